"""Box's complex method (Box 1965), the seed paper's estimator, and two published variants.

Three configured variants of one algorithm, each registered under its own name
(entry-point group ``workbench.estimators``):

``box_complex``
    M. J. Box, "A new method of constrained optimization and a comparison with
    other methods", Computer Journal 8(1):42-52 (1965); the seed paper's
    section 3.2 (its reference [9]).
``box_complex_guin``
    Box's method with J. A. Guin's modification, "Modification of the complex
    method of constrained optimization", Computer Journal 10(4):416-417 (1968):
    a new point that stays the worst is moved towards the best point once
    halving towards the centroid has failed, and an infeasible centroid
    contracts the complex towards the best point.
``complex_rf``
    Complex-RF: P. Krus and J. Andersson, "Optimizing optimization for design
    optimization", ASME DETC 2003 (and Krus and Olvander's later papers):
    a random term in every reflection and retraction, retraction towards a blend
    of the centroid and the best point, and a forgetting factor that ages old
    points.

The algorithm as implemented (docs/box-complex.md gives every choice, its
source and the options table):

1. Work in the unit cube u = (x - lower) / (upper - lower). Reflection and
   centroids commute with this per-coordinate affine map, so the search is
   Box's; the bound offset and Complex-RF's random term are then fractions of
   each parameter's range.
2. k = max(n + 1, ceil(points_per_dim * n), 3) points (Box: k = 2n; 3 for one unknown); the first is
   the problem's x0, the others uniformly random in the bounds from
   ``numpy.random.default_rng(seed)``. With an implicit constraint a random
   point that fails it is moved halfway to the centroid of the points already
   accepted, repeatedly. The k points are evaluated as one batch.
3. Each iteration reflects the worst point through the centroid c of the
   others: u = c + alpha (c - u_worst), alpha = 1.3. A coordinate beyond its
   bound is reset delta = 1e-6 (of the range) inside it. With an implicit
   constraint an infeasible point is moved halfway to c until feasible.
4. "Still the worst" is Box's reading: the new point is worse than every
   other point of the new complex (it would be the next one reflected), not
   merely worse than the point it replaces. While it is, it is moved halfway to
   c and re-evaluated, at most ``max_moves`` times.
5. Converged when max(f) - min(f) over the complex <= f_tol + f_rtol |min f|
   for 5 consecutive iterations (Box's "five consecutive" rule in Richardson
   and Kuester's form, Algorithm 454, CACM 16(8):487-489, 1973).
6. A failed evaluation (NaN or inf, which the Budget maps to inf) or a penalty
   makes ties for the worst: the oldest of the tied points is reflected, so no
   point can bounce between failed regions while the others wait.

Arrays: the complex ``U`` is (k, n) in the unit cube, ``F`` (k,) its objective
values; the centroid of all points comes from a running sum ``S`` (n,) updated
on every replacement, so an iteration costs O(n) plus the evaluations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from estimators import BoundedProblem, BudgetExhausted, EstimateResult
from estimators._common import resolve_options
from workbench.errors import InputError
from workbench.params import ParamSpec

#: Halvings towards a centroid while placing a point into an implicit constraint
#: (2**-50 of the distance: the point is then at the centroid in double precision).
MAX_PULLS = 50

COMMON_OPTIONS = (
    ParamSpec("points_per_dim", "-", 2.0, (1.0, 10.0),
              "complex size k = max(n + 1, ceil(points_per_dim x n), 3); Box 1965: k = 2n "
              "(k = n + 1 tends to collapse onto the first bound met)"),
    ParamSpec("reflection", "-", 1.3, (1.0, 3.0),
              "alpha: the worst point is reflected through the centroid of the others to alpha times "
              "its distance (Box 1965: 1.3)"),
    ParamSpec("bound_offset", "fraction of range", 1e-6, (0.0, 0.1),
              "delta: a coordinate that leaves its bound is put back this far inside (Box 1965: 1e-6)"),
    ParamSpec("max_moves", "-", 20, (1, 1000),
              "cap on the halvings of a new point that stays the worst of the complex (20 halvings: "
              "1e-6 of the first step)", whole=True),
    ParamSpec("f_tol", "objective units", 1e-8, (0.0, 1e12),
              "absolute tolerance on the spread max(f) - min(f) of the complex"),
    ParamSpec("f_rtol", "-", 1e-6, (0.0, 1.0),
              "relative tolerance on the spread, times abs(min f)"),
    ParamSpec("n_consecutive", "iterations", 5, (1, 1000),
              "converged when the spread stays within tolerance this many iterations running "
              "(Box 1965; Richardson and Kuester 1973: 5)", whole=True),
)

GUIN_OPTIONS = (
    ParamSpec("centroid_moves", "-", 5, (1, 1000),
              "Guin 1968: halvings towards the centroid before a still-worst point is moved towards "
              "the best point instead", whole=True),
)

RF_OPTIONS = (
    ParamSpec("random_factor", "-", 0.3, (0.0, 2.0),
              "Complex-RF randomisation: each coordinate of a new point gets "
              "random_factor x spread x U(-1/2, 1/2), spread = the complex's largest coordinate range "
              "(Hopsan's Complex-RF default 0.3)"),
    ParamSpec("forgetting", "-", 0.3, (0.0, 10.0),
              "Complex-RF forgetting factor gamma: every iteration each stored value grows by "
              "(max f - min f)(1 - (alpha/2)^(gamma/k)), so old points are replaced first"),
)

@dataclass(frozen=True)
class BoxComplex:
    """Box's complex method; ``variant`` is ``"box"``, ``"guin"`` or ``"rf"``."""

    name: str
    description: str
    variant: str
    options: tuple[ParamSpec, ...]
    references: str

    def minimize(self, problem: BoundedProblem, max_evals: int = 3000, seed: int = 0, *,
                 constraint: Callable[[np.ndarray], bool] | None = None, **options) -> EstimateResult:
        """Minimise ``problem`` within ``max_evals`` evaluations.

        ``constraint``: optional implicit constraint, ``constraint(x) -> bool`` on one point
        (P,) in the problem's units, True where feasible; it costs no evaluation. x0 must
        satisfy it. ``options``: the names of :attr:`options`; unknown names or values out
        of range raise InputError.
        """
        opts = self.check_options(options, problem.dim)
        budget = problem.budget(max_evals)
        run = _Run(self.variant, problem, budget, np.random.default_rng(seed), constraint, opts)
        try:
            success, message = run.search()
        except BudgetExhausted:
            success = False
            if budget.nfev < run.k:
                message = (f"evaluation budget of {budget.max_evals} is smaller than the complex "
                           f"({run.k} points): no iteration was made")
            else:
                message = (f"evaluation budget of {budget.max_evals} used up after {run.nit} iterations "
                           "before the spread of the complex converged")
        # named, as every NLopt and SciPy message is (runs.csv's message column read alike: session 38's probe)
        return budget.result(success=success, message=f"{self.name}: {message}", nit=run.nit)

    def check_options(self, options: dict, dim: int | None = None) -> dict:
        """The options resolved over their defaults (the contract's check, which `workbench run`
        makes before any run): the shared check of every built-in estimator, so that an experiment
        file and ``minimize`` accept the same values; the whole-number options as ints."""
        whole = {p.name for p in self.options if p.whole}
        out = resolve_options(self.name, self.options, options)
        return {k: int(v) if k in whole else v for k, v in out.items()}


