"""Model effects: extra physics a case may declare, as plugins.

The base model is the seed's: impact, two-wheel model, one tyre model, flat
level road, static axle loads, constant post-impact inputs. An effect adds one
piece of physics (a road grade, rolling resistance, ...) through the one hook
the post-impact kernel offers, so the core has no ``if`` per effect.

An effect is an :class:`Effect` registered in the entry-point group
``workbench.effects``. Its physics is one numba function, compiled with the
fixed signature :data:`HOOK_SIG`::

    hook(phase, t, state, ctx, p, off)

called at every force evaluation of every run, twice (the kernel is compiled
for the case's list of effects, with each hook bound into the machine code as
a constant, so that numba's cache can reuse it: workbench.physics.specialise):

``phase == PHASE_LOADS``, before the tyre forces: the hook may change the
    axle loads, frictions, steering angle and slip ratios in ``ctx``
    (slots ``FZF, FZR, MUF, MUR, STEER, SF, SR``), which the kernel resets to the
    case's values before every evaluation;
``phase == PHASE_FORCES``, after them: the hook may add a body-frame force and
    yaw moment (``FXB, FYB, MZB``, N and N m) and may read the tyre forces
    (``DFF, SFF, DFR, SFR``, wheel frame, N).

``t`` is the time since the impact (s); ``state`` the run's
``X, Y, PSI, VX, VY, R`` (global frame); ``ctx`` also holds the vehicle's
constants (``M, IZ, LF, LR, G, DT``), its body-frame longitudinal
acceleration at the previous evaluation (``AX``, for quasi-static load
transfer), the cosine and sine of the yaw ``state[2]`` (``COS_YAW, SIN_YAW``)
and, in phase 1, of the steering angle the tyre forces were computed with
(``COS_STEER, SIN_STEER``). ``p`` is the run's row of effect parameters and ``off`` the index
where this effect's parameters start in it, in the order its :meth:`Effect.pack`
returns them (SI).

A vehicle at rest (below the stop thresholds) is held there unless the
effects' force on it exceeds what its tyres can hold: a braked axle (slip
ratio > 0) its friction in any direction, a free-rolling one across the
heading only (simulation._held).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import math

from numba import njit, types

from workbench.params import ParamSpec

#: hook(phase, t, state, ctx, p, off)
HOOK_SIG = types.void(types.int64, types.float64, types.float64[::1], types.float64[::1], types.float64[::1],
                      types.int64)

PHASE_LOADS = 0
PHASE_FORCES = 1

# ctx slots: the inputs a phase-0 hook may change ...
FZF, FZR, MUF, MUR, STEER, SF, SR = 0, 1, 2, 3, 4, 5, 6
N_INPUTS = 7
# ... the vehicle's constants ...
M, IZ, LF, LR, G, DT = 7, 8, 9, 10, 11, 12
# ... the previous evaluation's body-frame longitudinal acceleration ...
AX = 13
# ... what a phase-1 hook adds, and the tyre forces it may read.
FXB, FYB, MZB = 14, 15, 16
DFF, SFF, DFR, SFR = 17, 18, 19, 20
# ... and cos and sin of the yaw (both phases) and of the steering angle the tyre forces were
# computed with (phase 1), which the kernel has: a hook reads them instead of computing them
# again (the same numbers; a run with one library effect on 5-23 % faster, docs/effects.md)
COS_YAW, SIN_YAW, COS_STEER, SIN_STEER = 21, 22, 23, 24
N_CTX = 25


@dataclass(frozen=True)
class Effect:
    """A registered model effect.

    ``params``: its parameters as a case declares them (docs/case-format.md names
    and units), each with default and valid range. ``pack(values, vehicle,
    gravity)`` turns them into the hook's SI parameters for one vehicle:
    ``values`` maps each declared name to an (N,) array of candidates, already
    in SI by the name's suffix (``_deg``, ``_deg_s`` in rad; ``_kmh``, ``_mph``
    in m/s; other names as written), not by the declared unit; it returns an
    (N, K) array. ``requires``: vehicle attributes the effect needs
    (e.g. ``cg_height``); a case declaring the effect must give them.
    ``fit_fixed`` and ``fit_starts`` tell the diagnosis how to refit with it.
    """

    name: str
    description: str
    params: tuple[ParamSpec, ...]
    hook: object = field(repr=False)
    pack: Callable = field(repr=False)
    #: number of SI values pack returns per vehicle (the hook's parameters)
    n_packed: int = 0
    requires: tuple[str, ...] = ()
    references: str = ""
    #: True for what happens to one car (a steering change, a locked wheel, a
    #: curb strike): a case declares it with ``vehicle = "<id>"`` and the
    #: diagnosis tries it on each vehicle separately. Road effects act on all.
    per_vehicle: bool = False
    #: True for a property of the road that every car on it feels alike (a grade): a case may
    #: not limit it to one car (``vehicle``). A car's own property (its drag area, rolling
    #: resistance, CG height) may be given for one car, though the diagnosis tries it on all.
    road: bool = False
    #: for the diagnosis' refits: parameters held fixed (at the start's value,
    #: else the default) because a trajectory cannot tell them or they are a
    #: choice rather than a number (air density; which wheel is locked) ...
    fit_fixed: tuple[str, ...] = ()
    #: ... and starting points (name -> value in the declared unit; the rest
    #: at their defaults). Several starts where one would find a local minimum
    #: (docs/physics.md: a grade needs several starting directions).
    fit_starts: tuple[dict, ...] = ()
    #: ... and values of its parameters that switch it off (the model is then the one without
    #: it: a zero size, an event after every car is at rest, a zone no car reaches). The
    #: diagnosis starts every refit also from the base fit with the effect there, so a refit
    #: with the effect is never worse than the base (it nests the base at these values).
    null: dict = field(default_factory=dict)

    @property
    def param_names(self) -> list[str]:
        return [p.name for p in self.params]


@njit(cache=True, inline="always")
def in_body(ctx, gx, gy):
    """A global-frame vector (gx, gy) in the body frame, from the yaw's cosine and sine in ``ctx``
    (hooks: the body velocity is ``in_body(ctx, state[3], state[4])``)."""
    c, s = ctx[COS_YAW], ctx[SIN_YAW]
    return c * gx + s * gy, -s * gx + c * gy


@njit(cache=True, inline="always")
def body_velocity(state):
    """CG velocity (vx, vy) in the body frame, for hooks (computing the yaw's cosine and sine: :func:`in_body`
    reads the kernel's)."""
    c, s = math.cos(state[2]), math.sin(state[2])
    return c * state[3] + s * state[4], -s * state[3] + c * state[4]


@njit(cache=True, inline="always")
def to_body(state, fx, fy):
    """A global-frame vector in the body frame, for hooks (computing the yaw's cosine and sine: :func:`in_body`
    reads the kernel's)."""
    c, s = math.cos(state[2]), math.sin(state[2])
    return c * fx + s * fy, -s * fx + c * fy
