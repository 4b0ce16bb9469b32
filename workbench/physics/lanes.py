"""Runs side by side: the base post-impact kernel with LANES runs advancing together, so it vectorises.

The scalar run of :mod:`workbench.physics.simulation` is one chain of
dependent divides, square roots and sines per step, which leaves the CPU's
vector units idle. Here LANES runs (a *lane group*) advance in lockstep: their
states are held as a structure of arrays (state component q of lane l next to
that of lane l + 1), and each stage of a step is a loop over the lanes with no branch the compiler cannot turn into a
select, so LLVM's loop vectoriser computes four lanes per AVX2 instruction.
The sine and cosine of the yaw have no vector form in numba without Intel's
SVML, so they are a loop of their own, kept out of the vectorised one.

Equations, operations and their order are those of the scalar run
(``simulation._run`` without effects): the same helper functions (those
of ``_derivative``), the same Heun step, stop test, sampling and rest handling,
and no fast-math, so each lane's numbers are the scalar run's bit for bit
(``tests/test_lanes.py``). What differs is bookkeeping: when a lane's run
rests (or reaches t_max) its outputs are written and the next pending run is
loaded into that lane, so lanes stay busy whatever the mix of stop times; a
lane with nothing left to load idles on its last, resting state.

The tyre model vectorises when its ``force`` reads its parameters before any
condition and selects between regimes instead of returning early (a load
under a condition cannot be speculated, tire_models/gim.py). Any other model
still runs correctly here, one lane after the other. Effects (hooks that
read and write a per-run context) keep the scalar run.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from workbench.physics.simulation import (KERNEL_OPTIONS, N_STATE, R_STOP, V_STOP, _accelerations, _axle_force,
                                         _axle_velocities, _body_forces, effective_mass)

#: runs per lane group: two AVX2 vectors of four doubles, which hides their latency
LANES = 8
#: below this many runs the scalar run is cheaper than a lane group with idle lanes (benchmarks/)
MIN_RUNS = 4
#: the lanes hold at most this many tyre parameters per axle; a model with more keeps the scalar run
MAX_PARAMS = 8

_TIRE = None  # the tyre model's force function, bound per specialisation (simulation.kernels)

# Rows of a lane group's one array W (row r, lane l at r * LANES + l, a flat array of compile-time
# size so that every offset is a constant): the state, the predictor's state, both
# derivatives, the next state (6 rows each), cos and sin of the yaw, then each lane's constants,
# then each lane's front tyre parameters (MAX_PARAMS places) and rear ones.
# One array of compile-time shape, because LLVM knows nothing of how numba's allocations overlap:
# within one array it works out that rows do not overlap, across arrays it needs a run-time check
# per pair of accesses, and past a few of those it does not vectorise.
_X, _X2, _D1, _D2, _X1 = 0, 6, 12, 18, 24
_COS, _SIN = 30, 31
_M, _IZ, _LF, _LR, _CH, _SH, _FZF, _FZR, _MU, _SF, _SR, _CAPF, _CAPR = range(32, 45)
N_ROWS = 45
_PF = N_ROWS * LANES                 # where the front tyre parameters start
_PR = _PF + LANES * MAX_PARAMS       # the rear ones
N_W = _PR + LANES * MAX_PARAMS


def _lanes_derivative(W, src, dst, n_lanes):
    """Template: time derivative of the lanes' states in rows src.. of W into rows dst.. (6 each).

    After the rows, W holds each lane's front tyre parameters (MAX_PARAMS places), then the rear ones.
    """
    for ln in range(n_lanes):  # not vectorised: numba has no vector sine without SVML
        W[_COS * LANES + ln] = math.cos(W[(src + 2) * LANES + ln])
        W[_SIN * LANES + ln] = math.sin(W[(src + 2) * LANES + ln])
    # vectorised: check with inspect_asm (vsqrtpd, vdivpd) after any change here, for the vectoriser gives
    # up silently (measured: naming the parameter slices or the row offsets in variables was enough)
    for ln in range(n_lanes):
        # simulation._derivative, its calls made here (numba's inlining goes one level deep; a call left
        # in the loop stops the vectoriser)
        c, s = W[_COS * LANES + ln], W[_SIN * LANES + ln]
        VX, VY, R = W[(src + 3) * LANES + ln], W[(src + 4) * LANES + ln], W[(src + 5) * LANES + ln]
        lf, lr, ch, sh, mu = (W[_LF * LANES + ln], W[_LR * LANES + ln], W[_CH * LANES + ln], W[_SH * LANES + ln],
                              W[_MU * LANES + ln])
        uf, vf, ur, vr = _axle_velocities(c, s, VX, VY, R, lf, lr, ch, sh)
        dff, sff = _axle_force(uf, vf, W[_SF * LANES + ln], W[_FZF * LANES + ln], mu,
                               W[_PF + ln * MAX_PARAMS:_PF + (ln + 1) * MAX_PARAMS], _TIRE, W[_CAPF * LANES + ln])
        dfr, sfr = _axle_force(ur, vr, W[_SR * LANES + ln], W[_FZR * LANES + ln], mu,
                               W[_PR + ln * MAX_PARAMS:_PR + (ln + 1) * MAX_PARAMS], _TIRE, W[_CAPR * LANES + ln])
        fxb, fyb, mz = _body_forces(dff, sff, dfr, sfr, lf, lr, ch, sh)
        W[dst * LANES + ln], W[(dst + 1) * LANES + ln], W[(dst + 2) * LANES + ln] = VX, VY, R
        W[(dst + 3) * LANES + ln], W[(dst + 4) * LANES + ln], W[(dst + 5) * LANES + ln] = _accelerations(
            c, s, fxb, fyb, mz, W[_M * LANES + ln], W[_IZ * LANES + ln])


@nb.njit(cache=True, **KERNEL_OPTIONS)
def _finish(W, ln, i, resting, t0, k, sample_times, samples, final, t_rest):
    """Write run i's outputs from lane ln (rest at t0 when ``resting``, else still moving)."""
    if resting:
        t_rest[i] = t0
        W[3 * LANES + ln], W[4 * LANES + ln], W[5 * LANES + ln] = 0.0, 0.0, 0.0
    else:
        t_rest[i] = math.nan
    for kk in range(k, sample_times.shape[0]):
        for q in range(N_STATE):
            samples[i, kk, q] = W[q * LANES + ln]
    for q in range(N_STATE):
        final[i, q] = W[q * LANES + ln]


