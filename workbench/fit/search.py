"""The best fit of a case with many local minima: a global estimator, then least squares from
many starts, the impact speeds scanned across their range.

Why a scan: the measured cases' objective is multi-modal in the speed itself. On RICSAC-3 (Gim
tyres, wls) least squares from the written start, from the global estimator's answer and from 8
Latin-hypercube starts all end in a basin at 25 km/h with chi-square 340, while a valley at 64
km/h has chi-square 179 (docs/measured-data.md): which basin a start falls into depends on
round-off (the result moved between SciPy/NumPy versions). Holding a speed at values spread over
its whole range and refitting the rest puts one start in each speed basin, whatever the other
parameters' landscape; the free least squares from the best of those then finds the valley's
floor. The scan costs about as much as the Latin-hypercube starts and is what a
reconstructionist does by hand ("try speeds across the range").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench import registry
from workbench.cases.case import Case
from workbench.fit.objective import CaseProblem

LOCAL = "scipy.least_squares"


def speed_parameter(case: Case, vid: str) -> str | None:
    """The name of vehicle ``vid``'s estimated speed, in km/h or mph (a speed in mph was left out of
    coverage's count without a word: session 32's probe), or None."""
    return next((n for n in (f"{vid}.speed_kmh", f"{vid}.speed_mph") if n in case.parameters), None)


def speed_names(case: Case) -> list[str]:
    """The case's speed parameters (``<id>.speed_kmh`` or ``_mph``), in vehicle order."""
    return [n for n in (speed_parameter(case, v.id) for v in case.vehicles) if n is not None]


class Fixed:
    """The problem with some columns held at given values: residuals of the others."""

    def __init__(self, problem: CaseProblem, fixed: dict[int, float]):
        self.problem = problem
        self.fixed = dict(fixed)
        n = len(problem.names)
        self.free = [j for j in range(n) if j not in self.fixed]
        b = problem.model.bounds()
        self.lower, self.upper = b[self.free, 0], b[self.free, 1]

    def full(self, Xf: np.ndarray) -> np.ndarray:
        Xf = np.atleast_2d(Xf)
        X = np.empty((Xf.shape[0], len(self.problem.names)))
        X[:, self.free] = Xf
        for j, v in self.fixed.items():
            X[:, j] = v
        return X

    def residuals(self, Xf):
        return self.problem.residuals(self.full(Xf))

    def objective(self, Xf):
        r = self.residuals(Xf)
        return np.einsum("ij,ij->i", r, r)

    def bounded(self, x0: np.ndarray):
        from estimators import BoundedProblem

        return BoundedProblem(names=[self.problem.names[j] for j in self.free], lower=self.lower, upper=self.upper,
                              objective=self.objective, x0=np.clip(x0, self.lower, self.upper),
                              residuals=self.residuals)


def local(bp, max_evals: int, options: dict | None = None):
    """Least squares (``LOCAL``) on a bounded problem from its x0."""
    est = registry.load("estimators", LOCAL)
    return est.minimize(bp, max_evals=max_evals, seed=0, **(options or {}))


@dataclass
class BestFit:
    x: np.ndarray
    chi2: float
    nfev: int
    estimator: str
    message: str
    #: other local minima the search ended in, (chi2, x) by chi2, each apart from the best and from
    #: one another (:func:`basins`): a profile refits from them too (speed.profile), since a second
    #: valley within the band is part of the interval (session 29's probe: one 1.7 above the best
    #: fit, which the profile never left, held the true speeds its 95 % interval excluded)
    basins: tuple = ()


#: at most this many other minima are kept, each at least this far from the others in some
#: parameter (a fraction of its range: refits of one valley end apart along its flat directions,
#: e_t 0.77-0.89 at one chi2 in the probe's case, while its second valley lay at e_t = -1), and
#: within this chi2 of the best (further ones cannot reach a profile's band)
BASINS = 3
BASIN_DISTANCE = 0.25
BASIN_DELTA = 50.0


def basins(problem: CaseProblem, cands: list[tuple[float, np.ndarray]], best: np.ndarray) -> tuple:
    """The distinct local minima among the search's results (chi2, x), best first, without the best."""
    b = problem.model.bounds()
    span = np.where(b[:, 1] > b[:, 0], b[:, 1] - b[:, 0], 1.0)
    kept, out = [np.asarray(best, dtype=float)], []
    chi2_best = min(c for c, _ in cands)
    for c, x in sorted(cands, key=lambda t: t[0]):
        x = np.asarray(x, dtype=float)
        if not np.isfinite(c) or c - chi2_best > BASIN_DELTA or len(out) >= BASINS:
            continue
        if all(np.max(np.abs(x - k) / span) > BASIN_DISTANCE for k in kept):
            kept.append(x)
            out.append((float(c), x))
    return tuple(out)


def nuisance_names(problem: CaseProblem) -> list[str]:
    """The problem's free parameters that are assumptions of the reconstruction with a prior: the
    impact geometry and the vehicle's own numbers (mass, yaw inertia), as addressing.py names them
    (docs/case-format.md, "Assumptions as nuisance parameters")."""
    from workbench.cases.addressing import IMPACT_NAMES, VEHICLE_NAMES

    own = tuple("." + k for k, (table, _, _) in VEHICLE_NAMES.items() if table == "")
    return [n for n in problem.names if (n in IMPACT_NAMES or n.endswith(own)) and n in problem.case.priors]


