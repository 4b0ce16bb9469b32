"""Post-impact driving simulation: the two-wheel (single-track) model, seed 2.3.

Two vehicles do not touch again after the impact, so each one is simulated on
its own: a *run* is one vehicle of one candidate parameter vector, and a batch
of N candidates is 2N runs advanced in one compiled call.

State of a run (global frame, SI)::

    X, Y, PSI, VX, VY, R  = CG position, yaw, CG velocity (global), yaw rate

Vehicle constants ``VEH = (m, I_z, l_f, l_r)``, driving inputs
``INP = (mu, H, s_f, s_r)`` (friction, steering angle, front and rear slip
ratio; constant after the impact, as in the seed), axle normal loads
``FZ = (F_zf, F_zr)`` and the tyre parameters of each axle.

Axle forces (seed eqs. 27-29, with the signs derived from the physics rather
than taken from the OCR text, docs/physics.md): each axle's velocity is
turned into its wheel frame; the slip angle comes from that axle's own velocity
vector, tan(alpha) = v / sqrt(u^2 + (0.1 m/s)^2) (regularised so that a wheel moving
sideways, backwards or not at all stays finite); the tyre model gives the
braking force against the direction of travel and the side force against the
lateral sliding; the forces are turned back into the body frame::

    F_x = DF_f cos H - SF_f sin H + DF_r
    F_y = DF_f sin H + SF_f cos H + SF_r
    M   = (DF_f sin H + SF_f cos H) l_f - SF_r l_r       (eq. 29; the seed's
                                                          "eq. (12)" is a typo)

LOW-SPEED CAP. Below about 1-2 m/s the linear range of a tyre acts on the
slip velocity like a damper of rate C / (m_axle sqrt(u^2 + (0.1 m/s)^2)), hundreds per
second: an explicit step of 0.01 s overshoots it and the run chatters around
zero velocity instead of coming to rest (seen in the first version, a car
spinning at +-0.8 deg/s for ever). Each wheel-frame force component is
therefore capped at m_eff |w| / dt, the force that would stop that velocity
component w of the axle within one step, with m_eff = 1 / (1/m + l^2/I_z) the
mass a force at the axle sees. The cap only acts where the explicit scheme
would overshoot, it keeps every force against the motion (no energy gain), and
it vanishes as dt -> 0, so rest positions still converge.

Integration: fixed step ``dt`` (0.01 s, the seed's), Heun's method (explicit
trapezoidal, 2nd order): the tyre forces are continuous in the state, so a
moving car's state converges as dt**2 for two force evaluations per step; rest
positions at about first order (the stop test fires on the first step below
V_STOP, an error of about V_STOP dt, and the low-speed cap shrinks with dt:
docs/physics.md). A run rests when its CG speed is below
``V_STOP`` and its yaw rate below ``R_STOP``; it is then held. A run still
moving at ``t_max`` is reported as not at rest.

Two implementations share these equations: the kernel of :func:`kernels`,
compiled with numba for one tyre model and list of effects and batched over
runs (the hot path, called by :func:`run_batch`), and
:func:`workbench.physics.reference.simulate_reference`, plain Python and numpy, one run at a time, written
independently (rotation matrices rather than scalar algebra) so that
``tests/test_simulation.py`` can check that the two agree to rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from tire_models import V_REG

from workbench.effects import (AX, COS_STEER, COS_YAW, DFF, DFR, DT, FXB, FYB, FZF, FZR, IZ, LF, LR, MUF, MUR, MZB, N_CTX,
                               N_INPUTS, PHASE_FORCES, PHASE_LOADS, SF, SFF, SFR, SIN_STEER, SIN_YAW, SR, STEER, G, M)
from workbench.physics.specialise import fingerprint, kernel_array, specialise, tag
# the shared kernel's plan (MAX_FLAT_HOOKS: how many hooks _hooks_flat holds), re-exported here
from workbench.physics.shared_kernel import MAX_FLAT_HOOKS, _registered_effects, kernel_plan, spread_switches

#: a run rests below this CG speed (m/s) ...
V_STOP = 0.05
#: ... and this yaw rate (rad/s, 0.5 deg/s) (docs/physics.md)
R_STOP = math.radians(0.5)
#: a force at rest within this fraction of the weight of what the tyres hold is held (rounding, _held)
HOLD_RTOL = 1e-9
#: speed scale of the smooth sign that turns the braking force against the
#: direction of travel, u / sqrt(u^2 + U_EPS^2); well below V_STOP so that the
#: braking force is at full strength wherever the run is still moving.
U_EPS = 0.01

N_STATE = 6
#: where a run's ``base`` array keeps the last angle a hook steered to, then its cos and sin
STEERED = N_INPUTS


@nb.njit(cache=True, inline="always")
def _axle_force(u, v, s, fz, mu, p, tire, cap):
    """Wheel-frame force of one axle moving at (u, v) in its wheel frame.

    ``cap`` = m_eff / dt bounds each component by what would stop that
    component of the axle's velocity within one step (see LOW-SPEED CAP).
    """
    tan_a = v / math.sqrt(u * u + V_REG * V_REG)
    su = s * u
    v_slip = math.sqrt(su * su + v * v)
    fx, fy = tire(s, tan_a, fz, mu, v_slip, p)
    fx = fx * (u / math.sqrt(u * u + U_EPS * U_EPS))
    lim = cap * abs(u)
    if fx > lim:
        fx = lim
    elif fx < -lim:
        fx = -lim
    lim = cap * abs(v)
    if fy > lim:
        fy = lim
    elif fy < -lim:
        fy = -lim
    return fx, fy


@nb.njit(cache=True, inline="always")
def effective_mass(m, iz, arm):
    """Mass a lateral force at distance ``arm`` from the CG sees: 1 / (1/m + arm^2 / I_z)."""
    return 1.0 / (1.0 / m + arm * arm / iz)


@nb.njit(cache=True, inline="always")
def _axle_velocities(c, s, VX, VY, R, lf, lr, ch, sh):
    """Wheel-frame velocities (u_f, v_f, u_r, v_r) of both axles; ``c, s`` = cos, sin of the yaw."""
    vx = c * VX + s * VY          # CG velocity in the body frame
    vy = -s * VX + c * VY
    # front axle: body velocity (vx, vy + R l_f), turned by the steering angle H (ch, sh = cos, sin H)
    vyf = vy + R * lf
    return ch * vx + sh * vyf, -sh * vx + ch * vyf, vx, vy - R * lr


@nb.njit(cache=True, inline="always")
def _body_forces(dff, sff, dfr, sfr, lf, lr, ch, sh):
    """Both axles' wheel-frame forces in the body frame (eqs. 27-29): F_x, F_y, M."""
    fyf = dff * sh + sff * ch
    return dff * ch - sff * sh + dfr, fyf + sfr, fyf * lf - sfr * lr