@nb.njit(cache=True, **KERNEL_OPTIONS)
def _load(W, ln, i, state0, veh, inp, fz, tire_p, dt, sample_times, samples):
    """Put run i into lane ln; write its samples at times <= 0. Returns its first sample index not written."""
    j = i % veh.shape[0]
    for q in range(N_STATE):
        W[q * LANES + ln] = state0[i, q]
    m, iz, lf, lr = veh[j, 0], veh[j, 1], veh[j, 2], veh[j, 3]
    W[_M * LANES + ln], W[_IZ * LANES + ln], W[_LF * LANES + ln], W[_LR * LANES + ln] = m, iz, lf, lr
    W[_CH * LANES + ln], W[_SH * LANES + ln] = math.cos(inp[i, 1]), math.sin(inp[i, 1])
    W[_FZF * LANES + ln], W[_FZR * LANES + ln] = fz[j, 0], fz[j, 1]
    W[_MU * LANES + ln], W[_SF * LANES + ln], W[_SR * LANES + ln] = inp[i, 0], inp[i, 2], inp[i, 3]
    W[_CAPF * LANES + ln] = effective_mass(m, iz, lf) / dt
    W[_CAPR * LANES + ln] = effective_mass(m, iz, lr) / dt
    for q in range(tire_p.shape[2]):
        W[_PF + ln * MAX_PARAMS + q] = tire_p[j, 0, q]
        W[_PR + ln * MAX_PARAMS + q] = tire_p[j, 1, q]
    k = 0
    while k < sample_times.shape[0] and sample_times[k] <= 0.0:
        for q in range(N_STATE):
            samples[i, k, q] = state0[i, q]
        k += 1
    return k


