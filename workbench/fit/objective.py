"""The estimation problem of a case: residuals and objectives over candidate populations.

Two objectives (docs/interface.md):

``paper``
    the seed's eq. (30): sum over the vehicles of ((x - x_o)/x_n)^2 +
    ((y - y_o)/y_n)^2 + ((theta - theta_o)/theta_n)^2, rest positions only,
    with the case's ``ranges``.
``wls``
    chi-square: every residual over its stated sigma, over rest positions,
    delta-v and tracked trajectory points, plus the case's Gaussian priors.

Both are the squared sum of a residual vector, so least-squares estimators
and the diagnosis use :meth:`CaseProblem.residuals` directly. It is computed
in one compiled call per population (workbench.fit.residual_kernel);
:meth:`CaseProblem.residuals_from` is the readable numpy definition it is
tested against. A candidate
whose simulation cannot be trusted (vehicles not approaching at the impact
centre, non-finite numbers, or an unphysical impact where the problem is
restricted to physical ones) gets residuals of ``PENALTY_RESIDUAL`` each, a
large finite value: estimators never see NaN, and the run never dies.
"""

from __future__ import annotations

import numpy as np

from workbench.cases import addressing
from workbench.cases.case import Case
from workbench.errors import InputError
from workbench.physics.numba_cache import compiled_call
from workbench.fit.residual_kernel import CompiledResiduals
from workbench.physics.model import CaseModel

PENALTY_RESIDUAL = 1.0e3
OBJECTIVES = ("paper", "wls")


def penalised(residuals: np.ndarray) -> bool:
    """Whether a candidate's residual vector is the penalty's: every entry ``PENALTY_RESIDUAL``, so it
    was not simulated meaningfully (the reasons above). The one test of it (estimate, speed)."""
    r = np.asarray(residuals)
    return bool(r.size) and bool(np.all(r == PENALTY_RESIDUAL))


def default_objective(case: Case) -> str:
    """docs/interface.md: ``wls`` where the case has sigmas, delta-v, a trajectory or priors, else ``paper``."""
    obs = case.observations
    if case.priors or (obs is not None and (obs.has_sigmas or obs.delta_v or obs.trajectory is not None)):
        return "wls"
    return "paper"


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap radians to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


