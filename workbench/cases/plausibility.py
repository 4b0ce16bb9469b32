"""Physical limits and plausible ranges of every number a case is made of, declared once.

Each quantity has two ranges, in SI:

``hard``
    the physical limit: a value outside it describes no car, road or impact
    (a negative friction, a slip ratio above 1 = a wheel turning backwards,
    gravity not the Earth's). It is bad input: exit 2 naming the key.
``plausible``
    what road vehicles and road surfaces span. A value outside it may be
    right (a truck of 44 t, racing tyres) but deserves a second look: a
    warning on the terminal and under ``warnings`` in the outputs' JSON.

The same ranges apply wherever a value enters: the case file (the loader's schema uses
:func:`file_check`), ``--set`` and the bounds under ``[parameters]`` (:func:`check_value`,
:func:`check_bounds`, by parameter name, :mod:`workbench.cases.addressing`; limits of several
values, :func:`check_case`), effect parameters (their ParamSpec bounds are the hard limit).
Warnings about a whole set of values (the case as simulated, an estimate): :func:`warnings`.

The work budget (:data:`MAX_STEPS`) bounds t_max/dt, so that a case cannot
ask for an allocation of gigabytes or a run that never ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import addressing
from .addressing import DEG, IMPACT_NAMES, KMH, TIME_OFFSET, VEHICLE_NAMES, si_factor, unit_of
from ..params import span, unit_suffix

#: at most this many integration steps per run (t_max/dt): 20 s at dt = 0.01 s is 2,000;
#: 50,000 keeps the samples of a population of 100 candidates under 500 MB
MAX_STEPS = 50_000


@dataclass(frozen=True)
class Quantity:
    """A physical quantity's limits, in SI (``unit``).

    ``positive``: the hard lower limit is exclusive (a mass must be > 0).
    """

    unit: str
    hard: tuple[float, float]
    plausible: tuple[float, float]
    meaning: str
    positive: bool = False

    def hard_problem(self, si: float, factor: float = 1.0, unit: str | None = None) -> str | None:
        """A message when ``si`` is outside the physical limit; shown in the unit of ``factor``."""
        if not math.isfinite(si):
            return f"must be a finite number, not {si / factor!r}"
        lo, hi = self.hard
        v, limit = si / factor, f"{_interval(self.hard, factor, self.positive)}{unit_suffix(unit or self.unit)}"
        if si <= 0 and (self.positive or lo > 0):
            return f"must be positive, not {v!r} (physical limit {limit}: {self.meaning})"
        if si < 0 and lo == 0:
            return f"must not be negative, not {v!r} (physical limit {limit}: {self.meaning})"
        if (si <= lo if self.positive else si < lo) or si > hi:
            return (f"{si / factor:g} is outside the physical limit "
                    f"{_interval(self.hard, factor, self.positive)}{unit_suffix(unit or self.unit)} ({self.meaning})")
        return None

    def implausible(self, si: float, factor: float = 1.0, unit: str | None = None) -> str | None:
        lo, hi = self.plausible
        if math.isfinite(si) and not lo <= si <= hi:
            return (f"{si / factor:g}{unit_suffix(unit or self.unit)} is outside the plausible range "
                    f"{_interval(self.plausible, factor)}{unit_suffix(unit or self.unit)} ({self.meaning})")
        return None


def _interval(r, factor=1.0, open_low=False) -> str:
    return f"{'(' if open_low else '['}{r[0] / factor:g}, {r[1] / factor:g}]"


INF = math.inf
#: one declaration per quantity (SI)
QUANTITIES = {
    "mass": Quantity("kg", (0.0, 1e6), (300.0, 40_000.0), "vehicle mass", positive=True),
    # its limits depend on the vehicle: check_case (at most m (length^2 + width^2)) and warnings
    # (0.5-2 x m a b, INERTIA_RATIO)
    "yaw_inertia": Quantity("kg m^2", (0.0, INF), (0.0, INF), "yaw moment of inertia about the CG; at most "
                            "m (length^2 + width^2), plausible 0.5-2 x m a b", positive=True),
    "length": Quantity("m", (0.0, 50.0), (2.0, 25.0), "body length", positive=True),
    "width": Quantity("m", (0.0, 5.0), (1.0, 2.6), "body width", positive=True),
    "axle_distance": Quantity("m", (0.0, 25.0), (0.3, 10.0), "CG-to-axle distance", positive=True),
    "front_overhang": Quantity("m", (0.0, 10.0), (0.2, 2.5), "front bumper ahead of the front axle", positive=True),
    "cg_height": Quantity("m", (0.0, 5.0), (0.2, 2.5), "CG height above the road", positive=True),
    "track_width": Quantity("m", (0.0, 5.0), (1.0, 2.6), "distance between the wheels of an axle", positive=True),
    "position": Quantity("m", (-1e5, 1e5), (-1e3, 1e3), "a coordinate of the scene"),
    "angle": Quantity("rad", (-4 * math.pi, 4 * math.pi), (-2 * math.pi, 2 * math.pi), "an angle of the scene"),
    "speed": Quantity("m/s", (0.0, 500 * KMH), (0.0, 250 * KMH), "CG speed"),
    "yaw_rate": Quantity("rad/s", (-20.0, 20.0), (-360 * DEG, 360 * DEG), "yaw rate"),
    "friction": Quantity("", (0.0, 3.0), (0.05, 1.2), "tyre-road friction coefficient"),
    "steer": Quantity("rad", (-90 * DEG, 90 * DEG), (-45 * DEG, 45 * DEG), "front-wheel steering angle"),
    "slip": Quantity("", (0.0, 1.0), (0.0, 1.0), "slip ratio, 0 free rolling .. 1 locked"),
    "restitution": Quantity("", (-1.0, 1.0), (0.0, 1.0), "coefficient of restitution"),
    "tangential_restitution": Quantity("", (-1.0, 1.0), (-1.0, 1.0), "tangential restitution (< 0 keeps sliding)"),
    "gravity": Quantity("m/s^2", (9.7, 9.9), (9.78, 9.84), "gravity on the Earth's surface"),
    "dt": Quantity("s", (0.0, 0.1), (0.0, 0.02), "integration step", positive=True),
    "t_max": Quantity("s", (0.0, 3600.0), (1.0, 600.0), "simulated time after the impact", positive=True),
    "time_offset": Quantity("s", (-60.0, 60.0), (-5.0, 5.0), "shift of the tracked times"),
}

#: case-file keys (per table) -> quantity; the schema in loader.py checks each with file_check
VEHICLE_KEYS = {"mass": "mass", "yaw_inertia": "yaw_inertia", "length": "length", "width": "width",
                "cg_to_front_axle": "axle_distance", "cg_to_rear_axle": "axle_distance",
                "front_overhang": "front_overhang", "cg_height": "cg_height", "track_width": "track_width"}

#: parameter names (addressing.py) -> quantity
_IMPACT_QUANTITY = {"impact.x": "position", "impact.y": "position", "impact.normal_deg": "angle"}
_VEHICLE_QUANTITY = {"mass": "mass", "yaw_inertia": "yaw_inertia", "friction": "friction", "steer_deg": "steer",
                     "slip_front": "slip", "slip_rear": "slip",
                     "speed_kmh": "speed", "speed_mph": "speed", "course_deg": "angle", "yaw_rate_deg_s": "yaw_rate"}
assert set(_IMPACT_QUANTITY) == set(IMPACT_NAMES) and set(_VEHICLE_QUANTITY) == set(VEHICLE_NAMES)

#: yaw inertia / (m a b), the "dynamic index" k^2/(a b) of Milliken & Milliken (Race Car Vehicle
#: Dynamics, 1995), is near 1 for road vehicles (0.8-1.2; the example cases give 0.92); outside
#: [0.5, 2] the value is most likely a typo or another unit
#: (a yaw inertia of 10 kg m^2, the issue's probe, is 0.005)
INERTIA_RATIO = (0.5, 2.0)


def file_check(quantity: str, factor: float = 1.0, unit: str | None = None):
    """A schema check (loader.py) for a file key of ``quantity`` given in the unit of ``factor``."""
    q = QUANTITIES[quantity]

    def check(v):
        return q.hard_problem(v * factor, factor, unit)
    return check


def _spec(case, name: str):
    """(Quantity or ParamSpec, factor to SI, unit shown) of a parameter name, or None if unknown."""
    if name in _IMPACT_QUANTITY:
        q = QUANTITIES[_IMPACT_QUANTITY[name]]
        return q, si_factor(name), unit_of(name) or q.unit
    if name == TIME_OFFSET:
        return QUANTITIES["time_offset"], 1.0, "s"
    if case.impact is not None and name in case.impact.params:  # the impact model's parameter: its quantity's limits, else its bounds
        from workbench import registry

        spec = {p.name: p for p in registry.load("impact_models", case.impact.model).params}[name]
        if spec.quantity:
            q = QUANTITIES[spec.quantity]
            return q, si_factor(name), unit_of(name) or q.unit
        return spec, 1.0, spec.unit
    head, _, suffix = name.partition(".")
    if head in case.vehicle_ids and suffix in _VEHICLE_QUANTITY:
        q = QUANTITIES[_VEHICLE_QUANTITY[suffix]]
        return q, si_factor(name), unit_of(name) or q.unit
    for decl in case.effects:
        if decl.id == head:
            from workbench import registry  # plugins only where an effect parameter is named
            from workbench.errors import InputError

            try:
                plugin = registry.load("effects", decl.name)
            except InputError:
                return None  # an unknown effect: reported where it is declared
            for p in getattr(plugin, "params", ()):
                if p.name == suffix:
                    return p, 1.0, p.unit
    return None


def _hard(spec, si, factor, unit):
    if isinstance(spec, Quantity):
        return spec.hard_problem(si, factor, unit)
    return spec.check(si)  # a ParamSpec: its bounds are the limit


def physical_limits(case, name: str) -> tuple[float, float] | None:
    """The physical limit [lo, hi] of parameter ``name`` in its name's unit (a quantity's hard
    range, an effect or impact-model parameter's bounds), or None if unknown."""
    return _limits(case, name, plausible=False)