@nb.njit(cache=True, inline="always")
def _accelerations(c, s, fxb, fyb, mz, m, iz):
    """Body-frame forces to the global accelerations and the yaw acceleration."""
    return (c * fxb - s * fyb) / m, (s * fxb + c * fyb) / m, mz / iz


@nb.njit(cache=True, inline="always")
def _derivative(c, s, VX, VY, R, m, iz, lf, lr, ch, sh, fzf, fzr, mu, s_f, s_r, pf, pr, tire, cap_f, cap_r):
    """Time derivative of a run's state, base model (no effects), ``c, s`` = cos, sin of its yaw: the hot path.

    workbench.physics.lanes makes the same calls in its loop (numba inlines them there only one level deep).
    """
    uf, vf, ur, vr = _axle_velocities(c, s, VX, VY, R, lf, lr, ch, sh)
    dff, sff = _axle_force(uf, vf, s_f, fzf, mu, pf, tire, cap_f)
    dfr, sfr = _axle_force(ur, vr, s_r, fzr, mu, pr, tire, cap_r)
    fxb, fyb, mz = _body_forces(dff, sff, dfr, sfr, lf, lr, ch, sh)
    ax, ay, ar = _accelerations(c, s, fxb, fyb, mz, m, iz)
    return VX, VY, R, ax, ay, ar


