"""Estimators: the plugin contract every estimator follows.

An estimator is an object registered in the entry-point group
``workbench.estimators`` with ``name``, ``description``, ``options`` (a tuple
of :class:`~workbench.params.ParamSpec`, its tunable settings, declared once)
and a method::

    result = estimator.minimize(problem, max_evals=3000, seed=0, **options)

``problem`` is a :class:`BoundedProblem`; the estimator must call the
objective only through ``problem.evaluate`` / ``problem.evaluate_batch`` /
``problem.residuals_batch`` of the :class:`Budget` it creates with
``problem.budget(max_evals)``, which counts every evaluation, records the best
point and the history of improvements, and refuses evaluations beyond the
budget (raising :class:`BudgetExhausted`, which the estimator catches; its
result is then the best point recorded). Points are in the problem's own units
and always inside its bounds (estimators clip or work in the unit cube).

An estimator may also have ``check_options(options, dim=None) -> dict``: the
options resolved over their defaults, or InputError naming each bad one as
``<estimator>.<option>``; ``dim`` is the number of unknowns where it is known.
`workbench run` calls it for every case before any run (:func:`option_problems`),
so a value the estimator would refuse later is exit 2 before a row is written;
every built-in estimator's ``minimize`` calls it too. Without it the declared
``options`` alone are checked.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from workbench.errors import InputError


class BudgetExhausted(Exception):
    """Raised by :class:`Budget` when an evaluation would exceed the budget."""


class EstimatorFault(RuntimeError):
    """An estimator plugin broke its contract (a result outside the bounds, a made-up objective or
    evaluation count, evaluating past its budget): a fault of the plugin, exit 1 naming it; ``run``
    records it in the run's row and goes on with the other runs."""


class BudgetOverrun(BaseException):
    """Raised where an estimator goes on evaluating after it was told its budget is used up.

    A BaseException, so that an estimator's ``except Exception`` cannot swallow it: a plugin that
    caught every exception and looped ran without end (session 27's plugin probe)."""


#: refusals (BudgetExhausted) one Budget gives before it raises :class:`BudgetOverrun`: the built-in
#: estimators stop at the first; a few more leave room for an estimator's own clean-up
REFUSALS = 100


@dataclass
class BoundedProblem:
    """Minimise ``objective(X)`` over ``lower <= x <= upper``.

    ``objective``: (N, P) -> (N,) objective values, finite (a failed simulation
    must already be mapped to a penalty). ``residuals``: optional (N, P) -> (N, R)
    residual vectors whose squared sum is the objective (for least squares).
    ``x0``: the starting guess (inside the bounds).
    """

    names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    objective: Callable[[np.ndarray], np.ndarray]
    x0: np.ndarray | None = None
    residuals: Callable[[np.ndarray], np.ndarray] | None = None

    def __post_init__(self):
        self.lower = np.asarray(self.lower, dtype=float)
        self.upper = np.asarray(self.upper, dtype=float)
        if self.x0 is None:
            self.x0 = 0.5 * (self.lower + self.upper)
        self.x0 = np.clip(np.asarray(self.x0, dtype=float), self.lower, self.upper)

    @property
    def dim(self) -> int:
        return len(self.names)

    def budget(self, max_evals: int) -> "Budget":
        return Budget(self, int(max_evals))