def plausible_limits(case, name: str) -> tuple[float, float] | None:
    """The plausible range [lo, hi] of parameter ``name`` in its name's unit, as :func:`physical_limits`."""
    return _limits(case, name, plausible=True)


def _limits(case, name: str, plausible: bool) -> tuple[float, float] | None:
    found = _spec(case, name)
    if found is None:
        return None
    spec, factor, _ = found
    if isinstance(spec, Quantity):
        lo, hi = spec.plausible if plausible else spec.hard
    else:
        lo, hi = spec.plausible_range() if plausible else spec.bounds
    return lo / factor, hi / factor


def check_value(case, name: str, value: float) -> str | None:
    """Message when parameter ``name`` (in its name's unit) is outside its physical limit."""
    found = _spec(case, name)
    if found is None:
        return None
    spec, factor, unit = found
    return _hard(spec, value * factor, factor, unit)


def check_bounds(case, name: str, bounds: tuple[float, float]) -> str | None:
    """Message when the bounds [lo, hi] of ``name`` reach outside its physical limit (an estimator
    may try any value between them, so both ends must be physical)."""
    found = _spec(case, name)
    if found is None:
        return None
    spec, factor, unit = found
    for end, v in zip(("lower", "upper"), bounds):
        msg = _hard(spec, v * factor, factor, unit)
        if msg:
            return f"the {end} bound {msg}; an estimator would try values that describe no car"
    return None