# ----------------------------------------------------------------------------
# The compiled kernel, specialised per plugin combination (workbench.physics.specialise).
# The functions below up to run_batch are templates: plain Python that numba
# compiles once per tyre model and list of effect hooks, with these globals
# bound to the chosen plugins' functions and to the other templates' copies.

_TIRE = None       # the tyre model's force function
_HOOKS = None      # all effect hooks of the run in order: _HOOKS(phase, t, st, ctx, ep, eon, eoff)
_N_HOOKS = 0       # how many
_HOOKS_BEFORE = _HOOK = None  # in _hooks_step: the hooks before hook number _K, and that hook
_K = 0
# in _hooks_flat: the number of hooks and the hooks in their slots
_N = 0
_H0 = _H1 = _H2 = _H3 = _H4 = _H5 = _H6 = _H7 = _H8 = _H9 = _H10 = _H11 = None
_DERIVATIVE_EFFECTS = _HELD = _RUN = _RUN_LANES = None
_LANES = _MAX_LANE_PARAMS = 0  # their count and the most tyre parameters they hold
_MIN_LANE_RUNS = 0  # from how many runs a batch without effects goes through the lanes (workbench.physics.lanes)


@nb.njit(cache=True)
def _no_hooks(phase, t, st, ctx, ep, eon, eoff):
    """The empty chain of hooks."""


@nb.njit(cache=True)
def _no_hook(phase, t, st, ctx, p, off):
    """An empty slot of :func:`_hooks_flat` (compiled out: its slot number is not below _N)."""


@nb.njit(cache=True, inline="always")
def any_hook_on(eon):
    """Whether a hook acts on a run (its row of switches); a run none acts on is the base model's."""
    for q in range(eon.shape[0]):
        if eon[q] != 0.0:
            return True
    return False




def _hooks_flat(phase, t, st, ctx, ep, eon, eoff):
    """Template: hooks 0 to _N - 1 in order, each where it acts on this run (eon[k] != 0).

    One function rather than a chain of calls: a call with array arguments costs about
    60 ns in the step even when its hook is switched off (measured: 8 chained hooks with
    one on made a run 5x slower), whereas a switched-off slot here is one comparison,
    and a slot at or past the constant _N is compiled out.
    """
    if _N > 0 and eon[0] != 0.0:
        _H0(phase, t, st, ctx, ep, eoff[0])
    if _N > 1 and eon[1] != 0.0:
        _H1(phase, t, st, ctx, ep, eoff[1])
    if _N > 2 and eon[2] != 0.0:
        _H2(phase, t, st, ctx, ep, eoff[2])
    if _N > 3 and eon[3] != 0.0:
        _H3(phase, t, st, ctx, ep, eoff[3])
    if _N > 4 and eon[4] != 0.0:
        _H4(phase, t, st, ctx, ep, eoff[4])
    if _N > 5 and eon[5] != 0.0:
        _H5(phase, t, st, ctx, ep, eoff[5])
    if _N > 6 and eon[6] != 0.0:
        _H6(phase, t, st, ctx, ep, eoff[6])
    if _N > 7 and eon[7] != 0.0:
        _H7(phase, t, st, ctx, ep, eoff[7])
    if _N > 8 and eon[8] != 0.0:
        _H8(phase, t, st, ctx, ep, eoff[8])
    if _N > 9 and eon[9] != 0.0:
        _H9(phase, t, st, ctx, ep, eoff[9])
    if _N > 10 and eon[10] != 0.0:
        _H10(phase, t, st, ctx, ep, eoff[10])
    if _N > 11 and eon[11] != 0.0:
        _H11(phase, t, st, ctx, ep, eoff[11])


def _hooks_step(phase, t, st, ctx, ep, eon, eoff):
    """Template: the hooks before number _K, then hook _K where it acts on this run (eon[_K] != 0).

    Only for lists longer than MAX_FLAT_HOOKS (slower per switched-off hook, see :func:`_hooks_flat`).
    """
    _HOOKS_BEFORE(phase, t, st, ctx, ep, eon, eoff)
    if eon[_K] != 0.0:
        _HOOK(phase, t, st, ctx, ep, eoff[_K])


