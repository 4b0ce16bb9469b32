"""Time histories as tracked observations (``workbench import-trajectory``).

The usual data of a real reconstruction are time histories: a PC-Crash or Virtual CRASH export,
or positions tracked on a video. This importer reads a CSV with a time, a position and a heading
per row (one vehicle per file, or a vehicle column), maps its column names and units to the
case's (``--columns t=time,x=X,y=Y,yaw=heading --units x=ft,y=ft,yaw=deg``), and writes a new case:
the given case with ``[observations.trajectory]`` pointing to a trajectory file in the case
format (``vehicle,t,x,y,yaw_deg,sigma_xy,sigma_yaw_deg``, times from the impact).

Rest positions. The last sample of a car still moving is an observation at its time, not where
the car stopped: the importer writes a ``[[observations.rest]]`` only for a car whose data show
it stopped, i.e. whose speed stayed below ``rest_speed`` (m/s) over the last ``rest_window``
seconds of its samples and its yaw rate below ``REST_YAW_RATE``; the rest position is then its last
sample, which is then not also a tracked sample (one measurement, counted once). The rest observations the
case had for the imported vehicles are replaced by these (the data are the source of their
paths); other vehicles' observations and delta-V are kept.

Samples before the impact (t < 0 after ``--impact-time`` is subtracted) are dropped: the model
starts at the impact (the number dropped is reported).
"""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench import io
from workbench.cases.case import load_case
from workbench.cases.schema import cell_number, number_text, read_limited, sigma_problem
from workbench.cases.trajectory_file import jump_problem
from workbench.cases.observation_checks import TRACKED_YAW_LIMIT_DEG
from workbench.cases.plausibility import case_warnings
from workbench.errors import InputError, Problem
from workbench.measured.import_checks import (DEFAULT_UNITS, approach_warnings, degrees_as_radians_warnings,
                                             first_sample_warnings, implied_speed_warnings, named_unit_problems,
                                             radians_warnings)

#: the importer's quantities -> the units they may be given in (factor to the case's unit)
UNITS = {
    "t": {"s": 1.0, "ms": 1e-3},
    "x": {"m": 1.0, "ft": 0.3048, "in": 0.0254, "cm": 0.01, "mm": 0.001},
    "y": {"m": 1.0, "ft": 0.3048, "in": 0.0254, "cm": 0.01, "mm": 0.001},
    "yaw": {"deg": 1.0, "rad": 180.0 / math.pi},
}
QUANTITIES = ("vehicle", "t", "x", "y", "yaw")
#: a car is at rest where its speed over the last REST_WINDOW_S of its data (the slope of its
#: positions, see at_rest) is below this (m/s): 3 standard errors of a parked car's slope at 3 cm of
#: noise and 10 Hz (more where the samples' sigma makes more: speed_limit), far under a rolling car's speed
REST_SPEED = 0.1
REST_WINDOW_S = 1.0
#: ... and its yaw rate below this (deg/s): 3 standard errors of the slope of a parked car's headings
#: at the default 2 deg tracking noise (11 samples over the 1-s window: 2 / 1.05 deg/s), well under a
#: spinning car's tens of degrees per second; more where the samples' noise makes more (yaw_rate_limit)
REST_YAW_RATE = 6.0
#: m/s^2: the gentle slowing (0.1 g) a rest told at a raised speed limit is checked against (import_trajectory)
REST_CHECK_DECEL = 0.981
#: the largest clock reading --impact-time may be (s): Unix time stays under it until 2286, and a
#: larger one leaves no precision for the samples' differences
MAX_CLOCK_S = 1e10

#: default sigmas of imported samples: position (m) and heading (deg), video-tracking order
SIGMA_XY = 0.10
SIGMA_YAW_DEG = 2.0
MAX_ROW_PROBLEMS = 10


@dataclass
class Imported:
    rows: list[dict]                 # trajectory rows in the case format
    at_rest: dict[str, bool]         # vehicle -> its data end at rest
    dropped_before_impact: int
    warnings: list[str] = field(default_factory=list)
    short: dict[str, bool] = field(default_factory=dict)   # vehicle -> too short a record to tell a stop
    sparse: dict[str, bool] = field(default_factory=dict)  # ... for too few samples in the last window
    rest_limit: dict[str, float] = field(default_factory=dict)   # vehicle -> the speed limit its rest was told at,
                                                                 # where above --rest-speed (m/s)

    def end_summary(self, vid: str, declared) -> str:
        """What the import made of the end of ``vid``'s data, for the terminal."""
        if vid in declared:
            return "declared at rest (--at-rest): its last sample is its rest position"
        if self.at_rest[vid]:
            lim = (f" (speed under {self.rest_limit[vid]:.2g} m/s, the rest test's limit at these sigmas)"
                   if vid in self.rest_limit else "")
            return f"at rest at the end of its data{lim}: its last sample is its rest position"
        if self.sparse.get(vid):
            return ("fewer than 3 samples in the last --rest-window, too few to tell whether it stopped: no rest "
                    "position (a longer --rest-window tells)")
        if self.short.get(vid):
            return "too short a record to tell whether it stopped: no rest position"
        return "still moving at the end of its data: no rest position"

    @property
    def carried(self) -> dict[str, int]:
        """Vehicle -> its tracked samples kept from the case (rows of a vehicle not in the data)."""
        from collections import Counter

        return dict(Counter(r["vehicle"] for r in self.rows if r["vehicle"] not in self.at_rest))


