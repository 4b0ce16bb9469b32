"""Staged-collision test tables to case files (``workbench import-table``).

A test table (CSV, one row per staged collision, the RICSAC subset's format)
gives what a crash-test report summarises: the vehicles' names, their measured
impact speeds, the relative heading, each vehicle's displacement from impact
to rest (dx, dy in the vehicle's own pre-impact axes, feet), its change of
heading (degrees) and its measured delta-V (mph). It does not give masses,
inertias, dimensions or the impact configuration. A vehicle-specification
file (TOML, ``experiments/cases/measured/vehicles.toml`` is the example) gives
those: per vehicle model its published dimensions and weight (with sources),
per test the impact geometry (which faces meet, where, and the impact normal),
and the defaults of the observation model (sigmas, friction prior, bounds).
:func:`import_test` combines one row and the specification into a case file
whose comments state every assumption, so the case can be read, checked and
regenerated without this module.

Table columns (all required, units in the names)::

    test,type,vehicle_1,vehicle_2,v1_impact_mph,v2_impact_mph,relative_heading_deg,
    v1_dx_ft,v1_dy_ft,v1_dyaw_deg,v2_dx_ft,v2_dy_ft,v2_dyaw_deg,v1_delta_v_mph,v2_delta_v_mph

A vehicle name may carry a note in parentheses, e.g. ``1974 Ford Pinto
(parked)``: the name without it is looked up in the specification; ``parked``
makes that vehicle stationary at impact (its speed is known to be 0 and is not
estimated).

Geometry (global frame of docs/case-format.md, x east, y north, yaw counter-clockwise):
vehicle 1's CG is at the origin heading +x; vehicle 2 heads ``heading_2_deg``.
The impact centre C is the point ``contact_1`` on vehicle 1's outline
(``face`` front/rear/left/right, ``offset_m`` along the face: to the left on
the front and rear faces, forwards on the sides); vehicle 2's CG is placed so
that its point ``contact_2`` lies on C. The impact normal is the inward normal
of vehicle 2's struck face (``normal = "face_2"``), the outward normal of
vehicle 1's face (``"face_1"``), or a direction in degrees. Rest positions:
rest = CG at impact + the displacement rotated from the vehicle's pre-impact
axes into the global frame (``displacement_frame = "vehicle"``; ``"global"``
takes dx, dy as global x, y), rest yaw = impact yaw + dyaw.

The table and the specification are read and checked in :mod:`workbench.measured.inputs`;
this module owns the geometry and writes the case.
"""

from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path

from workbench.cases.vehicle_table import DEFAULT_TABLE, LB
from workbench.errors import InputError, Problem
from workbench.params import span
from workbench.measured.inputs import FACE_NORMAL, FT, MPH_KMH, TABLE_COLUMNS, read_specs, read_table, split_name

# --------------------------------------------------------------------------- geometry

def _rot(psi: float, x: float, y: float) -> tuple[float, float]:
    c, s = math.cos(psi), math.sin(psi)
    return c * x - s * y, s * x + c * y


def _wrap_deg(a: float) -> float:
    a = math.fmod(a + 180.0, 360.0)
    a = a + 360.0 if a <= 0 else a
    return a - 180.0


def _fmt(v: float, digits: int = 4) -> str:
    """A number for the case file: fixed decimals, no trailing zeros, valid TOML."""
    if digits == 0:
        return f"{v:.0f}"
    s = f"{v:.{digits}f}".rstrip("0")
    s = s + "0" if s.endswith(".") else s
    return "0.0" if s in ("-0.0", "0.0") else s


def _quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _slug(name: str) -> str:
    return re.sub(r"[^a-z0-9_-]+", "-", name.lower()).strip("-") or "case"


def _wrap_comment(text: str, prefix: str = "# ", width: int = 100) -> list[str]:
    import textwrap
    return [prefix + line for line in textwrap.wrap(text, width=width - len(prefix))] or [prefix.rstrip()]


