"""Fitting one model to a case's observations, for the diagnosis (``workbench diagnose``).

Owns: a model's fit (:class:`ModelFit`, with chi2, dof and BIC), adding an effect to a case
(:func:`with_effect`), the raced least-squares runs (:func:`least_squares`), the finite-difference
Jacobian and the parameter uncertainties from it, the base fit (step 1 of the diagnosis,
:func:`fit_base`), and the residual in metres and degrees with its summary (the ``before`` and
``after`` keys of diagnosis.json, docs/interface.md). The method is described in
workbench/loop/diagnosis.py and docs/diagnosis.md.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from workbench import registry
from workbench.cases.case import Case, EffectDecl
from workbench.fit.objective import CaseProblem, wrap_angle
from workbench.loop.evidence import CHI2_LEVEL, chi2_critical, noise_test  # noqa: F401 - CHI2_LEVEL re-exported

#: finite-difference step as a fraction of each parameter's range: Jacobians for
#: the projection and the uncertainties (central)
JAC_REL_STEP = 1e-3
#: a race of least-squares runs gives each start this many Jacobians' worth of
#: evaluations, then the best RACE_KEEP go on
RACE_ITERATIONS = 10
RACE_KEEP = 2
#: seeded random starting points of the base fit's least squares, beside the estimator's best point
BASE_RANDOM_STARTS = 8
#: evaluation budget of each least-squares run (per start)
LS_MAX_EVALS = 2500


@dataclass
class AddedEffect:
    """An effect the diagnosis put into a model: its declaration and its free parameter names."""

    effect: object
    decl: EffectDecl
    free: list[str]            # parameter names "<id>.<name>" of the free parameters

    @property
    def name(self) -> str:
        return self.effect.name


@dataclass
class ModelFit:
    """A least-squares fit of one model (the case's, plus added effects) to the observations."""

    case: Case
    problem: CaseProblem
    x: np.ndarray
    r: np.ndarray
    nfev: int
    added: list[AddedEffect] = field(default_factory=list)

    @property
    def chi2(self) -> float:
        return float(self.r @ self.r)

    @property
    def n(self) -> int:
        return int(self.r.size)

    @property
    def k(self) -> int:
        return int(self.x.size)

    @property
    def dof(self) -> int:
        return self.n - self.k

    @property
    def bic(self) -> float:
        return self.chi2 + self.k * math.log(self.n)

    @property
    def names(self) -> list[str]:
        return self.problem.names

    @property
    def label(self) -> str:
        return " + ".join(["base model"] + [a.name for a in self.added])

    def values(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, self.x)}


def unique_effect_id(case: Case, name: str) -> str:
    taken = {e.id for e in case.effects} | set(case.vehicle_ids) | {"impact", "trajectory"}
    eid, k = name, 2
    while eid in taken:
        eid, k = f"{name}_{k}", k + 1
    return eid


def with_effect(case: Case, effect, fixed: dict | None = None,
                vehicle: str | None = None) -> tuple[Case, AddedEffect]:
    """``case`` with ``effect`` declared (its ``fit_fixed`` parameters at ``fixed`` or their
    defaults) on ``vehicle`` (None: every vehicle) and its other parameters added under
    [parameters] with their ParamSpec bounds."""
    eid = unique_effect_id(case, effect.name if vehicle is None else f"{effect.name}_{vehicle}")
    params = {p.name: float(p.default) for p in effect.params}
    params.update({k: float(v) for k, v in (fixed or {}).items()})
    decl = EffectDecl(name=effect.name, id=eid, params=params, vehicle=vehicle)
    free = [p for p in effect.params if p.name not in effect.fit_fixed]
    bounds = dict(case.parameters)
    for p in free:
        bounds[f"{eid}.{p.name}"] = (float(p.bounds[0]), float(p.bounds[1]))
    new = dataclasses.replace(case, effects=in_registry_order(case.effects, decl), parameters=bounds)
    return new, AddedEffect(effect, decl, [f"{eid}.{p.name}" for p in free])