@dataclass
class Budget:
    """Counts evaluations against a budget; remembers the best point and improvements."""

    problem: BoundedProblem
    max_evals: int
    nfev: int = 0
    best_x: np.ndarray | None = None
    best_f: float = np.inf
    history: list[tuple[int, float]] = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)
    refused: int = 0

    @property
    def remaining(self) -> int:
        return self.max_evals - self.nfev

    def _take(self, n: int) -> None:
        if n > self.remaining:
            self._refuse()

    def _refuse(self) -> None:
        self.refused += 1
        if self.refused > REFUSALS:
            raise BudgetOverrun(f"asked for evaluations {self.refused} times after its budget of {self.max_evals} "
                                "was used up (an estimator must stop at BudgetExhausted)")
        raise BudgetExhausted(f"evaluation budget of {self.max_evals} used up")

    def _record(self, X: np.ndarray, f: np.ndarray) -> None:
        for i in range(len(f)):  # improvements are rare: this loop is short work
            if f[i] < self.best_f:
                self.best_f = float(f[i])
                self.best_x = X[i].copy()
                self.history.append((self.nfev - len(f) + i + 1, self.best_f))

    def evaluate_batch(self, X: np.ndarray) -> np.ndarray:
        """Objective of each row of X (N, P); counts N evaluations. Raises BudgetExhausted
        (evaluating nothing) when fewer than N evaluations are left."""
        X = np.atleast_2d(np.asarray(X, dtype=float)).clip(self.problem.lower, self.problem.upper)
        self._take(len(X))
        f = np.asarray(self.problem.objective(X), dtype=float).reshape(len(X))
        f = np.where(np.isfinite(f), f, np.inf)
        self.nfev += len(X)
        self._record(X, f)
        return f

    def evaluate(self, x: np.ndarray) -> float:
        """Objective of one point (P,): :meth:`evaluate_batch` of one row, step for step the same
        numbers, without its array work (about 20 us a call, a fifth of an evaluation inside Box's
        complex on a rest-position case, which evaluates one point at a time)."""
        if self.remaining < 1:
            self._refuse()
        X = np.asarray(x, dtype=float)[None, :].clip(self.problem.lower, self.problem.upper)
        f = float(np.asarray(self.problem.objective(X), dtype=float).reshape(1)[0])
        if not math.isfinite(f):
            f = math.inf
        self.nfev += 1
        if f < self.best_f:
            self.best_f = f
            self.best_x = X[0].copy()
            self.history.append((self.nfev, f))
        return f

    def residuals_batch(self, X: np.ndarray) -> np.ndarray:
        """Residual vectors (N, R) of each row; counts N evaluations and records sum of squares."""
        if self.problem.residuals is None:
            raise TypeError("this problem has no residual vector")
        X = np.clip(np.atleast_2d(np.asarray(X, dtype=float)), self.problem.lower, self.problem.upper)
        self._take(len(X))
        r = np.asarray(self.problem.residuals(X), dtype=float)
        self.nfev += len(X)
        self._record(X, np.where(np.isfinite(r).all(axis=1), (r ** 2).sum(axis=1), np.inf))
        return r

    def result(self, *, success: bool, message: str, nit: int | None = None, x=None, fun=None) -> "EstimateResult":
        """The result: the best point the budget saw unless the estimator says otherwise."""
        bx = self.best_x if x is None else np.asarray(x, dtype=float)
        bf = self.best_f if fun is None else float(fun)
        if bx is None:
            bx, bf = self.problem.x0.copy(), np.inf
        return EstimateResult(x=bx, fun=bf, nfev=self.nfev, nit=nit, success=success, message=message,
                              history=list(self.history), wall_time_s=time.perf_counter() - self.started)


@dataclass
class EstimateResult:
    """One result type for every estimator (after SciPy's OptimizeResult)."""

    x: np.ndarray
    fun: float
    nfev: int
    success: bool
    message: str
    history: list[tuple[int, float]]
    wall_time_s: float
    nit: int | None = None


def checked(name: str, problem: BoundedProblem, result) -> EstimateResult:
    """An estimator's result as the workbench takes it: the contract's promises checked, since a
    third-party estimator is trusted with nothing (session 27's plugin probe: a made-up ``fun``, x far
    outside the bounds and a NaN x each came back as "success: yes", exit 0).

    RuntimeError (exit 1, a fault of the plugin) naming the estimator where the result is not an
    :class:`EstimateResult`, x is not finite or not inside the bounds (1e-9 of each range), or
    ``fun`` is not the problem's objective at x (one evaluation, relative 1e-9: the built-in
    estimators report the value their Budget recorded for that very point)."""
    if not isinstance(result, EstimateResult):
        raise EstimatorFault(f"estimator {name!r} returned a {type(result).__name__}, not an EstimateResult")
    x = np.asarray(result.x, dtype=float)
    if x.shape != problem.lower.shape or not np.all(np.isfinite(x)):
        raise EstimatorFault(f"estimator {name!r} returned x = {result.x!r}: not {problem.dim} finite numbers")
    if (outside := _outside(problem, x[None, :], "returned")) is not None:
        raise EstimatorFault(f"estimator {name!r} {outside}")
    if result.nit is not None and not (isinstance(result.nit, (int, np.integer)) and result.nit >= 0):
        raise EstimatorFault(f"estimator {name!r} reported nit = {result.nit!r}: a count of iterations is a whole "
                             "number >= 0 (or None where the estimator has no iterations)")
    f = float(problem.objective(x[None, :])[0])
    if not (math.isclose(f, float(result.fun), rel_tol=1e-9, abs_tol=1e-300) or (math.isinf(f) and math.isinf(result.fun))):
        raise EstimatorFault(f"estimator {name!r} reported an objective of {float(result.fun):g} at a point where it "
                           f"is {f:g}: the reported value must be the problem's at x")
    return result


