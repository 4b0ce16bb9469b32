"""Read and validate a case file (``docs/case-format.md``, format 1) into a :class:`Case`.

Three steps:

1. :data:`CASE` is the schema: one declarative table per TOML table, each key
   mapped to a :class:`Key` (type, required, default, check). A new optional key
   is one line there. Numbers are converted to SI by their key's unit suffix
   (``_deg``, ``_kmh``, ``_mph``, ``_deg_s``) and stored under the key without
   the suffix (``speed_kmh`` -> ``speed``), which is the attribute name of the
   dataclass in :mod:`workbench.cases.case`.
2. :class:`Walker` walks the file against the schema and collects every
   problem; an invalid value is replaced by a placeholder (NaN, None), so the
   walk always finishes and the cross-checks still run.
3. The cross-checks that need more than one key (vehicle ids, plugins, parameter
   names, the trajectory file, the approach at the impact centre).

Any problem at all raises :class:`InputError` with all of them; a :class:`Case`
is returned only for a file without problems.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from pathlib import Path

import numpy as np

from .. import registry
from ..errors import InputError, Problem
from ..physics.impact import point_velocity
from . import plausibility
from .addressing import DEG, addressable
from .plausibility import file_check as limit
from .case import (
    Alternative,
    Case,
    DeltaVObservation,
    EffectDecl,
    Impact,
    ImpactState,
    Observations,
    PostImpact,
    PreImpact,
    RestObservation,
    Trajectory,
    Vehicle,
)
from .schema import (Key, Walker, fields, join, mapping, matches, near, nonnegative, range_check,
                     number, number_problem, ordered, positive_sd,
                     read_toml, sigma, string, table, tables, unit_interval)
from .crush_table import check_crush_tables
from .trajectory_file import read_trajectory
from .vehicle_table import drop_what_a_bad_spec_left_missing, expand_specs

ID_RE = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")
SLUG_RE = re.compile(r"[A-Za-z0-9_-]+")
#: parameter-name prefixes an effect id must not take (they would make names ambiguous)
RESERVED_PREFIXES = ("impact", "trajectory")


# --------------------------------------------------------------------------- the schema (one place)

_REQ = number(required=True)
_POS = number(required=True, check=limit("position"))
_ANGLE = number(required=True, check=limit("angle", DEG, "deg"))

IMPACT_STATE = {
    "x": _POS,
    "y": _POS,
    "yaw_deg": _ANGLE,
    "speed_kmh|speed_mph": number(required=True, check=nonnegative),
    "course_deg": number(check=limit("angle", DEG, "deg")),  # default: yaw_deg (in _build_vehicle)
    "yaw_rate_deg_s": number(default=0.0, check=limit("yaw_rate", DEG, "deg/s")),
}
PRE_IMPACT = {
    "x": _POS,
    "y": _POS,
    "speed_kmh|speed_mph": number(required=True, check=nonnegative),
}
POST_IMPACT = {
    "friction": number(required=True, check=limit("friction")),
    "steer_deg": number(required=True, check=limit("steer", DEG, "deg")),
    "slip_front": number(required=True, check=unit_interval),
    "slip_rear": number(required=True, check=unit_interval),
}
VEHICLE = {
    "id": string(required=True, check=matches(ID_RE, "vehicle id")),
    "label": string(),                            # default: the id
    **{key: number(required=key not in ("cg_height", "track_width"), check=limit(q))
       for key, q in plausibility.VEHICLE_KEYS.items()},
    "impact_state": table(IMPACT_STATE, required=True),
    "pre_impact": table(PRE_IMPACT),
    "post_impact": table(POST_IMPACT, required=True),
    "tires": mapping(Key("raw_table")),           # model -> overrides, checked by the model
    "crush": Key("raw_table"),                    # crush profile, checked by _check_impact_model
}
IMPACT = {
    "x": _POS,
    "y": _POS,
    "normal_deg": _ANGLE,
    "model": string(default="ishikawa"),          # impact-model plugin, checked by _check_impact_model
}  # + the model's declared parameters (ishikawa: e_n, e_t), in their names' units: the table's extra keys

RANGES = {
    "x": number(default=10.0, check=range_check("m", 1e4)),
    "y": number(default=10.0, check=range_check("m", 1e4)),
    "yaw_deg": number(default=90.0, check=range_check("deg", 3600.0)),
}
REST = {
    "vehicle": string(required=True),
    "x": _POS,
    "y": _POS,
    # compared modulo 360 deg (objective.wrap_angle): beyond the angle's limit (+-720) a typo, not a heading
    "yaw_deg": _ANGLE,
    "sigma_xy": number(default=0.05, check=sigma("m")),
    "sigma_yaw_deg": number(default=1.0, check=sigma("deg")),
}
DELTA_V = {
    "vehicle": string(required=True),
    "kmh|mph": number(required=True, check=nonnegative, to="delta_v"),
    "sigma_kmh|sigma_mph": number(required=True, check=sigma("km/h or mph"), to="sigma"),
}
TRAJECTORY = {
    "file": string(required=True),
    "source": string(default=""),
}
OBSERVATIONS = {
    "ranges": table(RANGES, default={}),
    "rest": tables(REST),
    "delta_v": tables(DELTA_V),
    "trajectory": table(TRAJECTORY),
}
EFFECT = {
    "name": string(required=True),
    "id": string(check=matches(ID_RE, "effect id")),   # default: the name
    "vehicle": string(),                               # the one vehicle it acts on; default every vehicle
}
ALTERNATIVE = {
    "name": string(required=True, check=matches(SLUG_RE, "alternative name, a slug of letters, digits, '-' and '_'")),
    "case": string(required=True),                # another case file, relative to this one
    "prior": number(required=True, check=lambda v: None if 0 < v < 1 else f"must be in (0, 1), not {v!r}"),
}
CASE = {
    "format": Key("integer", required=True),
    "name": string(required=True, check=matches(SLUG_RE, "case name, a slug of letters, digits, '-' and '_'")),
    "title": string(),                            # default: the name
    "road": table({"gravity": number(default=9.81, check=limit("gravity"))}, default={}),
    "simulation": table({
        "dt": number(default=0.01, check=limit("dt")),
        "t_max": number(default=20.0, check=limit("t_max")),
    }, default={}),
    "vehicles": tables(VEHICLE, required=True),
    "impact": table(IMPACT, required=True, extra=True),
    "observations": table(OBSERVATIONS),
    "parameters": mapping(Key("pair", check=ordered)),
    "priors": mapping(Key("pair", check=positive_sd)),
    "truth": mapping(number(convert=False)),      # parameter values stay in their names' units
    "measured": mapping(number(convert=False)),
    "effects": tables(EFFECT, extra=True),        # an effect's own parameters: checked by the plugin
    "alternatives": tables(ALTERNATIVE),          # discrete alternatives of the assumptions
}



#: a one-vehicle case (docs/case-format.md, "One-vehicle cases"): a single car and no impact. Its
#: state at t = 0 and its driving inputs from then on take the same keys as a two-car case's
#: impact_state and post_impact, under table names that say what they are; there is no approach
#: and no crush profile. Inside, they are the same Vehicle fields, so parameter names do not change.
VEHICLE_ONE = {**{k: v for k, v in VEHICLE.items() if k not in ("impact_state", "pre_impact", "post_impact", "crush")},
               "initial_state": Key("table", True, schema=IMPACT_STATE, to="impact_state"),
               "inputs": Key("table", True, schema=POST_IMPACT, to="post_impact")}
CASE_ONE = {**{k: v for k, v in CASE.items() if k != "impact"}, "vehicles": tables(VEHICLE_ONE, required=True)}
#: tables of a two-car case that a one-vehicle case has not -> what to write instead
_NOT_ONE = {"impact_state": "the car's state at t = 0 is [vehicles.initial_state]",
            "post_impact": "the car's driving inputs are [vehicles.inputs]",
            "pre_impact": "there is no approach to an impact", "crush": "there is no impact to crush"}


def _one_vehicle(w: Walker, data: dict) -> bool:
    """Whether the file is a one-vehicle case (exactly one [[vehicles]] table); takes out, with a
    message each, the tables such a case cannot have ([impact], a vehicle's impact tables)."""
    vehicles = data.get("vehicles")
    if not (isinstance(vehicles, list) and len(vehicles) == 1 and isinstance(vehicles[0], dict)):
        return False
    if "impact" in data:
        w.add("impact", "a one-vehicle case has no impact: remove the [impact] table, or give a second "
              "[[vehicles]] table for a two-car case")
        del data["impact"]
    obs = data.get("observations")
    if isinstance(obs, dict) and "delta_v" in obs:
        w.add("observations.delta_v", "a one-vehicle case has no impact, so no delta-V to observe")
        data["observations"] = {k: v for k, v in obs.items() if k != "delta_v"}
    for key, instead in _NOT_ONE.items():
        if key in vehicles[0]:
            w.add(f"vehicles[0].{key}", f"a one-vehicle case has no impact: {instead}")
            vehicles[0] = {k: v for k, v in vehicles[0].items() if k != key}
    return True


# --------------------------------------------------------------------------- building the objects

def _build_vehicle(d: dict) -> Vehicle:
    s = fields(d["impact_state"])
    if s["course"] is None:
        s["course"] = s["yaw"]
    pre = d.get("pre_impact")
    top = {k: v for k, v in fields(d).items() if k not in ("impact_state", "pre_impact", "post_impact")}
    top["label"] = top["label"] if top["label"] is not None else top["id"]
    return Vehicle(
        **top,
        impact_state=ImpactState(**s),
        post_impact=PostImpact(**fields(d["post_impact"])),
        pre_impact=PreImpact(**fields(pre)) if pre is not None else None,
    )


def _build_observations(d: dict | None, trajectory: Trajectory | None) -> Observations | None:
    if d is None:
        return None
    r = d["ranges"]
    rest = tuple(RestObservation(**fields(x)) for x in d["rest"])
    delta_v = tuple(DeltaVObservation(**fields(x)) for x in d["delta_v"])
    has_sigmas = (any(x["_given"] & {"sigma_xy", "sigma_yaw_deg"} for x in d["rest"])
                  or bool(delta_v) or trajectory is not None)
    return Observations(range_x=r["x"], range_y=r["y"], range_yaw=r["yaw"], rest=rest,
                        delta_v=delta_v, trajectory=trajectory, has_sigmas=has_sigmas)


# --------------------------------------------------------------------------- cross-checks

def _check_vehicle_ids(w: Walker, vehicles: list[dict], given: bool) -> list[str]:
    """Two vehicles (or one, with no impact) with distinct ids; returns the usable ids."""
    if given and len(vehicles) not in (1, 2):
        w.add("vehicles", "a case has exactly two vehicles ([[vehicles]] tables) and an [impact], or one "
              f"vehicle and no [impact]; found {len(vehicles)}")
    seen: dict[str, int] = {}
    for i, v in enumerate(vehicles):
        vid = v["id"]
        if vid is None:
            continue
        if vid in seen:
            w.add(f"vehicles[{i}].id", f"duplicate vehicle id {vid!r} (also vehicles[{seen[vid]}].id)")
        else:
            seen[vid] = i
    return list(seen)


def _check_tires(w: Walker, vehicles: list[dict]) -> None:
    known = registry.names("tire_models")
    for i, v in enumerate(vehicles):
        for model, overrides in v["tires"].items():
            where = join(f"vehicles[{i}].tires", model)
            if model not in known:
                w.add(where, f"unknown tyre model {model!r}" + registry.suggest(model, known))
                continue
            if not isinstance(overrides, dict):
                continue  # already reported by the walker
            try:
                plugin = registry.load("tire_models", model)
            except InputError as e:
                w.problems.extend(Problem(w.file, where, p.message) for p in e.problems)
                continue
            w.problems.extend(plugin.check_overrides(overrides, file=w.file, key=where))


def _check_impact_model(w: Walker, d: dict) -> dict[str, float]:
    """[impact] model and its parameters, and every [vehicles.crush] table (width, depths, stiffness).

    The parameters a case must give are exactly the chosen model's declared
    ones (``ImpactModel.params``), as keys of [impact]; returns them (names'
    units, NaN where invalid).
    """
    name, known = d["impact"]["model"], registry.names("impact_models")
    given = d["impact"]["_extra"]
    model, params = None, {}
    if name is not None and name not in known:
        w.add("impact.model", f"unknown impact model {name!r}" + registry.suggest(name, known))
    elif name is not None:
        model = registry.load("impact_models", name)
        specs = {p.name: p for p in model.params}
        for key, value in given.items():
            if key not in specs:
                w.add(join("impact", key), f"unknown key: not a parameter of impact model {name!r} (its parameters: "
                      f"{', '.join(specs) or 'none'}, written in [impact] itself)" + near(key, specs))
        for pname, spec in specs.items():
            value = given.get(pname)
            if pname not in given:
                msg = (f"missing required key {pname!r}: a parameter of impact model {name!r} ({spec.meaning}, "
                       f"{spec.unit}; declared range [{spec.bounds[0]:g}, {spec.bounds[1]:g}])")
            else:  # a physical quantity's limit where the parameter is one, else its declared bounds
                msg = number_problem(value) or (limit(spec.quantity)(value) if spec.quantity else spec.check(value))
            if msg:
                w.add(join("impact", pname), msg)
            params[pname] = math.nan if msg else float(value)
    check_crush_tables(w, d["vehicles"], model)
    return params


def _check_effects(w: Walker, effects: list[dict], vehicle_ids: list[str]) -> tuple[list[EffectDecl], set[str]]:
    """Effects with their parameters checked and defaults filled; the declarations, and the ids of
    effects whose parameters are not known (an unregistered name): names under them are not
    reported a second time."""
    known = registry.names("effects")
    decls: list[EffectDecl] = []
    uncertain: set[str] = set()
    seen: dict[str, int] = {}
    for i, e in enumerate(effects):
        where = f"effects[{i}]"
        name = e["name"]
        eid = e["id"] if e["id"] is not None else (name if "id" not in e["_given"] else None)
        if eid is not None:
            if eid in seen:
                w.add(f"{where}.id", f"duplicate effect id {eid!r} (also effects[{seen[eid]}]); "
                      "give each declaration of the same effect its own 'id'")
            elif eid in vehicle_ids or eid in RESERVED_PREFIXES:
                w.add(f"{where}.id", f"effect id {eid!r} is taken by "
                      + ("a vehicle" if eid in vehicle_ids else "the case's own parameter names")
                      + "; give the effect another 'id'")
            elif not ID_RE.fullmatch(eid) and ("id" in e["_given"] or name not in known):
                # (a registered plugin of such a name is refused by the registry, which says why: the review)
                w.add(f"{where}.id" if "id" in e["_given"] else f"{where}.name",
                      f"{eid!r} is not a valid effect id (pattern {ID_RE.pattern}); give the effect an 'id'")
            seen.setdefault(eid, i)
        params: dict[str, float] = {}
        plugin = None
        if name is None:
            pass
        elif name not in known:
            w.add(f"{where}.name", f"unknown effect {name!r}" + registry.suggest(name, known))
            if eid is not None:
                uncertain.add(eid)
            params = {k: v for k, v in e["_extra"].items() if number_problem(v) is None}
        else:
            try:
                plugin = registry.load("effects", name)
            except InputError as err:
                w.problems.extend(Problem(w.file, f"{where}.name", p.message) for p in err.problems)
                uncertain.add(eid or "")
                continue
            specs = {p.name: p for p in getattr(plugin, "params", ())}
            for k, v in e["_extra"].items():
                if k not in specs:
                    w.add(join(where, k), f"unknown parameter {k!r} of effect {name!r}"
                          + near(k, specs, "its parameters"))
                    continue
                msg = specs[k].check(v)
                if msg:
                    w.add(join(where, k), msg)
                    params[k] = math.nan
                else:
                    params[k] = float(v)
            for k, spec in specs.items():
                if k in params:
                    continue
                if spec.default is None or not math.isfinite(spec.default):
                    w.add(join(where, k), f"missing required parameter {k!r} of effect {name!r}")
                    params[k] = math.nan
                else:
                    params[k] = float(spec.default)
        vehicle = e.get("vehicle")
        if vehicle is not None and vehicle not in vehicle_ids:
            w.add(f"{where}.vehicle", f"no vehicle has id {vehicle!r}" + near(vehicle, vehicle_ids, "vehicles"))
        elif vehicle is not None and getattr(plugin, "road", False):   # felt by every car on that road
            w.add(f"{where}.vehicle", f"{name!r} is a property of the road: it acts on every vehicle, so no 'vehicle'")
        decls.append(EffectDecl(name=name or "", id=eid or "", params=params, vehicle=vehicle))
    return decls, uncertain


def _check_observation_vehicles(w: Walker, obs: dict | None, vehicle_ids: list[str]) -> None:
    if obs is None:
        return
    ids = ", ".join(vehicle_ids) or "none"
    for table_name in ("rest", "delta_v"):
        for i, x in enumerate(obs[table_name]):
            vid = x["vehicle"]
            if vid is not None and vid not in vehicle_ids:
                w.add(f"observations.{table_name}[{i}].vehicle",
                      f"no vehicle has id {vid!r} (vehicles: {ids})" + near(vid, vehicle_ids))
    for table_name, what in (("rest", "rest position"), ("delta_v", "delta-v")):   # each would count twice
        first: dict[str, int] = {}
        for i, x in enumerate(obs[table_name]):
            vid = x["vehicle"]
            if vid in first:
                w.add(f"observations.{table_name}[{i}].vehicle", f"a second {what} for vehicle {vid!r} (first "
                      f"at observations.{table_name}[{first[vid]}])")
            elif vid is not None:
                first[vid] = i


def _check_parameter_names(w: Walker, d: dict, offered: dict | None, uncertain: set[str]) -> None:
    """Names under [parameters], [priors], [truth], [measured] against what the case offers.

    ``offered`` is None when the names cannot be known (a vehicle without a
    usable id); the names are then not checked, to avoid follow-on messages.
    """
    def unverifiable(name: str) -> bool:   # (a bare name is an impact model's: not again after a model's typo)
        return offered is None or name.split(".", 1)[0] in uncertain and "." in name or (
            "." not in name and not w.clean("impact.model"))

    params = d["parameters"]
    for name in params:
        if not unverifiable(name) and name not in offered:
            w.add(join("parameters", name), f"the case offers no parameter named {name!r}"
                  + near(name, offered, "parameter names"))
    for table_name in ("parameters", "measured"):
        # one quantity under two names: an estimate gave both, each its own value (65.8 km/h, 27 mph)
        for name in [n for n in d[table_name] if n.endswith(".speed_mph") and n[:-4] + "_kmh" in d[table_name]]:
            w.add(join(table_name, name), f"{name[:-4]}_kmh is listed too: one speed in two units; keep one")
    for table_name, what in (("priors", "a prior"), ("truth", "a truth value")):
        for name in d[table_name]:
            if name not in params:
                w.add(join(table_name, name), f"{what} for {name!r}, which is not under [parameters]"
                      + near(name, params, "parameters"))
    if d["truth"]:
        for name in params:   # (not for a name refused above: "no truth value" for a name that is none)
            if name not in d["truth"] and (unverifiable(name) or name in offered):
                w.add(join("truth", name), f"no truth value for {name!r}; [truth] gives a value "
                      "for every name under [parameters]")
    for name in d["measured"]:
        if not unverifiable(name) and name not in offered:
            w.add(join("measured", name), f"the case offers no quantity named {name!r}"
                  + near(name, offered, "parameter names"))


def _check_alternatives(w: Walker, path: Path, name: str, alternatives: list[dict]) -> tuple[Alternative, ...]:
    """[[alternatives]]: unique names (not the case's own), existing files other than this one,
    priors that leave the case's own configuration a positive prior. The alternative files are
    read where they are used (workbench.fit.alternatives), each checked as a case of its own."""
    out, seen, files = [], {name: "the case's own name"}, {}
    for i, a in enumerate(alternatives):
        where = f"alternatives[{i}]"
        if a["name"] is not None:
            if a["name"] in seen:
                w.add(f"{where}.name", f"name {a['name']!r} is taken ({seen[a['name']]}); give each alternative its own")
            seen.setdefault(a["name"], where)
        file = None
        if a["case"] is not None:
            file = (path.parent / a["case"]).resolve()
            problem = (f"no such file: {file}" if not file.is_file() else
                       "an alternative must be another case file, not this one" if file == path.resolve() else
                       f"{file.name} is {files[file]} already: one reading twice would count its prior twice"
                       if file in files else None)
            if problem:
                w.add(f"{where}.case", problem)
                file = None
            else:
                files[file] = where
        if a["name"] is not None and file is not None and a["prior"] is not None:
            out.append(Alternative(name=a["name"], path=file, prior=float(a["prior"])))
    total = sum(a["prior"] for a in alternatives if a["prior"] is not None)
    if alternatives and not total < 1.0 and math.isfinite(total):   # nan: a prior refused above
        w.add("alternatives", f"the alternatives' priors sum to {total:g}: they must leave the case's own "
              "configuration a positive prior (it gets 1 - their sum)")
    return tuple(out)


def closing_speed(v1: Vehicle, v2: Vehicle, impact: Impact) -> float:
    """-(g . n): the speed at which the impact centre points on the two vehicles approach (m/s).

    g = (velocity of C on vehicle 2) - (on vehicle 1), each v_cg + yaw_rate r_perp
    with r = C - CG (:func:`workbench.physics.impact.point_velocity`); approaching is g . n < 0.
    """
    def velocity_at_centre(v: Vehicle) -> np.ndarray:
        s = v.impact_state
        v_cg = s.speed * np.array([math.cos(s.course), math.sin(s.course)])
        return point_velocity(v_cg, s.yaw_rate, np.array([impact.x - s.x, impact.y - s.y]))

    g = velocity_at_centre(v2) - velocity_at_centre(v1)
    n = np.array([math.cos(impact.normal), math.sin(impact.normal)])
    return float(-(g @ n))


# --------------------------------------------------------------------------- load

def _read_toml(path: Path) -> tuple[bytes, dict]:
    file = str(path)
    raw, data = read_toml(path, "case")
    if not data:
        raise InputError(Problem(file, "", "the case file is empty"))
    return raw, data  # (read_toml refuses a format other than schema.FORMAT)


def load(path: Path, data_root: str | Path | None = None) -> Case:
    """Read and validate a case file; raise InputError listing every problem."""
    path = Path(path)
    raw, data = _read_toml(path)
    w = Walker(str(path))
    expand_specs(data, path, w.add)
    one = _one_vehicle(w, data)
    d = w.table(data, CASE_ONE if one else CASE, "")
    drop_what_a_bad_spec_left_missing(w)

    vehicle_ids = _check_vehicle_ids(w, d["vehicles"], "vehicles" in d["_given"])
    _check_tires(w, d["vehicles"])
    impact_params = {} if one else _check_impact_model(w, d)
    effects, uncertain = _check_effects(w, d["effects"], vehicle_ids)
    _check_observation_vehicles(w, d["observations"], vehicle_ids)
    obs = d["observations"]
    trajectory = None
    if obs is not None and obs["trajectory"] is not None:
        t_max = d["simulation"]["t_max"] if w.clean("simulation.t_max") else None
        trajectory = read_trajectory(w, path, obs["trajectory"], vehicle_ids, data_root, t_max)
    vehicles = tuple(_build_vehicle(v) for v in d["vehicles"])
    impact = None if one else Impact(**fields(d["impact"]), params=impact_params)
    observations = _build_observations(obs, trajectory)
    if obs is not None and obs["trajectory"] is not None and trajectory is None and observations is not None:
        # keep trajectory.time_offset a name the case offers, even where the file has problems
        observations = dataclasses.replace(observations, trajectory=_NO_TRAJECTORY)

    case = Case(
        path=path,
        sha256=hashlib.sha256(raw).hexdigest(),
        name=d["name"],
        title=d["title"] if d["title"] is not None else d["name"],
        vehicles=vehicles,
        impact=impact,
        gravity=d["road"]["gravity"],
        dt=d["simulation"]["dt"],
        t_max=d["simulation"]["t_max"],
        observations=observations,
        effects=tuple(effects),
        alternatives=_check_alternatives(w, path, d["name"], d["alternatives"]),
    )
    ids_usable = all(v["id"] is not None for v in d["vehicles"])
    offered = addressable(case) if ids_usable else None
    _check_parameter_names(w, d, offered, uncertain)
    for key, msg in plausibility.check_case(case, d["parameters"]):
        w.add(key, msg)
    for name, bounds in d["parameters"].items():
        if not w.clean(join("parameters", name)):
            continue  # already reported (its placeholder, nan, would be reported again as a bound)
        if offered is not None and name in offered and name.split(".", 1)[0] not in uncertain:
            msg = plausibility.check_bounds(case, name, bounds)
            if msg:
                w.add(join("parameters", name), msg)
    for table_name in ("truth", "measured"):   # values a run or a comparison takes as physical
        for name, value in d[table_name].items():   # (not again for a value already refused: its nan)
            if offered is not None and name in offered and name.split(".", 1)[0] not in uncertain \
                    and w.clean(join(table_name, name)):
                msg = plausibility.check_value(case, name, value)
                if msg:
                    w.add(join(table_name, name), msg)
    priors = {n: p for n, p in d["priors"].items() if w.clean(join("priors", n)) and w.clean(join("parameters", n))
              and n in d["parameters"]}
    for name, msg in plausibility.prior_problems(case, priors, d["parameters"], lambda n: offered is not None
                                                 and n in offered and n.split(".", 1)[0] not in uncertain):
        w.add(join("priors", name), msg)

    if len(vehicles) == 2 and w.clean("vehicles[0].impact_state", "vehicles[1].impact_state", "impact"):
        closing = closing_speed(vehicles[0], vehicles[1], impact)
        # NaN: a state refused or missing, said at its key ("+nan m/s" after it: session 33), so not again here
        if math.isfinite(closing) and closing <= 0:
            w.add("impact", f"the vehicles are not approaching each other at the impact centre "
                  f"({impact.x:g}, {impact.y:g}): closing speed along the normal {closing:+.3f} m/s "
                  f"(g.n = {-closing:+.3f} m/s, must be negative; n points from vehicles[0] "
                  "towards vehicles[1])")
    if len(vehicles) == 2 and w.clean("vehicles", "impact"):
        for key, msg in plausibility.geometry_problems(case):
            w.add(key, msg)
    if w.problems:
        raise InputError(w.problems)
    return dataclasses.replace(case, parameters=dict(d["parameters"]), priors=dict(d["priors"]),
                               truth=dict(d["truth"]), measured=dict(d["measured"]))


#: stands in for a trajectory whose file has problems (only while checking names; never returned)
_NO_TRAJECTORY = object()
