"""Machinery the SciPy and NLopt estimators share: unit cube, budget, penalties, options.

- The search runs in the unit cube ``u in [0, 1]^P``, mapped to the problem's
  units by ``x = lower + u * (upper - lower)``.
- Every evaluation goes through the problem's :class:`~estimators.Budget`
  (:class:`Evaluator`); :func:`run_on_budget` catches
  :class:`~estimators.BudgetExhausted` and returns the best point recorded.
- Non-finite values reach a back-end as :data:`PENALTY` (residual elements as
  :data:`RESIDUAL_PENALTY`).
- Gradients and Jacobians are forward differences in one batch call.
See ``scipy_estimators`` for the full account.
"""

from __future__ import annotations

import importlib
import math
from typing import Callable

import numpy as np

from workbench.errors import InputError, Problem
from workbench.params import ParamSpec
from workbench.registry import suggest

from . import BoundedProblem, BudgetExhausted, Budget, EstimateResult

#: what a back-end sees instead of a non-finite objective value: finite, so no
#: back-end's NaN/inf handling is involved, and far above any real objective
#: (chi-square values of a case are < 1e12)
PENALTY = 1.0e30
#: a non-finite residual element becomes this (its square is PENALTY); finite
#: residuals are clipped to +-RESIDUAL_PENALTY
RESIDUAL_PENALTY = 1.0e15

#: options with these units take integer values (0/1 for a flag)
INTEGER_UNITS = ("flag", "count", "choice")


# --------------------------------------------------------------------------- options

def flag(name: str, default: bool, meaning: str) -> ParamSpec:
    return ParamSpec(name, "flag", float(default), (0.0, 1.0), meaning + " (1 yes, 0 no)")


def count(name: str, default: int, bounds: tuple[int, int], meaning: str) -> ParamSpec:
    return ParamSpec(name, "count", float(default), (float(bounds[0]), float(bounds[1])), meaning)


def fraction(name: str, default: float, bounds: tuple[float, float], meaning: str) -> ParamSpec:
    """A length in the unit cube: a fraction of each parameter's range."""
    return ParamSpec(name, "fraction of range", default, bounds, meaning)


def resolve_options(estimator_name: str, specs: tuple[ParamSpec, ...], given: dict) -> dict[str, float]:
    """Defaults overridden by ``given``; InputError naming every unknown or bad option."""
    known = {p.name: p for p in specs}
    out = {p.name: p.default for p in specs}
    problems = []
    for key, value in given.items():
        where = f"{estimator_name}.{key}"
        if key not in known:
            problems.append(Problem("", where, f"unknown option of estimator {estimator_name!r}"
                                    + suggest(key, list(known))))
            continue
        spec = known[key]
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, bool) and spec.unit == "flag":   # true/false only where the option is one
            value = int(value)
        msg = spec.check(value)
        if msg is None and (spec.unit in INTEGER_UNITS or spec.whole) and float(value) != int(value):
            msg = f"must be a whole number ({spec.unit}), not {value!r}"
        if msg:
            problems.append(Problem("", where, msg))
            continue
        out[key] = float(value)
    if problems:
        raise InputError(problems)
    return out


class Options(dict):
    """Resolved options, readable as attributes (``o.popsize``)."""

    def __getattr__(self, name: str) -> float:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


# --------------------------------------------------------------------------- evaluation

