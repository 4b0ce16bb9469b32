"""``road_grade``: a plane road rising ``grade_percent`` towards ``direction_deg``.

docs/case-format.md: each tyre's normal load is m g cos(theta), shared between the
axles as usual, and gravity pulls every vehicle down the slope with
m g sin(theta), theta = atan(grade_percent / 100). The pull is constant in the
global frame; in the body frame it turns with the vehicle, which is what
separates a grade from a change of friction once a path changes direction
(docs/physics.md, "Closing the loop").
"""

from __future__ import annotations

import numpy as np
from numba import njit

from workbench.params import ParamSpec
from . import COS_YAW, FXB, FYB, FZF, FZR, G, HOOK_SIG, M, PHASE_LOADS, SIN_YAW, Effect


@njit(HOOK_SIG, cache=True)
def _hook(phase, t, state, ctx, p, off):
    cos_theta, sin_theta, down_x, down_y = p[off], p[off + 1], p[off + 2], p[off + 3]
    if phase == PHASE_LOADS:
        ctx[FZF] *= cos_theta
        ctx[FZR] *= cos_theta
    else:
        pull = ctx[M] * ctx[G] * sin_theta          # along the downhill unit vector (global)
        c, s = ctx[COS_YAW], ctx[SIN_YAW]
        ctx[FXB] += pull * (c * down_x + s * down_y)
        ctx[FYB] += pull * (-s * down_x + c * down_y)


def _pack(values, vehicle, gravity):
    theta = np.arctan(values["grade_percent"] / 100.0)
    direction = values["direction_deg"]          # rad (SI, by the name's suffix)
    # the road rises towards `direction`: downhill is the opposite way
    return np.stack([np.cos(theta), np.sin(theta), -np.cos(direction), -np.sin(direction)], axis=-1)


EFFECT = Effect(
    name="road_grade",
    description="plane road rising grade_percent towards direction_deg: loads m g cos(theta), pull m g sin(theta) downhill",
    params=(
        ParamSpec("grade_percent", "%", 0.0, (-30.0, 30.0), "rise over run x 100 (0.098 m/s^2 of pull per percent)",
                  plausible=(-15.0, 15.0)),
        ParamSpec("direction_deg", "deg", 0.0, (-360.0, 360.0), "global direction in which the road rises"),
    ),
    hook=_hook,
    pack=_pack,
    n_packed=4,
    null={"grade_percent": 0.0},
    road=True,
    fit_starts=tuple({"grade_percent": 3.0, "direction_deg": d} for d in (0.0, 90.0, 180.0, 270.0)),
)