def inertia_limit_problem(v, mass: float, inertia: float, at: str = "") -> str | None:
    """No mass lies beyond the body: I_z <= m (length^2 + width^2) (file, --set, bounds; NaN: a refused key).
    ``at`` qualifies the inertia in the message (", with the lowest mass, which")."""
    i_max = mass * (v.length ** 2 + v.width ** 2)
    return None if not inertia > i_max else (f"{inertia:g} kg m^2{at} exceeds the physical limit m (length^2 + width^2) = "
                                          f"{i_max:.4g} kg m^2 at a mass of {mass:g} kg (no mass can lie beyond the body)")


def check_case(case, parameters: dict | None = None) -> list[tuple[str, str]]:
    """(key, message) for limits that need more than one key of the file (``parameters``: its bounds)."""
    out, b = [], parameters or {}
    for i, v in enumerate(case.vehicles):
        where = f"vehicles[{i}]"
        reach = v.cg_to_front_axle + v.cg_to_rear_axle + v.front_overhang
        if reach > v.length * (1 + 1e-9):
            out.append((f"{where}.cg_to_rear_axle", f"the rear axle lies {reach - v.length:.3g} m behind the body: "
                        f"front overhang + wheelbase = {reach:g} m exceeds the length {v.length:g} m"))
        # no mass lies farther from the CG than the diagonal of the body; at the bounds' worst corner too
        m_lo, i_hi = b.get(f"{v.id}.mass", (v.mass,))[0], b.get(f"{v.id}.yaw_inertia", (0, v.yaw_inertia))[1]
        key = f'parameters."{v.id}.{"yaw_inertia" if f"{v.id}.yaw_inertia" in b else "mass"}"'   # the one to widen
        if msg := inertia_limit_problem(v, v.mass, v.yaw_inertia):
            out.append((f"{where}.yaw_inertia", msg))
        elif (all(isinstance(x, (int, float)) for x in (m_lo, i_hi)) and not QUANTITIES["mass"].hard_problem(m_lo)
              and (msg := inertia_limit_problem(v, m_lo, i_hi, " with the lowest mass, which"))):
            out.append((key, f"the bounds allow a yaw inertia of {msg}: an estimator would try values that "
                             "describe no car"))   # (a bad mass bound has its own message, above)
        speed = QUANTITIES["speed"].hard_problem(v.impact_state.speed, KMH, "km/h")
        if speed and math.isfinite(v.impact_state.speed):
            out.append((f"{where}.{case.state_table}.speed_kmh", speed))
        pre = v.pre_impact   # the approach's start speed: 1e300 km/h drove a car into the impact, exit 0
        if pre is not None and math.isfinite(pre.speed) and (speed := QUANTITIES["speed"].hard_problem(pre.speed, KMH,
                                                                                                   "km/h")):
            out.append((f"{where}.pre_impact.speed_kmh", speed))
    from .observation_checks import observation_problems

    from .approach_checks import approach_problems

    return (out + observation_problems(case, parameters) + budget_problems(case, case.dt) + approach_problems(case)[0]
            + centre_bounds_problems(case, b))


