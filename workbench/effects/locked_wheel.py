"""``locked_wheel``: one wheel locked by crash damage (a bent suspension, a jammed brake).

The single-track model has one wheel per axle; this effect puts back the one
wheel that is locked while its axle partner still turns. The extra braking
force at that wheel is

    F = friction_ratio x mu_axle x F_z,wheel x (1 - s_axle),   F_z,wheel = F_z,axle / 2

along the wheel's heading against its travel (the wheel-frame longitudinal
velocity u of that wheel's contact point, smooth sign u / sqrt(u^2 + U_EPS^2),
as the kernel's braking force). mu_axle, F_z,axle, s_axle are the axle's
friction, load and slip ratio after the PHASE_LOADS hooks (a friction zone, a
grade, load transfer). The factor (1 - s_axle): the axle's tyre model already
brakes both wheels at slip s_axle, the lock adds what is missing up to a slide
(0 when the axle is locked anyway). ``friction_ratio`` scales the axle's peak
friction to the locked wheel's sliding friction (a tyre model's lock friction
ratio, e.g. Gim's ``full_slip_friction_ratio``; 1 takes the peak).

The force acts at the wheel, l_f ahead of the CG (front, in a wheel frame
turned by the steering angle) or l_r behind it (rear), track_width / 2 to the
side: a yaw moment towards the locked side (a locked left wheel turns the car
left), body-fixed, growing with the load on that axle. The locked wheel's
side force is left to the axle's tyre model.

Which wheel, ``wheel``: 1 front-left, 2 front-right, 3 rear-left, 4 rear-right.
It is a category written as a number (a whole number; 2.5 is exit 2), not a
quantity to estimate: vary it by declaring the effect once per wheel, not
under ``[parameters]``.

Low speed: the force is capped, like the kernel's tyre forces, at
m_eff |u| / dt, the force that stops the wheel's longitudinal velocity within
one step (m_eff = 1 / (1/m + arm^2 / I_z), arm = the force's lever about the
CG): without it a locked wheel's smooth sign is too stiff for dt = 0.01 s and
the car would chatter instead of coming to rest.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from workbench.params import ParamSpec
from . import COS_STEER, DT, FXB, FYB, FZF, FZR, HOOK_SIG, IZ, LF, LR, MUF, MUR, MZB, PHASE_FORCES, SF, SIN_STEER, \
    SR, Effect, M, in_body

#: speed scale of the smooth sign (m/s), the kernel's U_EPS (workbench.physics.simulation)
U_EPS = 0.01


@njit(HOOK_SIG, cache=True)
def _hook(phase, t, state, ctx, p, off):
    if phase != PHASE_FORCES:
        return
    front, b, ratio = p[off], p[off + 1], p[off + 2]
    # the wheel's heading in the body frame (ch, sh): the front wheels' steering angle, whose cosine
    # and sine the kernel has (ctx), the rear's 0
    if front > 0.5:
        a, ch, sh, fz, mu, s = ctx[LF], ctx[COS_STEER], ctx[SIN_STEER], ctx[FZF], ctx[MUF], ctx[SF]
    else:
        a, ch, sh, fz, mu, s = -ctx[LR], 1.0, 0.0, ctx[FZR], ctx[MUR], ctx[SR]
    vx, vy = in_body(ctx, state[3], state[4])
    r = state[5]
    # velocity of the contact point (a, b): v_cg + r e_z x (a, b), along the wheel's heading (ch, sh)
    u = ch * (vx - r * b) + sh * (vy + r * a)
    arm = a * sh - b * ch                        # yaw moment of a unit force along (ch, sh) at (a, b)
    f = -ratio * mu * 0.5 * fz * max(0.0, 1.0 - s) * (u / math.sqrt(u * u + U_EPS * U_EPS))
    lim = abs(u) / ((1.0 / ctx[M] + arm * arm / ctx[IZ]) * ctx[DT])
    if f > lim:
        f = lim
    elif f < -lim:
        f = -lim
    ctx[FXB] += f * ch
    ctx[FYB] += f * sh
    ctx[MZB] += f * arm


def wheel_position(wheel):
    """(front, side) of wheel numbers: front 1.0 / 0.0, side +1 left / -1 right (whole numbers: the ParamSpec refuses others;
    rounded here all the same)."""
    w = np.clip(np.floor(np.asarray(wheel, dtype=float) + 0.5), 1.0, 4.0)
    return (w <= 2.0).astype(float), np.where(w % 2.0 == 1.0, 1.0, -1.0)


def _pack(values, vehicle, gravity):
    front, side = wheel_position(values["wheel"])
    ratio = np.asarray(values["friction_ratio"], dtype=float)
    return np.stack([front, side * 0.5 * vehicle.track_width, ratio], axis=-1)


EFFECT = Effect(
    name="locked_wheel",
    description="one wheel locked by damage: a braking force friction_ratio x mu x F_z,wheel at that wheel, "
                "with its yaw moment",
    params=(
        ParamSpec("wheel", "1", 1.0, (1.0, 4.0),
                  "which wheel: 1 front-left, 2 front-right, 3 rear-left, 4 rear-right (a category: 1, 2, 3 or 4)",
                  whole=True),
        ParamSpec("friction_ratio", "1", 1.0, (0.0, 1.5),
                  "locked wheel's sliding friction over the axle's peak friction (0 switches it off)",
                  plausible=(0.3, 1.2)),
    ),
    hook=_hook,
    pack=_pack,
    n_packed=3,
    null={"friction_ratio": 0.0},
    per_vehicle=True,
    fit_fixed=("wheel",),  # which wheel is a choice, not a continuous parameter: one start per wheel
    fit_starts=tuple({"wheel": w, "friction_ratio": 1.0} for w in (1.0, 2.0, 3.0, 4.0)),
    requires=("track_width",),
)