def lhs_starts(problem: CaseProblem, n: int, seed: int = 0) -> list[np.ndarray]:
    """``n`` Latin-hypercube starts (seeded): uniform inside the bounds, except that a parameter
    with a prior is drawn from it (mean +- 2 sd, clipped to the bounds)."""
    if n <= 0:
        return []
    from scipy.stats import qmc

    b = problem.model.bounds()
    u = qmc.LatinHypercube(d=len(b), seed=np.random.default_rng([seed, 4099])).random(n)
    X = b[:, 0] + u * (b[:, 1] - b[:, 0])
    for j, name in enumerate(problem.names):
        if name in problem.case.priors:
            mean, sd = problem.case.priors[name]
            X[:, j] = np.clip(mean + (4 * u[:, j] - 2) * sd, b[j, 0], b[j, 1])
    return list(X)


def scan_starts(problem: CaseProblem, names: list[str], n_values: int = 8, keep: int = 3,
                refit_evals: int = 600) -> tuple[list[tuple[float, np.ndarray]], int]:
    """Starts from a scan of each parameter in ``names`` across its bounds: held at the centres of
    ``n_values`` equal bins, the other parameters refitted by least squares from the written
    start. Returns the ``keep`` best points of each scan as (chi2, x) and the evaluations spent."""
    out, nfev = [], 0
    b = problem.model.bounds()
    for name in names:
        j = problem.names.index(name)
        lo, hi = b[j]
        found = []
        for v in lo + (np.arange(n_values) + 0.5) * (hi - lo) / n_values:
            sub = Fixed(problem, {j: float(v)})
            r = local(sub.bounded(np.delete(problem.model.x0, j)), refit_evals)
            nfev += r.nfev
            found.append((float(r.fun), np.insert(np.asarray(r.x, dtype=float), j, v)))
        out += sorted(found, key=lambda c: c[0])[:keep]
    return out, nfev


def best_fit(problem: CaseProblem, estimator: str = "box_complex", seed: int = 0, max_evals: int = 3000,
             options: dict | None = None, polish_evals: int = 1500, n_starts: int = 16,
             starts: list[np.ndarray] | None = None, scan: list[str] | None = None, scan_values: int = 8,
             staged: bool = False) -> BestFit:
    """The best of: the estimator's result polished by least squares, least squares from the written
    start, from ``n_starts`` Latin-hypercube starts (seeded), and from the best points of a scan of
    each impact speed (``scan``: default every speed parameter; ``[]`` for none) over its range.

    ``staged``: where the case frees assumptions as nuisances (:func:`nuisance_names`), first the
    same search with them held at their written values, its best point then one more start of
    the full search. Measured: on RICSAC-7 with a left-side impact and its nuisances free, the full
    search alone ended at chi2 165 (107 with 32 starts), while the model with the geometry held
    fixed reaches 40: in 19 dimensions the global search misses the valley the 12-dimensional
    one finds. (Off by default: the posterior and the coverage study keep their measured setup.)"""
    if staged:
        held = nuisance_names(problem)
        if held:
            names = [n for n in problem.names if n not in held]
            sub = CaseProblem(problem.case, problem.model.tire.name, problem.objective_name, param_names=names)
            f = best_fit(sub, estimator, seed, max_evals, options, polish_evals, n_starts, scan=scan,
                         scan_values=scan_values)
            x = np.array(problem.model.x0, dtype=float)
            x[[problem.names.index(n) for n in names]] = f.x
            starts = list(starts or []) + [x]
    est = registry.load("estimators", estimator)
    bp = problem.bounded_problem()
    from estimators import minimize_checked

    r = minimize_checked(estimator, est, bp, max_evals, seed, **(options or {}))
    nfev = r.nfev
    cands = [(float(r.fun), r.x, f"{estimator}: {r.message}")]
    scan = speed_names(problem.case) if scan is None and scan_values > 0 else (scan or [])
    scanned, n_scan = scan_starts(problem, [n for n in scan if n in problem.names], scan_values)
    nfev += n_scan
    inits = ([(r.x, "polishing it"), (problem.model.x0, "from the written start")]
             + [(x, f"from start {k + 1}") for k, x in enumerate(list(starts or []) + lhs_starts(problem, n_starts, seed))]
             + [(x, f"from the speed scan's point {k + 1}") for k, (_, x) in enumerate(scanned)])
    for x0, what in inits:
        bp.x0 = np.clip(np.asarray(x0, dtype=float), bp.lower, bp.upper)
        p = local(bp, polish_evals)
        nfev += p.nfev
        cands.append((float(p.fun), p.x, f"{LOCAL} {what}: {p.message}"))
    fun, x, msg = min(cands, key=lambda c: c[0])
    # least squares on this rough objective often stops at its budget still descending: go on
    # from the best point while that gains (at most 3 more runs)
    for _ in range(3):
        bp.x0 = np.clip(np.asarray(x, dtype=float), bp.lower, bp.upper)
        p = local(bp, polish_evals)
        nfev += p.nfev
        if not p.fun < fun - 1e-3:
            break
        fun, x, msg = float(p.fun), p.x, msg + f"; continued: {p.message}"
    return BestFit(x=np.asarray(x, dtype=float), chi2=float(fun), nfev=nfev, estimator=estimator,
                   message=f"best of {len(cands)} fits: {msg}", basins=basins(problem, [(c, xx) for c, xx, _ in cands], x))