def sigma_warnings(case) -> list[str]:
    """Rest and tracked sigmas above schema.SIGMA_PLAUSIBLE (within its SIGMA_LIMITS, so not refused)."""
    from .schema import SIGMA_PLAUSIBLE

    if (obs := case.observations) is None:
        return []
    out, rows = [], [(f"observations.rest ({r.vehicle})", r.sigma_xy, math.degrees(r.sigma_yaw)) for r in obs.rest]
    if obs.trajectory is not None and len(obs.trajectory.t):
        tr = obs.trajectory
        rows.append(("observations.trajectory", float(np.max(tr.sigma_xy)), float(np.degrees(np.max(tr.sigma_yaw)))))
    for where, xy, yaw in rows:
        if xy > SIGMA_PLAUSIBLE["m"]:
            out.append(f"{where}: sigma_xy {xy:g} m is above {SIGMA_PLAUSIBLE['m']:g} m (centimetres typed as metres?)")
        if yaw > SIGMA_PLAUSIBLE["deg"]:
            out.append(f"{where}: sigma_yaw_deg {yaw:g} is above {SIGMA_PLAUSIBLE['deg']:g} deg")
    return out


#: a prior narrower than this fraction of its parameter's range fixes the parameter (prior_problems)
PRIOR_SD_MIN = 1e-6
#: ... and one wider than this many ranges says nothing inside the bounds (at most (1/10)^2 = 0.01
#: of chi2 across the whole range), yet counted as an observation (degrees of freedom, the default
#: objective wls): as an observation sigma "so coarse it says nothing" is refused
PRIOR_SD_MAX = 10.0


#: km/h: faster than this backwards (course more than 90 deg from the heading) is warned of; a car's
#: reverse gear tops out near it (a spun car sliding backwards after an impact is what the model's
#: post-impact phase is for, not its starting state)
REVERSING_PLAUSIBLE_KMH = 30.0
#: a normal prior whose mean lies more than this many sd outside its parameter's bounds contradicts them
PRIOR_OUTSIDE_SD = 3.0


def prior_problems(case, priors: dict, parameters: dict, checkable) -> list[tuple[str, str]]:
    """(name, message) for priors no measurement gives: a mean outside the parameter's physical
    limit (a friction prior of 7.5 describes no car; ``checkable(name)``: the name's limits are
    known), a mean more than PRIOR_OUTSIDE_SD sd outside the bounds (the fit sat at the bound and its
    warnings blamed the data), an sd under PRIOR_SD_MIN of the parameter's range (that fixes the value;
    an sd of 1e-300 overflowed every residual: "no candidate could be evaluated") or over
    PRIOR_SD_MAX ranges (it says nothing)."""
    out = []
    for name, (mean, sd) in priors.items():
        msg = check_value(case, name, mean) if checkable(name) else None
        if msg:
            out.append((name, f"the prior's mean {msg}"))
        lo, hi = parameters[name]
        outside = max(lo - mean, mean - hi, 0.0) / sd if sd > 0 else 0.0
        if outside > PRIOR_OUTSIDE_SD:
            out.append((name, f"the prior {mean:g} +- {sd:g} lies {outside:.3g} sd outside the parameter's bounds "
                              f"{span(lo, hi)}: the bounds exclude all it allows, so every fit would sit at "
                              "a bound, held there by the prior, not by the data; widen the bounds or correct "
                              "the prior"))
        if hi > lo and sd < PRIOR_SD_MIN * (hi - lo):
            out.append((name, f"the prior's sd {sd:g} is under {PRIOR_SD_MIN:g} of the parameter's range "
                              f"{span(lo, hi)}: that fixes the value; write it in the case and leave it out of "
                              "[parameters] instead"))
        if hi > lo and sd > PRIOR_SD_MAX * (hi - lo):
            out.append((name, f"the prior's sd {sd:g} is over {PRIOR_SD_MAX:g} times the parameter's range "
                              f"{span(lo, hi)}: it says nothing inside the bounds (which already give a "
                              "uniform prior) but would count as an observation; leave it out"))
    return out