def in_registry_order(effects, decl: EffectDecl) -> tuple:
    """The declarations ``effects`` with ``decl`` added: where they are registered effects in
    registry order, each once, at its place in that order, else at the end.

    Why: registered effects in registry order run in the one kernel per tyre model that holds
    every registered effect (simulation.kernel_plan); any other list compiles a kernel of its
    own (23.7 and 25.5 s of CPU measured, benchmarks/bench_added_effect_kernel.py). A diagnosis
    adds a candidate to the effects selected before it; appended, 5 of the 7 candidates after a
    road grade came out of registry order: in a fresh installation
    (or after an upgrade, which changes the kernels' fingerprints) a diagnosis that selected one
    effect compiled a kernel for each. The order of the library's hooks changes the motion only by
    rounding, except a load transfer with a road grade, whose normal loads differ by the
    transfer times 1 - cos(grade angle) (tests/test_effects.py); a case's own declarations keep
    the order they are written in. The parameter vector is ordered by ``[parameters]``, not by
    the declarations, so the added effect's parameters stay the last ones."""
    order = registry.names("effects")
    pos = [order.index(e.name) if e.name in order else -1 for e in effects]
    k = order.index(decl.name) if decl.name in order else -1
    if k < 0 or any(p < 0 for p in pos) or any(b <= a for a, b in zip(pos, pos[1:])) or k in pos:
        return tuple(effects) + (decl,)
    i = sum(p < k for p in pos)
    return tuple(effects[:i]) + (decl,) + tuple(effects[i:])


def effect_start(effect, added: AddedEffect, start: dict) -> np.ndarray:
    """Values of the free parameters at a start (its given values, the rest at their defaults)."""
    specs = {p.name: p for p in effect.params}
    return np.array([float(start.get(n.split(".", 1)[1], specs[n.split(".", 1)[1]].default)) for n in added.free])



def least_squares(problem: CaseProblem, starts: list[np.ndarray], seed: int = 0,
                  max_evals: int = LS_MAX_EVALS, keep: int = RACE_KEEP) -> tuple[np.ndarray, np.ndarray, int]:
    """Best of ``scipy.least_squares`` runs from ``starts``: (x, residuals, evaluations used).

    More than ``keep`` starts are raced: each gets :data:`RACE_ITERATIONS` Jacobians' worth of
    evaluations, and the best ``keep`` of them go on with the full budget from where they got to.
    """
    from estimators import BoundedProblem

    est = registry.load("estimators", "scipy.least_squares")
    b = problem.model.bounds()

    def run(x0, budget):
        bp = BoundedProblem(names=list(problem.names), lower=b[:, 0], upper=b[:, 1], objective=problem.objective,
                            x0=np.asarray(x0, dtype=float), residuals=problem.residuals)
        return est.minimize(bp, max_evals=budget, seed=seed)

    nfev = 0
    if len(starts) > keep:
        short = RACE_ITERATIONS * (len(b) + 2)
        raced = []
        for x0 in starts:
            res = run(x0, short)
            nfev += res.nfev
            raced.append(res)
        raced.sort(key=lambda res: res.fun)
        starts = [res.x for res in raced[:keep]]
    best = None
    for x0 in starts:
        res = run(x0, max_evals)
        nfev += res.nfev
        if best is None or res.fun < best.fun:
            best = res
    x = np.asarray(best.x, dtype=float)
    return x, problem.residuals(x[None, :])[0], nfev


def jacobian(problem: CaseProblem, x: np.ndarray, rel_step: float = JAC_REL_STEP) -> np.ndarray:
    """d(residuals)/d(x) in each parameter's own unit, (R, P): central differences in one batch,
    one-sided at a bound."""
    b = problem.model.bounds()
    h = rel_step * (b[:, 1] - b[:, 0])
    up, down = np.minimum(x + h, b[:, 1]), np.maximum(x - h, b[:, 0])
    p = len(x)
    X = np.repeat(x[None, :], 2 * p, axis=0)
    X[np.arange(p), np.arange(p)] = up
    X[p + np.arange(p), np.arange(p)] = down
    R = problem.residuals(X)
    return ((R[:p] - R[p:]) / (up - down)[:, None]).T


def parameter_sd(jac: np.ndarray) -> np.ndarray:
    """sqrt(diag((J^T J)^-1)) in each parameter's unit; inf where J^T J is singular in that direction."""
    jtj = jac.T @ jac
    scale = np.sqrt(np.maximum(np.diag(jtj), 1e-300))
    m = jtj / np.outer(scale, scale)
    w, v = np.linalg.eigh(m)
    keep = w > 1e-12 * max(w.max(), 1e-300)
    inv = (v[:, keep] / w[keep]) @ v[:, keep].T
    var = np.diag(inv) / scale ** 2
    sd = np.sqrt(np.maximum(var, 0.0))
    # a direction dropped as singular leaves its parameters undetermined
    null = v[:, ~keep]
    if null.size:
        sd[np.abs(null).max(axis=1) > 1e-3] = np.inf
    return sd


