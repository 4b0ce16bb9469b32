"""``steering_change``: from ``time_s`` on, the steering angle is ``steer_deg`` instead of the case's.

A driver's late reaction or a steering linkage bent in the impact that gives
way: the seed's post-impact inputs are constant, this makes the steering angle
change once. Its signature is a change of path curvature at a time
(docs/physics.md), which a constant steering angle cannot fit and which
friction or a grade would fit only for one direction of travel.

Timing, as the integrator sees it: the hook is stateless and Heun's method
evaluates the forces at the ends of each step, so the angle is ramped over
one step, H(t) = H_case + w (steer - H_case) with w = clip((t - time_s) / dt, 0, 1),
i.e. each evaluation at t takes the angle averaged over the step [t - dt, t]
that ends there. Nothing changes before ``time_s`` (causal), the path depends
continuously on ``time_s`` (no jumps as it moves across a step boundary, which
an abrupt switch would give an estimator), and the change takes effect on
average dt / 2 after ``time_s`` (5 ms at dt = 0.01 s). ``time_s = 0`` therefore
still starts with the case's angle at t = 0 and has the new one from t = dt.

A run that has come to rest before ``time_s`` stays at rest (the kernel ends
a run at rest), as a parked car does when its wheels are turned.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from workbench.params import ParamSpec
from . import DT, HOOK_SIG, PHASE_LOADS, STEER, Effect


#: s: a change at this time (the upper bound of time_s, the null value) is no change at all. A change
#: at 20 s acted in a case run longer (t_max up to 100 s: 17 m at 30 s, session 33's probe)
NEVER_S = 20.0


@njit(HOOK_SIG, cache=True)
def _hook(phase, t, state, ctx, p, off):
    if phase != PHASE_LOADS:
        return
    t_change, steer = p[off], p[off + 1]
    if t <= t_change or t_change >= NEVER_S:   # (the bound is "never": the null value, whatever t_max)
        return
    w = (t - t_change) / ctx[DT]
    if w >= 1.0:
        ctx[STEER] = steer
    else:
        ctx[STEER] += w * (steer - ctx[STEER])


def _pack(values, vehicle, gravity):
    return np.stack([np.asarray(values["time_s"], dtype=float), np.asarray(values["steer_deg"], dtype=float)],
                    axis=-1)


EFFECT = Effect(
    name="steering_change",
    description="from time_s on, the front wheels are steered at steer_deg instead of the case's angle",
    params=(
        ParamSpec("time_s", "s", 1.0, (0.0, NEVER_S), "time after the impact at which the steering angle changes "
                  f"({NEVER_S:g}: never)"),
        ParamSpec("steer_deg", "deg", 0.0, (-45.0, 45.0),
                  "steering angle from then on, positive turns the front wheels left",
                  plausible=(-40.0, 40.0)),
    ),
    hook=_hook,
    pack=_pack,
    n_packed=2,
    # no change at all (NEVER_S, the bound)
    null={"time_s": NEVER_S},
    per_vehicle=True,
    fit_starts=tuple({"time_s": t, "steer_deg": s} for t in (0.3, 0.8, 1.5) for s in (-5.0, 5.0)),
)
