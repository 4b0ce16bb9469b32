"""NLopt estimators: one wrapper, nine configured algorithms.

Registered names (docs/interface.md): ``nlopt.<algorithm in lower case>``:
``nlopt.ln_bobyqa``, ``nlopt.ln_cobyla``, ``nlopt.ln_neldermead``,
``nlopt.ln_sbplx`` (local, derivative-free, from the case's start guess),
``nlopt.gn_crs2_lm``, ``nlopt.gn_direct_l``, ``nlopt.gn_isres``,
``nlopt.gn_esch`` (global) and ``nlopt.g_mlsl_lds`` (multi-level single
linkage on a low-discrepancy sequence, with a local solver chosen by an option).
NLopt is imported only when one of them runs (nevergrad's recastlib does the same).

The search runs in the unit cube, every evaluation through the Budget, with
non-finite values handed to NLopt as a finite penalty (see scipy_estimators for
the shared machinery). NLopt's traps (docs/physics.md) and what is done here:

- An exception inside the objective propagates through ``optimize`` and takes
  the best point with it: the Budget records the best point itself; the
  objective turns BudgetExhausted into ``nlopt.ForcedStop``, which is caught; any
  other exception is re-raised, with a note giving the best point so far.
- ``maxeval`` can overshoot: it is set, but the Budget is the authority and stops
  the run at exactly ``max_evals`` (ForcedStop).
- NLopt's exceptions carry empty texts: messages come from ``opt.get_errmsg()``;
  settings NLopt refuses (e.g. a population below dimension + 1) are an InputError
  carrying NLopt's text.
- BOBYQA and COBYLA raise RoundoffLimited when no tolerance is set: every
  algorithm gets ``xtol_abs`` and ``ftol_rel`` defaults, and RoundoffLimited (still
  possible with the tolerances set to 0) returns the best point with
  ``success=False`` (rule below).
- NaN handling differs by algorithm: NLopt never sees NaN or inf.
- Randomness: ``nlopt.srand(seed)`` immediately before each run (NLopt's generator
  is global to the process: runs in threads would share it).

``success`` is True only when the algorithm stopped on its own criterion
(NLopt's SUCCESS, STOPVAL_REACHED, FTOL_REACHED, XTOL_REACHED). It is False when
the budget ran out (MAXEVAL_REACHED or the Budget's ForcedStop) and on
ROUNDOFF_LIMITED: NLopt says the result is then "usually useful", but no
tolerance was met, so convergence is not claimed. The result is always the best
point the Budget recorded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import InputError
from workbench.params import ParamSpec

from . import BoundedProblem, BudgetExhausted, EstimateResult
from ._common import Evaluator, Options, count, fraction, resolve_options, run_on_budget

#: the local solvers G_MLSL_LDS may use, by option value (ParamSpec values are numbers)
LOCAL_SOLVERS = ("LN_BOBYQA", "LN_SBPLX", "LN_NELDERMEAD", "LN_COBYLA")

#: NLopt's return codes that mean "stopped on its own criterion"
_CONVERGED = {1: "NLopt success", 2: "stopval reached", 3: "ftol_rel reached", 4: "xtol_abs reached"}
_BUDGET = {5: "maxeval reached", 6: "maxtime reached"}

XTOL_ABS = fraction("xtol_abs", 1e-6, (0.0, 0.1),
                    "stop when a step changes every parameter by less than this fraction of its range "
                    "(NLopt xtol_abs in the unit cube; a relative xtol never stops on a parameter whose "
                    "optimum is 0)")
FTOL_REL = ParamSpec("ftol_rel", "-", 1e-10, (0.0, 0.1),
                     "stop when a step changes f by less than this fraction of abs(f)")
POPULATION = count("population", 0, (0, 100000),
                   "population size; 0 for NLopt's default (CRS2: 10 (n + 1), ISRES: 20 (n + 1), "
                   "ESCH: its own); CRS2 needs at least n + 1")
MLSL_POPULATION = count("population", 0, (0, 100000),
                        "random starting points sampled per MLSL iteration; 0 for NLopt's default")
LOCAL_SOLVER = ParamSpec("local_solver", "choice", 0.0, (0.0, float(len(LOCAL_SOLVERS) - 1)),
                         "local solver of MLSL: " + ", ".join(f"{i} {n}" for i, n in enumerate(LOCAL_SOLVERS)))
LOCAL_XTOL_ABS = fraction("local_xtol_abs", 1e-5, (1e-12, 0.1),
                          "xtol_abs of each local search (looser than xtol_abs: more starts fit the budget)")
LOCAL_FTOL_REL = ParamSpec("local_ftol_rel", "-", 1e-8, (0.0, 0.1), "ftol_rel of each local search")


def nlopt_seed(seed: int) -> int:
    """The seed NLopt's generator gets: ``seed`` itself below 2^32 (every result so far unchanged),
    a 32-bit hash of it above. Why: NLopt keeps the low 32 bits, so seeds 1 and 2^32 + 1 gave the
    same run (session 28's determinism probe), while the workbench takes seeds up to 2^63."""
    if seed < 2 ** 32:
        return int(seed)
    return int(np.random.SeedSequence(int(seed)).generate_state(1, np.uint32)[0])


def _local_solver_code(estimator_name: str, given: str) -> int:
    key = given.strip().upper().removeprefix("NLOPT.")
    for i, name in enumerate(LOCAL_SOLVERS):
        if key in (name, name.removeprefix("LN_")):
            return i
    raise InputError(f"unknown local solver {given!r}; one of {', '.join(LOCAL_SOLVERS)} "
                     f"(or 0-{len(LOCAL_SOLVERS) - 1})", key=f"{estimator_name}.local_solver")


@dataclass(frozen=True)
class NLoptEstimator:
    """One NLopt algorithm behind the estimator contract (estimators/__init__.py)."""

    name: str
    algorithm: str  # an attribute of the nlopt module, e.g. "LN_BOBYQA"
    description: str
    options: tuple[ParamSpec, ...]

    def check_options(self, options: dict, dim: int | None = None) -> dict:
        """The options resolved over their defaults (the contract's check, made by `workbench run`
        before any run, for each case's number of unknowns ``dim``). ``local_solver`` may also be
        given by name ("LN_SBPLX", "sbplx", "nlopt.ln_sbplx"). CRS2's population below n + 1,
        which NLopt refuses only when the run starts, is refused here."""
        if isinstance(options.get("local_solver"), str):
            options = {**options, "local_solver": _local_solver_code(self.name, options["local_solver"])}
        o = resolve_options(self.name, self.options, options)
        if dim is not None and self.algorithm == "GN_CRS2_LM" and 0 < o["population"] < dim + 1:
            raise InputError(f"{o['population']:g} is below n + 1 = {dim + 1}, which CRS2 needs for {dim} unknowns "
                             "(0 for NLopt's default, 10 (n + 1))", key=f"{self.name}.population")
        return o

    def minimize(self, problem: BoundedProblem, max_evals: int = 3000, seed: int = 0, **options) -> EstimateResult:
        o = Options(self.check_options(options, problem.dim))
        return run_on_budget(problem, max_evals, lambda ev: self._run(ev, o, int(seed), int(max_evals)),
                             what=self.name, backend="nlopt")

    def _configure(self, nlopt, opt, dim: int, o: Options, max_evals: int) -> None:
        opt.set_lower_bounds(np.zeros(dim))
        opt.set_upper_bounds(np.ones(dim))
        opt.set_maxeval(max_evals)  # may overshoot: the Budget has the last word
        opt.set_xtol_abs(o.xtol_abs)
        opt.set_ftol_rel(o.ftol_rel)
        if o.get("population", 0) > 0:
            opt.set_population(int(o.population))
        if "local_solver" in o:
            local = nlopt.opt(getattr(nlopt, LOCAL_SOLVERS[int(o.local_solver)]), dim)
            local.set_xtol_abs(o.local_xtol_abs)
            local.set_ftol_rel(o.local_ftol_rel)
            opt.set_local_optimizer(local)

    def _run(self, ev: Evaluator, o: Options, seed: int, max_evals: int):
        import nlopt

        # NLopt's own exception types (SWIG wrappers of C++'s; older releases raise ValueError/RuntimeError)
        refused = tuple(c for c in (ValueError, getattr(nlopt, "invalid_argument", None)) if c)
        failed = tuple(c for c in (RuntimeError, getattr(nlopt, "exception", None)) if c)

        def said(exc) -> str:  # NLopt's exception texts are empty: the message is kept on the opt
            return opt.get_errmsg() or str(exc) or f"{type(exc).__name__} (NLopt gave no message)"

        opt = nlopt.opt(getattr(nlopt, self.algorithm), ev.dim)
        try:
            self._configure(nlopt, opt, ev.dim, o, max_evals)
        except refused as exc:
            raise InputError(f"NLopt refused the settings of {self.name!r}: {said(exc)}", key="estimator") from exc

        raised: list[BaseException] = []  # the objective's own exception, re-raised after optimize

        def objective(u, grad):  # derivative-free algorithms only: grad is empty
            try:
                return ev.value(u)
            except BudgetExhausted:
                raise nlopt.ForcedStop("evaluation budget used up") from None
            except Exception as exc:
                raised.append(exc)
                raise nlopt.ForcedStop(f"the objective raised {type(exc).__name__}") from None

        opt.set_min_objective(objective)
        nlopt.srand(nlopt_seed(seed))
        try:
            opt.optimize(ev.u0)
        except nlopt.ForcedStop:
            if raised:
                raise raised[0] from None  # run_on_budget adds the best point recorded so far
            return False, f"{self.name}: evaluation budget of {max_evals} used up (forced stop)", None
        except nlopt.RoundoffLimited:
            return False, (f"{self.name}: stopped by roundoff (NLopt ROUNDOFF_LIMITED) before any tolerance "
                           "was met; best point returned"), None
        except refused as exc:
            raise InputError(f"NLopt refused the settings of {self.name!r}: {said(exc)}", key="estimator") from exc
        except failed as exc:
            return False, f"{self.name}: NLopt failure: {said(exc)}", None
        code = opt.last_optimize_result()
        if code in _CONVERGED:
            return True, f"{self.name}: {_CONVERGED[code]}", None
        if code in _BUDGET:
            return False, f"{self.name}: evaluation budget of {max_evals} used up ({_BUDGET[code]})", None
        return False, f"{self.name}: NLopt returned code {code}: {opt.get_errmsg() or 'no message'}", None


_LOCAL = (XTOL_ABS, FTOL_REL)
_GLOBAL = (XTOL_ABS, FTOL_REL, POPULATION)


def _make(algorithm: str, description: str, options: tuple[ParamSpec, ...]) -> NLoptEstimator:
    return NLoptEstimator(name=f"nlopt.{algorithm.lower()}", algorithm=algorithm, description=description,
                          options=options)


LN_BOBYQA = _make("LN_BOBYQA", "NLopt BOBYQA: Powell's bound-constrained trust region with quadratic models "
                  "(local, derivative-free, deterministic)", _LOCAL)
LN_COBYLA = _make("LN_COBYLA", "NLopt COBYLA: linear-approximation trust region, bounds respected "
                  "(local, derivative-free, deterministic)", _LOCAL)
LN_NELDERMEAD = _make("LN_NELDERMEAD", "NLopt Nelder-Mead simplex with bounds (local, deterministic)", _LOCAL)
LN_SBPLX = _make("LN_SBPLX", "NLopt Sbplx: Rowan's subplex, Nelder-Mead on subspaces; robust on noisy "
                 "objectives (local, deterministic)", _LOCAL)
GN_CRS2_LM = _make("GN_CRS2_LM", "NLopt CRS2 with local mutation: controlled random search "
                   "(global, stochastic)", _GLOBAL)
GN_DIRECT_L = _make("GN_DIRECT_L", "NLopt DIRECT-L: locally biased dividing rectangles "
                    "(global, deterministic)", (XTOL_ABS, FTOL_REL))
GN_ISRES = _make("GN_ISRES", "NLopt ISRES: improved stochastic ranking evolution strategy "
                 "(global, stochastic)", _GLOBAL)
GN_ESCH = _make("GN_ESCH", "NLopt ESCH: evolutionary algorithm of da Silva Santos et al. "
                "(global, stochastic)", _GLOBAL)
G_MLSL_LDS = _make("G_MLSL_LDS", "NLopt MLSL on a Sobol low-discrepancy sequence: local searches from "
                   "well-spread starts (global; local solver chosen by option, default BOBYQA)",
                   (XTOL_ABS, FTOL_REL, MLSL_POPULATION, LOCAL_SOLVER, LOCAL_XTOL_ABS, LOCAL_FTOL_REL))
