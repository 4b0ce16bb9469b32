"""Checks of a case's ``pre_impact`` approach (physics/approach.py), written or with the values of a
--set or an estimate (addressing.with_values): what the loader refuses and what it warns of."""

from __future__ import annotations

import math

from .addressing import KMH
from .plausibility import QUANTITIES


#: an approach line further than this from the car's course at the impact is warned of (deg): the
#: approach keeps the impact yaw, so the car would slide this far sideways all the way in
APPROACH_ANGLE_PLAUSIBLE_DEG = 20.0


def approach_problems(case) -> tuple[list[tuple[str, str]], list[str]]:
    """(problems, warnings) of each ``pre_impact`` approach (physics/approach.py: a straight line from
    the start point to the impact position, uniformly braked or accelerated, at the impact yaw).

    Exit 2: the line runs at 90 deg or more from the car's course at the impact (it would drive
    backwards or sideways into the impact: a start point ahead of the impact); a uniform change of
    speed over the line needing more than the friction's physical limit times g (400 km/h braked to
    50 in 30 m is 20 g); a start away from the impact at 0 km/h there and at the impact (its approach
    was dropped unsaid: session 33's probe). Warning: a start at the impact position itself (an approach
    of no length, not drawn, its speed not used: session 41's probe); the line more than APPROACH_ANGLE_PLAUSIBLE_DEG off
    the course, or the change of speed above the plausible friction times g (no tyre brakes or drives
    harder). Why: these were exit 0 with a trajectory and a diagram of a car that cannot move so."""
    problems, warns = [], []
    g = case.gravity if math.isfinite(case.gravity) and case.gravity > 0 else 9.81
    for i, v in enumerate(case.vehicles):
        pre, st = v.pre_impact, v.impact_state
        if pre is None or not all(map(math.isfinite, (pre.x, pre.y, pre.speed, st.x, st.y, st.speed, st.course))):
            continue
        dx, dy = st.x - pre.x, st.y - pre.y
        dist = math.hypot(dx, dy)
        where = f"vehicles[{i}].pre_impact"
        if dist > 0.0 and pre.speed + st.speed <= 0.0:
            problems.append((where, f"starts {dist:.3g} m from the impact position, at 0 km/h there and at the impact: "
                             "a car at rest covers no distance; give its speeds, or leave pre_impact out (parked)"))
        if dist == 0.0:
            # no approach, whatever the speeds (the table was dropped without a word: session 41's probe; a refusal
            # where the speeds differ made a fit's or a --set's speed "no approach reaches it": the review)
            warns.append(f"{v.id}.pre_impact: starts at the impact position itself: an approach of no length, not "
                         "drawn" + (f", its {pre.speed / KMH:g} km/h not used" if pre.speed != st.speed else ""))
            continue
        if pre.speed + st.speed <= 0.0 or max(pre.speed, st.speed) > QUANTITIES["speed"].hard[1]:
            continue   # (a speed over the physical limit is said at its key; 1e300 squared overflowed here)
        if st.speed > 0.0:
            cos = (dx * math.cos(st.course) + dy * math.sin(st.course)) / dist
            angle = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
            if cos <= 1e-9:
                problems.append((where, f"the approach from ({pre.x:g}, {pre.y:g}) to the impact position runs at "
                                 f"{angle:.0f} deg to vehicle {v.id}'s course at the impact: it would drive "
                                 f"{'backwards' if angle > 90.5 else 'sideways'} into the impact (a start point "
                                 "ahead of or beside the impact; check x, y and the course)"))
                continue
            if angle > APPROACH_ANGLE_PLAUSIBLE_DEG:
                warns.append(f"{v.id}.pre_impact: the approach line runs {angle:.0f} deg off the car's course at the "
                             f"impact (plausible up to {APPROACH_ANGLE_PLAUSIBLE_DEG:g}); the approach keeps the "
                             "impact yaw, so the car slides that far sideways all the way in")
        accel = (st.speed ** 2 - pre.speed ** 2) / (2.0 * dist)     # uniform change over the line
        what = "braking" if accel < 0 else "acceleration"
        hard, plausible = QUANTITIES["friction"].hard[1], QUANTITIES["friction"].plausible[1]
        if abs(accel) > hard * g:
            problems.append((f"{where}.speed_kmh", f"{pre.speed / KMH:g} km/h at the start and {st.speed / KMH:g} "
                             f"km/h at the impact {dist:.3g} m on need a uniform {what} of {abs(accel) / g:.3g} g, "
                             f"over the physical limit of a tyre's friction ({hard:g} g)"))
        elif abs(accel) > plausible * g:
            warns.append(f"{v.id}.pre_impact: the approach needs a uniform {what} of {abs(accel) / g:.3g} g, above "
                         f"the plausible friction {plausible:g}")
    return problems, warns