def _derivative_effects(t, X, Y, PSI, VX, VY, R, base, ch, sh, ctx, st, ep, eon, eoff, pf, pr, cap_f, cap_r):
    """Template: time derivative with effect hooks; ``ctx`` carries their view of the run (workbench.effects).

    ``base``: the run's (F_zf, F_zr, mu_f, mu_r, H, s_f, s_r), then the last angle a hook steered
    to and its cos and sin (:data:`STEERED`); ``ch, sh``: cos, sin H.
    """
    for q in range(N_INPUTS):
        ctx[q] = base[q]
    st[0], st[1], st[2], st[3], st[4], st[5] = X, Y, PSI, VX, VY, R
    c, s = math.cos(PSI), math.sin(PSI)
    ctx[COS_YAW], ctx[SIN_YAW] = c, s
    _HOOKS(PHASE_LOADS, t, st, ctx, ep, eon, eoff)
    if ctx[STEER] != base[STEER]:  # a hook steered: only then pay for the trigonometry, once per angle
        if ctx[STEER] != base[STEERED]:
            h = ctx[STEER]
            base[STEERED], base[STEERED + 1], base[STEERED + 2] = h, math.cos(h), math.sin(h)
        ch, sh = base[STEERED + 1], base[STEERED + 2]
    ctx[COS_STEER], ctx[SIN_STEER] = ch, sh
    m = ctx[M]
    lf, lr = ctx[LF], ctx[LR]
    uf, vf, ur, vr = _axle_velocities(c, s, VX, VY, R, lf, lr, ch, sh)
    dff, sff = _axle_force(uf, vf, ctx[SF], ctx[FZF], ctx[MUF], pf, _TIRE, cap_f)
    dfr, sfr = _axle_force(ur, vr, ctx[SR], ctx[FZR], ctx[MUR], pr, _TIRE, cap_r)
    fxb, fyb, mz = _body_forces(dff, sff, dfr, sfr, lf, lr, ch, sh)
    ctx[DFF], ctx[SFF], ctx[DFR], ctx[SFR] = dff, sff, dfr, sfr
    ctx[FXB], ctx[FYB], ctx[MZB] = 0.0, 0.0, 0.0
    _HOOKS(PHASE_FORCES, t, st, ctx, ep, eon, eoff)
    fxb += ctx[FXB]
    fyb += ctx[FYB]
    mz += ctx[MZB]
    ctx[AX] = fxb / m
    ax, ay, ar = _accelerations(c, s, fxb, fyb, mz, m, ctx[IZ])
    return VX, VY, R, ax, ay, ar


def _held(t, X, Y, PSI, base, ctx, st, ep, eon, eoff):
    """Template: whether a vehicle below the stop thresholds stays at rest.

    Without effects nothing pushes it: held. With effects, their force on the
    vehicle standing still must not exceed what its tyres can hold: a braked
    axle its friction in any direction (a disc of radius mu F_z), a free-rolling
    one across the heading only (a segment), so the force must lie in their sum:
    within the braked axles' grip of the segment [-free, free] across the heading.
    Why not each direction apart (as before session 33): a car locked on both
    axles was held on a slope at 45 deg to its heading with a pull of up to
    sqrt(2) times its grip (session 33's probe). A force along the heading of a
    free-rolling car within HOLD_RTOL of its weight is rounding (a cross slope's
    cos(90 deg) left 4e-14 N, and the parked car crept away for ever).
    """
    if _N_HOOKS == 0:
        return True
    for q in range(N_INPUTS):
        ctx[q] = base[q]
    st[0], st[1], st[2], st[3], st[4], st[5] = X, Y, PSI, 0.0, 0.0, 0.0
    ctx[COS_YAW], ctx[SIN_YAW] = math.cos(PSI), math.sin(PSI)
    ax = ctx[AX]
    ctx[AX] = 0.0  # standing still: no acceleration, so no load transfer, whatever the last step had
    _HOOKS(PHASE_LOADS, t, st, ctx, ep, eon, eoff)
    ctx[COS_STEER], ctx[SIN_STEER] = math.cos(ctx[STEER]), math.sin(ctx[STEER])
    ctx[DFF], ctx[SFF], ctx[DFR], ctx[SFR] = 0.0, 0.0, 0.0, 0.0
    ctx[FXB], ctx[FYB], ctx[MZB] = 0.0, 0.0, 0.0
    _HOOKS(PHASE_FORCES, t, st, ctx, ep, eon, eoff)
    ctx[AX] = ax
    grip_f = ctx[MUF] * ctx[FZF]
    grip_r = ctx[MUR] * ctx[FZR]
    brake = (grip_f if ctx[SF] > 0.0 else 0.0) + (grip_r if ctx[SR] > 0.0 else 0.0)
    across = max(abs(ctx[FYB]) - (grip_f + grip_r - brake), 0.0)   # beyond what the free axles hold
    return math.sqrt(ctx[FXB] * ctx[FXB] + across * across) <= brake + HOLD_RTOL * (ctx[FZF] + ctx[FZR])


