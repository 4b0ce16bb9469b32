"""The compiled evaluation: candidate vectors to weighted residual vectors in one numba call.

:class:`CompiledResiduals` does for :class:`~workbench.fit.objective.CaseProblem`
what ``CaseProblem.residuals_from(X, CaseModel.simulate(X))`` does in numpy,
candidate by candidate inside one compiled loop: the value row (the case's
numbers with the candidate's columns written in), the impact
(the case's impact model's compiled kernel, on one-candidate buffers), both vehicles' runs (the
specialised run of :func:`~workbench.physics.simulation.kernels`; one vehicle and no
impact in a one-vehicle case), sampling at
the tracked times, and the residuals against rest positions, delta-v, the
trajectory and the priors, with the same penalty rule. Why: an estimator such
as Box's complex evaluates one candidate per call, where numpy's per-array
overhead costs more than the simulation; and a tracked case of thousands of
points would need an (N, 2, K, 6) sample array at batch N, whereas here the
candidates go in chunks of at most CHUNK whose (2 CHUNK, K, 6) buffer is
reused, so the cost per candidate does not grow with the batch. The runs of a
chunk that no effect hook acts on (all of them without effects) advance side
by side in the lanes of workbench.physics.lanes (vectorised; the same numbers
as one run at a time). The numpy
path stays the readable reference;
``tests/test_residual_kernel.py`` checks the two agree.

Effect parameters are packed by each effect's Python ``pack`` before the
call (a plugin's packing is numpy, not compiled), once per problem when the
candidates do not vary them.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from workbench.physics.simulation import (KERNEL_OPTIONS, N_STATE, _plugin_copy, any_hook_on, kernel_plan, kernels,
                                         n_steps_for, spread_switches)
from workbench.physics.specialise import kernel_array, specialise

_RUN = None  # the specialised run, bound per tyre model and effect list
_RUN_LANES = None  # its runs side by side (workbench.physics.lanes), bound likewise
_LANES_OK = False  # whether the lanes apply (no effects)
_LANES = _MIN_LANE_RUNS = _MAX_LANE_PARAMS = 0  # lanes.LANES, MIN_RUNS, MAX_PARAMS
#: candidates whose runs are advanced together in lanes: enough that lanes rarely idle at a chunk's end
CHUNK = 64
#: ... and at most so many samples' numbers in a chunk's buffer (256 KB, within a core's L2 cache): a
#: tracked case of thousands of points keeps its samples in cache, one candidate at a time
CHUNK_SAMPLES = 1 << 15
_IMPACT = None  # the impact model's kernel (impact_models/), bound per impact model
_DEG = 180.0 / math.pi


@nb.njit(cache=True, inline="always")
def _wrap(a):
    """Radians to (-pi, pi], as objective.wrap_angle."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@nb.njit(cache=True, inline="always")
def _differ(a, b):
    """Two inputs that can give a run other numbers: unequal, or zeros of opposite sign (atan2 tells
    them apart), so that a copied run is the run bit for bit. NaN differs from itself: never copied."""
    return a != b or (a == 0.0 and math.copysign(1.0, a) != math.copysign(1.0, b))


@nb.njit(cache=True, inline="always")
def _same_run(r, r2, g0, state0s, inps, vcs, fzcs, tpcs, eff_p, eff_on):
    """Whether runs r and r2 of a chunk (whose first run is run g0 of the batch) have the same inputs
    bit for bit (:func:`_differ`): state after the impact, driver inputs, vehicle constants, axle loads,
    tyre and effect parameters, switches. The post-impact velocities first: they differ between most
    candidates."""
    for q in range(5, -1, -1):
        if _differ(state0s[r, q], state0s[r2, q]):
            return False
    for q in range(inps.shape[1]):
        if _differ(inps[r, q], inps[r2, q]):
            return False
    for q in range(vcs.shape[1]):
        if _differ(vcs[r, q], vcs[r2, q]):
            return False
    for q in range(fzcs.shape[1]):
        if _differ(fzcs[r, q], fzcs[r2, q]):
            return False
    a, b = tpcs[r].ravel(), tpcs[r2].ravel()
    for q in range(a.shape[0]):
        if _differ(a[q], b[q]):
            return False
    n_ep, n_eon = eff_p.shape[0], eff_on.shape[0]
    e, e2 = (g0 + r) % n_ep, (g0 + r2) % n_ep
    if e != e2:
        for q in range(eff_p.shape[1]):
            if _differ(eff_p[e, q], eff_p[e2, q]):
                return False
    e, e2 = (g0 + r) % n_eon, (g0 + r2) % n_eon
    if e != e2:
        for q in range(eff_on.shape[1]):
            if _differ(eff_on[e, q], eff_on[e2, q]):
                return False
    return True