#: the impact centre is where the impulse acts: in the contact region, which lies inside both
#: undeformed outlines (they overlap there by the crush). Farther than this (m) outside a car's
#: outline at the impact no part of that car is there: bad input (exit 2)
CENTRE_OUTSIDE_HARD_M = 2.0
#: farther than this (m) outside an outline: a warning (the impact positions, or a fitted centre,
#: deserve a second look; a reconstruction places them to a few decimetres)
CENTRE_OUTSIDE_PLAUSIBLE_M = 0.5
#: the undeformed outlines at the impact overlap by the two cars' crush; deeper than this (m) a
#: warning: the shipped measured cases overlap by up to 0.79 m (RICSAC-7, positions at maximum
#: engagement), and 1.5 m is two deep crushes together
OVERLAP_PLAUSIBLE_M = 1.5


def _corners_at(v, x: float, y: float, yaw: float) -> list[tuple[float, float]]:
    """The four corners of vehicle ``v``'s undeformed body rectangle with its CG at (x, y), heading ``yaw``."""
    c, sn = math.cos(yaw), math.sin(yaw)
    front, half = v.front_extent, v.width / 2.0
    return [(x + c * a - sn * b, y + sn * a + c * b)
            for a, b in ((front, half), (front, -half), (front - v.length, -half), (front - v.length, half))]


def overlap_depth(v1, v2) -> float:
    """How deep (m) the two body rectangles at the impact overlap (:func:`overlap_of`)."""
    s1, s2 = v1.impact_state, v2.impact_state
    return overlap_of(_corners_at(v1, s1.x, s1.y, s1.yaw), _corners_at(v2, s2.x, s2.y, s2.yaw))


def overlap_of(a: list, b: list) -> float:
    """How deep (m) two rectangles (corner lists) overlap: the smallest overlap of their projections
    on the four edge normals (the separating-axis theorem); 0 or less where they do not."""
    depth = math.inf
    for poly in (a, b):
        for (x0, y0), (x1, y1) in zip(poly, poly[1:] + poly[:1]):
            nx, ny = y0 - y1, x1 - x0
            norm = math.hypot(nx, ny)
            pa = [(x * nx + y * ny) / norm for x, y in a]
            pb = [(x * nx + y * ny) / norm for x, y in b]
            depth = min(depth, min(max(pa), max(pb)) - max(min(pa), min(pb)))
    return depth


def normal_towards_second(case, normal: float) -> float:
    """n . (CG of vehicles[1] - CG of vehicles[0]) at the impact (m): the normal points from the
    first car into the second, so the second car's CG lies ahead of the first's along it (for two
    convex bodies in contact each lies on its own side of the contact plane)."""
    a, b = (v.impact_state for v in case.vehicles)
    return math.cos(normal) * (b.x - a.x) + math.sin(normal) * (b.y - a.y)


def outside_outline(v, px: float, py: float) -> float:
    """Distance (m) of the point (px, py) from vehicle ``v``'s undeformed body rectangle at the
    impact (its impact_state position and yaw; length, width, front = l_f + front overhang);
    0 inside."""
    s = v.impact_state
    c, sn = math.cos(s.yaw), math.sin(s.yaw)
    dx, dy = px - s.x, py - s.y
    return outside_body(v, c * dx + sn * dy, -sn * dx + c * dy)


def outside_body(v, along: float, across: float) -> float:
    """Distance (m) of the point (along, across) in vehicle ``v``'s body frame (from its CG, x
    forward) from its undeformed body rectangle; 0 inside."""
    front = v.front_extent
    d_along = max(front - v.length - along, 0.0, along - front)
    d_across = max(abs(across) - v.width / 2.0, 0.0)
    return math.hypot(d_along, d_across)