def _run(state0, veh, inp, fz, pf, pr, ep, eon, eoff, dt, n_steps, gravity, sample_times, samples, final):
    """Template: one run from its post-impact state ``state0`` (6,) until it rests or n_steps steps.

    ``veh`` (4,), ``inp`` (4,), ``fz`` (2,), ``pf``/``pr`` front and rear tyre
    parameters, ``ep``/``eon`` the run's effect parameters and switches.
    Writes ``samples`` (K, 6) at ``sample_times`` and ``final`` (6,); returns
    the time of rest, NaN where still moving after n_steps.
    """
    n_samples = sample_times.shape[0]
    ctx = np.zeros(N_CTX)
    st = np.zeros(N_STATE)
    base = np.zeros(N_INPUTS + 3)
    base[STEERED] = math.nan  # no angle steered to yet
    X, Y, PSI, VX, VY, R = state0[0], state0[1], state0[2], state0[3], state0[4], state0[5]
    m, iz, lf, lr = veh[0], veh[1], veh[2], veh[3]
    fzf, fzr, mu, s_f, s_r = fz[0], fz[1], inp[0], inp[2], inp[3]
    base[FZF], base[FZR], base[MUF], base[MUR] = fzf, fzr, mu, mu
    base[STEER], base[SF], base[SR] = inp[1], s_f, s_r
    ch, sh = math.cos(inp[1]), math.sin(inp[1])
    ctx[M], ctx[IZ], ctx[LF], ctx[LR], ctx[G], ctx[DT] = m, iz, lf, lr, gravity, dt
    ctx[AX] = 0.0
    cap_f = effective_mass(m, iz, lf) / dt
    cap_r = effective_mass(m, iz, lr) / dt
    # a run no hook acts on (its effect declared for the other vehicle) is the base model's: its derivative
    # gives the same numbers (tests/test_effects.py) without the hooks' bookkeeping (a third of the time)
    plain = not any_hook_on(eon)
    k = 0
    while k < n_samples and sample_times[k] <= 0.0:
        samples[k, 0], samples[k, 1], samples[k, 2] = X, Y, PSI
        samples[k, 3], samples[k, 4], samples[k, 5] = VX, VY, R
        k += 1
    t_rest = math.nan
    t0 = 0.0
    for step in range(n_steps + 1):
        if math.sqrt(VX * VX + VY * VY) < V_STOP and abs(R) < R_STOP:
            if _N_HOOKS == 0 or plain or _HELD(t0, X, Y, PSI, base, ctx, st, ep, eon, eoff):
                t_rest = t0
                VX, VY, R = 0.0, 0.0, 0.0
                break
        if step == n_steps:
            break
        if _N_HOOKS == 0 or plain:
            d1 = _derivative(math.cos(PSI), math.sin(PSI), VX, VY, R, m, iz, lf, lr, ch, sh, fzf, fzr, mu, s_f,
                             s_r, pf, pr, _TIRE, cap_f, cap_r)
            PSI2 = PSI + dt * d1[2]
            d2 = _derivative(math.cos(PSI2), math.sin(PSI2), VX + dt * d1[3], VY + dt * d1[4], R + dt * d1[5],
                             m, iz, lf, lr, ch, sh, fzf, fzr, mu, s_f, s_r, pf, pr, _TIRE, cap_f, cap_r)
        else:
            # the derivative and the hooks are inlined here (_INLINED): a call with array arguments costs
            # about 60 ns; one call site in a two-stage loop would compile them once instead of twice,
            # but measured slower (107 against 61 us per run, a grade)
            d1 = _DERIVATIVE_EFFECTS(t0, X, Y, PSI, VX, VY, R, base, ch, sh, ctx, st, ep, eon, eoff,
                                     pf, pr, cap_f, cap_r)
            d2 = _DERIVATIVE_EFFECTS(t0 + dt, X + dt * d1[0], Y + dt * d1[1], PSI + dt * d1[2],
                                     VX + dt * d1[3], VY + dt * d1[4], R + dt * d1[5], base, ch, sh, ctx, st,
                                     ep, eon, eoff, pf, pr, cap_f, cap_r)
        h = 0.5 * dt
        X1 = X + h * (d1[0] + d2[0])
        Y1 = Y + h * (d1[1] + d2[1])
        PSI1 = PSI + h * (d1[2] + d2[2])
        VX1 = VX + h * (d1[3] + d2[3])
        VY1 = VY + h * (d1[4] + d2[4])
        R1 = R + h * (d1[5] + d2[5])
        t1 = (step + 1) * dt
        while k < n_samples and sample_times[k] <= t1:
            a = (sample_times[k] - t0) / dt
            b = 1.0 - a
            samples[k, 0] = b * X + a * X1
            samples[k, 1] = b * Y + a * Y1
            samples[k, 2] = b * PSI + a * PSI1
            samples[k, 3] = b * VX + a * VX1
            samples[k, 4] = b * VY + a * VY1
            samples[k, 5] = b * R + a * R1
            k += 1
        X, Y, PSI, VX, VY, R = X1, Y1, PSI1, VX1, VY1, R1
        t0 = t1
    while k < n_samples:
        samples[k, 0], samples[k, 1], samples[k, 2] = X, Y, PSI
        samples[k, 3], samples[k, 4], samples[k, 5] = VX, VY, R
        k += 1
    final[0], final[1], final[2] = X, Y, PSI
    final[3], final[4], final[5] = VX, VY, R
    return t_rest


