"""The pre-impact approach: a straight, uniformly braked (or accelerated) line into the impact state.

The seed simulates the approach from site data (section 3, "pre-impact
phase"); here it serves the diagram and the trajectory file. A vehicle with a
``pre_impact`` table moves from its start point at its start speed along the
straight line to its impact-state position, with the constant acceleration
that brings it to the impact speed there, keeping its impact yaw and no yaw rate.
Approaches no car can drive (backwards or sideways along the line, beyond a tyre's friction) are
refused when the case loads (``approach_checks.approach_problems``).
"""

from __future__ import annotations

import math

import numpy as np

from workbench.cases.case import Vehicle


def approach(vehicle: Vehicle, dt: float) -> dict[str, np.ndarray] | None:
    """Samples at t = -T, -T + dt, ... < 0 (times negative); None without a pre_impact table.

    Returns arrays ``t, x, y, yaw, vx, vy, yaw_rate`` (vx, vy in the vehicle frame).
    """
    pre, imp = vehicle.pre_impact, vehicle.impact_state
    if pre is None:
        return None
    dx, dy = imp.x - pre.x, imp.y - pre.y
    dist = math.hypot(dx, dy)
    if dist == 0.0 or pre.speed + imp.speed <= 0.0:
        return None
    duration = 2.0 * dist / (pre.speed + imp.speed)          # mean speed over a uniform change
    accel = (imp.speed - pre.speed) / duration
    n = int(math.floor(duration / dt + 1e-9))
    t = -duration + dt * np.arange(n + 1)
    t = t[t < -1e-12]
    tau = t + duration                                       # time since the start
    along = pre.speed * tau + 0.5 * accel * tau**2
    speed = pre.speed + accel * tau
    ex, ey = dx / dist, dy / dist
    course = math.atan2(ey, ex)
    rel = course - imp.yaw
    return {
        "t": t,
        "x": pre.x + ex * along,
        "y": pre.y + ey * along,
        "yaw": np.full_like(t, imp.yaw),
        "vx": speed * math.cos(rel),
        "vy": speed * math.sin(rel),
        "yaw_rate": np.zeros_like(t),
    }