class Evaluator:
    """A back-end's view of a problem: the unit cube, finite values, an exact budget.

    ``u`` is one point (P,) and ``U`` a batch (N, P) in the unit cube;
    ``to_x`` maps to problem units (N, P). Every method counts its evaluations
    on the Budget; none evaluates more than is left.
    """

    def __init__(self, problem: BoundedProblem, budget: Budget):
        self.problem = problem
        self.budget = budget
        self.lower = problem.lower
        self.width = problem.upper - problem.lower
        self.dim = problem.dim
        self._last_u: np.ndarray | None = None  # the last single point evaluated
        self._last_value: float = math.nan
        self._last_residuals: np.ndarray | None = None

    def to_x(self, U) -> np.ndarray:
        return self.lower + np.asarray(U, dtype=float) * self.width

    def to_u(self, X) -> np.ndarray:
        """Problem units to the unit cube (a parameter with lower == upper maps to 0)."""
        X = np.asarray(X, dtype=float)
        safe = np.where(self.width > 0, self.width, 1.0)
        return np.clip(np.where(self.width > 0, (X - self.lower) / safe, 0.0), 0.0, 1.0)

    @property
    def u0(self) -> np.ndarray:
        return self.to_u(self.problem.x0)

    def _fit(self, X: np.ndarray) -> None:
        """Raise BudgetExhausted when X does not fit, after evaluating what still fits."""
        left = self.budget.remaining
        if len(X) > left:
            if left > 0:
                self.budget.evaluate_batch(X[:left])  # spent, recorded: the best may be among them
            raise BudgetExhausted(f"evaluation budget of {self.budget.max_evals} used up")

    def values(self, U) -> np.ndarray:
        """Objective (N,) of a batch U (N, P), non-finite as PENALTY."""
        X = self.to_x(np.atleast_2d(U))
        self._fit(X)
        return np.minimum(self.budget.evaluate_batch(X), PENALTY)

    def value(self, u) -> float:
        """Objective of one point, non-finite as PENALTY (remembered for a gradient at u)."""
        u = np.array(u, dtype=float).reshape(self.dim)
        f = float(self.values(u[None, :])[0])
        self._last_u, self._last_value = u, f
        return f

    def residuals(self, U) -> np.ndarray:
        """Residual vectors (N, R) of a batch, non-finite elements as RESIDUAL_PENALTY."""
        X = self.to_x(np.atleast_2d(U))
        left = self.budget.remaining
        if len(X) > left:
            if left > 0:
                self.budget.residuals_batch(X[:left])
            raise BudgetExhausted(f"evaluation budget of {self.budget.max_evals} used up")
        r = self.budget.residuals_batch(X)
        return np.where(np.isfinite(r), np.clip(r, -RESIDUAL_PENALTY, RESIDUAL_PENALTY), RESIDUAL_PENALTY)

    def residual_vector(self, u) -> np.ndarray:
        """Residuals (R,) of one point (remembered for a Jacobian at u)."""
        u = np.array(u, dtype=float).reshape(self.dim)
        r = self.residuals(u[None, :])[0]
        self._last_u, self._last_residuals = u, r
        return r

    def _steps(self, u: np.ndarray, step: float) -> np.ndarray:
        """Forward steps (P,), backwards where a forward step would leave [0, 1]."""
        return np.where(u + step <= 1.0, step, -step)

    def _at(self, u: np.ndarray) -> bool:
        return self._last_u is not None and np.array_equal(self._last_u, u)

    def value_and_gradient(self, u, step: float) -> tuple[float, np.ndarray]:
        """f(u) and its forward-difference gradient: one batch of P + 1 points."""
        u = np.array(u, dtype=float).reshape(self.dim)
        h = self._steps(u, step)
        f = self.values(np.vstack([u, u + np.diag(h)]))
        self._last_u, self._last_value = u, float(f[0])
        return float(f[0]), (f[1:] - f[0]) / h

    def gradient(self, u, step: float) -> np.ndarray:
        """Forward-difference gradient at u; reuses f(u) when u was the last point evaluated."""
        u = np.array(u, dtype=float).reshape(self.dim)
        if not self._at(u) or not math.isfinite(self._last_value):
            return self.value_and_gradient(u, step)[1]
        h = self._steps(u, step)
        f = self.values(u + np.diag(h))
        return (f - self._last_value) / h

    def jacobian(self, u, step: float) -> np.ndarray:
        """Forward-difference Jacobian (R, P) of the residuals; one batch of P (or P + 1) points."""
        u = np.array(u, dtype=float).reshape(self.dim)
        h = self._steps(u, step)
        if self._at(u) and self._last_residuals is not None:
            r0, R = self._last_residuals, self.residuals(u + np.diag(h))
        else:
            R = self.residuals(np.vstack([u, u + np.diag(h)]))
            r0, R = R[0], R[1:]
        return ((R - r0) / h[:, None]).T


def run_on_budget(problem: BoundedProblem, max_evals: int, run: Callable[[Evaluator], tuple[bool, str, int | None]],
                  *, what: str, backend: str | None = None) -> EstimateResult:
    """Run ``run(evaluator) -> (success, message, nit)`` on a fresh Budget.

    ``backend``: the module the run imports (``scipy.optimize``, ``nlopt``), imported here before
    the Budget's clock starts. Why: the back-ends are imported on first use (a command's start-up
    stays short), and the first run in each process was charged the import (0.66 s for
    scipy.optimize against runs of 0.05 s): a Nelder-Mead looked 23 times slower with two workers
    than with one (session 28's benchmark probe).

    BudgetExhausted ends the run as planned: the result is the Budget's best
    point, success False. Any other exception (a bug, a failing objective) is
    re-raised, with a note giving the best point recorded so far (it would be
    lost otherwise).
    """
    if backend:
        importlib.import_module(backend)
    budget = problem.budget(max_evals)
    ev = Evaluator(problem, budget)
    if budget.remaining <= 0:
        return budget.result(success=False, message=f"{what}: a budget of {max_evals} evaluations allows none")
    try:
        success, message, nit = run(ev)
    except BudgetExhausted:
        success, message, nit = False, f"{what}: evaluation budget of {max_evals} used up", None
    except Exception as exc:
        exc.add_note(f"{what} stopped after {budget.nfev} evaluations; best so far f = {budget.best_f!r} "
                     f"at x = {None if budget.best_x is None else budget.best_x.tolist()}")
        raise
    if not message.startswith(what):
        message = f"{what}: {message}"
    if budget.best_x is None:  # every value was non-finite: the back-end "converged" on the penalty
        success, message = False, f"{message}; no finite objective value was found"
    elif not success and budget.remaining == 0 and "budget" not in message:
        message += f" (evaluation budget of {max_evals} used up)"  # the back-end's own limit, set to the budget
    return budget.result(success=bool(success), message=message, nit=nit)