@nb.njit(cache=True, inline="always")
def n_steps_for(t_max, dt):
    """Integration steps to reach t_max (a step's rounding below 1e-9 does not add a step)."""
    return int(math.ceil(t_max / dt - 1e-9))


def _simulate_runs(state0, veh, inp, fz, tire_p, dt, t_max, sample_times, samples, final, t_rest,
                   gravity, eff_p, eff_on, eff_off):
    """Template: advance every run from its post-impact state until it rests or ``t_max``.

    Shapes (M runs, K sample times, P tyre parameters, Q effect parameters)::

        state0 (M, 6)  inp (M, 4)  veh (V, 4)  fz (V, 2)  tire_p (V, 2, P)
        sample_times (K,) ascending, s >= 0     samples (M, K, 6) out
        final (M, 6) out: the state at rest (or at t_max)
        t_rest (M,) out: time of rest, NaN where still moving at t_max
        eff_p (M or V, Q) effect parameters per run; eff_off (n_hooks,) where each hook's start
        eff_on (M or V, n_hooks) nonzero where a hook acts on a run

    Run i takes the vehicle constants of row i % V: V = M gives every run its
    own, V = 2 with runs ordered candidate by candidate gives the two vehicles
    of a case to all candidates without copying them N times (likewise eff_p).
    Samples are linear interpolations between integration steps; after rest
    (or t_max) a run's samples hold its last state. At least ``lanes.MIN_RUNS``
    runs without effects, or no hook on, go through the lanes of
    workbench.physics.lanes (the same numbers, vectorised).
    """
    n_steps = n_steps_for(t_max, dt)
    n_veh, n_ep, n_eon = veh.shape[0], eff_p.shape[0], eff_on.shape[0]
    todo = np.arange(state0.shape[0])
    if state0.shape[0] >= _MIN_LANE_RUNS and tire_p.shape[2] <= _MAX_LANE_PARAMS:
        # every run without effects; with effects the runs no hook acts on (half of an effect tried on one
        # vehicle), which are the base model's
        plain = np.array([_N_HOOKS == 0 or not any_hook_on(eff_on[i % n_eon]) for i in todo])
        if plain.sum() >= _MIN_LANE_RUNS:
            _RUN_LANES(np.flatnonzero(plain), state0, veh, inp, fz, tire_p, dt, n_steps, sample_times, samples,
                       final, t_rest, _LANES)
            todo = np.flatnonzero(~plain)
    for i in todo:
        j = i % n_veh
        t_rest[i] = _RUN(state0[i], veh[j], inp[i], fz[j], tire_p[j, 0], tire_p[j, 1], eff_p[i % n_ep],
                         eff_on[i % n_eon], eff_off, dt, n_steps, gravity, sample_times, samples[i], final[i])