def _centre_outside(case, cx: float, cy: float) -> list[tuple[int, float]]:
    return [(i, outside_outline(v, cx, cy)) for i, v in enumerate(case.vehicles)]


def geometry_problems(case) -> list[tuple[str, str]]:
    """(key, message) for an impact configuration no collision has: a normal that points from the
    second car towards the first (:func:`normal_towards_second`: velocities that "approach" along it
    are cars moving apart), the centre beyond :data:`CENTRE_OUTSIDE_HARD_M` outside a car's outline,
    or a car's CG inside the other's outline (half a car or more of overlap: far beyond any crush).
    Two-vehicle cases only."""
    if case.impact is None or len(case.vehicles) != 2:
        return []
    out = []
    imp = case.impact
    ahead = normal_towards_second(case, imp.normal)
    if not ahead > 0.0:
        a, b = case.vehicles
        out.append(("impact.normal_deg", f"the normal {math.degrees(imp.normal):g} deg points from vehicle {b.id} "
                    f"towards vehicle {a.id} ({b.id}'s CG lies {abs(ahead):.3g} m behind {a.id}'s along it); it "
                    f"must point from vehicles[0] ({a.id}) into vehicles[1] ({b.id}), else cars moving apart "
                    "count as approaching; check normal_deg (or the order of the vehicles)"))
    for i, d in _centre_outside(case, imp.x, imp.y):
        if d > CENTRE_OUTSIDE_HARD_M:
            v = case.vehicles[i]   # keyed by the coordinate farther off the car (it was impact.x for a y 3 m off)
            off = "impact.x" if abs(imp.x - v.impact_state.x) >= abs(imp.y - v.impact_state.y) else "impact.y"
            out.append((off, f"the impact centre ({imp.x:g}, {imp.y:g}) lies {d:.3g} m outside "
                        f"vehicle {v.id}'s outline at the impact (CG at ({v.impact_state.x:g}, "
                        f"{v.impact_state.y:g}), yaw {math.degrees(v.impact_state.yaw):g} deg): the impulse "
                        f"acts where both cars are, and more than {CENTRE_OUTSIDE_HARD_M:g} m from a car none "
                        f"of it is there; check [impact] x, y and vehicles[{i}].impact_state"))
    for i, (v, other) in enumerate(zip(case.vehicles, case.vehicles[::-1])):
        if outside_outline(other, v.impact_state.x, v.impact_state.y) == 0.0:
            out.append((f"vehicles[{i}].impact_state", f"vehicle {v.id}'s CG ({v.impact_state.x:g}, "
                        f"{v.impact_state.y:g}) lies inside vehicle {other.id}'s outline at the impact: the "
                        "bodies would overlap by half a car or more, far beyond any crush; check both "
                        "vehicles' impact_state positions and yaws"))
    return out


def centre_bounds_problems(case, bounds: dict) -> list[tuple[str, str]]:
    """(key, message) where the ``[parameters]`` bounds of impact.x and impact.y (the written value of a
    coordinate that is not a parameter) let the impact centre go beyond CENTRE_OUTSIDE_HARD_M outside a
    car's outline at the impact, what the loader refuses of a written centre. The distance outside a
    convex outline is convex, so the box's worst point is a corner. Why: bounds [-100, 100] on impact.x
    let a fit put the centre 46 m off both cars at exit 0 (session 35's probe), where mass bounds that
    reach beyond a physical limit were already refused."""
    names = [n for n in ("impact.x", "impact.y") if n in bounds]
    if case.impact is None or len(case.vehicles) != 2 or not names:
        return []
    xs = bounds.get("impact.x", (case.impact.x, case.impact.x))
    ys = bounds.get("impact.y", (case.impact.y, case.impact.y))
    if not all(isinstance(c, (int, float)) and math.isfinite(c) for c in (*xs, *ys)):
        return []   # (a bad bound has its own message)
    worst = max(((d, i, cx, cy) for cx in xs for cy in ys for i, d in _centre_outside(case, cx, cy)))
    d, i, cx, cy = worst
    if d <= CENTRE_OUTSIDE_HARD_M:
        return []
    return [(f'parameters."{names[0]}"',
             f"the bounds of {' and '.join(names)} let the impact centre reach ({cx:g}, {cy:g}), {d:.3g} m outside "
             f"vehicle {case.vehicles[i].id}'s outline at the impact: more than {CENTRE_OUTSIDE_HARD_M:g} m from a "
             "car none of it is there, and an estimator would try centres where no car is; narrow the bounds")]