def _run_lanes(runs, state0, veh, inp, fz, tire_p, dt, n_steps, sample_times, samples, final, t_rest, n_lanes):
    """Template: the runs numbered in ``runs`` (batch rows), as ``_run`` of each without effects.

    Shapes as in ``simulation._simulate_runs`` (vehicle constants of run i in row i % V).
    ``n_lanes``: LANES, as an argument: W's shape is a compile-time constant, the loops' count is
    not, or LLVM unrolls them instead of vectorising.
    """
    n_runs = runs.shape[0]
    n_samples = sample_times.shape[0]
    W = np.zeros(N_W)
    W[_M * LANES:(_M + 1) * LANES] = 1.0  # idle lanes: finite numbers
    W[_IZ * LANES:(_IZ + 1) * LANES] = 1.0
    lane_run = np.full(LANES, -1)
    step = np.zeros(LANES, dtype=np.int64)
    k = np.zeros(LANES, dtype=np.int64)
    nxt = 0
    busy = 0
    for ln in range(n_lanes):
        if nxt < n_runs:
            k[ln] = _load(W, ln, runs[nxt], state0, veh, inp, fz, tire_p, dt, sample_times, samples)
            lane_run[ln] = runs[nxt]
            nxt += 1
            busy += 1
    h = 0.5 * dt
    while True:
        for ln in range(n_lanes):  # rest test; a finished lane takes the next run, which may rest at once
            while lane_run[ln] >= 0:
                t0 = step[ln] * dt
                vx, vy, r = W[3 * LANES + ln], W[4 * LANES + ln], W[5 * LANES + ln]
                resting = math.sqrt(vx * vx + vy * vy) < V_STOP and abs(r) < R_STOP
                if not resting and step[ln] < n_steps:
                    break
                _finish(W, ln, lane_run[ln], resting, t0, k[ln], sample_times, samples, final, t_rest)
                if nxt < n_runs:
                    k[ln] = _load(W, ln, runs[nxt], state0, veh, inp, fz, tire_p, dt, sample_times,
                                  samples)
                    lane_run[ln] = runs[nxt]
                    step[ln] = 0
                    nxt += 1
                else:
                    lane_run[ln] = -1
                    busy -= 1
        if busy == 0:
            break
        _LANES_DERIVATIVE(W, _X, _D1, n_lanes)
        for q in range(N_STATE):
            for ln in range(n_lanes):
                W[(_X2 + q) * LANES + ln] = W[(_X + q) * LANES + ln] + dt * W[(_D1 + q) * LANES + ln]
        _LANES_DERIVATIVE(W, _X2, _D2, n_lanes)
        for q in range(N_STATE):
            for ln in range(n_lanes):
                W[(_X1 + q) * LANES + ln] = W[(_X + q) * LANES + ln] + h * (W[(_D1 + q) * LANES + ln]
                                                                             + W[(_D2 + q) * LANES + ln])
        if n_samples > 0:
            for ln in range(n_lanes):
                i = lane_run[ln]
                if i < 0:
                    continue
                t0 = step[ln] * dt
                t1 = (step[ln] + 1) * dt
                while k[ln] < n_samples and sample_times[k[ln]] <= t1:
                    a = (sample_times[k[ln]] - t0) / dt
                    b = 1.0 - a
                    for q in range(N_STATE):
                        samples[i, k[ln], q] = b * W[(_X + q) * LANES + ln] + a * W[(_X1 + q) * LANES + ln]
                    k[ln] += 1
        for q in range(N_STATE):
            for ln in range(n_lanes):
                W[(_X + q) * LANES + ln] = W[(_X1 + q) * LANES + ln]
        for ln in range(n_lanes):
            step[ln] += 1


_LANES_DERIVATIVE = None  # the specialised _lanes_derivative (simulation.kernels)