class _Run:
    """The state of one search; ``nit`` survives a BudgetExhausted for the result."""

    def __init__(self, variant, problem, budget, rng, constraint, opts):
        self.variant = variant
        self.budget = budget
        self.rng = rng
        self.opts = opts
        self.lower = problem.lower
        self.span = problem.upper - problem.lower
        n = problem.dim
        self.n = n
        # at least 3: with one unknown and 2 points the centroid of "the others" is the other point, and a
        # reflection through it never lands between the two, so a minimum there is never reached (session
        # 34's probe: a one-unknown case stopped 2 sigma off, "cannot proceed", on every seed)
        self.k = max(n + 1, math.ceil(opts["points_per_dim"] * n - 1e-9), 3)
        self.u0 = np.divide(problem.x0 - self.lower, self.span, out=np.zeros(n), where=self.span > 0)
        if constraint is None:
            self.feasible = None
        else:
            lower, span = self.lower, self.span
            self.feasible = lambda u: bool(constraint(lower + u * span))
            if not self.feasible(self.u0):
                raise InputError("the starting point x0 does not satisfy the implicit constraint; "
                                 "Box's method needs a feasible first point", key="x0")
        self.nit = 0

    # -- pieces ---------------------------------------------------------------

    def evaluate(self, u: np.ndarray) -> float:
        return self.budget.evaluate(self.lower + u * self.span)

    def into_bounds(self, u: np.ndarray) -> np.ndarray:
        """Box's rule: a coordinate beyond its bound goes back delta inside (others untouched)."""
        delta = self.opts["bound_offset"]
        ul = u.tolist()  # Python's min and max of ten numbers: a fifth of numpy's call cost
        if min(ul) < 0.0 or max(ul) > 1.0:
            u = np.where(u < 0.0, delta, np.where(u > 1.0, 1.0 - delta, u))
        return u

    def pull(self, u: np.ndarray, towards: np.ndarray) -> np.ndarray | None:
        """Halve the way to ``towards`` until the implicit constraint holds; None if it never does."""
        if self.feasible is None:
            return u
        for _ in range(MAX_PULLS):
            if self.feasible(u):
                return u
            u = 0.5 * (u + towards)
        return u if self.feasible(u) else None

    def initial_complex(self):
        k, n = self.k, self.n
        U = np.empty((k, n))
        U[0] = self.u0
        U[1:] = self.rng.random((k - 1, n))
        if self.feasible is not None:
            for j in range(1, k):
                u = self.pull(U[j], U[:j].mean(axis=0))
                if u is None:  # the accepted points' centroid is infeasible: fall back on x0
                    u = self.pull(U[j], self.u0)
                if u is None:
                    raise InputError(f"could not place initial point {j} inside the implicit constraint "
                                     "by moving it towards the centroid or x0", key="constraint")
                U[j] = u
        m = min(k, self.budget.remaining)
        F = self.budget.evaluate_batch(self.lower + U[:m] * self.span)
        if m < k:  # too small a budget: spend it on the first points, then stop
            raise BudgetExhausted(f"the budget is smaller than the complex ({k} points)")
        return U, F

    # -- the search -------------------------------------------------------------

    def search(self) -> tuple[bool, str]:
        o = self.opts
        k, n = self.k, self.n
        alpha, max_moves = o["reflection"], o["max_moves"]
        rf, guin = self.variant == "rf", self.variant == "guin"
        beta = o.get("random_factor", 0.0)
        # Krus and Andersson's forgetting: the amount old values age per iteration
        aging = 1.0 - (alpha / 2.0) ** (o["forgetting"] / k) if rf else 0.0
        U, F = self.initial_complex()
        R = F.copy() if rf else F  # the values that rank the points (aged in Complex-RF)
        S = U.sum(axis=0)
        born = np.arange(k)  # when each point entered the complex: ties go to the oldest
        quiet = 0  # consecutive iterations with the spread within tolerance
        while True:
            if aging > 0.0:
                finite = R[np.isfinite(R)]  # a failed evaluation (inf) must not age the others to inf
                if finite.size > 1:
                    R += (finite.max() - finite.min()) * aging
            # ranks from a list: the complex holds k ~ 20 numbers, where every numpy call costs more
            # than the work (the same first index of the largest as np.argmax, exact comparisons)
            Rl = R.tolist()
            w = Rl.index(max(Rl))
            if Rl.count(Rl[w]) > 1:  # e.g. several failed simulations at one penalty: reflect the oldest
                tied = np.flatnonzero(R == R[w])
                w = int(tied[np.argmin(born[tied])])
            c = (S - U[w]) / (k - 1)
            if guin and self.feasible is not None and not self.feasible(c):
                U, F, S = self.contract_towards_best(U, F)
                R = F
                born[:] = k + self.nit
                self.nit += 1
                continue
            spread = float((U.max(axis=0) - U.min(axis=0)).max()) if rf else 0.0
            u = c + alpha * (c - U[w])
            if rf:
                u = u + beta * spread * (self.rng.random(n) - 0.5)
            u = self.pull(self.into_bounds(u), c)
            if u is None:
                return False, ("the reflected point stays outside the implicit constraint however close to the "
                               "centroid it moves: the centroid is infeasible (a non-convex region; "
                               "box_complex_guin contracts towards the best point instead)")
            f = self.evaluate(u)
            b = Rl.index(min(Rl))  # the best point (w itself only when all values are equal)
            worst_other = max(Rl[:w] + Rl[w + 1:])
            moves = 0
            while f > worst_other:  # still the worst of the new complex (Box's reading); a tie is not:
                # the oldest of tied points is reflected next
                if moves == max_moves:
                    if self.variant == "box":
                        return False, (f"the new point stayed the worst of the complex after {max_moves} "
                                       "halvings towards the centroid, which is worse than every other point: "
                                       "Box's method cannot proceed (box_complex_guin moves towards the best "
                                       "point instead)")
                    break
                if rf:
                    a = 1.0 - math.exp(-moves / 5.0)
                    target = (1.0 - a) * c + a * U[b]
                    u = 0.5 * (u + target) + beta * spread * 10.0 / (9.0 + moves) * (self.rng.random(n) - 0.5)
                    u = self.into_bounds(u)
                else:
                    target = U[b] if guin and moves >= o["centroid_moves"] else c
                    u = 0.5 * (u + target)
                u = self.pull(u, target)
                if u is None:
                    return False, "a retracted point stays outside the implicit constraint"
                moves += 1
                f = self.evaluate(u)
            self.replace(U, F, R, S, w, u, f)
            born[w] = k + self.nit
            self.nit += 1
            if self.nit % 256 == 0:  # the running sum's rounding never builds up
                S = U.sum(axis=0)
            Fl = F.tolist()
            fmin = min(Fl)
            if max(Fl) - fmin <= o["f_tol"] + o["f_rtol"] * abs(fmin):
                quiet += 1
                if quiet >= o["n_consecutive"]:
                    return True, (f"converged: max(f) - min(f) over the complex within tolerance for "
                                  f"{quiet} consecutive iterations")
            else:
                quiet = 0

    @staticmethod
    def replace(U, F, R, S, w, u, f):
        S += u - U[w]
        U[w] = u
        F[w] = f
        R[w] = f

    def contract_towards_best(self, U, F):
        """Guin 1968: the centroid is infeasible, so move every point halfway to the best one."""
        b = int(np.argmin(F))
        others = [i for i in range(self.k) if i != b]
        for i in others:
            u = self.pull(0.5 * (U[i] + U[b]), U[b])
            U[i] = U[b] if u is None else u
        F[others] = self.budget.evaluate_batch(self.lower + U[others] * self.span)
        return U, F, U.sum(axis=0)


