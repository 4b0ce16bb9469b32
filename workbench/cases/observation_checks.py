"""Observations no car can make (exit 2) and observations that deserve a second look (warnings).

Split from :mod:`workbench.cases.plausibility`, whose limits they use: what is checked here needs
the observations together with the vehicles (where each starts, its outline, its mass).

Exit 2 (:func:`observation_problems`, called by the loader through ``plausibility.check_case``):
a delta-V beyond the physical limit of a speed; a rest position, or a car's first tracked sample,
farther from where the car starts than the physical limit of a speed covers in the time (the first
sample: plus :data:`START_SLACK_M`; a unit, a frame or a typing error; between two samples :func:`trajectory_file.jump_problem` already tests the
same); a tracked point more than :data:`POINT_OUTSIDE_HARD_M` outside its car's body; a tracked yaw
beyond :data:`TRACKED_YAW_LIMIT_DEG` (+-1800 deg: five turns of an unwrapped spin).

Warnings (:func:`observation_warnings`, in ``plausibility.warnings``): the two cars' rest outlines
overlapping, the two cars tracked at one place at one time, delta-Vs whose momenta disagree.
"""

from __future__ import annotations

import math

import numpy as np

from .addressing import KMH, TIME_OFFSET
from .case import Trajectory

#: a tracked point (a marker, a corner, the roof centre) lies on its car: farther than this (m)
#: outside the body rectangle no part of the car is there (the impact centre's limit, the same reason)
POINT_OUTSIDE_HARD_M = 2.0
#: a car's first tracked sample may lie this far (m) beyond what the physical limit of a speed covers
#: from where the case starts it: that start is a reconstruction's estimate, good to a metre or so
#: (import-trajectory warns from 2 m); ten more is a unit, a frame or a typing error
START_SLACK_M = 10.0
#: a tracked yaw beyond this (deg) is a typo or an offset of whole turns gone wrong: a tracked yaw
#: is unwrapped (a spin counts on), so the limit is five full turns, not a rest yaw's two (loader.REST)
TRACKED_YAW_LIMIT_DEG = 1800.0
#: two cars' rest outlines overlapping by more than this (m): one of the rest positions is wrong
#: (cars can come to rest touching, crushed into each other by a few decimetres)
REST_OVERLAP_PLAUSIBLE_M = 0.5
#: two cars' tracked CGs closer than this (m) at one time: one car's track is the other's
TRACKS_APART_M = 0.5
#: |m_A dv_A| / |m_B dv_B| beyond this factor (either way): the impulses of a two-car impact are
#: equal and opposite (the tyre forces during ~0.1 s of contact are small beside it), so the
#: delta-Vs and masses disagree by more than delta-V measurements' usual error (about 10 %)
MOMENTUM_RATIO_PLAUSIBLE = 1.5


def observation_problems(case, parameters: dict | None = None) -> list[tuple[str, str]]:
    """(key, message) for observations no car can make. ``parameters``: the case's bounds (a fitted
    time offset of the tracking clock moves every sample by up to its largest bound)."""
    from .plausibility import QUANTITIES, outside_body

    obs = case.observations
    if obs is None:
        return []
    out = []
    for i, dv in enumerate(obs.delta_v):
        msg = QUANTITIES["speed"].hard_problem(dv.delta_v, KMH, "km/h")
        if msg and math.isfinite(dv.delta_v):
            out.append((f"observations.delta_v[{i}].kmh", msg))
    v_max = QUANTITIES["speed"].hard[1]
    start = {v.id: v.impact_state for v in case.vehicles}
    for i, r in enumerate(obs.rest):
        s = start.get(r.vehicle)
        if s is None or not all(map(math.isfinite, (r.x, r.y, s.x, s.y, case.t_max))):
            continue
        d = math.hypot(r.x - s.x, r.y - s.y)
        if d > v_max * case.t_max:
            out.append((f"observations.rest[{i}]", f"vehicle {r.vehicle} rests {d:.4g} m from where it starts, "
                        f"more than {v_max * case.t_max:.4g} m, what the physical limit of a speed "
                        f"({v_max / KMH:g} km/h) covers in t_max = {case.t_max:g} s: no run can reach it "
                        "(a unit, a frame or a typing error)"))
    tr = obs.trajectory
    if not isinstance(tr, Trajectory) or not len(tr.t):   # (the loader's stand-in for a file with problems)
        return out
    key = "observations.trajectory.file"
    name = tr.file.name
    offset = 0.0
    bounds = (parameters or {}).get(TIME_OFFSET)
    if bounds is not None and all(map(math.isfinite, bounds)):
        offset = max(abs(b) for b in bounds)
    yaw_deg = np.degrees(np.abs(tr.yaw))
    if np.any(yaw_deg > TRACKED_YAW_LIMIT_DEG):
        k = int(np.argmax(yaw_deg > TRACKED_YAW_LIMIT_DEG))
        out.append((key, f"{name}: yaw {np.degrees(tr.yaw[k]):g} deg of vehicle {tr.vehicle[k]} at {tr.t[k]:g} s is "
                         f"beyond +-{TRACKED_YAW_LIMIT_DEG:g} deg, five full turns of an unwrapped spin: a typo or "
                         f"an offset of whole turns ({int(np.sum(yaw_deg > TRACKED_YAW_LIMIT_DEG))} such rows)"))
    for v in case.vehicles:
        rows = np.flatnonzero(tr.vehicle == v.id)
        if not rows.size:
            continue
        s = v.impact_state
        first = rows[np.argmin(tr.t[rows])]
        reach_point = math.hypot(tr.point_x[first], tr.point_y[first])
        allow = (v_max * (tr.t[first] + offset) + reach_point + 6.0 * math.sqrt(2.0) * tr.sigma_xy[first]
                 + START_SLACK_M)
        d = math.hypot(tr.x[first] - s.x, tr.y[first] - s.y)
        if all(map(math.isfinite, (s.x, s.y, d))) and d > allow:
            out.append((key, f"{name}: vehicle {v.id}'s first sample, at {tr.t[first]:g} s, lies {d:.4g} m from "
                             f"where it starts ({s.x:g}, {s.y:g}); the physical limit of a speed "
                             f"({v_max / KMH:g} km/h), its tracked point's offset, 6 sigma and {START_SLACK_M:g} m for "
                             f"the start's own error allow {allow:.3g} m (a unit, a frame or a typing error)"))
        away = [outside_body(v, px, py) for px, py in {(float(a), float(b)) for a, b in
                                                         zip(tr.point_x[rows], tr.point_y[rows])}]
        worst = max(away)
        if worst > POINT_OUTSIDE_HARD_M:
            out.append((key, f"{name}: a tracked point of vehicle {v.id} (point_x, point_y) lies {worst:.3g} m outside "
                             f"its body ({v.length:g} m x {v.width:g} m), more than {POINT_OUTSIDE_HARD_M:g} m: a "
                             "tracked point is on the car (the columns are metres in the car's frame, from its CG)"))
    return out


