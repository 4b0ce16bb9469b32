"""``curb_strike``: a step in velocity, ``delta_v_kmh`` towards ``direction_deg``, at ``time_s``.

A wheel striking a curb, a post or a second, light contact changes the
vehicle's velocity within a few tens of milliseconds. It is modelled as a
force pulse m delta_v / duration_s at the CG in the global direction
``direction_deg`` (the direction of the velocity change, the push), during
[time_s, time_s + duration_s]: the pulse's impulse is m delta_v, so the CG
velocity steps by delta_v (plus what the tyres do meanwhile), with no yaw
moment. Its signature is a kink in the path at a time (docs/physics.md),
which no friction, grade or steering angle can fit.

The pulse is as short as a few integration steps, so how the integrator
samples it matters: the stateless hook gives each evaluation at t the pulse's
mean over the step [t - dt, t] that ends there. Heun's method weighs every
evaluation time with dt in total (half in the step before, half in the step
after), and those steps tile the time axis, so the impulse delivered is
exactly m delta_v for any time_s and duration_s (even one shorter than dt),
it depends continuously on both, nothing happens before ``time_s``, and the
velocity change lags the pulse by dt / 2 on average. A vehicle that has come
to rest before ``time_s`` is not struck (the kernel ends a run at rest); a
pulse after t_max is lost.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from workbench.params import ParamSpec
from . import DT, FXB, FYB, HOOK_SIG, PHASE_FORCES, Effect, M, in_body


@njit(HOOK_SIG, cache=True)
def _hook(phase, t, state, ctx, p, off):
    if phase != PHASE_FORCES:
        return
    t_start, t_end, acc, ux, uy = p[off], p[off + 1], p[off + 2], p[off + 3], p[off + 4]
    dt = ctx[DT]
    overlap = min(t, t_end) - max(t - dt, t_start)      # of the pulse with the step ending at t
    if overlap <= 0.0:
        return
    f = ctx[M] * acc * overlap / dt
    fx, fy = in_body(ctx, f * ux, f * uy)
    ctx[FXB] += fx
    ctx[FYB] += fy


def _pack(values, vehicle, gravity):
    t_start = np.asarray(values["time_s"], dtype=float)
    duration = np.asarray(values["duration_s"], dtype=float)
    direction = np.asarray(values["direction_deg"], dtype=float)       # rad (SI, by the name's suffix)
    dv = np.asarray(values["delta_v_kmh"], dtype=float)                # m/s (SI, by the name's suffix)
    return np.stack([t_start, t_start + duration, dv / duration, np.cos(direction), np.sin(direction)], axis=-1)


EFFECT = Effect(
    name="curb_strike",
    description="a step delta_v in velocity towards direction_deg at time_s: a force pulse m delta_v / duration_s",
    params=(
        ParamSpec("time_s", "s", 0.5, (0.0, 20.0), "time after the impact at which the pulse starts"),
        ParamSpec("delta_v_kmh", "km/h", 5.0, (0.0, 50.0), "size of the velocity step (0 switches it off)",
                  plausible=(0.0, 25.0)),
        ParamSpec("direction_deg", "deg", 0.0, (-360.0, 360.0),
                  "global direction of the velocity change (the direction the vehicle is pushed)"),
        ParamSpec("duration_s", "s", 0.05, (0.01, 0.5), "length of the pulse (curb or post contact: 0.02-0.1)"),
    ),
    hook=_hook,
    pack=_pack,
    n_packed=5,
    null={"delta_v_kmh": 0.0},
    per_vehicle=True,
    fit_fixed=("duration_s",),  # a pulse shorter than the sampling is a step: its length is not seen
    fit_starts=tuple({"time_s": t, "delta_v_kmh": 5.0, "direction_deg": d}
                     for t in (0.3, 0.8) for d in (0.0, 90.0, 180.0, 270.0)),
)
