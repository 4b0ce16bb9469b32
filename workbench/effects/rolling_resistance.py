"""``rolling_resistance``: a force ``coefficient x F_z x (1 - slip)`` at each axle.

docs/case-format.md: at each axle a force along the wheel's heading, against the
wheel's travel. A rolling tyre loses energy by hysteresis in the carcass; the
force is proportional to the normal load (0.010-0.015 of it for car tyres on
asphalt, docs/physics.md) and acts along the wheel's heading only. It is
weighted by (1 - slip): a locked wheel (slip 1) no longer rolls, its sliding
friction is already the tyre model's, so it adds nothing; a free-rolling wheel
(slip 0) feels all of it.

The direction is the smooth sign u / sqrt(u^2 + U_EPS^2) of the wheel-frame
longitudinal velocity u, as the kernel's braking force uses: it vanishes at
rest (the hold rule sees no force) and changes sign smoothly when a wheel
rolls backwards. The front axle's wheel frame is turned by the steering angle
``ctx[STEER]`` (after any PHASE_LOADS hook, e.g. ``steering_change``), so a
steered front axle's resistance also has a side component and a yaw moment.

Stability near rest: the smooth sign acts like a damper of rate
coefficient g / U_EPS <= 0.05 x 9.81 / 0.01 = 49 1/s, so dt x rate <= 0.5 at
dt = 0.01 s, inside Heun's stability range; no low-speed cap is needed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from workbench.params import ParamSpec
from . import COS_STEER, FXB, FYB, FZF, FZR, HOOK_SIG, LF, MZB, PHASE_FORCES, SF, SIN_STEER, SR, Effect, in_body

#: speed scale of the smooth sign (m/s), the kernel's U_EPS (workbench.physics.simulation)
U_EPS = 0.01


@njit(HOOK_SIG, cache=True)
def _hook(phase, t, state, ctx, p, off):
    if phase != PHASE_FORCES:
        return
    c_rr = p[off]
    vx, vy = in_body(ctx, state[3], state[4])
    ch, sh = ctx[COS_STEER], ctx[SIN_STEER]   # of ctx[STEER], the angle the tyre forces were computed with
    # front axle: velocity of the axle centre (vx, vy + r l_f), in the wheel frame turned by H
    u_f = ch * vx + sh * (vy + state[5] * ctx[LF])
    f_f = -c_rr * ctx[FZF] * max(0.0, 1.0 - ctx[SF]) * (u_f / math.sqrt(u_f * u_f + U_EPS * U_EPS))
    # rear axle: not steered, u = vx
    u_r = vx
    f_r = -c_rr * ctx[FZR] * max(0.0, 1.0 - ctx[SR]) * (u_r / math.sqrt(u_r * u_r + U_EPS * U_EPS))
    ctx[FXB] += f_f * ch + f_r
    ctx[FYB] += f_f * sh
    ctx[MZB] += f_f * sh * ctx[LF]


def _pack(values, vehicle, gravity):
    return np.asarray(values["coefficient"], dtype=float)[:, None]


EFFECT = Effect(
    name="rolling_resistance",
    description="rolling resistance coefficient x F_z x (1 - slip) at each axle, along the wheel's heading "
                "against its travel",
    params=(
        ParamSpec("coefficient", "1", 0.012, (0.0, 0.05),
                  "rolling resistance force over normal load (car tyres on asphalt 0.010-0.015)",
                  plausible=(0.005, 0.04)),
    ),
    hook=_hook,
    pack=_pack,
    n_packed=1,
    null={"coefficient": 0.0},
)