# --------------------------------------------------------------------------- the case

def import_test(table: str | Path, test: str, specs: str | Path, out: str | Path | None = None,
                command: str | None = None, force: bool = False) -> str:
    """The case file text for row ``test`` of ``table`` with the specification ``specs``.

    Writes it to ``out`` when given (atomically). Everything is checked first;
    InputError names the file and the key of every problem.
    """
    from workbench import io

    table, specs = Path(table), Path(specs)
    if out is not None and Path(out).suffix != ".toml":   # as import-trajectory: r7.csv got a TOML case
        raise InputError(f"{str(out)!r}: the new case file must end in .toml", key="--out")
    rows = read_table(table, test)
    spec = read_specs(specs)
    matches = [r for r in rows if r["test"] == test]
    if not matches:
        raise InputError(f"no row for test {test!r} (tests in the table: {', '.join(r['test'] for r in rows)})",
                         file=str(table), key="--test")
    if len(matches) > 1:
        raise InputError(f"test {test!r} appears on more than one line "
                         f"({', '.join(str(r['_line']) for r in matches)})", file=str(table), key="--test")
    row = matches[0]
    d = spec["defaults"]
    problems = []
    models, notes = [], []
    for k in ("vehicle_1", "vehicle_2"):
        model, note = split_name(row[k])
        models.append(model)
        notes.append(note)
        if model not in spec["vehicles"]:
            problems.append(Problem(str(specs), f'vehicles."{model}"',
                                    f"no specification for the table's {k} {model!r} ({table.name} line "
                                    f"{row['_line']}); known: {', '.join(spec['vehicles']) or 'none'}"
                                    + ("" if DEFAULT_TABLE.is_file() else f" (the shipped vehicle table {DEFAULT_TABLE} "
                                       "is not in this installation: a non-editable install carries no experiments/; "
                                       "use a clone, or give the vehicles in the specification file)")))
    t = spec["tests"].get(test, {})
    rel = row["relative_heading_deg"]
    heading2 = float(t.get("heading_2_deg", rel))
    line_angle = abs(_wrap_deg(heading2)) if abs(_wrap_deg(heading2)) <= 90 else 180 - abs(_wrap_deg(heading2))
    if abs(line_angle - min(abs(rel) % 180, 180 - abs(rel) % 180)) > 1e-6:
        problems.append(Problem(str(specs), f'tests."{test}".heading_2_deg',
                                f"heading {heading2:g} deg puts the vehicles' axes {line_angle:g} deg apart, "
                                f"but the table's relative_heading_deg is {rel:g}"))
    if row["type"] != "collinear" and test not in spec["tests"]:
        problems.append(Problem(str(specs), f'tests."{test}"',
                                f"a {row['type']!r} test needs its impact geometry (heading_2_deg, contact_1, "
                                "contact_2, normal) in the specification; only collinear front-to-rear tests "
                                "have a default"))
    elif row["type"] == "collinear" and abs(_wrap_deg(heading2)) > 90 and not ({"contact_1", "contact_2"} & set(t)):
        # (session 38's probe: a head-on row got the front-to-rear default and was refused as "not approaching")
        problems.append(Problem(str(specs), f'tests."{test}"',
                                f"a collinear test with the vehicles heading {heading2:g} deg apart (head-on) needs its "
                                "contact faces (contact_1, contact_2) in the specification; the default is "
                                "front into rear"))
    parked = [n == "parked" for n in notes]
    for i, p in enumerate(parked):
        if p and row[f"v{i + 1}_impact_mph"] != 0:
            problems.append(Problem(str(table), f"line {row['_line']}, column v{i + 1}_impact_mph",
                                    "the vehicle is marked (parked) but its measured speed is not 0"))
    for i, (vid, p) in enumerate(zip(d["ids"], parked)):
        # the measured speed of an estimated car inside the bounds it is estimated over (session 30's probe:
        # 80 mph against [5, 100] km/h was written with exit 0, an interval that can never reach it)
        lo, hi = t.get("parameters", {}).get(f"{vid}.speed_kmh", d["speed_bounds_kmh"])
        kmh = row[f"v{i + 1}_impact_mph"] * MPH_KMH
        if not p and not lo <= kmh <= hi:
            problems.append(Problem(str(table), f"line {row['_line']}, column v{i + 1}_impact_mph",
                                    f"the measured {kmh:.4g} km/h lies outside the bounds {span(lo, hi)} km/h the "
                                    f"speed is estimated over ({specs.name}: defaults.speed_bounds_kmh, or "
                                    f'tests."{test}".parameters); '
                                    + ("mark a stationary vehicle (parked) in its name" if kmh == 0 else
                                       "widen the bounds, or the interval could never reach it")))
    unknown_notes = [n for n in notes if n and n != "parked"]
    for n in unknown_notes:
        problems.append(Problem(str(table), f"line {row['_line']}",
                                f"unknown vehicle note ({n}); the importer knows (parked)"))
    if problems:
        raise InputError(problems)

    va, vb = spec["vehicles"][models[0]], spec["vehicles"][models[1]]
    ida, idb = d["ids"]
    c1 = t.get("contact_1", {"face": "front", "offset_m": 0.0})
    c2 = t.get("contact_2", {"face": "rear", "offset_m": 0.0})
    normal_rule = t.get("normal", "face_2")
    psi_a, psi_b = 0.0, math.radians(heading2)
    pa = va.face_point(c1["face"], float(c1.get("offset_m", 0.0)))
    pb = vb.face_point(c2["face"], float(c2.get("offset_m", 0.0)))
    cx, cy = _rot(psi_a, *pa)                       # vehicle 1's CG at the origin
    bx, by = _rot(psi_b, *pb)
    xb, yb = cx - bx, cy - by
    if normal_rule == "face_2":
        nx, ny = _rot(psi_b, *[-c for c in FACE_NORMAL[c2["face"]]])
        normal_deg = math.degrees(math.atan2(ny, nx))
        normal_text = f"the inward normal of {idb}'s {c2['face']} face"
    elif normal_rule == "face_1":
        nx, ny = _rot(psi_a, *FACE_NORMAL[c1["face"]])
        normal_deg = math.degrees(math.atan2(ny, nx))
        normal_text = f"the outward normal of {ida}'s {c1['face']} face"
    else:
        normal_deg = float(normal_rule)
        normal_text = "given in the specification"

    # rest positions from the displacements
    def rest(i, x0, y0, psi):
        dx, dy = row[f"v{i}_dx_ft"] * FT, row[f"v{i}_dy_ft"] * FT
        if d["displacement_frame"] == "vehicle":
            dx, dy = _rot(psi, dx, dy)
        return x0 + dx, y0 + dy, math.degrees(psi) + row[f"v{i}_dyaw_deg"]

    ra = rest(1, 0.0, 0.0, psi_a)
    rb = rest(2, xb, yb, psi_b)
    speeds_mph = [row["v1_impact_mph"], row["v2_impact_mph"]]
    dv_mph = [row["v1_delta_v_mph"], row["v2_delta_v_mph"]]
    params = parameter_bounds(d, t, parked)
    front_into_rear = (row["type"] == "collinear" and not ({"contact_1", "contact_2"} & set(t))
                       and abs(_wrap_deg(heading2)) <= 90)
    start = starting_values(d, t, test, specs, parked, params, front_into_rear)
    e_n0, e_t0 = start["e_n"], start["e_t"]

    # ---------------------------------------------------------------- the text
    L: list[str] = []
    add = L.append
    # names only, so that the text does not depend on where it is written (the round-trip test)
    rel_table, rel_specs = table.name, specs.name
    sha = hashlib.sha256(table.read_bytes()).hexdigest()
    add(f"# {test}: a measured staged collision ({row['type']}), {row['vehicle_1']} and {row['vehicle_2']}.")
    add("#")
    add("# GENERATED by `workbench import-table` from one row of a test table and a vehicle-specification")
    add("# file; do not edit by hand: change the specification and regenerate:")
    add(f"#   workbench import-table {rel_table} --test {test} --vehicles {rel_specs} --out {Path(out).name if out else 'CASE.toml'}")
    add(f"#   (in the folder of the table and the specification; table sha256 {sha[:16]}...)")
    add("#")
    if d["table_source"]:
        L.extend(_wrap_comment(d["table_source"]))
    add("# Units of the table: mph, feet, degrees (as its column names say). Masses, inertias, dimensions")
    add("# and the impact configuration are not in the table: they come from the specification file, and")
    add("# every assumption is stated below.")
    add("#")
    add(f"# Table row ({table.name} line {row['_line']}):")
    for k in TABLE_COLUMNS:
        add(f"#   {k} = {row[k] if isinstance(row[k], str) else format(row[k], 'g')}")
    add("#")
    add("# FRAMES AND SIGNS. Global frame of docs/case-format.md (x east, y north, yaw counter-clockwise, metres).")
    add(f"# {ida} ({models[0]}) has its CG at the origin at impact, heading 0 deg; {idb} ({models[1]}) heads "
        f"{_fmt(heading2, 3)} deg.")
    for s in t.get("geometry_notes", []):
        L.extend(_wrap_comment(s))
    if d["displacement_frame"] == "vehicle":
        add("# The table's dx, dy are read in each vehicle's own PRE-IMPACT axes (x forward, y left), from its CG")
        add("# at impact to its CG at rest: rest = CG at impact + R(yaw at impact) (dx, dy); rest yaw = yaw at")
        add("# impact + dyaw. The table's frame is not stated; a mirrored (y-right, clockwise-positive) reading")
        add("# gives the mirror image of this case, which the model fits the same (the geometry is chosen to")
        add("# match the signs, see the test's notes).")
    else:
        add("# The table's dx, dy are read as global x, y displacements of the CG; rest yaw = yaw at impact + dyaw.")
    add("#")
    for s in t.get("notes", []):
        L.extend(_wrap_comment(s))
    if t.get("notes"):
        add("#")
    add("# What is estimated: the impact speeds (the question a court asks) and the seed's ten unknowns")
    add("# (restitution e_n, e_t; per vehicle friction, steering angle, front and rear slip ratio). The")
    add("# impact geometry below is held fixed at the assumed values.")
    add("")
    add("format = 1")
    add(f"name = {_quote(_slug(test))}")
    title = t.get("title") or (f"{test}: {row['vehicle_1']} and {row['vehicle_2']}, {row['type']} "
                               "(measured staged collision)")
    add(f"title = {_quote(title)}")
    add("")
    add("[simulation]")
    add(f"dt = {_fmt(d['dt'])}")
    add(f"t_max = {_fmt(d['t_max'])}                                # s")
    states = []
    for i, (vid, v, model, psi, (x0, y0), park) in enumerate(
            ((ida, va, models[0], psi_a, (0.0, 0.0), parked[0]), (idb, vb, models[1], psi_b, (xb, yb), parked[1]))):
        add("")
        add("[[vehicles]]")
        add(f"id = {_quote(vid)}")
        label = row[f"vehicle_{i + 1}"]
        add(f"label = {_quote(label)}")
        add(f"# {model}" + (f", {v.text['body']}" if "body" in v.text else "") + ".")
        if v.added_mass:
            add(f"# mass = {_fmt(v.mass / LB, 0)} lb ({_fmt(v.mass, 1)} kg) + {_fmt(v.added_mass, 1)} kg added "
                f"= {_fmt(v.total_mass, 1)} kg.")
        else:
            add(f"# mass = {_fmt(v.mass / LB, 0)} lb = {_fmt(v.mass, 1)} kg.")
        for k in ("mass_note", "dimensions_note", "weight_distribution_note", "yaw_inertia_note", "cg_note"):
            if k in v.text:
                L.extend(_wrap_comment(v.text[k]))
        if v.yaw_inertia is None:
            add(f"# yaw_inertia = DI m a b = {_fmt(v.yaw_dynamic_index, 3)} x {_fmt(v.total_mass, 1)} x "
                f"{_fmt(v.cg_to_front_axle, 3)} x {_fmt(v.cg_to_rear_axle, 3)} kg m^2 (yaw dynamic index DI).")
        add(f"# a = l_f = (1 - {_fmt(v.front_weight_fraction, 3)}) x wheelbase {_fmt(v.wheelbase, 4)} m "
            f"(front share of the weight {_fmt(v.front_weight_fraction, 3)}).")
        for s in v.notes:
            L.extend(_wrap_comment(s))
        for s in v.sources:
            L.extend(_wrap_comment("source: " + s))
        add(f"mass = {_fmt(v.total_mass, 1)}")
        add(f"yaw_inertia = {_fmt(v.inertia, 0)}")
        add(f"cg_to_front_axle = {_fmt(v.cg_to_front_axle, 3)}")
        add(f"cg_to_rear_axle = {_fmt(v.cg_to_rear_axle, 3)}")
        add(f"length = {_fmt(v.length, 3)}")
        add(f"width = {_fmt(v.width, 3)}")
        add(f"front_overhang = {_fmt(v.front_overhang, 3)}")
        if v.cg_height is not None:
            add(f"cg_height = {_fmt(v.cg_height, 3)}")
        if v.track_width is not None:
            add(f"track_width = {_fmt(v.track_width, 3)}")
        add("")
        add("[vehicles.impact_state]")
        add(f"x = {_fmt(x0)}")
        add(f"y = {_fmt(y0)}")
        add(f"yaw_deg = {_fmt(math.degrees(psi), 3)}")
        if park:
            add("speed_kmh = 0.0                             # parked: known to be stationary, not estimated")
        else:
            add(f"speed_kmh = {_fmt(start[f'{vid}.speed_kmh'], 2)}                            "
                "# the estimator's starting guess, NOT the measured speed (see [measured])")
        add("")
        add("[vehicles.post_impact]                      # starting guess of the estimator (a prior's mean where "
            "there is one)")
        for q in POST_IMPACT:
            add(f"{q} = {_fmt(start[f'{vid}.{q}'], 3)}")
        states.append((vid, park))
    add("")
    add("[impact]")
    add(f"# Impact centre: {ida}'s {c1['face']} face at offset {_fmt(float(c1.get('offset_m', 0.0)), 3)} m "
        f"({'left' if c1['face'] in ('front', 'rear') else 'forward'} positive) = "
        f"{idb}'s {c2['face']} face at offset {_fmt(float(c2.get('offset_m', 0.0)), 3)} m.")
    add(f"# Normal: {normal_text}, pointing from {ida} towards {idb}.")
    add(f"x = {_fmt(cx)}")
    add(f"y = {_fmt(cy)}")
    add(f"normal_deg = {_fmt(normal_deg, 3)}")
    add(f"e_n = {_fmt(e_n0, 3)}                                 # starting guess")
    add(f"e_t = {_fmt(e_t0, 3)}                                 # starting guess")
    add("")
    add("[observations]")
    add("")
    L.extend(_wrap_comment(d["rest_note"]))
    for vid, (x, y, yaw), i in ((ida, ra, 1), (idb, rb, 2)):
        add("[[observations.rest]]")
        add(f"vehicle = {_quote(vid)}                              # dx {row[f'v{i}_dx_ft']:g} ft, "
            f"dy {row[f'v{i}_dy_ft']:g} ft, dyaw {row[f'v{i}_dyaw_deg']:g} deg")
        add(f"x = {_fmt(x)}")
        add(f"y = {_fmt(y)}")
        add(f"yaw_deg = {_fmt(yaw, 3)}")
        add(f"sigma_xy = {_fmt(d['rest_sigma_xy_m'])}")
        add(f"sigma_yaw_deg = {_fmt(d['rest_sigma_yaw_deg'], 3)}")
        add("")
    L.extend(_wrap_comment(d["delta_v_note"] + f" (at least {_fmt(d['delta_v_sigma_min_kmh'], 2)} km/h)"))
    for vid, dv in zip((ida, idb), dv_mph):
        kmh = dv * MPH_KMH
        sig = max(d["delta_v_sigma_percent"] / 100.0 * kmh, d["delta_v_sigma_min_kmh"])
        add("[[observations.delta_v]]")
        add(f"vehicle = {_quote(vid)}                              # {dv:g} mph")
        add(f"kmh = {_fmt(kmh, 3)}")
        add(f"sigma_kmh = {_fmt(sig, 3)}")
        add("")
    add("[parameters]                                # the unknowns and their bounds")
    L.extend(_wrap_comment(f"e_n in [{_fmt(d['e_n_bounds'][0], 2)}, {_fmt(d['e_n_bounds'][1], 2)}]: the physical "
                           "reading (e_n >= 0 separates the vehicles, docs/physics.md); e_t as the seed; speeds "
                           f"over a broad range [{_fmt(d['speed_bounds_kmh'][0], 1)}, "
                           f"{_fmt(d['speed_bounds_kmh'][1], 1)}] km/h: an interval that reaches a bound means "
                           "the data cannot determine the speed."))
    for k, (lo, hi) in params.items():
        add(f"{_quote(k)} = [{_fmt(lo, 3)}, {_fmt(hi, 3)}]")
    add("")
    add("[priors]                                    # Gaussian (mean, sd)")
    L.extend(_wrap_comment("friction: " + d["friction_prior_note"]))
    priors = {f"{vid}.friction": d["friction_prior"] for vid, _ in states}
    priors.update(t.get("priors", {}))
    for s in t.get("prior_notes", []):
        L.extend(_wrap_comment(s))
    for k, (m, sd) in priors.items():
        add(f"{_quote(k)} = [{_fmt(m, 4)}, {_fmt(sd, 4)}]")
    add("")
    add("[measured]                                  # measured in the test; never used by an estimator")
    for vid, mph in zip((ida, idb), speeds_mph):
        add(f"{_quote(vid + '.speed_kmh')} = {_fmt(mph * MPH_KMH, 3)}                   # {mph:g} mph")
    text = "\n".join(L) + "\n"
    problems = [p for p in _unknown_names(params, priors, specs, test)]
    if problems:
        raise InputError(problems)
    if out is not None:  # (made from the inputs in a moment: the inputs' problems are reported first)
        from workbench.cases.case import load_case

        outs = io.case_outputs([out], force=force, command="import-table", inputs=[table, specs])
        name = Path(out).name
        with outs:
            outs.write_text(name, text)
            try:  # the generated case must load (a bad specification must never leave a broken case behind)
                load_case(outs.staged(name))
            except InputError as e:
                raise InputError([Problem(str(specs), f'tests."{test}"', "the generated case does not load: "
                                          + p.message + (f" (key {p.key})" if p.key else "")) for p in e.problems])
    return text


