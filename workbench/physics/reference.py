"""The plain reference path of the post-impact simulation: one run, Python and numpy, vector algebra.

Written independently of the compiled kernel of workbench.physics.simulation
(rotation matrices rather than scalar algebra, the plugins' plain-Python
``py_func``) so that ``tests/test_simulation.py`` and ``tests/test_effects.py``
can check that the two agree to rounding. Same equations: docs/physics.md.
"""

from __future__ import annotations

import math

import numpy as np

from tire_models import V_REG

from workbench.effects import (COS_STEER, COS_YAW, DFF, DFR, DT, FXB, FYB, FZF, FZR, IZ, LF, LR, MUF, MUR, MZB, N_CTX,
                               PHASE_FORCES, PHASE_LOADS, SF, SFF, SFR, SIN_STEER, SIN_YAW, SR, STEER, AX, G, M)
from workbench.physics.simulation import HOLD_RTOL, R_STOP, U_EPS, V_STOP, effect_offsets, n_steps_for



def _rot(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _reference_derivative(t, state, veh, inp, fz, tire_py, tire_p, dt, effects, ep, off, gravity):
    m, iz, lf, lr = veh
    ctx = np.zeros(N_CTX)
    ctx[[M, IZ, LF, LR, G, DT]] = m, iz, lf, lr, gravity, dt
    ctx[[FZF, FZR, MUF, MUR, STEER, SF, SR]] = fz[0], fz[1], inp[0], inp[0], inp[1], inp[2], inp[3]
    ctx[AX] = _reference_derivative.ax
    ctx[[COS_YAW, SIN_YAW]] = math.cos(state[2]), math.sin(state[2])
    hooks = [e.hook.py_func for e in effects]
    for hook, o in zip(hooks, off):
        hook(PHASE_LOADS, t, state, ctx, ep, o)
    ctx[[COS_STEER, SIN_STEER]] = math.cos(ctx[STEER]), math.sin(ctx[STEER])
    body_from_global = _rot(state[2]).T
    v_body = body_from_global @ state[3:5]
    r = state[5]
    forces_body, wheel = [], []
    for axle, (offset, angle, slip, load, mu) in enumerate(((lf, ctx[STEER], ctx[SF], ctx[FZF], ctx[MUF]),
                                                           (-lr, 0.0, ctx[SR], ctx[FZR], ctx[MUR]))):
        # velocity of the axle centre: v_cg + r e_z x (offset, 0)
        v_axle = v_body + r * np.array([0.0, offset])
        u, v = _rot(angle).T @ v_axle
        tan_a = v / math.hypot(u, V_REG)
        v_slip = math.hypot(slip * u, v)
        fx, fy = tire_py(slip, tan_a, load, mu, v_slip, tire_p[axle])
        direction = u / math.sqrt(u * u + U_EPS * U_EPS)
        m_eff = 1.0 / (1.0 / m + offset**2 / iz)
        lim = m_eff / dt * abs(np.array([u, v]))
        force_wheel = np.clip([fx * direction, fy], -lim, lim)
        wheel.extend(force_wheel)
        forces_body.append(_rot(angle) @ force_wheel)
    total = forces_body[0] + forces_body[1]
    moment = lf * forces_body[0][1] - lr * forces_body[1][1]
    if effects:
        ctx[[DFF, SFF, DFR, SFR]] = wheel
        ctx[[FXB, FYB, MZB]] = 0.0
        for hook, o in zip(hooks, off):
            hook(PHASE_FORCES, t, state, ctx, ep, o)
        total = total + ctx[[FXB, FYB]]
        moment += ctx[MZB]
        _reference_derivative.ax = total[0] / m
    acc = _rot(state[2]) @ total / m
    return np.array([state[3], state[4], r, acc[0], acc[1], moment / iz])


_reference_derivative.ax = 0.0  # the previous evaluation's acceleration, for load transfer


def _reference_held(t, state, veh, inp, fz, effects, ep, off, gravity, dt) -> bool:
    if not effects:
        return True
    ctx = np.zeros(N_CTX)
    ctx[[M, IZ, LF, LR, G, DT]] = *veh, gravity, dt
    ctx[[FZF, FZR, MUF, MUR, STEER, SF, SR]] = fz[0], fz[1], inp[0], inp[0], inp[1], inp[2], inp[3]
    still = np.array([state[0], state[1], state[2], 0.0, 0.0, 0.0])
    ctx[[COS_YAW, SIN_YAW]] = math.cos(state[2]), math.sin(state[2])
    for e, o in zip(effects, off):
        e.hook.py_func(PHASE_LOADS, t, still, ctx, ep, o)
    ctx[[COS_STEER, SIN_STEER]] = math.cos(ctx[STEER]), math.sin(ctx[STEER])
    for e, o in zip(effects, off):
        e.hook.py_func(PHASE_FORCES, t, still, ctx, ep, o)
    grip = ctx[MUF] * ctx[FZF], ctx[MUR] * ctx[FZR]
    brake = (grip[0] if ctx[SF] > 0 else 0.0) + (grip[1] if ctx[SR] > 0 else 0.0)
    # the force within the braked axles' grip (a disc) of what the free-rolling ones hold across the
    # heading (a segment): simulation._held's rule
    across = max(abs(ctx[FYB]) - (sum(grip) - brake), 0.0)
    return math.hypot(ctx[FXB], across) <= brake + HOLD_RTOL * (ctx[FZF] + ctx[FZR])


def simulate_reference(tire_model, state0, veh, inp, fz, tire_p, dt, t_max, gravity=9.81, effects=(),
                       effect_params=None, effect_on=None):
    """One run in plain Python: returns (times (n,), states (n, 6), t_rest or None).

    The states end at the rest time with the small velocity the run had there;
    the compiled kernel's ``final`` holds the rest position with zero velocity.
    """
    tire_py = tire_model.force.py_func
    ep = np.zeros(1) if effect_params is None else np.asarray(effect_params, dtype=float)
    off = effect_offsets(effects, len(ep)) if effects else []
    if effect_on is not None:  # effects declared for another vehicle do not act on this run
        keep = [k for k, on in enumerate(np.ravel(effect_on)) if on]
        effects, off = [effects[k] for k in keep], [off[k] for k in keep]
    _reference_derivative.ax = 0.0
    state = np.array(state0, dtype=float)
    n_steps = n_steps_for(t_max, dt)
    times, states = [0.0], [state.copy()]
    for step in range(n_steps + 1):
        t = step * dt
        if math.hypot(state[3], state[4]) < V_STOP and abs(state[5]) < R_STOP and \
                _reference_held(t, state, veh, inp, fz, effects, ep, off, gravity, dt):
            return np.array(times), np.array(states), t
        if step == n_steps:
            break
        args = (veh, inp, fz, tire_py, tire_p, dt, effects, ep, off, gravity)
        d1 = _reference_derivative(t, state, *args)
        d2 = _reference_derivative(t + dt, state + dt * d1, *args)
        state = state + 0.5 * dt * (d1 + d2)
        times.append((step + 1) * dt)
        states.append(state.copy())
    return np.array(times), np.array(states), None
