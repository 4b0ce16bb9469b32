"""SciPy estimators: global optimisers, bounded ``minimize`` methods, least squares.

Registered names (docs/interface.md): ``scipy.differential_evolution``,
``scipy.dual_annealing``, ``scipy.direct``, ``scipy.nelder_mead``,
``scipy.powell``, ``scipy.l_bfgs_b``, ``scipy.cobyqa``, ``scipy.least_squares``.
Each is an instance of :class:`ScipyEstimator`: one configured SciPy function,
its options declared once as :class:`~workbench.params.ParamSpec`. SciPy is
imported only when an estimator runs.

How every estimator sees a problem (also used by ``nlopt_estimators``):

- The search runs in the unit cube ``u in [0, 1]^P``, mapped to the problem's
  units by ``x = lower + u * (upper - lower)``: tolerances and step sizes are
  fractions of each parameter's range, the same for a speed in m/s and an angle
  in degrees, and a parameter whose optimum is 0 has no relative-tolerance trap.
- Every evaluation goes through the problem's :class:`~estimators.Budget`
  (:class:`Evaluator`). A batch larger than what is left is evaluated up to the
  budget, then :class:`~estimators.BudgetExhausted` is raised and caught by
  :func:`run_on_budget`: a run that runs out spends exactly ``max_evals`` and
  returns the best point the Budget recorded, whatever the back-end's own count
  says (``least_squares``' ``nfev`` leaves out the Jacobian's evaluations; NLopt's
  and DIRECT's limits can overshoot).
- A non-finite objective (the Budget maps NaN to inf) reaches the back-end as
  :data:`PENALTY`, a large finite number: back-ends treat NaN and inf
  differently, some crash on them. Non-finite residual elements become
  :data:`RESIDUAL_PENALTY`, whose square is ``PENALTY``. The recorded best
  value is the problem's own, never the penalty.
- Gradients and Jacobians are forward differences computed in ONE batch call
  (n points), stepping backwards at an upper bound, so finite-difference points
  never leave the bounds and a vectorised simulation runs them together.
- SciPy's COBYLA is not offered: it evaluates points outside the bounds
  (docs/physics.md).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Callable

import numpy as np

from workbench.errors import InputError
from workbench.params import ParamSpec

from . import BoundedProblem, BudgetExhausted, EstimateResult
from ._common import Evaluator, Options, count, flag, fraction, resolve_options, run_on_budget

#: machine epsilon: least_squares needs one of its tolerances above it
EPS = float(np.finfo(float).eps)

# --------------------------------------------------------------------------- the estimators

@dataclass(frozen=True)
class ScipyEstimator:
    """One configured SciPy optimiser behind the estimator contract (estimators/__init__.py).

    ``run(ev, options, seed, max_evals) -> (success, message, nit)`` calls SciPy on
    the Evaluator ``ev`` (unit cube); ``needs_residuals`` refuses problems without
    residual vectors.
    """

    name: str
    description: str
    options: tuple[ParamSpec, ...]
    run: Callable = None
    needs_residuals: bool = False
    #: a rule between its options, each inside its range, that SciPy would refuse once the run has begun:
    #: rule(options) -> (option, message) or None
    rule: Callable | None = None

    def check_options(self, options: dict, dim: int | None = None) -> dict:
        """The options resolved over their defaults (the contract's check, made by `workbench run`
        before any run); a dithered mutation whose lower end is above its upper end is refused
        (SciPy sorted the pair without a word: session 33's probe), and so is what the estimator's
        ``rule`` refuses (session 41's probe: SciPy raised it mid-run, an "estimator fault" row)."""
        o = resolve_options(self.name, self.options, options)
        if "mutation_min" in o and o["mutation_min"] > o["mutation_max"]:
            raise InputError(f"{o['mutation_min']:g} is above mutation_max = {o['mutation_max']:g}: the dithered "
                             "mutation factor is drawn from [mutation_min, mutation_max]",
                             key=f"{self.name}.mutation_min")
        broken = self.rule(o) if self.rule is not None else None
        if broken:
            raise InputError(broken[1], key=f"{self.name}.{broken[0]}")
        return o

    def minimize(self, problem: BoundedProblem, max_evals: int = 3000, seed: int = 0, **options) -> EstimateResult:
        o = Options(self.check_options(options, problem.dim))
        if self.needs_residuals and problem.residuals is None:
            raise InputError(f"estimator {self.name!r} fits residual vectors, and this problem has none "
                             "(its objective is a scalar only); choose an objective with residuals "
                             "or another estimator", key="estimator")
        return run_on_budget(problem, max_evals, lambda ev: self.run(ev, o, int(seed), int(max_evals)),
                             what=self.name, backend="scipy.optimize")


def _unit_bounds(dim: int):
    from scipy.optimize import Bounds

    return Bounds(np.zeros(dim), np.ones(dim))


def _seeded(func: Callable, seed: int) -> dict:
    """The seed keyword: ``rng=`` from SciPy 1.15 on (``seed=`` is the legacy name)."""
    return {"rng": seed} if "rng" in inspect.signature(func).parameters else {"seed": seed}


def _status(res) -> tuple[bool, str, int | None]:
    return bool(res.success), str(res.message), getattr(res, "nit", None)


def _lbfgsb(ev: Evaluator, u0: np.ndarray, *, fd_step: float, ftol: float, gtol: float, maxcor: int,
            max_evals: int):
    """L-BFGS-B on the unit cube, gradients by one batched forward difference per point."""
    from scipy.optimize import minimize

    return minimize(ev.value_and_gradient, u0, args=(fd_step,), jac=True, method="L-BFGS-B",
                    bounds=_unit_bounds(ev.dim),
                    options={"maxfun": max_evals, "maxiter": max_evals, "ftol": ftol, "gtol": gtol,
                             "maxcor": maxcor})


FD_STEP = fraction("fd_step", 1e-6, (1e-10, 0.1),
                   "forward-difference step for gradients, as a fraction of each parameter's range")
LBFGSB_FTOL = ParamSpec("ftol", "-", 2.220446e-09, (0.0, 1.0),
                        "stop when the relative reduction of f in a step is below this (SciPy's default)")
LBFGSB_GTOL = ParamSpec("gtol", "objective per range", 1e-5, (0.0, 1.0e6),
                        "stop when every component of the projected gradient (unit cube) is below this")


def _run_de(ev: Evaluator, o: Options, seed: int, max_evals: int):
    from scipy.optimize import differential_evolution

    def population(UT):  # vectorized DE hands the population as (P, S) and wants (S,)
        return ev.values(np.asarray(UT, dtype=float).T)

    res = differential_evolution(
        population, _unit_bounds(ev.dim), strategy="best1bin", maxiter=max_evals,
        popsize=int(o.popsize), tol=o.tol, atol=0.0, mutation=(o.mutation_min, o.mutation_max),
        recombination=o.recombination, init="latinhypercube", x0=ev.u0,
        polish=False,  # polished below with the batched-gradient L-BFGS-B, on the same budget
        updating="deferred", vectorized=True, workers=1, **_seeded(differential_evolution, seed))
    success, message, nit = _status(res)
    if o.polish:
        try:
            pol = _lbfgsb(ev, res.x, fd_step=o.fd_step, ftol=LBFGSB_FTOL.default, gtol=LBFGSB_GTOL.default,
                          maxcor=10, max_evals=max_evals)
        except BudgetExhausted:  # DE's own stop is worth reporting: say both
            return False, f"{message}; L-BFGS-B polish stopped by the evaluation budget of {max_evals}", nit
        message += f"; polished with L-BFGS-B: {pol.message}"
    return success, message, nit


DIFFERENTIAL_EVOLUTION = ScipyEstimator(
    name="scipy.differential_evolution",
    description="SciPy differential evolution (best1bin, Latin hypercube start, dithered mutation): "
                "the whole population evaluated in one batch per generation, then an L-BFGS-B polish",
    options=(
        count("popsize", 5, (1, 1000),
              "population = popsize x number of unknowns; SciPy's 15 leaves 20 generations for 10 "
              "unknowns in 3000 evaluations, 5 leaves 60 and does better there (docs/estimators.md)"),
        ParamSpec("mutation_min", "-", 0.5, (0.0, 1.99), "lower end of the dithered mutation factor F"),
        ParamSpec("mutation_max", "-", 1.0, (0.0, 1.99), "upper end of the dithered mutation factor F"),
        ParamSpec("recombination", "-", 0.7, (0.0, 1.0), "crossover probability CR"),
        ParamSpec("tol", "-", 0.01, (0.0, 1.0),
                  "converged when std(population f) <= tol x abs(mean(population f))"),
        flag("polish", True, "polish the best member with L-BFGS-B on the remaining budget"),
        FD_STEP,
    ),
    run=_run_de,
)


def _run_dual_annealing(ev: Evaluator, o: Options, seed: int, max_evals: int):
    from scipy.optimize import dual_annealing

    # Given minimizer_kwargs, SciPy drops its own bounds for the local search: pass them.
    local = {"method": "L-BFGS-B", "bounds": [(0.0, 1.0)] * ev.dim,
             "jac": lambda u: ev.gradient(u, o.fd_step),
             "options": {"maxiter": min(max(6 * ev.dim, 100), 1000)}}
    res = dual_annealing(
        ev.value, _unit_bounds(ev.dim), maxiter=max_evals, minimizer_kwargs=local,
        initial_temp=o.initial_temp, restart_temp_ratio=o.restart_temp_ratio, visit=o.visit,
        accept=o.accept, maxfun=max_evals, no_local_search=bool(o.no_local_search), x0=ev.u0,
        **_seeded(dual_annealing, seed))
    return _status(res)


DUAL_ANNEALING = ScipyEstimator(
    name="scipy.dual_annealing",
    description="SciPy dual annealing (generalised simulated annealing with an L-BFGS-B local search "
                "whose gradients are batched forward differences)",
    options=(
        ParamSpec("initial_temp", "-", 5230.0, (0.01, 5.0e4), "initial temperature of the visiting distribution"),
        ParamSpec("restart_temp_ratio", "-", 2e-5, (1e-12, 0.999),
                  "reanneal when the temperature falls to this fraction of the initial one"),
        # (3 itself divides by zero in SciPy's visiting distribution: 1232 of 2000 candidates NaN, session 41)
        ParamSpec("visit", "-", 2.62, (1.01, 2.99), "visiting distribution parameter q_v"),
        ParamSpec("accept", "-", -5.0, (-1.0e4, -5.0), "acceptance distribution parameter q_a"),
        flag("no_local_search", False, "plain generalised simulated annealing, without the local search"),
        FD_STEP,
    ),
    run=_run_dual_annealing,
)


def _run_direct(ev: Evaluator, o: Options, seed: int, max_evals: int):
    from scipy.optimize import direct

    res = direct(ev.value, _unit_bounds(ev.dim), eps=o.eps, maxfun=max_evals, maxiter=max_evals,
                 locally_biased=bool(o.locally_biased), vol_tol=o.vol_tol, len_tol=o.len_tol)
    return _status(res)


DIRECT = ScipyEstimator(
    name="scipy.direct",
    description="SciPy DIRECT (dividing rectangles; deterministic, global, Lipschitz-based)",
    options=(
        ParamSpec("eps", "-", 1e-4, (0.0, 1.0), "minimal relative improvement for a rectangle to be potentially optimal"),
        flag("locally_biased", True, "DIRECT-L (locally biased) rather than the original DIRECT"),
        ParamSpec("vol_tol", "-", 0.0, (0.0, 1.0),
                  "stop when the best point's rectangle has this volume (unit cube); SciPy's 1e-16 stops "
                  "10-D runs after ~500 evaluations (a side of 0.025), so 0: off"),
        fraction("len_tol", 1e-6, (0.0, 1.0), "stop when the best point's rectangle is this small"),
    ),
    run=_run_direct,
)


def _run_minimize(method: str, options: Callable[[Evaluator, Options, int], dict]):
    def run(ev: Evaluator, o: Options, seed: int, max_evals: int):  # deterministic: seed unused
        from scipy.optimize import minimize

        res = minimize(ev.value, ev.u0, method=method, bounds=_unit_bounds(ev.dim),
                       options=options(ev, o, max_evals))
        return _status(res)

    return run


def _initial_simplex(ev: Evaluator, step: float) -> np.ndarray:
    """x0 and one vertex per axis at ``step`` of the range, mirrored inwards at an upper bound."""
    u0 = ev.u0
    return np.vstack([u0, u0 + np.diag(np.where(u0 + step <= 1.0, step, -step))])


NELDER_MEAD = ScipyEstimator(
    name="scipy.nelder_mead",
    description="SciPy Nelder-Mead simplex, bounded, from the case's start guess (deterministic)",
    options=(
        fraction("initial_step", 0.1, (1e-6, 0.5), "edge of the initial simplex"),
        fraction("xatol", 1e-6, (0.0, 0.1), "stop when the simplex is this small ..."),
        ParamSpec("fatol", "objective units", 1e-9, (0.0, 1.0e6), "... and its f values differ by less than this"),
        flag("adaptive", True, "dimension-adapted coefficients (Gao and Han 2012), better above ~5 unknowns"),
    ),
    run=_run_minimize("Nelder-Mead", lambda ev, o, n: {
        "maxfev": n, "maxiter": n, "xatol": o.xatol, "fatol": o.fatol, "adaptive": bool(o.adaptive),
        "initial_simplex": _initial_simplex(ev, o.initial_step)}),
)

POWELL = ScipyEstimator(
    name="scipy.powell",
    description="SciPy Powell's conjugate-direction method, bounded line searches (deterministic)",
    options=(
        fraction("xtol", 1e-6, (1e-12, 0.1), "line-search tolerance"),
        ParamSpec("ftol", "-", 1e-9, (0.0, 0.1), "stop when an iteration reduces f by less than this, relatively"),
    ),
    run=_run_minimize("Powell", lambda ev, o, n: {"maxfev": n, "maxiter": n, "xtol": o.xtol, "ftol": o.ftol}),
)


def _run_lbfgsb(ev: Evaluator, o: Options, seed: int, max_evals: int):
    return _status(_lbfgsb(ev, ev.u0, fd_step=o.fd_step, ftol=o.ftol, gtol=o.gtol, maxcor=int(o.maxcor),
                           max_evals=max_evals))


L_BFGS_B = ScipyEstimator(
    name="scipy.l_bfgs_b",
    description="SciPy L-BFGS-B, bounded quasi-Newton, gradients by batched forward differences (deterministic)",
    options=(FD_STEP, LBFGSB_FTOL, LBFGSB_GTOL,
             count("maxcor", 10, (3, 100), "number of correction pairs in the limited-memory Hessian")),
    run=_run_lbfgsb,
)

COBYQA = ScipyEstimator(
    name="scipy.cobyqa",
    description="SciPy COBYQA, derivative-free trust region with quadratic models; never leaves the bounds "
                "(deterministic; SciPy >= 1.14)",
    options=(
        fraction("initial_tr_radius", 0.1, (1e-6, 1.0), "initial trust-region radius"),
        fraction("final_tr_radius", 1e-6, (1e-12, 0.1), "stop when the trust region is this small"),
    ),
    run=_run_minimize("COBYQA", lambda ev, o, n: {
        "maxfev": n, "maxiter": n, "initial_tr_radius": o.initial_tr_radius,
        "final_tr_radius": o.final_tr_radius, "scale": False}),
    rule=lambda o: ("final_tr_radius", f"{o['final_tr_radius']:g} is above initial_tr_radius = "
                    f"{o['initial_tr_radius']:g}: the trust region shrinks from the initial radius to the final one"
                    ) if o["final_tr_radius"] > o["initial_tr_radius"] else None,
)


def _run_least_squares(ev: Evaluator, o: Options, seed: int, max_evals: int):
    from scipy.optimize import least_squares

    res = least_squares(ev.residual_vector, ev.u0, jac=lambda u: ev.jacobian(u, o.fd_step), bounds=(0.0, 1.0),
                        method="trf", ftol=o.ftol, xtol=o.xtol, gtol=o.gtol, x_scale=1.0, loss="linear",
                        max_nfev=max_evals)
    return bool(res.success), str(res.message), None


LEAST_SQUARES = ScipyEstimator(
    name="scipy.least_squares",
    description="SciPy least_squares (trust-region reflective) on the problem's residual vector, "
                "Jacobian by one batched forward difference; refuses problems without residuals",
    options=(
        FD_STEP,
        ParamSpec("ftol", "-", 1e-8, (0.0, 0.1), "stop when the cost falls by less than this, relatively"),
        ParamSpec("xtol", "-", 1e-8, (0.0, 0.1), "stop when the step is this small relative to x (unit cube)"),
        ParamSpec("gtol", "-", 1e-8, (0.0, 0.1), "stop when the scaled gradient is this small"),
    ),
    run=_run_least_squares,
    needs_residuals=True,
    rule=lambda o: ("ftol", "ftol, xtol and gtol are all below machine epsilon (2.2e-16): SciPy needs one "
                    "of them at least that to know when to stop") if max(o["ftol"], o["xtol"], o["gtol"]) < EPS else None,
)