def parse_mapping(text: str | None, option: str, allowed) -> dict[str, str]:
    """``a=b,c=d`` -> {a: b, c: d}; keys must be in ``allowed``."""
    out: dict[str, str] = {}
    for part in (text or "").split(","):
        if not part.strip():
            continue
        key, sep, value = part.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise InputError(f"{part.strip()!r} is not NAME=VALUE", key=option)
        if key not in allowed:
            raise InputError(f"unknown quantity {key!r} (known: {', '.join(allowed)})", key=option)
        if key in out:  # the later one would silently win
            raise InputError(f"{key!r} is given twice ({out[key]!r} and {value!r})", key=option)
        out[key] = value
    return out


def unit_factors(units: dict[str, str]) -> dict[str, float]:
    out = {}
    for q in UNITS:
        u = units.get(q, DEFAULT_UNITS[q])
        if u not in UNITS[q]:
            raise InputError(f"unit {u!r} of {q} not known (known: {', '.join(UNITS[q])})", key="--units")
        out[q] = UNITS[q][u]
    return out


def column_names(columns: dict[str, str], header: list[str]) -> dict[str, str]:
    """Quantity -> the data's column read for it: ``--columns``' mapping, else the quantity's own name;
    yaw from ``yaw_deg`` where the file has no ``yaw`` (this workbench's own trajectory.csv, degrees)."""
    names = {q: columns.get(q, q) for q in QUANTITIES}
    if "yaw" not in columns and "yaw" not in header and "yaw_deg" in header:
        names["yaw"] = "yaw_deg"
    return names


