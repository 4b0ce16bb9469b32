"""Parameter names: which number of a case each one addresses, and its unit.

This is the one place that knows the names of docs/case-format.md ("Parameter
names"). A parameter's value is always in the unit its name says (``_deg``
degrees, ``_kmh`` km/h, ``_mph`` mph, ``_deg_s`` degrees per second, otherwise
SI); :func:`si_factor` converts to the SI value used inside the code.
"""

from __future__ import annotations

import math

KMH = 1.0 / 3.6
MPH = 0.44704
DEG = math.pi / 180.0

#: impact-level names -> (attribute of Case.impact, factor to SI)
#: (the impact model's own parameters, e.g. ishikawa's e_n and e_t, are named by the model: impact_models/)
IMPACT_NAMES = {
    "impact.x": ("x", 1.0),
    "impact.y": ("y", 1.0),
    "impact.normal_deg": ("normal", DEG),
}
#: per-vehicle suffixes -> (table, attribute, factor to SI); table "" is the vehicle itself (its
#: mass and yaw inertia: assumptions of a reconstruction, estimated as nuisance parameters)
VEHICLE_NAMES = {
    "mass": ("", "mass", 1.0),
    "yaw_inertia": ("", "yaw_inertia", 1.0),
    "friction": ("post_impact", "friction", 1.0),
    "steer_deg": ("post_impact", "steer", DEG),
    "slip_front": ("post_impact", "slip_front", 1.0),
    "slip_rear": ("post_impact", "slip_rear", 1.0),
    "speed_kmh": ("impact_state", "speed", KMH),
    "speed_mph": ("impact_state", "speed", MPH),
    "course_deg": ("impact_state", "course", DEG),
    "yaw_rate_deg_s": ("impact_state", "yaw_rate", DEG),
}
TIME_OFFSET = "trajectory.time_offset"


def si_factor(name: str) -> float:
    """Factor from the unit of parameter ``name`` to SI."""
    if name in IMPACT_NAMES:
        return IMPACT_NAMES[name][1]
    suffix = name.split(".", 1)[-1]
    if suffix in VEHICLE_NAMES and "." in name:
        return VEHICLE_NAMES[suffix][2]
    if suffix.endswith("_deg") or suffix.endswith("_deg_s"):
        return DEG
    if suffix.endswith("_kmh"):
        return KMH
    if suffix.endswith("_mph"):
        return MPH
    return 1.0


def unit_of(name: str) -> str:
    """The unit parameter ``name`` is written in, for messages ("" for a pure number or SI without suffix)."""
    if name == TIME_OFFSET:
        return "s"
    if name in ("impact.x", "impact.y"):
        return "m"
    suffix = name.rsplit(".", 1)[-1]
    if "." in name and suffix in ("mass", "yaw_inertia"):
        return "kg" if suffix == "mass" else "kg m^2"
    for tail, unit in (("_deg_s", "deg/s"), ("_deg", "deg"), ("_kmh", "km/h"), ("_mph", "mph"), ("_percent", "%")):
        if suffix.endswith(tail):
            return unit
    return ""


def addressable(case) -> dict[str, float]:
    """Every parameter name the case offers, with its current value in the name's unit.

    The impact model's parameters come first, under their own names (ishikawa:
    ``e_n``, ``e_t``), then ``impact.x``, ``impact.y``, ``impact.normal_deg``
    and the vehicles' names (a one-vehicle case has no impact names: its ``<id>.speed_kmh``,
    ``<id>.course_deg``, ``<id>.yaw_rate_deg_s`` address the initial state); effect parameters come from the declared effects (``<effect id>.<name>``);
    ``trajectory.time_offset`` exists where the case has a trajectory.
    """
    out: dict[str, float] = {}
    if case.impact is not None:  # a one-vehicle case has none
        out.update(case.impact.params)  # the impact model's (the loader gives every declared one)
        for name, (attr, f) in IMPACT_NAMES.items():
            out[name] = getattr(case.impact, attr) / f
    for v in case.vehicles:
        for suffix, (table, attr, f) in VEHICLE_NAMES.items():
            out[f"{v.id}.{suffix}"] = getattr(getattr(v, table) if table else v, attr) / f
    for eff in case.effects:
        for pname, value in eff.params.items():
            out[f"{eff.id}.{pname}"] = value
    if case.observations is not None and case.observations.trajectory is not None:
        out[TIME_OFFSET] = 0.0
    return out


def values_used(case, values: dict[str, float]) -> dict[str, float]:
    """Every parameter name with the value a run uses: ``values`` (a --set, an estimate) over the
    case's own; one spelling per speed (km/h), so that a speed is judged once."""
    out = {**addressable(case), **values}
    for name in [n for n in out if n.endswith(".speed_mph")]:
        kmh = name[:-4] + "_kmh"
        if name in values and kmh not in values:
            out[kmh] = values[name] * MPH / KMH
        del out[name]
    return out


def with_values(case, values: dict[str, float]):
    """The case with ``values`` (a --set, an estimate; names' units) in place of the impact centre,
    normal and model parameters and of each vehicle's impact state (speed, course, yaw rate) it
    writes: what the approach, the impact checks and the diagram must use (session 35's probe: the
    approach of `simulate --set A.speed_kmh=100` was drawn and written at the case's 50 km/h)."""
    import dataclasses

    impact = case.impact
    if impact is not None:
        moved = {attr: values[name] * f for name, (attr, f) in IMPACT_NAMES.items() if name in values}
        params = {n: values.get(n, v) for n, v in impact.params.items()}
        impact = dataclasses.replace(impact, **moved, **({"params": params} if params != impact.params else {}))
    vehicles = []
    for v in case.vehicles:
        state = {attr: values[f"{v.id}.{suffix}"] * f for suffix, (table, attr, f) in VEHICLE_NAMES.items()
                 if table == "impact_state" and f"{v.id}.{suffix}" in values}
        vehicles.append(dataclasses.replace(v, impact_state=dataclasses.replace(v.impact_state, **state)))
    return dataclasses.replace(case, impact=impact, vehicles=vehicles)