def time_ordered(case: Case) -> Case:
    """The case with its trajectory rows in time order, rows at one time in the case's vehicle order.

    CaseProblem samples the simulation at the rows' times in row order, and the
    kernel's sampler needs them non-decreasing: a file listed vehicle by vehicle
    (all of A, then all of B) would otherwise compare B's rows with the state at
    the wrong times. Reordering rows changes nothing else (each row keeps its
    vehicle, time, sigma and tracked point).
    """
    obs = case.observations
    tr = None if obs is None else obs.trajectory
    if tr is None:
        return case
    # rows at one time in the case's vehicle order too: a file listed B before A kept B's row first at
    # each time, and the diagnosis's numbers moved in their sixth digit (session 31's probe)
    rank = {v: i for i, v in enumerate(case.vehicle_ids)}
    order = np.lexsort((np.array([rank.get(v, len(rank)) for v in tr.vehicle]), tr.t))
    if np.array_equal(order, np.arange(len(order))):
        return case
    fields = {f: getattr(tr, f)[order] for f in ("vehicle", "t", "x", "y", "yaw", "sigma_xy", "sigma_yaw",
                                                 "point_x", "point_y")}
    return dataclasses.replace(case, observations=dataclasses.replace(obs, trajectory=dataclasses.replace(tr, **fields)))


def random_starts(b: np.ndarray, seed: int, n: int = BASE_RANDOM_STARTS) -> list[np.ndarray]:
    """``n`` seeded random points, uniform within the bounds ``b`` (P, 2)."""
    rng = np.random.default_rng([seed, 1301])
    return list(b[:, 0] + rng.random((n, len(b))) * (b[:, 1] - b[:, 0]))


def fit_base(case: Case, tire: str, estimator: str, seed: int, max_evals: int) -> tuple[ModelFit, dict]:
    """Step 1: the case's own model fitted to every observation (wls)."""
    problem = CaseProblem(case, tire, "wls")
    info = {"estimator": estimator, "max_evals": max_evals}
    est = registry.load("estimators", estimator)
    t0 = time.perf_counter()
    from estimators import minimize_checked

    res = minimize_checked(estimator, est, problem.bounded_problem(), max_evals, seed)
    info.update(estimator_fun=float(res.fun), estimator_nfev=int(res.nfev), estimator_message=str(res.message))
    # least squares from the estimator's best point, the written values and a few seeded random
    # points (raced): one local search from one point was not reliable enough on spinning cars
    starts = [np.asarray(res.x, dtype=float), problem.model.x0] + random_starts(problem.model.bounds(), seed)
    x, r, nfev = least_squares(problem, starts, seed)
    info.update(polish_nfev=nfev, wall_time_s=time.perf_counter() - t0)
    return ModelFit(case, problem, x, r, int(res.nfev) + nfev), info


# --------------------------------------------------------------------------- residual analysis

def residual_parts(problem: CaseProblem, r: np.ndarray) -> dict:
    """Split a wls residual vector into its observations, back in metres and degrees.

    rest: (n_rest, 3) dx, dy (m), dyaw (deg); traj: dx, dy (m), dyaw (deg) per tracked point (T,).
    """
    obs = problem.case.observations
    n_rest = len(obs.rest)
    out = {}
    k = 3 * n_rest
    rest = r[:k].reshape(n_rest, 3) * problem.rest_scale
    rest[:, 2] = np.degrees(rest[:, 2])
    out["rest"] = rest
    k += len(problem.dv)
    tr = problem.traj
    if tr is not None:
        t = len(tr.t)
        out["traj_dx"] = r[k:k + t] * tr.sigma_xy
        out["traj_dy"] = r[k + t:k + 2 * t] * tr.sigma_xy
        out["traj_dyaw"] = r[k + 2 * t:k + 3 * t] * np.degrees(tr.sigma_yaw)
    return out


