"""The two inputs of ``workbench import-table``, read and checked: the test table and the
vehicle-specification file.

Owns the table's columns (:data:`TABLE_COLUMNS`, units in the names; :func:`read_table`) and
the specification's keys, units and defaults (:data:`DEFAULTS`, :func:`read_specs`). The
vehicles' data come from the shipped vehicle table (:mod:`workbench.cases.vehicle_table`),
to which the specification file may add entries. Every problem is reported with the file
and key, all in one round. How the two make a case file:
:mod:`workbench.measured.import_table`.
"""

from __future__ import annotations

import csv
import difflib
import math
import re
from pathlib import Path
from typing import Any

from workbench.cases.addressing import MPH
from workbench.cases.loader import ID_RE
from workbench.cases.plausibility import QUANTITIES
from workbench.cases.schema import cell_number, number_text, read_toml, sigma_problem
from workbench.cases.vehicle_table import DEFAULT_TABLE, parse_vehicles, read_vehicle_table
from workbench.errors import InputError, Problem
from workbench.params import span

FT = 0.3048
MPH_KMH = 1.609344

TABLE_COLUMNS = (
    "test", "type", "vehicle_1", "vehicle_2", "v1_impact_mph", "v2_impact_mph", "relative_heading_deg",
    "v1_dx_ft", "v1_dy_ft", "v1_dyaw_deg", "v2_dx_ft", "v2_dy_ft", "v2_dyaw_deg",
    "v1_delta_v_mph", "v2_delta_v_mph",
)
TEXT_COLUMNS = ("test", "type", "vehicle_1", "vehicle_2")
FACES = ("front", "rear", "left", "right")
NOTE_RE = re.compile(r"^(?P<name>.*?)\s*\((?P<note>[^()]*)\)\s*$")

#: defaults of the observation model and the bounds; each can be set in [defaults]
DEFAULTS: dict[str, Any] = {
    "ids": ["A", "B"],
    "friction_prior": [0.75, 0.05],
    "friction_prior_note": "dry asphalt, as from a skid test at the scene (mean 0.75, sd 0.05); "
                           "docs/physics.md gives 0.7-0.8 for dry asphalt",
    "delta_v_sigma_percent": 10.0,
    "delta_v_sigma_min_kmh": 1.0,
    "delta_v_note": "sigma 10 % of the value: accelerometer-integrated delta-V of a 1970s test",
    "rest_sigma_xy_m": 0.1 * FT,
    "rest_sigma_yaw_deg": 1.0,
    "rest_note": "sigma one unit of the table's last digit: 0.1 ft (0.030 m) for x and y, 1 deg for yaw",
    "displacement_frame": "vehicle",
    "speed_bounds_kmh": [5.0, 100.0],
    "speed_start_kmh": 50.0,
    "e_n_bounds": [0.0, 1.0],
    "e_t_bounds": [-1.0, 1.0],
    "friction_bounds": [0.0, 1.0],
    "steer_bounds_deg": [-45.0, 45.0],
    "slip_bounds": [0.0, 1.0],
    "e_n_start": 0.2,
    "e_t_start": 0.0,
    "friction_start": 0.75,
    "steer_start_deg": 0.0,
    "slip_start": 0.1,
    "dt": 0.01,
    "t_max": 20.0,
    "table_source": "",
}
TEST_KEYS = ("title", "heading_2_deg", "contact_1", "contact_2", "normal", "priors", "prior_notes", "notes",
             "geometry_notes", "parameters", "start")
CONTACT_KEYS = ("face", "offset_m")


FACE_NORMAL = {"front": (1.0, 0.0), "rear": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}


# --------------------------------------------------------------------------- reading the table