#: templates inlined into their callers, with the hooks inlined into them: a run with one effect on took
#: 79-105 us with them called, 59-61 with them inlined (a grade; benchmarks/bench_effect_runs.py, README
#: "Hooks inlined"); the shared kernel's first compilation takes longer (`workbench precompile` 72 -> 123 s)
_INLINED = {"_DERIVATIVE_EFFECTS": _derivative_effects}
_TEMPLATES = {"_HELD": _held, "_RUN": _run, "simulate_runs": _simulate_runs}


@dataclass(frozen=True)
class Kernels:
    """The compiled kernel of one tyre model and effect list (see :func:`kernels`)."""

    suffix: str             #: plugin names and fingerprint, in the copies' qualified names
    cache: bool             #: whether numba writes them to its cache
    run: object             #: one run, :func:`_run`
    simulate_runs: object   #: a batch of runs, :func:`_simulate_runs`
    run_lanes: object       #: runs side by side without effects, workbench.physics.lanes._run_lanes


_KERNELS: dict[tuple, Kernels] = {}

#: numba options of the kernel and of its copies of the plugins' functions. error_model "numpy": a
#: division by zero gives inf or NaN (which the objective penalises) instead of raising, so numba
#: leaves out the zero test and exception branch it otherwise puts before every division (about 22
#: per step); results are otherwise bit for bit the same (no fastmath: no reassociation, no FMA).
KERNEL_OPTIONS = {"error_model": "numpy"}


_COPIES: dict[object, object] = {}


def _plugin_copy(dispatcher, name: str, inline: bool = False):
    """A plugin's jitted function recompiled with KERNEL_OPTIONS (its own other options kept), once per process.

    Named after the plugin (``name``) and its fingerprint, so every kernel that uses it shares the copy.
    ``inline``: numba inlines it into its callers (the tyre model: the lanes of workbench.physics.lanes
    vectorise only with its body in their loop).
    """
    found = _COPIES.get(dispatcher)
    if found is None:
        fp = fingerprint((dispatcher,))
        own = {k: v for k, v in dispatcher.targetoptions.items() if k not in ("cache", "nopython")}
        options = own | KERNEL_OPTIONS | ({"inline": "always"} if inline else {})
        found = _COPIES[dispatcher] = specialise({"f": dispatcher.py_func}, {}, f"{tag([name])}_{fp or 'uncached'}",
                                                 fp is not None, options)["f"]
    return found