def read_time_history(path: Path, columns: dict[str, str], units: dict[str, str], vehicle: str | None,
                      vehicle_ids: list[str], impact_time: float = 0.0, sigma_xy: float = SIGMA_XY,
                      sigma_yaw_deg: float = SIGMA_YAW_DEG) -> tuple[dict[str, np.ndarray], list[str], list[str]]:
    """The CSV's samples per vehicle as arrays (t s from the impact, x m, y m, yaw deg), in time
    order, its header's column names, and the warnings of its columns' named units (named_unit_problems); every bad cell is a problem naming the file, line and column
    (at most MAX_ROW_PROBLEMS), and so is a sample the car could not reach from its previous one
    (:func:`jump_problem`)."""
    file = str(path)
    factors = unit_factors(units)
    try:
        text = read_limited(path).decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"cannot read the time history: not UTF-8 text (byte {e.start})", file=file) from None
    except (OSError, ValueError) as e:
        raise InputError(f"cannot read the time history: {getattr(e, 'strerror', None) or e}", file=file) from None
    reader = csv.reader(text.splitlines())
    header = [c.strip() for c in next(reader, [])]
    if not any(header):
        raise InputError("the file is empty (expected a header line: vehicle,t,x,y,yaw or the columns that "
                         "--columns maps)", file=file)
    if len(header) == 1 and any(sep in header[0] for sep in ";\t"):
        raise InputError(f"line 1: one column {header[0]!r}: the values are separated by "
                         f"{'semicolons' if ';' in header[0] else 'tabs'}; this importer reads comma-separated "
                         "values (convert the file, e.g. save it as CSV with commas)", file=file)
    names = column_names(columns, header)
    if vehicle is not None:
        names.pop("vehicle")
        # its other cars' rows were all read as this one's (a 'Vehicle' column too: session 38's probe)
        same = [h for h in header if h.lower() == columns.get("vehicle", "vehicle").lower()]
        if same:
            raise InputError(f"the file has a {same[0]!r} column: --vehicle is for a file "
                             "of one vehicle; leave it out (or map the column with --columns vehicle=NAME)",
                             key="--vehicle", file=file)
    seen: dict[str, str] = {}
    for q, c in names.items():  # one column read as two quantities (x=X,y=X, or x=y) is a typo, never a path
        if c in seen:
            raise InputError(f"column {c!r} would be read as both {seen[c]} and {q} (a quantity not mapped "
                             "reads the column of its own name)", key="--columns")
        seen[c] = q
    missing = [f"{q} (column {c!r})" for q, c in names.items() if c not in header]
    if missing and any(map(_is_number, header)) and all(_is_number(c) or c in vehicle_ids for c in header if c):
        # (the hint was to give --vehicle: session 38's probe)
        raise InputError(f"line 1 is data, not a header (numbers and vehicle ids: {','.join(header)}): the file "
                         "needs a first line naming its columns (vehicle,t,x,y,yaw, or names that --columns maps)",
                         file=file)
    if missing:
        hint = "" if vehicle is not None or "vehicle" not in [m.split()[0] for m in missing] else \
            "; give --vehicle ID for a file of one vehicle, or map its column with --columns vehicle=NAME"
        raise InputError(f"line 1: no column for {', '.join(missing)} (the header is {','.join(header)}){hint}",
                         file=file, key="--columns")
    twice = [c for c in names.values() if header.count(c) > 1]
    if twice:   # which copy is the data? (the case loader's trajectory reader refuses the same)
        raise InputError(f"line 1: column(s) {', '.join(map(repr, twice))} appear more than once", file=file,
                         key="--columns")
    errors, named_warnings = named_unit_problems(names, units)
    if errors:
        raise InputError([Problem(file, "--units", e) for e in errors])
    index = {q: header.index(c) for q, c in names.items()}
    problems: list[Problem] = []
    n_bad, bad_lines = 0, set()   # problems, and the lines they are on (a row of 4 bad cells is one bad row)
    samples: dict[str, list[tuple[float, float, float, float]]] = {}

    def bad(line: int, msg: str) -> None:
        nonlocal n_bad
        n_bad += 1
        bad_lines.add(line)
        if n_bad <= MAX_ROW_PROBLEMS:
            problems.append(Problem(file, f"line {line}", msg))

    for row in reader:
        line = reader.line_num
        if not any(c.strip() for c in row):
            continue
        if len(row) != len(header):
            bad(line, f"{len(row)} values, but the header has {len(header)} columns")
            continue
        vid = vehicle if vehicle is not None else row[index["vehicle"]].strip()
        ok = vid in vehicle_ids
        if not ok:
            bad(line, f"column {names['vehicle']!r}: no vehicle of the case has id {vid!r} "
                      f"(vehicles: {', '.join(vehicle_ids)})")
        vals = []
        for q in ("t", "x", "y", "yaw"):
            cell = row[index[q]].strip()
            try:
                v = cell_number(cell)
            except ValueError as exc:
                bad(line, f"column {names[q]!r}: {cell!r} {number_text(cell, exc)}")
                ok = False
                vals.append(math.nan)
                continue
            if not math.isfinite(v):
                bad(line, f"column {names[q]!r}: {cell!r} is not a finite number")
                ok = False
            vals.append(v * factors[q])
        if ok and abs(vals[3]) > TRACKED_YAW_LIMIT_DEG:
            # the case loader's limit, said here at the input's line (it named the staged file: session 38's probe)
            bad(line, f"column {names['yaw']!r}: heading {row[index['yaw']].strip()} ({vals[3]:.6g} deg) is beyond "
                      f"+-{TRACKED_YAW_LIMIT_DEG:g} deg, the case format's limit (five turns of an unwrapped spin): "
                      "a typo, an offset of whole turns, or a unit (--units yaw=)")
            ok = False
        if not ok:
            continue
        vals[0] = round(vals[0] - impact_time, 9)   # ns: no "0.09999999999999998" in the file written
        prev = samples.get(vid)
        if prev and vals[0] <= prev[-1][0]:
            bad(line, f"column {names['t']!r}: time {row[index['t']].strip()} is not after the previous sample "
                      f"of vehicle {vid} (times must increase)")
            continue
        if prev:
            jump = jump_problem(prev[-1], vals, sigma_xy, sigma_yaw_deg)
            if jump:
                if "heading" in jump and factors["yaw"] != 1.0:   # the likeliest cause: the option itself
                    jump += " (--units yaw=rad was given: is the column in degrees?)"
                bad(line, f"columns {names['x']!r}, {names['y']!r}, {names['yaw']!r}: {jump} (vehicle {vid}; "
                          "each sample is compared with the car's last sample accepted)")
                continue
        samples.setdefault(vid, []).append(tuple(vals))
    if n_bad > MAX_ROW_PROBLEMS:
        shown = {int(p.key.split()[1]) for p in problems if p.key.startswith("line ")}
        problems.append(Problem(file, "", f"{n_bad - MAX_ROW_PROBLEMS} more problems not listed ({n_bad} in all, on "
                                          f"{len(bad_lines)} rows; {len(bad_lines - shown)} rows not shown)"))
    if problems:
        raise InputError(problems)
    if not samples:
        raise InputError("no samples (a header but no rows)", file=file)
    return {vid: np.array(rows, dtype=float) for vid, rows in samples.items()}, header, named_warnings