def read_table(path: Path, test: str | None = None) -> list[dict]:
    """Rows of a test table as dicts (numbers as float); InputError naming file, line and column.

    ``test``: only that test's row must be complete; another row's bad or empty cells are left out of
    it (it keeps its line and test name): a table of staged tests often lacks a value for some test,
    and one empty cell blocked importing every other (session 34's probe)."""
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError("test table not found", file=file) from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read the test table: {e}", file=file) from None
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if header is None or not any(c.strip() for c in header):
        raise InputError("the test table is empty (expected a header: " + ",".join(TABLE_COLUMNS) + ")", file=file)
    header = [c.strip() for c in header]
    if len(header) == 1 and any(sep in header[0] for sep in ";\t"):   # as import-trajectory says it
        raise InputError(f"line 1: one column {header[0]!r}: the values are separated by "
                         f"{'semicolons' if ';' in header[0] else 'tabs'}; this importer reads comma-separated "
                         "values (convert the file, e.g. save it as CSV with commas)", file=file)
    problems = []
    missing = [c for c in TABLE_COLUMNS if c not in header]
    if missing:
        problems.append(Problem(file, "line 1", "missing column(s) " + ", ".join(missing)))
    twice = sorted({c for c in header if c and header.count(c) > 1})
    if twice:   # the later copy would silently win (a pasted column changed [measured])
        problems.append(Problem(file, "line 1", "column(s) " + ", ".join(twice) + " appear more than once"))
    unknown = [c for c in header if c not in TABLE_COLUMNS]
    if unknown:
        close = {c: difflib.get_close_matches(c, missing, n=1, cutoff=0.6) for c in unknown}
        problems.append(Problem(file, "line 1", "unknown column(s) " + ", ".join(
            c + (f" (did you mean {close[c][0]!r}?)" if close[c] else "") for c in unknown)
            + " (columns: " + ",".join(TABLE_COLUMNS) + ")"))
    if problems:
        raise InputError(problems)
    rows = []
    for row in reader:
        line = reader.line_num
        if not any(c.strip() for c in row):
            continue
        # another test's problems are not this import's (its first cell, `test`, read even from a short row)
        other = test is not None and "test" in header and len(row) > header.index("test") and \
            row[header.index("test")].strip() != test
        mine = problems if not other else []
        if len(row) != len(header):
            mine.append(Problem(file, f"line {line}", f"{len(row)} values, but the header has {len(header)}"))
            if other:   # kept by its name, for the list of tests an unknown --test gets
                rows.append({"_line": line, "test": row[header.index("test")].strip()})
            continue
        d: dict[str, Any] = {"_line": line}
        for c, cell in zip(header, row):
            cell = cell.strip()
            if c in TEXT_COLUMNS:
                if not cell:
                    mine.append(Problem(file, f"line {line}, column {c}", "no value"))
                d[c] = cell
                continue
            try:
                v = cell_number(cell)
            except ValueError as exc:
                mine.append(Problem(file, f"line {line}, column {c}", f"{cell!r} {number_text(cell, exc)}"))
                continue
            if not math.isfinite(v):
                mine.append(Problem(file, f"line {line}, column {c}", f"{cell!r} is not a finite number"))
                continue
            if (c.endswith("_impact_mph") or c.endswith("_delta_v_mph")) and v < 0:
                mine.append(Problem(file, f"line {line}, column {c}", f"a speed must not be negative, not {v:g}"))
            elif c.endswith("_mph") and (msg := QUANTITIES["speed"].hard_problem(v * MPH, MPH, "mph")):
                mine.append(Problem(file, f"line {line}, column {c}", msg))
            elif c.endswith(("_dx_ft", "_dy_ft")) and (msg := QUANTITIES["position"].hard_problem(v * FT, FT, "ft")):
                # named here, at its cell: the generated case's rest position would fail to load,
                # and that message named the specification file and a key of a case not yet written
                mine.append(Problem(file, f"line {line}, column {c}", msg))
            d[c] = v
        rows.append(d)
    if problems:
        raise InputError(problems)
    if not rows:
        raise InputError("the test table has a header but no rows", file=file)
    return rows