def fit_summary(fit: ModelFit) -> dict:
    """The contract's ``before``/``after`` keys and more (docs/interface.md).

    ``consistent_with_noise`` is the correlation-corrected test (:func:`noise_test`); the plain
    chi-square test (every residual independent) is ``p_value`` and ``chi2_critical``.
    """
    problem = fit.problem
    parts = residual_parts(problem, fit.r)
    obs = problem.case.observations
    d2 = [parts["rest"][:, 0] ** 2 + parts["rest"][:, 1] ** 2]
    s2 = [2 * np.array([ro.sigma_xy for ro in obs.rest]) ** 2]
    if problem.traj is not None:
        d2.append(parts["traj_dx"] ** 2 + parts["traj_dy"] ** 2)
        s2.append(2 * problem.traj.sigma_xy ** 2)
    d2, s2 = np.concatenate(d2), np.concatenate(s2)
    dof = fit.dof
    crit = chi2_critical(dof)
    test = noise_test(fit)
    return {
        "fun": fit.chi2,
        "rms_position_m": float(np.sqrt(d2.mean())) if d2.size else None,
        "rest_distance_m": {ro.vehicle: float(math.hypot(*parts["rest"][i, :2])) for i, ro in enumerate(obs.rest)},
        "chi2_per_dof": fit.chi2 / dof if dof > 0 else None,
        "chi2": fit.chi2,
        "dof": dof,
        "n_residuals": fit.n,
        "n_parameters": fit.k,
        "bic": fit.bic,
        "p_value": float(stats.chi2.sf(fit.chi2, dof)) if dof > 0 else None,
        "chi2_critical": crit,
        "consistent_with_noise": test["consistent"],
        "noise_test": {k: v for k, v in test.items() if k != "consistent"},
        "noise_rms_position_m": float(np.sqrt(s2.mean())) if s2.size else None,
        "model": fit.label,
        # the fit's own (after an adopted tyre-model change not the one the diagnosis was asked for:
        # after.x read with diagnosis.json's tire_model gave chi2 143,822 for 112.8, session 32's probe)
        "tire_model": fit.problem.model.tire.name,
        "x": reported_values(fit),
    }


def reported_values(fit: ModelFit) -> dict[str, float]:
    """The fit's values, its added effects' parameters in the form ``selected`` reports them
    (:func:`canonical_params`: a grade rising, directions wrapped), the same model. Why: after.x and the
    report's parameter table gave -5.6 % towards -42 deg where the kept effect said 5.6 % towards 138
    (session 40's probe)."""
    x = fit.values()
    for added in fit.added:
        shown = effect_params(fit, added)
        for n in added.free:
            x[n] = shown[n.split(".", 1)[1]]
    return x


def lag1_autocorrelation(v: np.ndarray) -> float | None:
    """Lag-1 autocorrelation of a residual series (descriptive only: whiteness tests raise false
    alarms after non-smooth stops, docs/physics.md, so no decision rests on it)."""
    v = np.asarray(v, dtype=float)
    if v.size < 4 or not np.any(v - v.mean()):
        return None
    v = v - v.mean()
    return float((v[1:] @ v[:-1]) / (v @ v))


def residual_structure(fit: ModelFit) -> dict:
    """Per vehicle: RMS of the tracked-point residual in x and y and its lag-1 autocorrelation."""
    tr = fit.problem.traj
    if tr is None:
        return {}
    parts = residual_parts(fit.problem, fit.r)
    out = {}
    for vid in fit.case.vehicle_ids:
        m = tr.vehicle == vid
        if not m.any():
            continue
        dx, dy = parts["traj_dx"][m], parts["traj_dy"][m]
        out[vid] = {"n_points": int(m.sum()), "rms_x_m": float(np.sqrt(np.mean(dx ** 2))),
                    "rms_y_m": float(np.sqrt(np.mean(dy ** 2))),
                    "max_m": float(np.max(np.hypot(dx, dy))),
                    "lag1_autocorr_x": lag1_autocorrelation(dx), "lag1_autocorr_y": lag1_autocorrelation(dy)}
    return out


def canonical_params(effect, values: dict[str, float]) -> dict[str, float]:
    """Report an effect's parameters in one form: a grade that falls (negative percent) towards d
    rises towards d + 180; directions wrapped to (-180, 180]."""
    v = dict(values)
    if effect.name == "road_grade" and v.get("grade_percent", 0.0) < 0:
        v["grade_percent"] = -v["grade_percent"]
        v["direction_deg"] = v.get("direction_deg", 0.0) + 180.0
    for k in list(v):
        if k.endswith("_deg") and ("direction" in k or "normal" in k):
            v[k] = float(math.degrees(wrap_angle(math.radians(v[k]))))
    return v


def effect_params(fit: ModelFit, added: AddedEffect) -> dict[str, float]:
    """All of an added effect's parameters at a fit (free ones fitted, fixed ones at their values)."""
    vals = fit.values()
    out = dict(added.decl.params)
    for n in added.free:
        out[n.split(".", 1)[1]] = vals[n]
    return canonical_params(added.effect, out)