def _outside(problem: BoundedProblem, X: np.ndarray, did: str) -> str | None:
    """The first value of the rows X outside the problem's bounds (1e-9 of each range), said as what the
    estimator ``did`` with it ("returned", "evaluated"), or None."""
    slack = 1e-9 * (problem.upper - problem.lower)
    out = (X < problem.lower - slack) | (X > problem.upper + slack)
    if not out.any():
        return None
    i, j = (int(k[0]) for k in np.nonzero(out))
    return (f"{did} {problem.names[j]} = {X[i, j]:g}, outside its bounds [{problem.lower[j]:g}, "
            f"{problem.upper[j]:g}]: the contract keeps every point inside")


def minimize_checked(name: str, estimator, problem: BoundedProblem, max_evals: int, seed: int,
                     **options) -> EstimateResult:
    """``estimator.minimize`` on ``problem`` with the contract enforced from outside the estimator,
    then :func:`checked`: the objective and residuals it is given count every evaluation, whichever
    way it calls them; more than ``max_evals`` are refused (BudgetExhausted), and asking again after
    a refusal raises :class:`BudgetOverrun`; the result's ``nfev`` must be the count.

    Why: a Budget is created by the estimator itself, so a plugin that called the objective
    directly, or made a Budget of its own size, was held to nothing, and a wrong ``nfev`` skews
    every evaluations-to-target comparison. RuntimeError (exit 1, a fault of the plugin) names the
    estimator. The built-in estimators evaluate only through their Budget, which refuses first. The
    result's history and wall time are this function's own (the improvements it counted, its clock around
    ``minimize``), not the estimator's; the estimator gets copies of the bounds, and an improving point it
    evaluated outside them is a fault, raised once ``minimize`` returns (session 39's plugin probe)."""
    count = [0, 0]                                   # evaluations, refusals

    def take(n: int) -> None:
        if count[0] + n > max_evals:
            count[1] += 1
            if count[1] > 1:
                raise BudgetOverrun(f"evaluated again after being refused at its budget of {max_evals}")
            raise BudgetExhausted(f"evaluation budget of {max_evals} used up")
        count[0] += n

    def ours(call, X):   # an error raised by the problem itself (the simulation, bad input) is not the plugin's
        X = np.asarray(X)
        if X.ndim != 2 or X.shape[1] != problem.dim:   # ... but a malformed batch the estimator made is
            raise EstimatorFault(f"estimator {name!r} asked for the objective of an array of shape {X.shape}, "
                                 f"not (N, {problem.dim}): one row of {problem.dim} values per candidate")
        try:
            return call(X)
        except Exception as e:
            e.workbench_problem = True
            raise

    # the history every runtime statistic reads (evaluations to a target, aRT, the ECDF) is what was counted
    # here, not what the plugin says (session 38's probe: a made-up history gave a random search aRT 1 at a 1e-6
    # target its best value 9e-3 never reached). Recorded by a Budget's own rule (Budget._record), so that a
    # built-in estimator's history, which its Budget records from the same values in the same order, is this one
    rec = Budget(problem, max_evals)
    strayed: list[str] = []   # the first point outside the bounds that would improve the record

    def inside(X) -> bool:
        """A batch that improves the record is inside the bounds (checked where it improves, rare: an
        estimator that evaluated outside had its impossible points' values in the history: session 39's
        probe). Not recorded if not; the fault is raised after minimize returns, where the plugin's own
        ``except Exception`` cannot swallow it (the review of that change)."""
        if (outside := _outside(problem, X, "evaluated")) is None:
            return True
        strayed[:1] = strayed[:1] or [outside]
        return False

    def record(X, f) -> None:
        rec.nfev = count[0]
        if len(f) == 1:   # one point (Box's complex): no array work unless it improves
            v = float(f[0])
            if math.isfinite(v) and v < rec.best_f and inside(np.asarray(X, dtype=float)):
                rec._record(X, np.array([v]))
            return
        f = np.asarray(f, dtype=float).reshape(-1)
        f = np.where(np.isfinite(f), f, math.inf)
        if f.size and f.min() < rec.best_f and inside(np.asarray(X, dtype=float)):   # (Budget._record loops
            rec._record(X, f)                                                           # over the batch)

    def objective(X):
        take(len(X))
        f = ours(problem.objective, X)
        record(X, f)
        return f

    def residuals(X):
        take(len(X))
        r = ours(problem.residuals, X)
        a = np.asarray(r, dtype=float)
        if a.ndim == 2:
            record(X, np.where(np.isfinite(a).all(axis=1), (a ** 2).sum(axis=1), math.inf))
        return r

    # copies of the bounds and start: a plugin that widened problem.lower in place (`lo = problem.lower;
    # lo -= ...`, session 39's probe) moved the bounds its result was then checked against
    counted = replace(problem, objective=objective, x0=problem.x0.copy(), lower=problem.lower.copy(),
                      upper=problem.upper.copy(), residuals=None if problem.residuals is None else residuals)
    started = time.perf_counter()
    try:
        result = estimator.minimize(counted, max_evals=max_evals, seed=seed, **options)
    except BudgetOverrun as e:
        raise EstimatorFault(f"estimator {name!r} {e}") from None
    except BudgetExhausted:
        raise EstimatorFault(f"estimator {name!r} went past its budget of {max_evals} evaluations and did not "
                           "stop: it must evaluate through problem.budget(max_evals) and stop at "
                           "BudgetExhausted") from None
    except (InputError, OSError, MemoryError):
        raise   # bad settings the estimator refused (NLopt's, an infeasible x0): the user's, exit 2
    except Exception as e:
        if getattr(e, "workbench_problem", False) or isinstance(e, EstimatorFault):
            raise
        # the estimator's own code raised (a bug, a minimize of another signature): a fault of that
        # plugin, named, and in `workbench run` that run's alone (it ended the experiment, unnamed:
        # session 32's plugin probe)
        raise EstimatorFault(f"estimator {name!r} raised {type(e).__name__}: {e}") from e
    if strayed:
        raise EstimatorFault(f"estimator {name!r} {strayed[0]}")
    if isinstance(result, EstimateResult) and result.nfev != count[0]:
        raise EstimatorFault(f"estimator {name!r} reported {result.nfev} evaluations and made {count[0]}: "
                           "nfev must count every evaluation")
    wall = time.perf_counter() - started   # the workbench's clock, as the history is its count (a plugin said -3 s)
    result = checked(name, problem, result)
    return replace(result, history=rec.history, wall_time_s=wall)


def option_problems(name: str, estimator, given: dict, dims) -> list:
    """What is wrong with ``given`` as ``estimator``'s options, for every number of unknowns in
    ``dims`` (none known: the options alone): its ``check_options`` where it has one, else the
    declared options (Problems keyed ``<estimator>.<option>``, each said once)."""
    from estimators._common import resolve_options

    out = []
    for dim in sorted(set(dims)) or [None]:
        try:
            if hasattr(estimator, "check_options"):
                estimator.check_options(dict(given), dim)
            else:
                resolve_options(name, estimator.options, given)
        except InputError as exc:
            out += [q for q in exc.problems if q not in out]
        except Exception as exc:  # noqa: BLE001 - anything else its check raises is the plugin's fault
            # (session 41's plugin probe: a KeyError in a check_options was exit 1 naming neither the
            # estimator nor its options)
            raise EstimatorFault(f"estimator {name!r} raised {type(exc).__name__} checking its options "
                                 f"{dict(given)!r}: {exc}") from exc
    return out