_REFS_BOX = ("Box, Computer Journal 8(1):42-52 (1965); Richardson & Kuester, Algorithm 454, "
             "CACM 16(8):487-489 (1973)")

BOX_COMPLEX = BoxComplex(
    name="box_complex",
    description="Box's complex method (1965): 2n points, reflection through the centroid by 1.3, halving "
                "towards the centroid while the new point stays the worst; the seed paper's estimator",
    variant="box",
    options=COMMON_OPTIONS,
    references=_REFS_BOX,
)

BOX_COMPLEX_GUIN = BoxComplex(
    name="box_complex_guin",
    description="Box's complex method with Guin's modification (1968): a point that stays the worst moves "
                "towards the best point; an infeasible centroid contracts the complex towards the best point",
    variant="guin",
    options=COMMON_OPTIONS + GUIN_OPTIONS,
    references=_REFS_BOX + "; Guin, Computer Journal 10(4):416-417 (1968)",
)

COMPLEX_RF = BoxComplex(
    name="complex_rf",
    description="Complex-RF (Krus & Andersson 2003): Box's complex with random reflection, retraction "
                "towards the centroid and the best point, and a forgetting factor",
    variant="rf",
    options=COMMON_OPTIONS + RF_OPTIONS,
    references=_REFS_BOX + "; Krus & Andersson, ASME DETC 2003; Hopsan's Complex-RF (Ops library)",
)