def observation_warnings(case) -> list[str]:
    """Observations that may be right but deserve a second look: two cars at rest on top of each
    other, two cars tracked at one place at one time, delta-Vs whose momenta disagree."""
    from .plausibility import _corners_at, overlap_of

    obs = case.observations
    if obs is None or len(case.vehicles) != 2:
        return []
    out = []
    a, b = case.vehicles
    rest = {r.vehicle: r for r in obs.rest}
    if a.id in rest and b.id in rest:
        ra, rb = rest[a.id], rest[b.id]
        depth = overlap_of(_corners_at(a, ra.x, ra.y, ra.yaw), _corners_at(b, rb.x, rb.y, rb.yaw))
        if depth > REST_OVERLAP_PLAUSIBLE_M:
            out.append(f"observations.rest: the two cars' outlines at rest overlap by {depth:.2f} m (more than "
                       f"{REST_OVERLAP_PLAUSIBLE_M:g} m): two cars cannot rest on top of each other; check both "
                       "rest positions (a row copied for the wrong vehicle?)")
    tr = obs.trajectory
    if isinstance(tr, Trajectory) and len(tr.t):
        cg = (tr.point_x == 0.0) & (tr.point_y == 0.0)
        ia, ib = np.flatnonzero(cg & (tr.vehicle == a.id)), np.flatnonzero(cg & (tr.vehicle == b.id))
        common, ka, kb = np.intersect1d(np.round(tr.t[ia], 9), np.round(tr.t[ib], 9), return_indices=True)
        if common.size:
            d = np.hypot(tr.x[ia[ka]] - tr.x[ib[kb]], tr.y[ia[ka]] - tr.y[ib[kb]])
            close = int(np.sum(d < TRACKS_APART_M))
            if close:
                out.append(f"observations.trajectory: vehicles {a.id} and {b.id} are tracked within "
                           f"{TRACKS_APART_M:g} m of each other at {close} of their {common.size} common times (first "
                           f"at {common[np.argmax(d < TRACKS_APART_M)]:g} s): two CGs cannot be at one place; one "
                           "car's track may be the other's")
    dv = {o.vehicle: o.delta_v for o in obs.delta_v}
    sd = {o.vehicle: o.sigma for o in obs.delta_v}
    for p, q in ((a, b), (b, a)):   # one delta-V of 0 against another's: the ratio below is infinite (session
        # 33's probe: RICSAC-3 with A's 0 km/h against B's 24.8, no word), beyond 3 sigma of the 0
        if dv.get(p.id) == 0.0 and dv.get(q.id, 0.0) > 0 and q.mass * dv[q.id] / p.mass > 3.0 * sd[p.id]:
            out.append(f"observations.delta_v: {p.id}'s delta-V is 0 while {q.id}'s is {dv[q.id] / KMH:.3g} km/h; the "
                       f"impulses of an impact are equal and opposite, so {p.id}'s is {q.mass:g} / {p.mass:g} x that, "
                       f"{q.mass * dv[q.id] / p.mass / KMH:.3g} km/h (a delta-V of the wrong car, or one not measured?)")
    if a.id in dv and b.id in dv and dv[a.id] > 0 and dv[b.id] > 0:
        ratio = (a.mass * dv[a.id]) / (b.mass * dv[b.id])
        if not 1.0 / MOMENTUM_RATIO_PLAUSIBLE <= ratio <= MOMENTUM_RATIO_PLAUSIBLE:
            out.append(f"observations.delta_v: m dv of {a.id} ({a.mass:g} kg x {dv[a.id] / KMH:.3g} km/h) is {ratio:.2f} x "
                       f"that of {b.id} ({b.mass:g} kg x {dv[b.id] / KMH:.3g} km/h); the impulses of an impact are "
                       "equal and opposite, so these delta-Vs and masses disagree by more than "
                       f"{MOMENTUM_RATIO_PLAUSIBLE:g} x (a delta-V of the wrong car or in the wrong unit?)")
    return out