def _evaluate(X, base_si, param_cols, si, cols, has_impact, imp_cols, imp_data, n_info, inp_cols, cg, yaw0, veh, fz,
              tire_p, tire_dp, eff_p, eff_on, eff_off,
              dt, t_max, gravity, sample_times, rest_index, rest_obs, rest_scale, dv_vehicle, dv_value, dv_sigma,
              traj_vehicle, traj_k, traj_t, offset_col, traj_obs, prior_index, prior_mean, prior_sd,
              physical_only, penalty, out):
    """Template: residuals (N, R) into ``out`` for candidates X (N, P) in their names' units.

    ``cols``: value-row columns of speed (V), course (V), yaw rate (V), impact
    centre x, y, normal, mass (V), yaw inertia (V), V = 2 vehicles, or 1 without impact
    (``has_impact`` False: the state at t = 0 is the initial state; the impact columns are
    placeholders, never read); a candidate's mass scales its static axle
    loads ``fz`` and adds ``(ratio - 1) tire_dp`` to its tyre parameters (the per-load part,
    CaseModel.vehicle_constants); ``imp_cols`` those of the impact model's parameters,
    ``imp_data`` its packed case data and ``n_info`` its out_info width
    (impact_models/__init__.py); ``inp_cols`` (V, 4) those of friction,
    steering, slip front, slip rear per vehicle. ``traj_obs`` (7, T): point x,
    point y (vehicle frame), observed x, y, yaw, sigma_xy, sigma_yaw; with
    ``offset_col`` >= 0 the tracked times are ``traj_t`` plus that column of X
    and the samples (every step) are interpolated, else point p is sample
    ``traj_k[p]``.
    """
    n, n_par = X.shape
    nv = cg.shape[0]  # vehicles
    n_k = sample_times.shape[0]
    n_w = max(1, min(n, CHUNK, CHUNK_SAMPLES // (nv * N_STATE * max(n_k, 1))))
    rows = np.empty((n_w, base_si.shape[0]))
    posts = np.empty((n_w, 3 * nv))
    simulated = np.zeros(n_w, dtype=np.bool_)
    # the chunk's runs (run nv cc + i: vehicle i of the chunk's candidate cc), advanced together
    state0s = np.empty((nv * n_w, N_STATE))
    inps = np.empty((nv * n_w, 4))
    vcs = np.empty((nv * n_w, veh.shape[1]))
    fzcs = np.empty((nv * n_w, 2))
    tpcs = np.empty((nv * n_w,) + tire_p.shape[1:])
    all_samples = np.empty((nv * n_w, n_k, N_STATE))
    finals = np.empty((nv * n_w, N_STATE))
    t_rest = np.empty(nv * n_w)
    runs = np.empty(nv * n_w, dtype=np.int64)
    plain_runs = np.empty(nv * n_w, dtype=np.int64)
    copy_of = np.empty(nv * n_w, dtype=np.int64)   # a run whose inputs an earlier one of the chunk has: that run
    n_steps = n_steps_for(t_max, dt)
    n_ep = eff_p.shape[0]
    n_eon = eff_on.shape[0]
    n_rest, n_dv, n_traj, n_prior = rest_index.shape[0], dv_vehicle.shape[0], traj_vehicle.shape[0], prior_index.shape[0]
    n_res = out.shape[1]
    # one-candidate buffers of the impact model's batched kernel, reused for every candidate
    mass, inertia = np.empty(nv), np.empty(nv)
    vel1, w1, centre1, normal1 = np.empty((1, nv, 2)), np.empty((1, nv)), np.empty((1, 2)), np.empty(1)
    p1, state1, info1 = np.empty((1, imp_cols.shape[0])), np.empty((1, nv, 3)), np.empty((1, n_info))
    for c0 in range(0, n, n_w):
        n_c = min(n_w, n - c0)
        n_runs = 0
        for cc in range(n_c):  # impacts; the runs' inputs
            c = c0 + cc
            row = rows[cc]
            post = posts[cc]
            row[:] = base_si
            for p in range(n_par):
                row[param_cols[p]] = X[c, p] * si[p]
            for i in range(nv):
                r = nv * cc + i
                vcs[r, :] = veh[i, :]
                fzcs[r, :] = fz[i, :]
                tpcs[r] = tire_p[i]
                vcs[r, 0], vcs[r, 1] = row[cols[3 * nv + 3 + i]], row[cols[4 * nv + 3 + i]]
                mass[i], inertia[i] = vcs[r, 0], vcs[r, 1]
                ratio = vcs[r, 0] / veh[i, 0]
                if ratio != 1.0:  # exact where the mass is the case's: the same numbers as before
                    fzcs[r, 0], fzcs[r, 1] = fz[i, 0] * ratio, fz[i, 1] * ratio
                    tpcs[r] = tire_p[i] + (ratio - 1.0) * tire_dp[i]
                speed, course = row[cols[i]], row[cols[nv + i]]
                vel1[0, i, 0], vel1[0, i, 1] = speed * math.cos(course), speed * math.sin(course)
                w1[0, i] = row[cols[2 * nv + i]]
            simulated[cc] = True
            if not has_impact:  # one vehicle: it starts in its initial state
                for i in range(nv):
                    post[3 * i], post[3 * i + 1], post[3 * i + 2] = vel1[0, i, 0], vel1[0, i, 1], w1[0, i]
            else:
                centre1[0, 0], centre1[0, 1], normal1[0] = row[cols[6]], row[cols[7]], row[cols[8]]
                for q in range(imp_cols.shape[0]):
                    p1[0, q] = row[imp_cols[q]]
                _IMPACT(mass, inertia, cg, vel1, w1, centre1, normal1, p1, imp_data, state1, info1)
                for i in range(nv):
                    for q in range(3):
                        post[3 * i + q] = state1[0, i, q]
                simulated[cc] = not (info1[0, 3] >= 0.0 or (physical_only and not info1[0, 7] > 0.5))
            if not simulated[cc]:
                out[c, :] = penalty  # not approaching, or unphysical where asked: no need to simulate
                continue
            for i in range(nv):
                r = nv * cc + i
                state0s[r, 0], state0s[r, 1], state0s[r, 2] = cg[i, 0], cg[i, 1], yaw0[i]
                state0s[r, 3], state0s[r, 4], state0s[r, 5] = post[3 * i], post[3 * i + 1], post[3 * i + 2]
                for q in range(4):
                    inps[r, q] = row[inp_cols[i, q]]
                # a vehicle's slide depends on its own inputs alone: in a Jacobian's batch every candidate
                # that steps another vehicle's parameter gives this vehicle the inputs of the others, and
                # its run is copied from the first, not made again (the same numbers: a run is a function
                # of its inputs; tests/test_residual_kernel.py)
                copy_of[r] = -1
                for o in range(n_runs):
                    if runs[o] % nv == i and _same_run(r, runs[o], nv * c0, state0s, inps, vcs, fzcs, tpcs,
                                                       eff_p, eff_on):
                        copy_of[r] = runs[o]
                        break
                if copy_of[r] < 0:
                    runs[n_runs] = r
                    n_runs += 1
        # the runs no hook acts on (every run without effects; with them, e.g. the other vehicle's runs of
        # an effect declared for one) go through the lanes where there are enough of them, the rest one by one
        n_plain = 0
        if n_runs >= _MIN_LANE_RUNS and tire_p.shape[2] <= _MAX_LANE_PARAMS:
            for o in range(n_runs):
                if _LANES_OK or not any_hook_on(eff_on[(nv * c0 + runs[o]) % n_eon]):
                    plain_runs[n_plain] = runs[o]
                    n_plain += 1
        if n_plain >= _MIN_LANE_RUNS:
            _RUN_LANES(plain_runs[:n_plain], state0s, vcs, inps, fzcs, tpcs, dt, n_steps, sample_times,
                       all_samples, finals, t_rest, _LANES)
        for o in range(n_runs):
            r = runs[o]
            g = nv * c0 + r  # the run's row in the whole batch
            if n_plain >= _MIN_LANE_RUNS and (_LANES_OK or not any_hook_on(eff_on[g % n_eon])):
                continue  # done in the lanes
            _RUN(state0s[r], vcs[r], inps[r], fzcs[r], tpcs[r, 0], tpcs[r, 1], eff_p[g % n_ep],
                 eff_on[g % n_eon], eff_off, dt, n_steps, gravity, sample_times, all_samples[r], finals[r])
        for cc in range(n_c):  # the copied runs
            if simulated[cc]:
                for i in range(nv):
                    r = nv * cc + i
                    if copy_of[r] >= 0:
                        all_samples[r] = all_samples[copy_of[r]]   # (what the residuals read; t_rest is not)
                        finals[r] = finals[copy_of[r]]
        for cc in range(n_c):  # residuals
            if not simulated[cc]:
                continue
            c = c0 + cc
            row = rows[cc]
            post = posts[cc]
            final = finals[nv * cc:nv * (cc + 1)]
            samples = all_samples[nv * cc:nv * (cc + 1)]
            j = 0
            for o in range(n_rest):
                i = rest_index[o]
                for q in range(3):
                    d = final[i, q] - rest_obs[o, q]
                    out[c, j] = (_wrap(d) if q == 2 else d) / rest_scale[o, q]
                    j += 1
            for o in range(n_dv):
                i = dv_vehicle[o]
                speed, course = row[cols[i]], row[cols[nv + i]]
                change = math.hypot(post[3 * i] - speed * math.cos(course), post[3 * i + 1] - speed * math.sin(course))
                out[c, j] = (change - dv_value[o]) / dv_sigma[o]
                j += 1
            for o in range(n_traj):
                i = traj_vehicle[o]
                if offset_col < 0:
                    k0 = traj_k[o]
                    x, y, yaw = samples[i, k0, 0], samples[i, k0, 1], samples[i, k0, 2]
                else:
                    pos = min(max((traj_t[o] + X[c, offset_col]) / dt, 0.0), n_k - 1.000001)
                    k0 = int(math.floor(pos))
                    a = pos - k0
                    x = (1 - a) * samples[i, k0, 0] + a * samples[i, k0 + 1, 0]
                    y = (1 - a) * samples[i, k0, 1] + a * samples[i, k0 + 1, 1]
                    yaw = (1 - a) * samples[i, k0, 2] + a * samples[i, k0 + 1, 2]
                cs, sn = math.cos(yaw), math.sin(yaw)
                px = x + cs * traj_obs[0, o] - sn * traj_obs[1, o]
                py = y + sn * traj_obs[0, o] + cs * traj_obs[1, o]
                out[c, j + o] = (px - traj_obs[2, o]) / traj_obs[5, o]
                out[c, j + n_traj + o] = (py - traj_obs[3, o]) / traj_obs[5, o]
                out[c, j + 2 * n_traj + o] = _wrap(yaw - traj_obs[4, o]) * _DEG / (traj_obs[6, o] * _DEG)
            j += 3 * n_traj
            for o in range(n_prior):
                out[c, j] = (X[c, prior_index[o]] - prior_mean[o]) / prior_sd[o]
                j += 1
            for j in range(n_res):
                if not math.isfinite(out[c, j]):
                    out[c, :] = penalty
                    break


_EVALUATORS: dict[str, object] = {}


def evaluator(tire_model, effects=(), impact_model=None):
    """The compiled :func:`_evaluate` for a tyre model, effect list and impact model (one per process)."""
    if impact_model is None:
        from workbench import registry

        impact_model = registry.load("impact_models", "ishikawa")
    effects, _ = kernel_plan(effects)  # registered effects share one kernel per tyre model
    k = kernels(tire_model, effects)
    impact = _plugin_copy(impact_model.kernel, impact_model.name)
    suffix = f"{k.suffix}__{impact.py_func.__qualname__}"
    found = _EVALUATORS.get(suffix)
    if found is None:
        from workbench.physics import lanes

        bind = {"_RUN": k.run, "_IMPACT": impact, "_RUN_LANES": k.run_lanes, "_LANES_OK": not effects,
                "_LANES": lanes.LANES, "_MIN_LANE_RUNS": lanes.MIN_RUNS, "_MAX_LANE_PARAMS": lanes.MAX_PARAMS}
        found = _EVALUATORS[suffix] = specialise({"evaluate": _evaluate}, bind,
                                                 suffix, k.cache and "uncached" not in suffix,
                                                 KERNEL_OPTIONS)["evaluate"]
    return found


def _i(a) -> np.ndarray:
    return kernel_array(a, np.int64)


def _f(a) -> np.ndarray:
    return kernel_array(a)


class CompiledResiduals:
    """A CaseProblem's residuals through :func:`_evaluate`: ``self(X)`` (N, P) -> (N, R)."""

    def __init__(self, problem, penalty: float):
        model, case = problem.model, problem.case
        c = model._cols
        import impact_models

        # a one-vehicle case has no impact: the default model's kernel is compiled in, never called
        bound = impact_models.bind(case, model.column) if case.impact else None
        self.kernel = evaluator(model.tire, [e for e, _ in model.effects], bound and bound.model)
        self.model = model
        varied = set(model.param_columns.tolist())
        if model.effects:
            on = _f(model.effect_on)
            if any(set(cols) & varied for _, cols in model.effects):
                eff_p = None  # packed per call
            else:
                eff_p = _f(model.effect_params(model.value_matrix(model.x0[None, :])))  # (2, Q), one row a vehicle
            eff_off = _i(model.packed_offsets)
            hooks, positions = kernel_plan([e for e, _ in model.effects])
            if positions is not None:  # the shared kernel of every registered effect: switch the others off
                on, eff_off = spread_switches(positions, len(hooks), on, eff_off)
        else:
            eff_p, on, eff_off = np.zeros((1, 1)), np.zeros((1, 1)), np.zeros(0, dtype=np.int64)
        traj = problem.traj
        if traj is not None:
            n_t = len(traj.t)
            traj_obs = _f(np.stack([np.broadcast_to(np.asarray(a, dtype=float), (n_t,)) for a in
                                    (traj.point_x, traj.point_y, traj.x, traj.y, traj.yaw, traj.sigma_xy,
                                     traj.sigma_yaw)]))
            traj_vehicle, traj_t = _i(problem.traj_index), _f(traj.t)
            traj_k = _i(problem.traj_k) if problem.time_offset_col is None else np.zeros(n_t, dtype=np.int64)
        else:
            traj_obs, traj_vehicle, traj_t, traj_k = np.zeros((7, 0)), np.zeros(0, np.int64), np.zeros(0), \
                np.zeros(0, np.int64)
        ids = case.vehicle_ids
        impact_cols = c["centre"] + [c["normal"]] if bound else [0, 0, 0]  # placeholders without impact
        self._fixed = (
            _f(model.base_si), _i(model.param_columns), _f(model.si),
            _i(c["speed"] + c["course"] + c["yaw_rate"] + impact_cols + c["mass"] + c["inertia"]), bound is not None,
            _i(bound.columns if bound else []), _f(bound.data if bound else []),
            len(impact_models.INFO) + (len(bound.model.extras) if bound else 0), _i(c["inputs"]),
            _f(model.cg), _f(model.yaw0), _f(model.veh), _f(model.fz), _f(model.tire_p), _f(model.tire_dp))
        self._eff = (eff_p, on, eff_off)
        self._rest = (float(case.dt), float(case.t_max), float(case.gravity),
                      _f(np.zeros(0) if problem.sample_times is None else problem.sample_times),
                      _i(problem.rest_index), _f(problem.rest_obs), _f(problem.rest_scale),
                      _i([ids.index(d.vehicle) for d in problem.dv]), _f([d.delta_v for d in problem.dv]),
                      _f([d.sigma for d in problem.dv]), traj_vehicle, traj_k, traj_t,
                      -1 if problem.time_offset_col is None else int(problem.time_offset_col), traj_obs,
                      _i(problem.prior_index), _f(problem.prior_mean), _f(problem.prior_sd),
                      bool(problem.physical_only), float(penalty))
        self.n_residuals = 3 * len(problem.rest_index) + len(problem.dv) + 3 * len(traj_t) + len(problem.prior_index)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = kernel_array(np.atleast_2d(X))
        out = np.empty((X.shape[0], self.n_residuals))
        eff_p, on, off = self._eff
        if eff_p is None:
            eff_p = _f(self.model.effect_params(self.model.value_matrix(X)))
        self.kernel(X, *self._fixed, eff_p, on, off, *self._rest, out)
        return out
