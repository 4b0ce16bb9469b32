"""``friction_zone``: a region of the road with its own friction (wet patch, gravel, grass verge).

docs/case-format.md: the road beyond the line through (x, y) whose normal points
towards ``normal_deg`` (global) has friction ``friction`` instead of each
vehicle's own. The test is made at each axle's position, front axle at
CG + l_f (cos psi, sin psi), rear axle at CG - l_r (cos psi, sin psi), so a car
crossing the line changes one axle's friction before the other's, which gives a
yaw moment while it straddles the line; "beyond" is strictly beyond (a point on
the line keeps the vehicle's friction).

The step in friction is discontinuous in position, as a wet patch is. Taken
as a switch at the integrator's evaluations, the crossing would snap to a
step: Heun's trapezoid gives half the crossing step to each friction whatever
the crossing instant (a velocity error up to dt / 2 x delta_mu x g x the
axle's share of the load: 6 cm in a rest position at dt = 0.01 s), and the
rest position moves in jumps, not continuously, as the line moves (measured:
flat, then 11 cm at once, over 5 cm of line position). So each evaluation at
t takes the friction averaged over the path the axle covers in
[t - dt/2, t + dt/2] (its position and velocity at t, the path straight),
mu = mu_own + w (friction - mu_own), w the share of that path beyond the line.
Heun's method weighs each evaluation time with dt (half in the step before,
half in the step after), and these intervals tile the time axis, so each
friction acts for the time it really acts, to first order: no lag, rest
positions within millimetres of the closed form and continuous in ``x``,
``y``, ``normal_deg``. The physics is still the step (an axle more than half
a step's travel across the line has ``friction`` exactly, one more than that
short of it its own); only its sampling is consistent. (A causal average over [t - dt, t]
would lag by dt / 2, i.e. move the line by v dt / 2, 10 cm at 20 m/s, and
that showed in rest positions: 12 cm short.) At rest the test is the plain
step.

Two patches are two declarations with their own ids; where they overlap the
later one wins.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from workbench.params import ParamSpec
from . import COS_YAW, DT, HOOK_SIG, SIN_YAW, LF, LR, MUF, MUR, PHASE_LOADS, Effect


@njit(cache=True, inline="always")
def _share_beyond(d, v_n, dt):
    """Share of the path covered in [t - dt/2, t + dt/2] that lies beyond the line.

    ``d``: the point's signed distance beyond the line at t, ``v_n`` its
    velocity along the normal; the path is taken straight over that time.
    """
    half = 0.5 * v_n * dt
    lo, hi = min(d - half, d + half), max(d - half, d + half)
    if lo > 0.0:
        return 1.0
    if hi <= 0.0:
        return 0.0
    return hi / (hi - lo)


@njit(HOOK_SIG, cache=True)
def _hook(phase, t, state, ctx, p, off):
    if phase != PHASE_LOADS:
        return
    x0, y0, nx, ny, mu = p[off], p[off + 1], p[off + 2], p[off + 3], p[off + 4]
    c, s = ctx[COS_YAW], ctx[SIN_YAW]
    r, dt = state[5], ctx[DT]
    # the CG's distance beyond the line and velocity along its normal; an axle at l (c, s) from
    # the CG adds l (c, s).n to the distance and r l (-s, c).n to the velocity
    d_cg = (state[0] - x0) * nx + (state[1] - y0) * ny
    v_cg = state[3] * nx + state[4] * ny
    along = c * nx + s * ny
    across = -s * nx + c * ny
    w = _share_beyond(d_cg + ctx[LF] * along, v_cg + r * ctx[LF] * across, dt)
    if w >= 1.0:
        ctx[MUF] = mu
    elif w > 0.0:
        ctx[MUF] += w * (mu - ctx[MUF])
    w = _share_beyond(d_cg - ctx[LR] * along, v_cg - r * ctx[LR] * across, dt)
    if w >= 1.0:
        ctx[MUR] = mu
    elif w > 0.0:
        ctx[MUR] += w * (mu - ctx[MUR])


def _pack(values, vehicle, gravity):
    normal = np.asarray(values["normal_deg"], dtype=float)       # rad (SI, by the name's suffix)
    return np.stack([np.asarray(values["x"], dtype=float), np.asarray(values["y"], dtype=float),
                     np.cos(normal), np.sin(normal), np.asarray(values["friction"], dtype=float)], axis=-1)


EFFECT = Effect(
    name="friction_zone",
    description="the road beyond a line (through x, y, normal normal_deg) has friction `friction`, "
                "tested at each axle",
    params=(
        ParamSpec("x", "m", 0.0, (-1000.0, 1000.0), "a point of the zone's boundary line, global x"),
        ParamSpec("y", "m", 0.0, (-1000.0, 1000.0), "a point of the zone's boundary line, global y"),
        ParamSpec("normal_deg", "deg", 0.0, (-360.0, 360.0),
                  "global direction of the line's normal, pointing into the zone"),
        ParamSpec("friction", "1", 0.4, (0.0, 1.5),
                  "tyre-road friction (peak, mu_m) inside the zone (wet asphalt 0.4-0.6, gravel 0.4-0.6, "
                  "grass 0.2-0.4)", plausible=(0.1, 1.1)),
    ),
    hook=_hook,
    pack=_pack,
    n_packed=5,
    # the zone beyond x = 1000 m (the bound): no case's vehicles reach it
    null={"x": 1000.0, "y": 0.0, "normal_deg": 0.0},
    fit_starts=tuple({"friction": 0.4, "normal_deg": d} for d in (0.0, 90.0, 180.0, 270.0)),
)