def geometry_warnings(case, values: dict[str, float]) -> list[str]:
    """The impact centre used (``values``' impact.x, impact.y over the case's) more than
    :data:`CENTRE_OUTSIDE_PLAUSIBLE_M` outside a car's outline at the impact; a fitted normal that
    points from the second car towards the first; outlines overlapping by more than
    :data:`OVERLAP_PLAUSIBLE_M`."""
    if case.impact is None or len(case.vehicles) != 2:
        return []
    cx, cy = values.get("impact.x", case.impact.x), values.get("impact.y", case.impact.y)
    out = []
    normal = math.radians(values["impact.normal_deg"]) if "impact.normal_deg" in values else case.impact.normal
    if not normal_towards_second(case, normal) > 0.0:   # a fitted normal (a written one is exit 2)
        out.append(f"impact: the normal {math.degrees(normal):.3g} deg points from vehicle {case.vehicles[1].id} "
                   f"towards vehicle {case.vehicles[0].id} (it points from vehicles[0] into vehicles[1]): the "
                   "cars would be moving apart; narrow the bounds of impact.normal_deg")
    depth = overlap_depth(*case.vehicles)
    if depth > OVERLAP_PLAUSIBLE_M:
        out.append(f"impact: the two cars' outlines overlap by {depth:.2f} m at the impact (more than "
                   f"{OVERLAP_PLAUSIBLE_M:g} m, two deep crushes together); check both vehicles' impact_state "
                   "positions and yaws")
    return out + [f"impact: the centre ({cx:.3g}, {cy:.3g}) lies {d:.2g} m outside vehicle {case.vehicles[i].id}'s "
            f"outline at the impact (more than {CENTRE_OUTSIDE_PLAUSIBLE_M:g} m): an impulse acts where both "
            "cars are; check the centre and the positions at impact"
            for i, d in _centre_outside(case, cx, cy) if d > CENTRE_OUTSIDE_PLAUSIBLE_M]


def budget_problems(case, dt: float) -> list[tuple[str, str]]:
    """(key, message) where a run at step ``dt`` would exceed the work budget: the post-impact
    simulation (t_max/dt steps) or an approach (sampled at dt over its duration, physics/approach.py)."""
    out = []
    steps = case.t_max / dt
    # t_max and dt are each finite here (or reported already); their ratio may still overflow to inf
    if math.isfinite(case.t_max) and math.isfinite(dt) and not steps <= MAX_STEPS:
        out.append(("simulation.t_max", f"t_max / dt = {case.t_max:g} s / {dt:g} s = {steps:.3g} steps exceeds "
                    f"the work budget of {MAX_STEPS:,} steps per run; shorten t_max or lengthen dt"))
    if math.isfinite(case.t_max) and math.isfinite(dt) and case.t_max < dt:
        # the run's one step would go past t_max: the summary held a state after dt, the trajectory none
        out.append(("simulation.t_max", f"t_max = {case.t_max:g} s is shorter than one step, dt = {dt:g} s: "
                    "the simulation cannot make a single step; lengthen t_max or shorten dt"))
    for i, v in enumerate(case.vehicles):
        pre, st = v.pre_impact, v.impact_state
        if pre is not None and pre.speed + st.speed > 0:
            duration = 2.0 * math.hypot(st.x - pre.x, st.y - pre.y) / (pre.speed + st.speed)
            if duration / dt > MAX_STEPS:
                out.append((f"vehicles[{i}].pre_impact", f"the approach lasts {duration:.4g} s = "
                            f"{duration / dt:.3g} steps of dt = {dt:g} s, over the work budget of {MAX_STEPS:,} "
                            "steps; start it nearer the impact or faster"))
    return out


def case_warnings(case) -> list[str]:
    """The warnings of a case as written (its own values), as `simulate` gives them (import-trajectory,
    import-table and `run` say them of the cases they write or run)."""
    return warnings(case, addressing.values_used(case, {}), dt=case.dt)


