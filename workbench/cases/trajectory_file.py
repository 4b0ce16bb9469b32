"""A case's trajectory file (observations.trajectory.file): tracked points, read and checked.

The file must lie inside the case's folder (or a ``--data-root``), is read in
bounded chunks (schema.MAX_FILE_BYTES), and messages never quote its text beyond
short tokens: a path to some other file must not leak that file's lines.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from .case import Trajectory
from .schema import MAX_FILE_BYTES, Walker, cell_number, near, number_text, read_limited, sigma_problem

#: at most this many bad rows of a trajectory file are reported one by one
MAX_ROW_PROBLEMS = 20

#: text from a data file shown in a message only if it looks like this (never a line of some other file)
_SHOWN_RE = re.compile(r"[A-Za-z0-9_.+-]{1,32}")


def _shown(text: str) -> str:
    """``text`` from a file, quoted, if it is a short printable token; else only its length."""
    return repr(text) if _SHOWN_RE.fullmatch(text) else f"({len(text)} characters, not shown)"


def _inside(path: Path, folders: list[Path]) -> bool:
    real = path.resolve()
    return any(real == f or f in real.parents for f in (f.resolve() for f in folders))


#: trajectory CSV columns -> (required, default); yaw in degrees, converted on reading
TRAJECTORY_COLUMNS = {
    "vehicle": (True, None),
    "t": (True, None),
    "x": (True, None),
    "y": (True, None),
    "yaw_deg": (True, None),
    "sigma_xy": (False, 0.10),
    "sigma_yaw_deg": (False, 2.0),
    "point_x": (False, 0.0),
    "point_y": (False, 0.0),
}
TRAJECTORY_SIGMAS = ("sigma_xy", "sigma_yaw_deg")


def jump_problem(prev: tuple, cur: tuple, sigma_xy: float, sigma_yaw_deg: float,
                 points: tuple = ((0.0, 0.0), (0.0, 0.0))) -> str | None:
    """Why two consecutive samples (t, x, y, yaw deg) of one car cannot both be right, or None: the
    car would move faster than the physical limit of a CG speed, or turn faster than that of a yaw
    rate (workbench/cases/plausibility.py), by more than the tracking noise allows (6 sigma of a
    difference of two samples, sqrt(2) sigma each). A mis-tracked sample, a typing error, or two
    cars' rows under one id.

    ``points``: the tracked points of the two samples in the body frame (point_x, point_y; the CG
    is (0, 0)). With x_i = c_i + R_i p_i, x_2 - x_1 = (c_2 - c_1) + R_2 (p_2 - p_1) + (R_2 - R_1) p_1,
    and |R_2 - R_1| = 2 sin(dyaw / 2) <= min(yaw rate dt, 2): two points of one car tracked at one
    instant may lie |p_2 - p_1| apart."""
    from workbench.cases.plausibility import QUANTITIES

    dt = max(cur[0] - prev[0], 0.0)
    (p1x, p1y), (p2x, p2y) = points
    r_max = QUANTITIES["yaw_rate"].hard[1]
    d = math.hypot(cur[1] - prev[1], cur[2] - prev[2])
    reach = (QUANTITIES["speed"].hard[1] * dt + math.hypot(p2x - p1x, p2y - p1y)
             + math.hypot(p1x, p1y) * min(r_max * dt, 2.0) + 6.0 * math.sqrt(2.0) * sigma_xy)
    if d > reach:
        speed = f"{d / dt:.4g} m/s" if dt > 0 else "at one time"
        return (f"the car moves {d:.4g} m in {dt:.4g} s since its previous sample ({speed}; the physical "
                f"limit of a CG speed and 6 sigma of tracking noise allow {reach:.3g} m): a mis-tracked sample, "
                "a typing error or two cars under one id")
    turn = abs((cur[3] - prev[3] + 180.0) % 360.0 - 180.0)
    reach = math.degrees(r_max) * dt + 6.0 * math.sqrt(2.0) * sigma_yaw_deg
    if turn > reach:
        return (f"the heading turns {turn:.4g} deg in {dt:.4g} s since the previous sample (the physical limit of "
                f"a yaw rate and 6 sigma of tracking noise allow {reach:.3g} deg): a mis-tracked heading or a "
                "heading in degrees read as radians")
    return None


def read_trajectory(w: Walker, case_path: Path, d: dict, vehicle_ids: list[str],
                     data_root: Path | None = None, t_max: float | None = None) -> Trajectory | None:
    where = "observations.trajectory.file"
    if d["file"] is None:
        return None
    if "\0" in d["file"]:  # (open() raised "embedded null byte": exit 1)
        w.add(where, "the file name contains a NUL character, which no file name can hold")
        return None
    folders = [case_path.parent] + ([Path(data_root)] if data_root is not None else [])
    path = (case_path.parent / d["file"]) if not Path(d["file"]).is_absolute() else Path(d["file"])
    if not _inside(path, folders):
        w.add(where, f"trajectory file {d['file']!r} lies outside the case's folder"
              + (f" and --data-root {data_root}" if data_root is not None else "")
              + "; a case reads data only from beside it (or give --data-root)")
        return None
    try:
        found = path.is_file()
    except OSError as e:  # a name too long for the file system (is_file raises rather than say False)
        w.add(where, f"trajectory file name cannot be looked up: {e.strerror or type(e).__name__}")
        return None
    if not found:
        w.add(where, f"trajectory file {d['file']!r} not found (looked for {path})")
        return None
    try:
        text = read_limited(path, MAX_FILE_BYTES).decode("utf-8-sig")
    except ValueError as e:  # too large, or not UTF-8 (UnicodeDecodeError)
        w.add(where, f"trajectory file {d['file']!r} "
              + (f"is not UTF-8 text (byte {e.start})" if isinstance(e, UnicodeDecodeError) else str(e)))
        return None
    except OSError as e:
        w.add(where, f"cannot read trajectory file {d['file']!r}: {e.strerror or type(e).__name__}")
        return None
    rows = csv.reader(text.splitlines())
    name = d["file"]
    header = next(rows, None)
    if header is None or not any(c.strip() for c in header):
        w.add(where, f"trajectory file {name!r} is empty (expected a header "
              + ",".join(c for c, (req, _) in TRAJECTORY_COLUMNS.items() if req) + ")")
        return None
    header = [c.strip() for c in header]
    bad_header = False
    for k, c in enumerate(header, 1):
        if c not in TRAJECTORY_COLUMNS:
            shown = _SHOWN_RE.fullmatch(c) is not None
            w.add(where, f"{name} line 1: unknown column " + (repr(c) if shown else f"{k} {_shown(c)}")
                  + (near(c, TRAJECTORY_COLUMNS, "columns") if shown else
                     f" (columns: {', '.join(TRAJECTORY_COLUMNS)})"))
            bad_header = True
        elif header.count(c) > 1:
            w.add(where, f"{name} line 1: column {c!r} appears more than once")
            bad_header = True
    missing = [c for c, (req, _) in TRAJECTORY_COLUMNS.items() if req and c not in header]
    if missing:
        w.add(where, f"{name} line 1: missing required column(s) {', '.join(missing)}")
        bad_header = True
    if bad_header:
        return None
    cols: dict[str, list] = {c: [] for c in TRAJECTORY_COLUMNS}
    last_t: dict[str, tuple[float, int]] = {}  # per vehicle: the latest time and its line
    last_row: dict[str, tuple] = {}  # per vehicle: its last good row's (t, x, y, yaw_deg), point and sigmas
    seen: dict[tuple, int] = {}  # (vehicle, t, point) -> its line
    n_bad = 0

    def bad(line: int, msg: str) -> None:
        nonlocal n_bad
        n_bad += 1
        if n_bad <= MAX_ROW_PROBLEMS:
            w.add(where, f"{name} line {line}: {msg}")

    for row in rows:
        line = rows.line_num
        if not any(c.strip() for c in row):
            continue  # blank line
        if len(row) != len(header):
            bad(line, f"{len(row)} values, but the header has {len(header)} columns")
            continue
        values: dict[str, Any] = {}
        ok = True
        for c, cell in zip(header, row):
            cell = cell.strip()
            if c == "vehicle":
                if cell not in vehicle_ids:
                    bad(line, f"no vehicle has id {_shown(cell)} (vehicles: {', '.join(vehicle_ids) or 'none'})")
                    ok = False
                values[c] = cell
                continue
            if cell == "":
                if TRAJECTORY_COLUMNS[c][0]:
                    bad(line, f"column {c!r} has no value")
                    ok = False
                continue  # optional column left empty: its default
            try:
                x = cell_number(cell)
            except ValueError as exc:
                bad(line, f"column {c!r}: {_shown(cell)} {number_text(cell, exc)}")
                ok = False
                continue
            if not math.isfinite(x):
                bad(line, f"column {c!r}: {_shown(cell)} is not a finite number")
                ok = False
            elif c in TRAJECTORY_SIGMAS and (msg := sigma_problem(x, "m" if c == "sigma_xy" else "deg")):
                bad(line, f"column {c!r}: a standard deviation {msg}")
                ok = False
            elif c == "t" and not (0 <= x <= (t_max if t_max is not None else math.inf)):
                bad(line, f"column 't': time {x:g} s is outside the simulated span, 0 to "
                          + (f"simulation.t_max = {t_max:g} s" if t_max is not None else "simulation.t_max"))
                ok = False
            values[c] = x
        if ok and "t" in values:
            vid = values.get("vehicle")
            if vid in last_t and values["t"] < last_t[vid][0]:
                bad(line, f"column 't': time {values['t']:g} s of vehicle {vid} goes back from "
                          f"{last_t[vid][0]:g} s (line {last_t[vid][1]}); a vehicle's rows must be in time order")
                ok = False
            else:
                last_t[vid] = (values["t"], line)
        if ok:
            row_of = {c: values.get(c, default) for c, (_, default) in TRAJECTORY_COLUMNS.items()}
            here = (tuple(row_of[c] for c in ("t", "x", "y", "yaw_deg")), (row_of["point_x"], row_of["point_y"]),
                    (row_of["sigma_xy"], row_of["sigma_yaw_deg"]))
            if vid in last_row:
                before = last_row[vid]
                jump = jump_problem(before[0], here[0], max(before[2][0], here[2][0]), max(before[2][1], here[2][1]),
                                    (before[1], here[1]))
                if jump:
                    bad(line, f"{jump} (vehicle {vid})")
                    ok = False
            key = (vid, here[0][0], here[1])
            if ok and key in seen:
                # a row given twice (a copy-paste, a merged export) would count at double weight
                bad(line, f"repeats the vehicle, time and tracked point of line {seen[key]} ({vid} at "
                          f"{here[0][0]:g} s): each is one observation; average the two rows or drop one")
                ok = False
            elif ok:
                seen[key] = line
        if not ok:
            continue
        last_row[vid] = here
        for c, (_, default) in TRAJECTORY_COLUMNS.items():
            cols[c].append(values.get(c, default))
    if n_bad > MAX_ROW_PROBLEMS:
        w.add(where, f"{name}: {n_bad - MAX_ROW_PROBLEMS} more bad rows not listed ({n_bad} in all)")
    if n_bad:
        return None
    if not cols["t"]:
        w.add(where, f"trajectory file {name!r} has a header but no rows")
        return None
    f = {c: np.asarray(v, dtype=float) for c, v in cols.items() if c != "vehicle"}
    return Trajectory(
        file=path, source=d["source"], vehicle=np.asarray(cols["vehicle"], dtype=str),
        t=f["t"], x=f["x"], y=f["y"], yaw=np.radians(f["yaw_deg"]),
        sigma_xy=f["sigma_xy"], sigma_yaw=np.radians(f["sigma_yaw_deg"]),
        point_x=f["point_x"], point_y=f["point_y"],
    )