class CaseProblem:
    """A case's parameters and observations as a problem for any estimator.

    ``residuals(X)``: (N, P) in each parameter's own unit -> (N, R).
    ``objective(X)``: (N,) the squared sums.
    """

    def __init__(self, case: Case, tire_model: str = "gim", objective: str | None = None, *,
                 physical_only: bool = False, param_names: list[str] | None = None):
        obs = case.observations
        if obs is None or not (obs.rest or obs.delta_v or obs.trajectory is not None):
            raise InputError("the case has no observations to estimate from", file=str(case.path), key="observations")
        self.objective_name = objective or default_objective(case)
        if self.objective_name not in OBJECTIVES:
            raise InputError(f"unknown objective {self.objective_name!r} (known: {', '.join(OBJECTIVES)})",
                             key="--objective")
        self.model = CaseModel(case, tire_model, param_names)
        if not self.model.param_names:
            raise InputError("the case has no [parameters] to estimate", file=str(case.path), key="parameters")
        self.case = case
        self.physical_only = physical_only
        ids = case.vehicle_ids
        self.rest_index = np.array([ids.index(r.vehicle) for r in obs.rest], dtype=int)
        self.rest_obs = np.array([[r.x, r.y, r.yaw] for r in obs.rest]).reshape(-1, 3)
        if self.objective_name == "paper":
            if not obs.rest:
                raise InputError("the paper objective needs rest positions", file=str(case.path),
                                 key="observations.rest")
            scale = np.array([obs.range_x, obs.range_y, obs.range_yaw])
            self.rest_scale = np.broadcast_to(scale, self.rest_obs.shape)
        else:
            self.rest_scale = np.array([[r.sigma_xy, r.sigma_xy, r.sigma_yaw] for r in obs.rest]).reshape(-1, 3)
        use_all = self.objective_name == "wls"
        self.dv = obs.delta_v if use_all else ()
        self.traj = obs.trajectory if use_all else None
        self.priors = case.priors if use_all else {}
        names = self.model.param_names
        self.prior_index = np.array([names.index(n) for n in self.priors if n in names], dtype=int)
        self.prior_mean = np.array([self.priors[names[j]][0] for j in self.prior_index])
        self.prior_sd = np.array([self.priors[names[j]][1] for j in self.prior_index])
        self.time_offset_col = names.index(addressing.TIME_OFFSET) if addressing.TIME_OFFSET in names else None
        if self.traj is not None:
            self.traj_index = np.array([ids.index(v) for v in self.traj.vehicle], dtype=int)
            if self.time_offset_col is None:
                # the kernel samples at ascending times; rows may come vehicle by vehicle
                self.sample_times, self.traj_k = np.unique(np.asarray(self.traj.t, dtype=float),
                                                           return_inverse=True)
            else:  # candidate-dependent times: sample every step, interpolate per candidate
                lo, hi = self.model.bounds()[self.time_offset_col]
                t_end = min(case.t_max, float(np.max(self.traj.t)) + max(hi, 0.0))
                self.sample_times = case.dt * np.arange(int(np.ceil(t_end / case.dt)) + 2)
        else:
            self.sample_times = None
        self._compiled = CompiledResiduals(self, PENALTY_RESIDUAL)
        self.n_residuals = self.residuals(self.model.x0[None, :]).shape[1]
        if case.impact is not None and case.impact.model != "ishikawa":
            # the fits' compiled kernel takes an impact model's states on trust: checked once here, at the start,
            # by the laws every impact keeps (CaseModel.impact: a broken plugin fitted to the end before)
            compiled_call(lambda: self.model.impact(self.model.value_matrix(self.model.x0[None, :])),
                          self.model.plugin_fault)

    @property
    def names(self) -> list[str]:
        return self.model.param_names

    def simulate(self, X: np.ndarray):
        return self.model.simulate(np.atleast_2d(X), self.sample_times)

    def _trajectory_residuals(self, X: np.ndarray, result) -> np.ndarray:
        tr = self.traj
        s = result.samples  # (N, 2, K, 6)
        n = s.shape[0]
        if self.time_offset_col is None:
            st = s[:, self.traj_index, self.traj_k, :]                # (N, T, 6)
        else:
            t = tr.t[None, :] + X[:, [self.time_offset_col]]          # (N, T)
            pos = np.clip(t / self.case.dt, 0.0, s.shape[2] - 1.000001)
            k0 = np.floor(pos).astype(int)
            a = (pos - k0)[..., None]
            vi = np.broadcast_to(self.traj_index, k0.shape)
            ni = np.arange(n)[:, None]
            st = (1 - a) * s[ni, vi, k0, :] + a * s[ni, vi, k0 + 1, :]
        yaw = st[..., 2]
        c, sn = np.cos(yaw), np.sin(yaw)
        px = st[..., 0] + c * tr.point_x - sn * tr.point_y
        py = st[..., 1] + sn * tr.point_x + c * tr.point_y
        return np.concatenate([(px - tr.x) / tr.sigma_xy, (py - tr.y) / tr.sigma_xy,
                               np.degrees(wrap_angle(yaw - tr.yaw)) / np.degrees(tr.sigma_yaw)], axis=1)

    def residuals_from(self, X: np.ndarray, result) -> np.ndarray:
        """Residuals (N, R) of candidates X given their simulation result."""
        X = np.atleast_2d(X)
        n = X.shape[0]
        parts = []
        rest = result.rest[:, self.rest_index, :]                     # (N, n_rest, 3)
        d = rest - self.rest_obs
        d[..., 2] = wrap_angle(d[..., 2])
        parts.append((d / self.rest_scale).reshape(n, -1))
        if self.dv:
            ids = self.case.vehicle_ids
            post = result.post_impact
            vals = self.model.value_matrix(X)
            col = self.model.column
            cols = []
            for dv in self.dv:
                i = ids.index(dv.vehicle)
                speed, course = vals[:, col[f"{dv.vehicle}.speed_kmh"]], vals[:, col[f"{dv.vehicle}.course_deg"]]
                v0 = np.stack([speed * np.cos(course), speed * np.sin(course)], -1)
                change = np.hypot(*(post[:, i, 3:5] - v0).T)
                cols.append((change - dv.delta_v) / dv.sigma)
            parts.append(np.stack(cols, -1))
        if self.traj is not None:
            parts.append(self._trajectory_residuals(X, result))
        if len(self.prior_index):
            parts.append((X[:, self.prior_index] - self.prior_mean) / self.prior_sd)
        r = np.concatenate(parts, axis=1)
        bad = ~np.isfinite(r).all(axis=1)
        if result.impact is not None:  # a one-vehicle case has no impact to judge
            bad |= result.impact.g_n >= 0
            if self.physical_only:
                bad |= ~result.impact.physical
        r[bad] = PENALTY_RESIDUAL
        return r

    def residuals(self, X: np.ndarray) -> np.ndarray:
        """Residuals (N, R) of candidates X (N, P), in one compiled call (the hot path)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.ndim != 2 or X.shape[1] != len(self.names):   # the kernel reads rows of this width (and a
            raise ValueError(f"candidates of shape {X.shape}: expected (N, {len(self.names)})")   # wider one crashed)
        # raised inside a plugin's compiled code: named (CaseModel.plugin_fault); numba's cache: told apart
        return compiled_call(lambda: self._compiled(X), self.model.plugin_fault)

    def residuals_reference(self, X: np.ndarray) -> np.ndarray:
        """The same as :meth:`residuals` through the readable numpy path (CaseModel.simulate, residuals_from)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return self.residuals_from(X, self.simulate(X))

    def log_sigma_sum(self) -> float:
        """Sum of ln(sigma) over every residual, each sigma in the unit its residual divides by (rest
        x, y in m and yaw in rad, delta-V in m/s, tracked x, y in m and yaw in deg, a prior's sd in its
        name's unit). -2 ln L = chi2 + 2 * this + const for Gaussian errors: the term that makes
        chi-squares of the same residuals under different sigmas comparable (discrete alternatives
        that differ in their sigmas, workbench.fit.alternatives)."""
        total = float(np.sum(np.log(self.rest_scale)))
        total += float(sum(np.log(dv.sigma) for dv in self.dv))
        if self.traj is not None:
            total += float(2 * np.sum(np.log(self.traj.sigma_xy)) + np.sum(np.log(np.degrees(self.traj.sigma_yaw))))
        return total + float(np.sum(np.log(self.prior_sd)))

    def objective(self, X: np.ndarray) -> np.ndarray:
        r = self.residuals(X)
        return np.einsum("ij,ij->i", r, r)

    def bounded_problem(self):
        """The problem in the estimators' terms (estimators.BoundedProblem)."""
        from estimators import BoundedProblem

        b = self.model.bounds()
        return BoundedProblem(names=list(self.names), lower=b[:, 0], upper=b[:, 1], objective=self.objective,
                              x0=self.model.x0, residuals=self.residuals)