#: the post-impact inputs of each vehicle, with their keys in the specification's [defaults]
POST_IMPACT = {"friction": ("friction_start", "friction_bounds"), "steer_deg": ("steer_start_deg", "steer_bounds_deg"),
               "slip_front": ("slip_start", "slip_bounds"), "slip_rear": ("slip_start", "slip_bounds")}


def parameter_bounds(d: dict, t: dict, parked: list[bool]) -> dict:
    """The case's [parameters]: e_n, e_t, each moving car's speed, every car's post-impact inputs
    (the [defaults] bounds), then the test's own ``parameters``."""
    params = {"e_n": d["e_n_bounds"], "e_t": d["e_t_bounds"]}
    for vid, park in zip(d["ids"], parked):
        if not park:
            params[f"{vid}.speed_kmh"] = d["speed_bounds_kmh"]
    for vid in d["ids"]:
        for q, (_, bounds) in POST_IMPACT.items():
            params[f"{vid}.{q}"] = d[bounds]
    params.update(t.get("parameters", {}))
    return params


def starting_values(d: dict, t: dict, test: str, specs: Path, parked: list[bool], bounds: dict,
                    front_into_rear: bool) -> dict:
    """The estimator's start of every quantity the case writes (e_n, e_t, ``<id>.speed_kmh`` of a
    moving car, ``<id>.friction`` ...): the test's ``start``, else a prior's mean, else [defaults].

    A ``start`` key that names nothing the case writes, or a start outside its ``bounds``, is an error
    at the key that holds the value (session 38's probe: ``start."A.speed_kmh"`` and a typo
    ``"A.fricton"`` were dropped without a word). ``front_into_rear``: the default geometry of a
    collinear test, the cars on one heading; where both move and neither the test's start nor a prior
    gives the struck car's speed, it starts at half the striker's start (at equal speeds they do not
    approach, and the case was refused: the same probe), at least its lower bound."""
    idb = d["ids"][1]
    where = f'tests."{test}"'
    out, source = {"e_n": d["e_n_start"], "e_t": d["e_t_start"]}, {"e_n": "defaults.e_n_start",
                                                                    "e_t": "defaults.e_t_start"}
    for vid, park in zip(d["ids"], parked):
        if not park:
            out[f"{vid}.speed_kmh"], source[f"{vid}.speed_kmh"] = d["speed_start_kmh"], "defaults.speed_start_kmh"
        for q, (key, _) in POST_IMPACT.items():
            out[f"{vid}.{q}"], source[f"{vid}.{q}"] = d[key], f"defaults.{key}"
    problems = []
    for k, (mean, _) in t.get("priors", {}).items():   # a parameter with a prior starts at its mean
        if k in out:
            out[k], source[k] = mean, f'{where}.priors."{k}"'
    for k, v in t.get("start", {}).items():
        if k not in out:
            problems.append(Problem(str(specs), f'{where}.start."{k}"',
                                    "names no quantity the case starts from"
                                    + (" (the vehicle is parked: its speed is 0, not estimated)"
                                       if k.endswith(".speed_kmh") and k.split(".")[0] in d["ids"] else "")
                                    + f"; known: {', '.join(out)}"))
            continue
        out[k], source[k] = float(v), f'{where}.start."{k}"'
    struck, striker = f"{idb}.speed_kmh", f"{d['ids'][0]}.speed_kmh"
    if front_into_rear and not any(parked) and source[struck].startswith("defaults."):
        out[struck] = max(0.5 * out[striker], bounds[struck][0])
        source[struck] = f"half the striker's start {out[striker]:g}, at least the bound"
    for k, v in out.items():
        lo, hi = bounds.get(k, (-math.inf, math.inf))
        if not lo <= v <= hi:
            key = source[k] if source[k].startswith(("defaults.", where)) else f'{where}.start."{k}"'
            problems.append(Problem(str(specs), key,
                                    f"the start {v:g} of {k} ({source[k]}) is outside its bounds {span(lo, hi)}"
                                    + (f' ({where}.parameters)' if k in t.get("parameters", {}) else "")
                                    + f': the estimators start inside the bounds; give {where}.start."{k}" inside '
                                    "them"))
    if problems:
        raise InputError(problems)
    return out


def _unknown_names(params: dict, priors: dict, specs: Path, test: str) -> list[Problem]:
    return [Problem(str(specs), f'tests."{test}".priors."{k}"', "a prior for a name that is not a parameter")
            for k in priors if k not in params]