def kernels(tire_model, effects=()) -> Kernels:
    """The kernel compiled for ``tire_model`` and the hooks of ``effects`` in this order (one per process)."""
    functions = (tire_model.force,) + tuple(e.hook for e in effects)
    found = _KERNELS.get(functions)
    if found is None:
        fp = fingerprint(functions)
        suffix = f"{tag([tire_model.name] + [e.name for e in effects])}_{fp or 'uncached'}"
        cache = fp is not None
        hooks = [_plugin_copy(e.hook, e.name, inline=True) for e in effects]
        if len(hooks) <= MAX_FLAT_HOOKS:
            slots = {f"_H{k}": hooks[k] if k < len(hooks) else _no_hook for k in range(MAX_FLAT_HOOKS)}
            chain = specialise({"_HOOKS": _hooks_flat}, slots | {"_N": len(hooks)}, suffix, cache,
                               KERNEL_OPTIONS | {"inline": "always"})["_HOOKS"]
        else:
            chain = _no_hooks
            for k, hook in enumerate(hooks):
                chain = specialise({"_HOOKS": _hooks_step}, {"_HOOKS_BEFORE": chain, "_HOOK": hook, "_K": k},
                                   f"{suffix}_{k}", cache, KERNEL_OPTIONS)["_HOOKS"]
        tire = _plugin_copy(tire_model.force, tire_model.name, inline=True)
        from workbench.physics import lanes  # imports this module: here, not at the top

        plugins = {"_TIRE": tire, "_HOOKS": chain, "_N_HOOKS": len(effects),
                   "_MIN_LANE_RUNS": lanes.MIN_RUNS, "_LANES": lanes.LANES, "_MAX_LANE_PARAMS": lanes.MAX_PARAMS}
        inner = specialise(_INLINED, plugins, suffix, cache, KERNEL_OPTIONS | {"inline": "always"})
        if effects:
            # the runs no hook acts on go through the lanes of the tyre model's kernel without effects: the
            # same compiled code, compiled once (a copy of its own: precompile 176 -> 210 s CPU, one measurement)
            run_lanes = kernels(tire_model, ()).run_lanes
            done = specialise(_TEMPLATES, plugins | inner | {"_RUN_LANES": run_lanes}, suffix, cache, KERNEL_OPTIONS)
        else:
            # the lanes' derivative is inlined into their loop: there the compiler knows their arrays do not
            # overlap, so it vectorises without run-time overlap checks (too many of them stop it)
            lanes_derivative = specialise({"d": lanes._lanes_derivative}, {"_TIRE": tire}, suffix, cache,
                                          KERNEL_OPTIONS | {"inline": "always"})["d"]
            done = specialise(_TEMPLATES | {"_RUN_LANES": lanes._run_lanes},
                              plugins | inner | {"_LANES_DERIVATIVE": lanes_derivative}, suffix, cache, KERNEL_OPTIONS)
            run_lanes = done["_RUN_LANES"]
        found = _KERNELS[functions] = Kernels(suffix, cache, done["_RUN"], done["simulate_runs"], run_lanes)
    return found


_NO_EFFECT_PARAMS = np.zeros((1, 1))
_NO_OFFSETS = np.zeros(0, dtype=np.int64)


def run_batch(tire_model, state0, veh, inp, fz, tire_p, dt, t_max, sample_times=None, gravity=9.81,
              effects=(), effect_params=None, effect_on=None):
    """Allocate outputs and call the kernel of :func:`kernels`. Returns (final, t_rest, samples).

    ``effects``: Effect objects (their hooks run in this order, :func:`kernel_plan`); ``effect_params``
    (M or V, Q) their packed parameters, each effect's block after the previous one's;
    ``effect_on`` (M or V, n_effects): which effects act on which run (default all),
    for effects declared for one vehicle.
    """
    state0 = kernel_array(state0)
    m = state0.shape[0]
    sample_times = kernel_array(np.zeros(0) if sample_times is None else sample_times)
    samples = np.empty((m, sample_times.shape[0], N_STATE))
    final = np.empty((m, N_STATE))
    t_rest = np.empty(m)
    if effects:
        ep = kernel_array(np.atleast_2d(effect_params))
        off = np.asarray(effect_offsets(effects, ep.shape[1]), dtype=np.int64)
        on = np.ones((1, len(effects))) if effect_on is None else np.atleast_2d(effect_on)
        on = kernel_array(on)
    else:
        ep, off, on = _NO_EFFECT_PARAMS, _NO_OFFSETS, _NO_EFFECT_PARAMS
    effects, positions = kernel_plan(effects)
    if positions is not None:
        on, off = spread_switches(positions, len(effects), on, off)
    kernels(tire_model, effects).simulate_runs(
        state0, kernel_array(veh), kernel_array(inp), kernel_array(fz), kernel_array(tire_p), float(dt),
        float(t_max), sample_times, samples, final, t_rest, float(gravity), ep, on, off)
    return final, t_rest, samples


def effect_offsets(effects, width: int) -> list[int]:
    """Start of each effect's block in a packed parameter row (blocks in order)."""
    sizes = [e.n_packed for e in effects]
    if sum(sizes) != width:
        raise ValueError(f"effect parameters have {width} columns, the effects pack {sum(sizes)}")
    return list(np.cumsum([0] + sizes[:-1]))