def _is_number(cell: str) -> bool:
    try:
        cell_number(cell.strip())
        return True
    except ValueError:
        return False


def too_short(s: np.ndarray, window: float = REST_WINDOW_S) -> bool:
    """Whether samples (t, ...) are too few, or span too short a time, to tell a stop: fewer than
    3, less than ``window`` seconds, or fewer than 3 in the last ``window`` seconds (1-Hz data in the
    default 1-s window: a stopped car was summed up as "still moving", its warning beside it saying "too
    short": session 40's probe)."""
    return len(s) < 3 or s[-1, 0] - s[0, 0] < window - 1e-9 or int((s[:, 0] >= s[-1, 0] - window - 1e-9).sum()) < 3


def sparse_window(s: np.ndarray, window: float = REST_WINDOW_S) -> bool:
    """Whether a record long enough to tell a stop has fewer than 3 samples in its last ``window`` seconds
    (sparse data: a longer --rest-window tells)."""
    return (len(s) >= 3 and s[-1, 0] - s[0, 0] >= window - 1e-9
            and int((s[:, 0] >= s[-1, 0] - window - 1e-9).sum()) < 3)


def _last(s: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """The samples (t, x, y, yaw deg) of the last ``window`` seconds, and their headings unwrapped (data
    wrapped into (-180, 180] read a car parked at 180 deg as turning at 33 deg/s: session 34's review)."""
    w = s[s[:, 0] >= s[-1, 0] - window - 1e-9]
    return w, np.degrees(np.unwrap(np.radians(w[:, 3])))


def rest_motion(s: np.ndarray, window: float = REST_WINDOW_S) -> tuple[float, float] | None:
    """(CG speed in m/s, yaw rate in deg/s) over the last ``window`` seconds of samples (t, x, y, yaw
    in deg): the least-squares slopes of x(t), y(t) and yaw(t); None where the data are too short
    to tell (:func:`too_short`)."""
    if too_short(s, window):
        return None
    w, yaw = _last(s, window)
    tk = w[:, 0] - w[:, 0].mean()
    vx, vy, r = ((tk @ q) / (tk @ tk) for q in (w[:, 1], w[:, 2], yaw))
    return math.hypot(vx, vy), abs(r)


def end_motion(s: np.ndarray, window: float, sigma_xy: float, sigma_yaw_deg: float):
    """(speed m/s, yaw rate deg/s, and 3 standard errors of each) at the last sample: the slope at t_end of
    a quadratic least-squares fit over the last ``window`` seconds (at least 4 samples), None if fewer.
    A quadratic, so that a car braking to a stop at the end of the data (`simulate`'s own export, rows
    ending at the stop) reads about 0, where the window's mean speed read 3.5 m/s (session 34's probe)."""
    w, yaw = _last(s, window)
    if len(w) < 4:
        return None
    tk = w[:, 0] - w[-1, 0]
    design = np.column_stack([np.ones_like(tk), tk, tk * tk])
    slope = np.linalg.pinv(design)[1]        # the fit's slope at t_end, as weights on the samples
    se = math.sqrt(slope @ slope)            # its standard error per unit of sample noise
    return (math.hypot(slope @ w[:, 1], slope @ w[:, 2]), abs(slope @ yaw), 3.0 * sigma_xy * se * math.sqrt(2.0),
            3.0 * sigma_yaw_deg * se)


def speed_limit(s: np.ndarray, sigma_xy: float, speed: float = REST_SPEED, window: float = REST_WINDOW_S) -> float:
    """m/s: ``speed`` (--rest-speed), or 3 standard errors of a parked car's speed over the window at the
    samples' noise where that is more (3 sigma / sqrt(sum (t - mean t)^2), the standard error of each of
    the two slopes; a parked car's speed, the length of two such slopes, exceeds it with probability
    exp(-9/2) = 1.1 %). Why: 0.1 m/s is 3 of them only near 3 cm at 10 Hz; at the default 10 cm a
    parked car read as at rest in 45 % of draws and its surveyed rest position was dropped (session 40's
    probe: 99.5 % at 3 cm, 89.8 % at 5 cm). With noise that large a car creeping at under the limit
    cannot be told from a parked one by its data."""
    return max(speed, _three_standard_errors(s, sigma_xy, window))


def _three_standard_errors(s: np.ndarray, sigma: float, window: float) -> float:
    """3 sigma / sqrt(sum (t - mean t)^2) over the last ``window`` seconds: three standard errors of a
    least-squares slope of samples of noise ``sigma`` (0 where the window has no spread of times)."""
    t = _last(s, window)[0][:, 0]
    tk = t - t.mean()
    return 3.0 * sigma / math.sqrt(tk @ tk) if tk @ tk > 0 else 0.0


def yaw_rate_limit(s: np.ndarray, sigma_yaw_deg: float, window: float = REST_WINDOW_S) -> float:
    """deg/s: REST_YAW_RATE, or 3 standard errors of the heading slope over the window at the samples'
    noise where that is more (3 sigma / sqrt(sum (t - mean t)^2)): 6 deg/s is 3 of them only at
    10 Hz and 2 deg, and at 5 deg of noise a fifth of parked cars read as turning (session 34's review)."""
    return max(REST_YAW_RATE, _three_standard_errors(s, sigma_yaw_deg, window))


def at_rest(s: np.ndarray, speed: float = REST_SPEED, window: float = REST_WINDOW_S,
            sigma_yaw_deg: float = SIGMA_YAW_DEG, sigma_xy: float = 0.0) -> bool:
    """Whether samples (t, x, y, yaw) end at rest: the data span at least ``window`` seconds and,
    over the last ``window`` seconds, the CG speed (the least-squares slope of x(t) and y(t)) is
    below :func:`speed_limit` (``speed`` or more at the samples' noise) and the yaw rate (the slope of
    yaw(t)) below :func:`yaw_rate_limit` (deg/s). A car whose data end while it moves or turns, or that
    has too short a record to tell, is not at rest. ``sigma_xy`` 0 (the default here; the import passes
    --sigma-xy): the speed limit is ``speed`` alone.

    Why a slope and not sample-to-sample speeds: tracking noise of sigma per sample makes a
    parked car's sample-to-sample speed sqrt(2) sigma / dt (0.42 m/s at 3 cm and 10 Hz), while
    the slope's standard error over n samples spread over the window is about
    sigma / (window sqrt(n / 12)) (0.03 m/s for 11 samples over 1 s): 0.1 m/s is then
    3 standard errors above a parked car and still under a car rolling to a stop. Why the yaw
    rate too: a car whose spin outlasts its slide stood still turning at 40 deg/s, and its last
    heading became its rest heading (session 34's probe)."""
    motion = rest_motion(s, window)
    return (motion is not None and motion[0] < speed_limit(s, sigma_xy, speed, window)
            and motion[1] < yaw_rate_limit(s, sigma_yaw_deg, window))


def import_samples(samples: dict[str, np.ndarray], sigma_xy: float, sigma_yaw_deg: float,
                   rest_speed: float = REST_SPEED, rest_window: float = REST_WINDOW_S,
                   declared_at_rest=()) -> Imported:
    """The rows of the new trajectory; a car ends at rest where its data show it (:func:`at_rest`)
    or the user declares it (``declared_at_rest``, --at-rest: seen to stop, or an export whose rows
    end at the stop, as `workbench simulate`'s trajectory.csv does)."""
    rows, rest, short, sparse, limit, dropped = [], {}, {}, {}, {}, 0
    for vid, s in samples.items():
        keep = s[:, 0] >= 0.0
        dropped += int((~keep).sum())
        s = s[keep]
        rest[vid] = len(s) > 0 and (vid in declared_at_rest or at_rest(s, rest_speed, rest_window, sigma_yaw_deg, sigma_xy))
        if rest[vid] and vid not in declared_at_rest and (lim := speed_limit(s, sigma_xy, rest_speed, rest_window)) > rest_speed:
            limit[vid] = lim   # a rest told at a limit above --rest-speed (large --sigma-xy): said by the import
        short[vid] = too_short(s, rest_window)
        sparse[vid] = sparse_window(s, rest_window)
        rows += [{"vehicle": vid, "t": float(t), "x": float(x), "y": float(y), "yaw_deg": float(yaw),
                  "sigma_xy": sigma_xy, "sigma_yaw_deg": sigma_yaw_deg} for t, x, y, yaw in s]
    return Imported(rows=rows, at_rest=rest, dropped_before_impact=dropped, short=short, sparse=sparse,
                    rest_limit=limit)


def check_within_t_max(samples: dict[str, np.ndarray], case, data, cols: dict, unit: dict) -> None:
    """InputError (exit 2) when a vehicle's samples run past the case's ``simulation.t_max`` after the
    impact: the case would not load (a tracked time outside the simulated span), and a time column
    in milliseconds read as seconds (``--units t=ms`` forgotten) is the usual cause: it failed, exit 1,
    only when the written case was loaded."""
    late = {vid: float(s[-1, 0]) for vid, s in samples.items() if len(s) and s[-1, 0] > case.t_max}
    if not late:
        return
    vid, t_end = max(late.items(), key=lambda kv: kv[1])
    # a time history in ms read as s: samples 10-100 "s" apart (tracking runs at 10-1000 Hz); real
    # seconds a second or more apart (a 1-Hz logger) are possible too, so both fixes are named, the
    # likelier first
    steps = np.concatenate([np.diff(s[:, 0]) for s in samples.values()])
    ms = "if the time column is in milliseconds, give --units t=ms"
    longer = "raise simulation.t_max in the case (at most 3600 s) or leave out the later samples"
    if unit.get("t", "s") != "s":
        hint = f"; {longer}"
    elif steps.size and float(np.median(steps)) >= 1.0:
        hint = f"; {ms}; else {longer}"
    else:
        hint = f"; {longer}; or, {ms}"
    raise InputError(f"vehicle {vid}'s samples run to {t_end:g} s after the impact, past the case's "
                     f"simulation.t_max = {case.t_max:g} s, where the simulation ends{hint}",
                     file=str(data), key=f"column {cols.get('t', 't')!r}")


def import_trajectory(data: str, case_path: str, out: str, *, columns: str | None = None,
                      units: str | None = None, vehicle: str | None = None, impact_time: float = 0.0,
                      sigma_xy: float = SIGMA_XY, sigma_yaw_deg: float = SIGMA_YAW_DEG, rest_speed: float = REST_SPEED,
                      rest_window: float = REST_WINDOW_S, at_rest_ids: str | None = None,
                      force: bool = False) -> tuple[Path, Imported]:
    """``workbench import-trajectory``: check everything, then write OUT.toml and OUT.trajectory.csv."""
    import tomli_w

    from workbench.loop.synth import _header_comment, trajectory_csv

    out_path = Path(out)
    if out_path.suffix != ".toml":
        raise InputError(f"{out!r}: the new case file must end in .toml", key="--out")
    if out_path.resolve() == Path(case_path).resolve():
        raise InputError(f"{out!r} is the input case; write the new case to another file", key="--out")
    for key, v in (("--sigma-xy", sigma_xy), ("--sigma-yaw-deg", sigma_yaw_deg), ("--rest-speed", rest_speed),
                   ("--rest-window", rest_window)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"must be a positive number, not {v!r}", key=key)
    for key, v, unit in (("--sigma-xy", sigma_xy, "m"), ("--sigma-yaw-deg", sigma_yaw_deg, "deg")):
        if sigma_problem(v, unit):  # 1e300 m gave the positions no weight, without a word
            raise InputError(sigma_problem(v, unit), key=key)
    if not (math.isfinite(impact_time) and abs(impact_time) <= MAX_CLOCK_S):
        # (1e300 left every sample at the same time, reported as times that do not increase)
        raise InputError(f"must be a time in the data's clock within +-{MAX_CLOCK_S:g} s (Unix time of 2286), "
                         f"not {impact_time!r}", key="--impact-time")
    stem = out_path.name[: -len(".toml")]
    traj_name = f"{stem}.trajectory.csv"
    # checked before any work: an existing case file is never replaced without --force
    outs = io.case_outputs([out_path, out_path.with_name(traj_name)], force=force, command="import-trajectory",
                           inputs=[data, case_path])
    case = load_case(case_path)
    cols = parse_mapping(columns, "--columns", QUANTITIES)
    unit = parse_mapping(units, "--units", tuple(UNITS))
    if unit.get("x", "m") != unit.get("y", "m"):   # one frame: "--units x=ft" alone read y in metres, 3.28x off
        raise InputError(f"x in {unit.get('x', 'm')} but y in {unit.get('y', 'm')}: the positions of one frame share "
                         f"a unit; give both (x={unit.get('x', unit.get('y'))},y={unit.get('x', unit.get('y'))})",
                         key="--units")
    if vehicle is not None and vehicle not in case.vehicle_ids:
        raise InputError(f"no vehicle of the case has id {vehicle!r} (vehicles: {', '.join(case.vehicle_ids)})",
                         key="--vehicle")
    samples, header, named_warnings = read_time_history(Path(data), cols, unit, vehicle, case.vehicle_ids,
                                                        impact_time, sigma_xy, sigma_yaw_deg)
    check_within_t_max(samples, case, data, cols, unit)
    declared = [v.strip() for v in (at_rest_ids or "").split(",") if v.strip()]
    unknown = [v for v in declared if v not in samples]
    if unknown:
        raise InputError(f"no vehicle of the data has id {', '.join(map(repr, unknown))} (vehicles in the data: "
                         f"{', '.join(samples) or 'none'})", key="--at-rest")
    # a car whose samples all lie before the impact is not in these data: its observations in the case
    # stay (session 32's probe: its 15 tracked samples and its rest position were dropped, exit 0)
    before = {vid: len(s) for vid, s in samples.items() if not np.any(s[:, 0] >= 0.0)}
    if len(before) == len(samples):   # no car has a sample after the impact: the error below says so
        before = {}
    if before:
        if said := [v for v in declared if v in before]:
            raise InputError(f"{', '.join(said)}: every sample of it is before the impact (t < 0), so it has no "
                             "sample to be at rest at", key="--at-rest")
        samples = {vid: s for vid, s in samples.items() if vid not in before}
    imp = import_samples(samples, sigma_xy, sigma_yaw_deg, rest_speed, rest_window, declared)
    if not imp.rows:
        # with the data's clock span (session 38's probe: --impact-time 500 meant as ms with --units t=ms)
        t = np.concatenate([s_[:, 0] for s_ in samples.values()]) + impact_time if samples else np.zeros(0)
        span = f"; the data's clock runs {t.min():g} to {t.max():g} s" if t.size else ""
        raise InputError(f"no samples at or after the impact (t >= 0; see --impact-time, in seconds of the data's "
                         f"clock whatever --units t= says{span})", file=str(data))
    imp.dropped_before_impact += sum(before.values())
    imp.warnings = (named_warnings + [f"{vid}: all {n} of its samples are before the impact (t < 0): not imported; "
                                      f"the case's observations of {vid} are kept" for vid, n in before.items()]
                    + radians_warnings(samples, unit, column_names(cols, header)["yaw"])
                    + degrees_as_radians_warnings(samples, unit, column_names(cols, header)["yaw"])
                    + first_sample_warnings(case, imp.rows) + implied_speed_warnings(case, samples)
                    + approach_warnings(case, samples, impact_time))
    # a declaration the data contradict: a typo in --at-rest makes a moving car's last sample a rest position
    for vid in declared:
        end = end_motion(samples[vid][samples[vid][:, 0] >= 0.0], rest_window, sigma_xy, sigma_yaw_deg)
        if end is not None and (end[0] > max(rest_speed, end[2]) or end[1] > max(REST_YAW_RATE, end[3])):
            imp.warnings.append(f"{vid}: declared at rest (--at-rest), though at the end of its data it moves at "
                                f"{end[0]:.3g} m/s and turns at {end[1]:.3g} deg/s: its last sample is made its rest "
                                "position all the same")
    # a rest told at a limit above --rest-speed (large --sigma-xy): the limit is said in the summary, and warned of
    # where a car still moving at it and slowing gently (REST_CHECK_DECEL) would end more than --sigma-xy beyond
    # its last sample (the review of session 40: at 1 m of noise a car rolling at 2 m/s read as at rest in 156 of
    # 200 draws; at the default 10 cm the limit, 0.29 m/s, leaves 4 cm)
    for vid, lim in imp.rest_limit.items():
        if lim * lim / (2.0 * REST_CHECK_DECEL) > sigma_xy:
            imp.warnings.append(f"{vid}: at rest by its data at --sigma-xy {sigma_xy:g} m, which cannot tell a car "
                                f"moving at under {lim:.2g} m/s over the last {rest_window:g} s from a parked one "
                                "(3 standard errors of the speed there; slowing at 0.1 g from that speed a car "
                                f"goes {lim * lim / (2.0 * REST_CHECK_DECEL):.2g} m more): a longer --rest-window "
                                "tells more; its last sample is its rest position")
    text = Path(case_path).read_text(encoding="utf-8-sig")
    d = tomllib.loads(text)
    obs = dict(d.get("observations", {}))
    rest = [r for r in obs.get("rest", []) if r.get("vehicle") not in samples]
    for r in obs.get("rest", []):
        if r.get("vehicle") in samples and not imp.at_rest[r["vehicle"]]:
            # dropped, and none in its place: said, since it may be a surveyed position of these data
            motion = rest_motion(samples[r["vehicle"]][samples[r["vehicle"]][:, 0] >= 0.0], rest_window)
            s_ = samples[r["vehicle"]][samples[r["vehicle"]][:, 0] >= 0.0]
            why = (f"its last {rest_window:g} s hold fewer than 3 samples, too few to tell whether it stopped (a "
                   "longer --rest-window tells)" if sparse_window(s_, rest_window) else
                   "its record is too short to tell whether it stopped" if motion is None else
                   f"its data do not end at rest (over their last {rest_window:g} s it moves at {motion[0]:.3g} "
                   f"m/s and turns at {motion[1]:.3g} deg/s)")
            imp.warnings.append(
                f"the case's rest position of {r['vehicle']} (x {r.get('x')}, y {r.get('y')}) is not carried "
                f"over: {why}, so the new case has no rest position for it (add the surveyed one back by hand "
                "if it belongs to these data, or give --at-rest)")
    for names, what in ((("sigma_xy", "sigma_yaw_deg"), f"every sample gets --sigma-xy {sigma_xy:g} m and "
                                                        f"--sigma-yaw-deg {sigma_yaw_deg:g}"),
                        (("point_x", "point_y"), "every sample is taken as the CG's")):
        unread = [c for c in names if c in header and c not in cols.values()]
        if unread:
            imp.warnings.append(f"the data's column(s) {', '.join(unread)} are not read: {what}")
    for vid, s in samples.items():
        if imp.at_rest[vid]:
            mine = [r for r in imp.rows if r["vehicle"] == vid]
            last = mine[-1]
            # the last sample becomes the rest position and leaves the tracked rows (unless it is the car's
            # only one): one measurement counted once; it was both, the same residual twice once the
            # simulated car rests (session 34's probe)
            if len(mine) > 1:
                imp.rows.remove(last)
            # a rest heading in (-180, 180]: the tracked rows may run to +-1800 deg unwrapped (a spin), a
            # rest position only to +-720, and residuals compare headings modulo 360 (an unwrapped 900
            # deg was exit 1 naming a staging folder); math.remainder is exact (180 - (180 - y) % 360
            # wrote 7.7246000000000095 for 7.7246)
            yaw = math.remainder(last["yaw_deg"], 360.0)
            rest.append({"vehicle": vid, "x": last["x"], "y": last["y"], "yaw_deg": 180.0 if yaw == -180.0 else yaw,
                         "sigma_xy": sigma_xy, "sigma_yaw_deg": sigma_yaw_deg})
    obs["rest"] = rest
    if not rest:
        obs.pop("rest")
    # the case's tracked samples of vehicles not in these data stay (session 30's probe: a second car's
    # track, imported alone, deleted the first car's without a word; docs: other observations are kept)
    tr = case.observations.trajectory if case.observations is not None else None
    carried = [] if tr is None else [
        {"vehicle": str(v), "t": float(t), "x": float(x), "y": float(y), "yaw_deg": math.degrees(w),
         "sigma_xy": float(sx), "sigma_yaw_deg": math.degrees(sw), "point_x": float(px), "point_y": float(py)}
        for v, t, x, y, w, sx, sw, px, py in zip(tr.vehicle, tr.t, tr.x, tr.y, tr.yaw, tr.sigma_xy, tr.sigma_yaw,
                                                 tr.point_x, tr.point_y) if str(v) not in samples]
    imp.rows = imp.rows + carried
    obs["trajectory"] = {"file": traj_name, "source": f"imported from {Path(data).name} by workbench "
                         f"import-trajectory (columns {columns or 'as named'}, units {units or 'SI, yaw deg'})"
                         + (f"; the tracked samples of {', '.join(imp.carried)} kept from {Path(case_path).name}"
                            if imp.carried else "")}
    from workbench.cases.vehicle_table import absolute_vehicle_table

    absolute_vehicle_table(d, Path(case_path))
    d["observations"] = obs
    moving = [v for v, r in imp.at_rest.items() if not r]
    head = [f"# Made by `workbench import-trajectory` from {Path(case_path).name} and {Path(data).name}: the",
            "# time history became [observations.trajectory]; "
            + (f"vehicles still moving at the end of their data ({', '.join(moving)}) have no rest position."
               if moving else "every imported vehicle ends at rest (its last sample is its rest position)."),
            "# Comments of the original file are not kept, except its header:", "#"]
    head += ["# | " + line.lstrip("#").lstrip() if line.strip("#").strip() else "# |"
             for line in _header_comment(text)]
    with outs:
        outs.write_text(traj_name, trajectory_csv(imp.rows))
        outs.write_text(out_path.name, "\n".join(head) + "\n\n" + tomli_w.dumps(d))
        try:
            made = load_case(outs.staged(out_path.name))
        except InputError as exc:
            if any(p.key == "observations.trajectory.file" for p in exc.problems):
                # the data themselves break a check of the case (a first sample no car can reach from
                # the case's impact position: feet read as metres, another frame): the input's fault
                raise InputError([Problem(str(data), "", f"the case made from it does not load: {p.message}; "
                                          "check --units, --impact-time and whether the data and the case "
                                          "share one frame") for p in exc.problems]) from None
            raise RuntimeError(f"the case made for {out_path} does not load: {exc}") from None  # a bug: exit 1
        # what `simulate` would say of the case made (a sigma of 30 m: centimetres typed as metres?)
        imp.warnings += [w for w in case_warnings(made) if w not in imp.warnings]
    return out_path, imp