def split_name(name: str) -> tuple[str, str]:
    """'1974 Ford Pinto (parked)' -> ('1974 Ford Pinto', 'parked')."""
    m = NOTE_RE.match(name)
    return (m["name"], m["note"].strip()) if m else (name, "")


# --------------------------------------------------------------------------- reading the specification

def _num(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


def _pair(v) -> bool:
    return isinstance(v, list) and len(v) == 2 and all(_num(x) for x in v)


def read_specs(path: Path) -> dict:
    """The specification file, checked; InputError names the file and the key."""
    file = str(path)
    _, data = read_toml(path, "vehicle-specification")
    problems: list[Problem] = []

    def bad(key, msg):
        problems.append(Problem(file, key, msg))

    for k in data:
        if k not in ("format", "defaults", "vehicles", "tests"):
            bad(k, "unknown key (known: format, defaults, vehicles, tests)")
    defaults = dict(DEFAULTS)
    given = data.get("defaults", {})
    if not isinstance(given, dict):
        bad("defaults", "must be a table")
        given = {}
    for k, v in given.items():
        if k not in DEFAULTS:
            import difflib
            close = difflib.get_close_matches(k, DEFAULTS, n=1)
            bad(f"defaults.{k}", "unknown key" + (f"; did you mean {close[0]!r}?" if close else ""))
            continue
        want = DEFAULTS[k]
        ok = (isinstance(v, str) if isinstance(want, str) else
              (_pair(v) if isinstance(want, list) and len(want) == 2 and _num(want[0]) else
               (isinstance(v, list) and all(isinstance(x, str) for x in v)) if isinstance(want, list) else _num(v)))
        if not ok:
            bad(f"defaults.{k}", f"must be {'a string' if isinstance(want, str) else 'a list of two numbers' if isinstance(want, list) and _num(want[0]) else 'a list of strings' if isinstance(want, list) else 'a number'}, not {v!r}")
            continue
        defaults[k] = v
    if defaults["displacement_frame"] not in ("vehicle", "global"):
        bad("defaults.displacement_frame", "must be 'vehicle' or 'global'")
    if len(defaults["ids"]) != 2 or len(set(defaults["ids"])) != 2:
        bad("defaults.ids", "must be two distinct vehicle ids")
    for v in defaults["ids"]:
        # here, as the case loader would judge them (session 38's probe: an id 'A.1' was reported as
        # "a prior for a name that is not a parameter" of the test, the id itself never named)
        if isinstance(v, str) and not ID_RE.fullmatch(v):
            bad("defaults.ids", f"{v!r} is not a valid vehicle id (a letter, then letters, digits, _ or -)")
    # the observation model and the search ranges as the case loader will judge them (a start of
    # 500 km/h in bounds of 5-100 and a delta-V sigma of -10 % were written into the case)
    for k in ("delta_v_sigma_percent", "delta_v_sigma_min_kmh"):
        if k in given and _num(defaults[k]) and not defaults[k] > 0:
            bad(f"defaults.{k}", f"must be positive, not {defaults[k]!r}")
    for k in ("dt", "t_max"):   # the case's physical limits, at the key the user wrote (not the case's)
        if k in given and _num(defaults[k]) and (msg := QUANTITIES[k].hard_problem(defaults[k])):
            bad(f"defaults.{k}", msg)
    for k, unit in (("rest_sigma_xy_m", "m"), ("rest_sigma_yaw_deg", "deg")):
        if k in given and _num(defaults[k]) and sigma_problem(defaults[k], unit):
            bad(f"defaults.{k}", sigma_problem(defaults[k], unit))
    for start, bounds in (("speed_start_kmh", "speed_bounds_kmh"), ("e_n_start", "e_n_bounds"),
                          ("e_t_start", "e_t_bounds"), ("friction_start", "friction_bounds"),
                          ("steer_start_deg", "steer_bounds_deg"), ("slip_start", "slip_bounds")):
        if not ({start, bounds} & set(given)) or not (_num(defaults[start]) and len(defaults[bounds]) == 2
                                                       and all(map(_num, defaults[bounds]))):
            continue
        lo, hi = defaults[bounds]
        if not lo < hi:
            bad(f"defaults.{bounds}", f"must be [low, high] with low < high, not {defaults[bounds]!r}")
        elif not lo <= defaults[start] <= hi:
            bad(f"defaults.{start}", f"{defaults[start]:g} is outside {bounds} {span(lo, hi)}: the estimators "
                                     "start inside the bounds")
    # the shipped vehicle table first; the specification file's own entries add to it or replace
    vehicles = read_vehicle_table(DEFAULT_TABLE, lambda k, m: bad(f"{DEFAULT_TABLE}: {k}", m)) \
        if DEFAULT_TABLE.is_file() else {}
    vehicles.update(parse_vehicles(data.get("vehicles", {}), bad))
    tests: dict[str, dict] = {}
    tdata = data.get("tests", {})
    if not isinstance(tdata, dict):
        bad("tests", "must be a table of tests")
        tdata = {}
    for name, t in tdata.items():
        where = f'tests."{name}"'
        if not isinstance(t, dict):
            bad(where, "must be a table")
            continue
        for k in t:
            if k not in TEST_KEYS:
                import difflib
                close = difflib.get_close_matches(k, TEST_KEYS, n=1)
                bad(f"{where}.{k}", "unknown key" + (f"; did you mean {close[0]!r}?" if close else ""))
        if "heading_2_deg" in t and not _num(t["heading_2_deg"]):
            bad(f"{where}.heading_2_deg", "must be a number (degrees)")
        for c in ("contact_1", "contact_2"):
            if c not in t:
                continue
            v = t[c]
            if not isinstance(v, dict):
                bad(f"{where}.{c}", "must be a table { face = ..., offset_m = ... }")
                continue
            for k in v:
                if k not in CONTACT_KEYS:
                    bad(f"{where}.{c}.{k}", "unknown key (known: face, offset_m)")
            if v.get("face") not in FACES:
                bad(f"{where}.{c}.face", f"must be one of {', '.join(FACES)}, not {v.get('face')!r}")
            if not _num(v.get("offset_m", 0.0)):
                bad(f"{where}.{c}.offset_m", "must be a number (m)")
        if "normal" in t and not (t["normal"] in ("face_1", "face_2") or _num(t["normal"])):
            bad(f"{where}.normal", "must be 'face_1', 'face_2' or a direction in degrees")
        for tab in ("priors", "parameters", "start"):
            if not isinstance(t.get(tab, {}), dict):   # (a list or a number here was exit 1, AttributeError)
                bad(f"{where}.{tab}", "must be a table of parameter names, e.g. "
                                      + ('{ "A.speed_kmh" = 40.0 }' if tab == "start" else '{ "A.friction" = [0.75, 0.05] }'))
                t = {**t, tab: {}}
        for tab in ("priors", "parameters"):
            for k, v in t.get(tab, {}).items():
                if not _pair(v):
                    bad(f'{where}.{tab}."{k}"', "must be a list of two numbers")
        for k, v in t.get("start", {}).items():
            if not _num(v):
                bad(f'{where}.start."{k}"', "must be a number")
        for k in ("prior_notes", "notes", "geometry_notes"):
            v = t.get(k, [])
            if not (isinstance(v, list) and all(isinstance(x, str) for x in v)):
                bad(f"{where}.{k}", "must be a list of strings")
        if "title" in t and not isinstance(t["title"], str):
            bad(f"{where}.title", "must be a string")
        tests[name] = t
    if problems:
        raise InputError(problems)
    return {"defaults": defaults, "vehicles": vehicles, "tests": tests, "path": path}