def warnings(case, values: dict[str, float], *, dt: float | None = None) -> list[str]:
    """Values (parameter names, their names' units) and vehicle data outside the plausible ranges.

    ``values``: every parameter name with the value used (the case's, a --set, an estimate).
    """
    out = []
    for name, value in values.items():
        found = _spec(case, name)
        if found is None:
            continue
        spec, factor, unit = found
        if isinstance(spec, Quantity):
            msg = spec.implausible(value * factor, factor, unit)
        else:
            lo, hi = spec.plausible if getattr(spec, "plausible", None) else spec.bounds
            msg = None if lo <= value <= hi else f"{value:g}{unit_suffix(unit)} is outside the plausible range {span(lo, hi)}"
        if msg:   # (a course the case does not give is its yaw_deg: 720 there was "A.course_deg", session 33)
            st = next((v.impact_state for v in case.vehicles if name == f"{v.id}.course_deg"), None)
            out.append(f"{name}: {msg}" + (" (the course is yaw_deg where no course_deg is given)"
                                           * (st is not None and st.course == st.yaw)))
    for v in case.vehicles:
        for key, qname in VEHICLE_KEYS.items():
            value = getattr(v, key)
            if value is not None and f"{v.id}.{key}" not in values:   # (a parameter's value: warned of above)
                msg = QUANTITIES[qname].implausible(value)
                if msg:
                    out.append(f"{v.id}.{key}: {msg}")
        if v.track_width is not None and v.track_width > v.width:   # (2.6 m on a 1 m body passed: session 33)
            out.append(f"{v.id}.track_width: {v.track_width:g} m is more than the body's width {v.width:g} m: the "
                       "wheels' centres lie within the body (check both, and their units)")
        mass, inertia = values.get(f"{v.id}.mass", v.mass), values.get(f"{v.id}.yaw_inertia", v.yaw_inertia)
        ratio = inertia / (mass * v.cg_to_front_axle * v.cg_to_rear_axle)
        if not INERTIA_RATIO[0] <= ratio <= INERTIA_RATIO[1]:
            out.append(f"{v.id}.yaw_inertia: {inertia:g} kg m^2 is {ratio:.3g} x the regression m a b = "
                       f"{mass * v.cg_to_front_axle * v.cg_to_rear_axle:.4g} kg m^2 of road vehicles "
                       f"(plausible {INERTIA_RATIO[0]:g}-{INERTIA_RATIO[1]:g} x)")
        st = v.impact_state
        speed = values.get(f"{v.id}.speed_kmh", st.speed / KMH)
        # the course more than 90 deg from the heading: the car moves backwards
        if math.cos(st.course - st.yaw) < 0.0 and speed > REVERSING_PLAUSIBLE_KMH:
            out.append(f"{v.id}: moves backwards at {speed:.3g} km/h (course {math.degrees(st.course):.3g} deg, "
                       f"heading {math.degrees(st.yaw):.3g} deg) at its {case.state_table}: no car reverses "
                       f"faster than about {REVERSING_PLAUSIBLE_KMH:g} km/h; check course_deg and yaw_deg")
    from .case import in_unit, unit_twin

    for table, given in (("truth", case.truth), ("measured", case.measured)):
        for name, (lo, hi) in case.parameters.items():
            value = in_unit(given, name)   # (a speed in the other unit converted: session 38's probe)
            if value is not None and not lo <= value <= hi:   # no estimate can reach it: every comparison is off
                written = name if name in given else unit_twin(name)[0]
                unit = "" if written == name else f" ({value:.4g} in {name}'s unit)"
                out.append(f"{table}.{written} = {given[written]:g}{unit} lies outside the [parameters] bounds of "
                           f"{name} {span(lo, hi)}: no estimate can reach it; widen the bounds")
    out += geometry_warnings(case, values)
    from .observation_checks import observation_warnings

    out += observation_warnings(case)
    from .approach_checks import approach_problems

    hard, soft = approach_problems(addressing.with_values(case, values))   # the speeds used, not the written
    out += soft + [f"{where}: {msg}: with the values used (an estimate's, or --set) no car approaches so; check "
                   "the speed's bounds and the pre_impact start" for where, msg in hard]
    out += sigma_warnings(case)
    for key, value in (("road.gravity", case.gravity), ("simulation.dt", case.dt if dt is None else dt),
                       ("simulation.t_max", case.t_max)):
        msg = QUANTITIES[key.split(".")[1]].implausible(value)
        if msg:
            out.append(f"{key}: {msg}")
    return out


def limits_table() -> str:
    """A Markdown table of every quantity's physical limit and plausible range (for the documentation)."""
    rows = ["| quantity | unit (SI) | physical limit (exit 2) | plausible range (warning) | meaning |",
            "| --- | --- | --- | --- | --- |"]
    for name, q in QUANTITIES.items():
        rows.append(f"| `{name}` | {q.unit or '-'} | {_interval(q.hard, 1.0, q.positive)} | "
                    f"{_interval(q.plausible)} | {q.meaning} |")
    return "\n".join(rows)
