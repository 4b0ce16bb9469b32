"""``aero_drag``: a force ``0.5 rho cd_area v^2`` at the CG against the CG velocity.

docs/case-format.md. The drag of the body in still air; cd_area is the drag
coefficient times the frontal area (about 0.6-0.8 m^2 for a passenger car).
The model takes the drag along the CG velocity whatever the body's attitude
(a car sliding sideways has a larger cd_area than head-on: one constant here),
acting at the CG (no yaw moment, no lift). About 0.1 m/s^2 at 20 m/s for a
car (docs/physics.md): it matters for long, fast slides only.

The force is smooth in the velocity and vanishes at rest like v^2, so the
hold rule sees no force and no low-speed treatment is needed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from workbench.params import ParamSpec
from . import FXB, FYB, HOOK_SIG, PHASE_FORCES, Effect, in_body


@njit(HOOK_SIG, cache=True)
def _hook(phase, t, state, ctx, p, off):
    if phase != PHASE_FORCES:
        return
    k = p[off]                      # 0.5 rho cd_area, N s^2 / m^2
    vx, vy = in_body(ctx, state[3], state[4])
    speed = math.sqrt(vx * vx + vy * vy)
    ctx[FXB] -= k * speed * vx
    ctx[FYB] -= k * speed * vy


def _pack(values, vehicle, gravity):
    return (0.5 * np.asarray(values["air_density"], dtype=float) * np.asarray(values["cd_area"], dtype=float))[:, None]


EFFECT = Effect(
    name="aero_drag",
    description="aerodynamic drag 0.5 rho cd_area v^2 at the CG against the CG velocity",
    params=(
        ParamSpec("cd_area", "m^2", 0.7, (0.0, 3.0),
                  "drag coefficient x frontal area (passenger car 0.6-0.8, van or SUV up to 1.5)",
                  plausible=(0.3, 2.0)),
        ParamSpec("air_density", "kg/m^3", 1.2, (0.9, 1.5), "density of the air (1.2 at 20 C, sea level)"),
    ),
    hook=_hook,
    pack=_pack,
    n_packed=1,
    null={"cd_area": 0.0},
    fit_fixed=("air_density",),  # a trajectory sees 0.5 rho CdA only: hold rho at its default
)
