"""Estimating a case's parameters with any registered estimator (``workbench estimate``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from workbench import io, registry
from workbench.cases.case import Case, load_case
from workbench.cases.schema import SEED_LIMIT
from workbench.errors import InputError
from workbench.fit.objective import PENALTY_RESIDUAL, CaseProblem, penalised, wrap_angle


def rest_errors(case, sim, k: int = 0) -> dict[str, dict[str, float]]:
    """Per observed rest: distance (m) and yaw difference (deg, wrapped) of candidate ``k``'s simulated
    rest minus the observed one. A car still moving at t_max gets the distance to where it is then
    (an estimator benchmark charges the miss; ``validate`` leaves such a car out, naming it)."""
    out = {}
    for r in case.observations.rest:
        i = case.vehicle_ids.index(r.vehicle)
        x, y, yaw = sim.rest[k, i]
        out[r.vehicle] = {"distance_m": float(math.hypot(x - r.x, y - r.y)),
                          "yaw_deg": float(np.degrees(wrap_angle(yaw - r.yaw)))}
    return out


@dataclass
class Fit:
    """An estimate with everything reported about it."""

    problem: CaseProblem
    estimator: str
    seed: int
    result: object  # estimators.EstimateResult
    #: the estimator's own result where ``polish_fit`` ran a local least-squares polish after it
    pre_polish: object | None = None

    @property
    def x(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.problem.names, self.result.x)}

    def simulation(self, sample_times=None):
        if sample_times is None:
            return self.best_run
        return self.problem.model.simulate(self.result.x[None, :], sample_times)

    @cached_property
    def best_run(self):
        """The answer simulated (no sample times), once: the verdict, the rest errors and the warnings
        each simulated it again (session 36's review)."""
        return self.problem.model.simulate(np.asarray(self.result.x, dtype=float)[None, :])

    def rest_error(self) -> dict[str, dict[str, float]]:
        """Distance (m) and yaw difference (deg, wrapped) of simulated minus observed rest, per vehicle."""
        return rest_errors(self.problem.case, self.best_run)

    def verdict(self) -> tuple[bool, str]:
        """(success, message): the estimator's own, unless the answer cannot be trusted.

        A best candidate whose residuals are all the penalty (objective.py) was never simulated
        meaningfully (vehicles not approaching, non-finite numbers, an unphysical impact where
        only physical ones count): then every candidate tried was at least that bad. One whose car
        is still moving at t_max where its rest is observed matched a position it passes through.
        """
        why = self.unusable
        if why:
            return False, why
        from workbench.physics.checks import moving_where_rest_observed

        moving = moving_where_rest_observed(self.problem.case, self.best_run)   # (fun is finite: not unusable)
        if moving:   # the estimator's own test passed on a match that is no rest (checks.moving_where_rest_observed)
            return False, (f"{', '.join(moving)} still moving at t_max = {self.problem.case.t_max:g} s where the case "
                           "observes a rest position: the fit matches it with a car passing through it, not at "
                           f"rest (the estimator said: {self.result.message})")
        return bool(self.result.success), str(self.result.message)

    @cached_property
    def unusable(self) -> str | None:
        """Why the answer is no estimate at all (its objective not finite, or its best candidate
        penalised), or None. runs.csv's ``usable`` column; the tables count and skip such runs.
        Cached: the verdict and that column ask it of one result (one simulation, not two)."""
        r = self.result
        if not math.isfinite(r.fun):
            return f"the best objective is not finite ({r.fun!r}): no candidate could be evaluated"
        res = self.problem.residuals(np.asarray(r.x, dtype=float)[None, :])[0]
        if penalised(res):
            return ("the best candidate is penalised (objective = "
                    f"{res.size} x {PENALTY_RESIDUAL:g}^2): no candidate within the bounds gave a usable "
                    "simulation (vehicles not approaching at the impact centre, non-finite numbers, or an "
                    "unphysical impact); check [parameters] bounds and the impact geometry")
        return None

    def warnings(self) -> tuple[dict, list[str]]:
        """Step-size check and warnings about the answer: plausibility, rest, energy, and the fit
        itself (workbench.fit.adequacy: chi2 of a ``wls`` fit, parameters on a bound, rest
        positions missed by more than 5 sigma)."""
        from workbench.cases import addressing, plausibility
        from workbench.fit import adequacy
        from workbench.physics import checks

        case = self.problem.case
        x = np.asarray(self.result.x, dtype=float)
        sim = self.best_run
        step, step_warnings = checks.step_size_check(case, self.problem.model, x, sim, case.dt)
        fit = []
        scored = math.isfinite(self.result.fun) and self.unusable is None   # (a penalised answer: no chi2 to read)
        if self.problem.objective_name == "wls" and scored:
            bad = adequacy.inadequacy_warning(float(self.result.fun), self.problem.n_residuals, len(x))
            fit += [f"{bad}; the chi2 lies in: {adequacy.chi2_location(self.problem, x)}"] if bad else []
        fit += adequacy.start_warnings(self.problem.names, self.problem.model.x0, self.problem.model.bounds())
        if self.problem.n_residuals > len(x) and scored and (flat := adequacy.unidentified_warning(self.problem, x)):
            fit.append(flat)
        if self.problem.n_residuals <= len(x):   # (every estimator fitted 6 rest numbers to 1e-12, far from the truth)
            # (the paper objective reads the rest positions alone: no priors to count, session 33's probe)
            counted = " (priors counted)" if self.problem.objective_name == "wls" and case.priors else ""
            fit.append(f"{self.problem.n_residuals} observed numbers{counted} for {len(x)} unknowns: many "
                       "parameter vectors fit them exactly, and this answer is one of them; the seeds and "
                       "estimators of a study show how far apart they lie (tracked positions or delta-V add "
                       "information)")
        obs = case.observations
        unused = [what for what, there in (("tracked trajectory", obs is not None and obs.trajectory is not None),
                                           ("delta-v", obs is not None and bool(obs.delta_v)),
                                           ("priors", bool(case.priors)))
                  if there and self.problem.objective_name == "paper"]
        if unused:   # (a one-vehicle slide fitted 3 rest numbers for 5 unknowns, 15 tracked samples unread)
            fit.append(f"the paper objective uses the rest positions alone: the case's {' and '.join(unused)} "
                       f"{'is' if len(unused) == 1 else 'are'} not used (the wls objective uses them)")
        own = self.pre_polish or self.result   # the estimator's own search, before any polish
        lo, hi = self.problem.model.bounds().T
        start = np.clip(self.problem.model.x0, lo, hi)   # (the answer through the unit cube: equal to rounding)
        if own.nfev > 1 and len(own.history) <= 1 and np.all(np.abs(np.asarray(own.x, dtype=float) - start)
                                                              <= 1e-9 * (hi - lo)):
            # (session 35's probe: 150 evaluations, the start returned, nothing said)
            fit.append(f"none of the {own.nfev} candidates {self.estimator} tried beat its start (the values written in "
                       "the case): every other one was worse or penalised"
                       + ("; the polish went on from that start" if self.pre_polish is not None else
                          ", so the answer is the start; widen the search (--max-evals, another estimator) or check "
                          "the bounds"))
        fit += adequacy.bound_warnings(self.problem.names, x, self.problem.model.bounds(), case)
        if case.observations is not None and case.observations.rest:
            fit += adequacy.rest_miss_warnings(case, self.rest_error())
        return step, (plausibility.warnings(case, addressing.values_used(case, self.x))
                      + checks.outcome_warnings(case, sim, model=self.problem.model)
                      + step_warnings + fit)

    def parameter_error(self) -> dict[str, float]:
        truth = self.problem.case.truth
        return {n: v - truth[n] for n, v in self.x.items() if n in truth}

    def measured_error(self) -> dict[str, float]:
        case = self.problem.case
        values = {n: float(v[0]) for n, v in self.problem.model.values(self.result.x[None, :]).items()}
        out = {}
        for name, measured in case.measured.items():
            if name in self.x:
                out[name] = self.x[name] - measured
            elif name in values:
                from workbench.cases.addressing import si_factor

                out[name] = values[name] / si_factor(name) - measured
        return out


#: the largest evaluation budget of one estimator run: about an hour of one core at 0.3 ms per
#: evaluation (a budget of 10^12 ran a differential evolution without end)
MAX_EVALS = 10_000_000


def check_estimate_options(seed, max_evals) -> None:
    if not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT:
        # (the limit `run` has: an estimate at seed 10^30 could not be made again in a run, session 41's probe)
        raise InputError(f"must be a whole number from 0 to 2**63 - 1, not {seed!r}", key="--seed")
    if not isinstance(max_evals, int) or not 1 <= max_evals <= MAX_EVALS:
        raise InputError(f"must be a whole number from 1 to {MAX_EVALS:,} (about an hour of one core), "
                         f"not {max_evals!r}", key="--max-evals")


def fit_case(case: Case, tire: str = "gim", estimator: str = "box_complex", objective: str | None = None,
             seed: int = 0, max_evals: int = 3000, options: dict | None = None, physical_only: bool = False) -> Fit:
    """Estimate ``case``'s parameters; the problem is built (and checked) before anything runs."""
    check_estimate_options(seed, max_evals)
    est = registry.load("estimators", estimator)
    problem = CaseProblem(case, tire, objective, physical_only=physical_only)
    from estimators import minimize_checked

    result = minimize_checked(estimator, est, problem.bounded_problem(), max_evals, seed, **(options or {}))
    return Fit(problem, estimator, seed, result)


#: the local estimator that polishes a global estimator's result (``workbench estimate`` by default)
POLISHER = "scipy.least_squares"
#: its evaluation budget: a least-squares run from a good start converges in a few hundred
#: evaluations (one Jacobian is P + 1 of them); the budget is on top of the estimator's own
POLISH_EVALS = 1500


def polish_fit(fit: Fit, max_evals: int = POLISH_EVALS) -> Fit:
    """The fit's result polished by local least squares (``scipy.least_squares`` on the weighted
    residuals of the CaseProblem), started from the estimator's answer.

    A global estimator stops where its budget ends, usually near a minimum but not in it; least
    squares then walks into the valley's floor in a few Jacobians. The polish never makes the
    answer worse: where it finds no lower objective the estimator's point is kept. The returned
    Fit's ``result`` is the polished one (evaluations and wall time include both), ``pre_polish``
    the estimator's own.
    """
    from estimators import EstimateResult

    pre = fit.result
    bp = fit.problem.bounded_problem()
    bp.x0 = np.clip(np.asarray(pre.x, dtype=float), bp.lower, bp.upper)
    p = registry.load("estimators", POLISHER).minimize(bp, max_evals=max_evals, seed=fit.seed)
    better = math.isfinite(p.fun) and p.fun < pre.fun
    history = list(pre.history) + [(pre.nfev + n, f) for n, f in p.history if f < pre.fun]
    result = EstimateResult(
        x=np.asarray(p.x if better else pre.x, dtype=float), fun=float(p.fun if better else pre.fun),
        nfev=pre.nfev + p.nfev, success=pre.success, history=history, nit=pre.nit,
        wall_time_s=pre.wall_time_s + p.wall_time_s,
        message=f"{pre.message}; polished by {POLISHER}: "
                + (p.message if better else f"no lower objective found ({p.message}), the estimator's point kept"))
    return Fit(fit.problem, fit.estimator, fit.seed, result, pre_polish=pre)


def polish_json(fit: Fit) -> dict:
    """What result.json says about the polish: the objective before and after, the evaluations."""
    pre, post = fit.pre_polish, fit.result
    fin = (lambda v: float(v) if math.isfinite(v) else None)
    return {"estimator": POLISHER, "fun_before": fin(pre.fun), "fun_after": fin(post.fun),
            "nfev_before": int(pre.nfev), "nfev_polish": int(post.nfev - pre.nfev),
            "x_before": {n: float(v) for n, v in zip(fit.problem.names, pre.x)}}


def result_json(fit: Fit) -> dict:
    case = fit.problem.case
    r = fit.result
    success, message = fit.verdict()
    step, warnings = fit.warnings()
    out = {
        "case": case.name, "tire_model": fit.problem.model.tire.name, "impact_model": None if case.one_vehicle else case.impact.model,
        # the impact model's parameters as the run began, held ones included (an --impact-model run's are
        # the model's declared defaults, which the case file does not hold: session 33's probe)
        "impact_parameters": None if case.one_vehicle else {k: float(v) for k, v in case.impact.params.items()},
        "estimator": fit.estimator,
        "objective": fit.problem.objective_name, "seed": fit.seed, "provenance": io.provenance(case.sha256),
        "x": fit.x, "fun": float(r.fun) if math.isfinite(r.fun) else None, "nfev": int(r.nfev),
        "wall_time_s": float(r.wall_time_s), "success": success, "message": message,
        "rest_error": fit.rest_error() if case.observations.rest else {},
        "step_size_check": step, "warnings": warnings,
    }
    if fit.pre_polish is not None:
        out["polish"] = polish_json(fit)
    if case.truth:
        out["parameter_error"] = fit.parameter_error()
    if case.measured:
        out["measured_error"] = fit.measured_error()
    return out


def fit_figure(fit: Fit, title: str):
    from workbench.plots import legend, scale_diagram

    case = fit.problem.case
    from workbench.physics.simulation import n_steps_for

    times = case.dt * np.arange(n_steps_for(case.t_max, case.dt) + 1)   # every step of the run (its end: n_steps_for)
    sim = fit.simulation(times)
    paths, rest, timed = {}, {}, {}
    for i, v in enumerate(case.vehicles):
        keep = times <= (sim.t_rest[0, i] if sim.at_rest[0, i] else case.t_max) + 1e-9
        s = sim.samples[0, i, keep]
        paths[v.id] = (s[:, 0], s[:, 1])
        timed[v.id] = (times[keep], s[:, 0], s[:, 1], s[:, 2])
        rest[v.id] = tuple(sim.rest[0, i])
    observed = {r.vehicle: (r.x, r.y, r.yaw) for r in case.observations.rest}
    vals = fit.problem.model.values(fit.result.x[None, :])
    fig = scale_diagram(case, paths, rest, observed=observed, title=title, timed=timed,
                        impact_centre=None if case.one_vehicle else
                        (vals["impact.x"][0], vals["impact.y"][0], vals["impact.normal_deg"][0]))
    ax = fig.axes[0]
    tr = case.observations.trajectory
    if tr is not None:
        ax.plot(tr.x, tr.y, ".", color="0.3", ms=3, label="tracked points (observed)")
        legend(ax)
    return fig


def estimate(case_path: str, tire: str = "gim", estimator: str = "box_complex", objective: str | None = None,
             seed: int = 0, max_evals: int = 3000, out: str | None = None, impact_model: str | None = None,
             force: bool = False, data_root: str | None = None, polish: bool = True) -> Path:
    """``workbench estimate``; ``polish``: end with :func:`polish_fit` (not after least squares itself)."""
    import impact_models

    case = impact_models.use(load_case(case_path, data_root=data_root), impact_model)
    registry.load("tire_models", tire)
    registry.load("estimators", estimator)
    check_estimate_options(seed, max_evals)
    outs = io.output_set(Path(out) if out else Path("results") / case.name / "estimate",
                         ["result.json", "history.csv", "fit.png"], force=force, command="estimate")
    fit = fit_case(case, tire, estimator, objective, seed, max_evals)
    if polish and estimator != POLISHER:
        fit = polish_fit(fit)
    data = result_json(fit)
    hist = pd.DataFrame(fit.result.history, columns=["nfev", "fun"])
    how = f"{estimator} + {POLISHER} polish" if fit.pre_polish is not None else estimator
    fig = fit_figure(fit, f"{case.title or case.name}: fitted with {how}, {tire} tyre model "
                          f"({fit.problem.objective_name} objective {_fmt(data['fun'])})")
    with outs:
        outs.write_json("result.json", data)
        outs.write_csv("history.csv", hist)
        outs.save_figure("fit.png", fig)
    return outs.out_dir


def _fmt(v) -> str:
    return "not finite" if v is None else f"{v:.3g}"
