"""Impact-speed reconstruction with an uncertainty interval (profile likelihood).

The question a court asks is "how fast was each car going?". A case that lists ``<id>.speed_kmh`` under
``[parameters]`` estimates it with the other unknowns; this module adds the interval. Method: the **profile
of the wls objective** (chi-square, residuals over their stated sigmas, priors included). For each vehicle's
speed parameter and each speed v on a grid walked outwards from the best fit, every other parameter is
refitted with ``scipy.least_squares`` (through the estimators registry, from two starts: the neighbouring
grid point's solution and the best fit's), giving chi2_p(v). With Gaussian errors and an adequate model,
the set {v : chi2_p(v) - chi2_min <= 1} is a 68 % interval and <= 3.84 a 95 % interval (Wilks; one
parameter of interest). The reported interval is the hull of that set on the grid (crossings bisected to
0.25 % of the range and to a tenth of their distance from the estimate, then interpolated in
sqrt(delta chi2)): where refits stop in local minima the profile is bumpy and the set can have gaps. Both
are reported; the ``speed_low_kmh`` / ``speed_high_kmh`` of the validation table are the 95 % ones. A
one-vehicle case has no impact: its ``<id>.speed_kmh`` is the car's initial speed at t = 0
(docs/case-format.md), profiled in the same way; the output says which speed it is (``speed_is``).

Where the profile stays below the threshold up to a parameter bound, the interval "runs to the bound": the
data cannot determine the speed on that side, and ``determined`` is false (a bound is the case author's
search range, not a physical limit, so an interval that reaches it is no interval). Caveat (reported, not
hidden): the interval measures the information in the data *given the model*. Where chi2_min exceeds the
degrees of freedom (residuals minus parameters), a second 95 % interval is reported with the threshold
scaled by chi2_min/dof (the "Birge ratio" rule of the Particle Data Group for inconsistent data: the stated
sigmas are taken to be too small by that common factor); with no degrees of freedom it cannot be formed.
Where the best fit's chi-square is far above the number of residuals, the model does not explain the data at
the stated noise, and the interval is too narrow by an unknown factor; the output then carries
``model_adequate: false``. Sampling the posterior over every parameter and nuisance (``workbench
posterior``, :mod:`workbench.fit.posterior`) answers the same question by integrating instead of refitting,
at a higher cost and with the same caveat.

The best fit comes from :func:`workbench.fit.search.best_fit`: the estimator polished by least squares, least
squares from the written start, Latin-hypercube starts and a scan of every speed across its range (measured
cases have narrow valleys a global estimator rarely enters, and basins in the speed itself).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from workbench import registry
from workbench.cases.case import Case
from workbench.errors import InputError
from workbench.fit.adequacy import held_by_range as _held_by_range
from workbench.physics.checks import moving_where_rest_observed
from workbench.fit.objective import CaseProblem, penalised
from workbench.fit.profile_bands import _jagged, at_bounds, format_interval, hull, interval_digits  # noqa: F401 (hull: alternatives.py's)
# the best-fit search lives in search.py; its names are re-exported here for the callers of speed.py
from workbench.fit.search import (LOCAL, BestFit, Fixed as _Fixed, best_fit, lhs_starts,  # noqa: F401
                                  local as _local, speed_names)

#: delta chi-square thresholds: one parameter of interest
LEVELS = {"68": 1.0, "95": 3.841458820694124}


@dataclass
class SpeedProfile:
    name: str
    vehicle: str
    estimate: float
    chi2_min: float
    low: dict[str, float | None]            # level -> bound (None where it runs to the parameter bound)
    high: dict[str, float | None]
    low_at_bound: dict[str, bool]
    high_at_bound: dict[str, bool]
    bounds: tuple[float, float]
    grid: list[tuple[float, float]] = field(default_factory=list)   # (value, profile chi2), sorted
    nfev: int = 0
    #: every parameter at the profile's minimum (the best fit, or a better point the walk found)
    x_min: np.ndarray | None = None

    scale: float | None = None
    #: the chi2 of the fit the profile was walked from, whose scale ``scale`` is (clamped at 1: the
    #: scale alone cannot give it back; ``scale * dof`` reported the dof where chi2 < dof)
    scale_chi2: float | None = None
    #: the profile still falls by more than ``jag_tol`` somewhere walking away from its minimum
    #: after the neighbour restarts: refits ended in different local minima, the interval is rough
    jagged: bool = False
    #: a case with [[alternatives]] (workbench.fit.alternatives): each member's part in this profile,
    #: and per level whether the union of the members' bands has gaps (the interval is their hull)
    alternatives: list[dict] = field(default_factory=list)
    gaps: dict[str, bool] = field(default_factory=dict)
    #: side ("low", "high") -> the other parameters a bound holds at that end of the 95 % band
    #: (profile_bands.at_bounds): that end is the bounds' reading, not the data's
    held: dict[str, list[str]] = field(default_factory=dict)

    def determined(self, level: str = "95") -> bool | None:
        if self.low_at_bound.get(level) is None:
            return None
        return not (self.low_at_bound[level] or self.high_at_bound[level])

    def as_dict(self) -> dict:
        return {"name": self.name, "vehicle": self.vehicle, "estimate": self.estimate, "chi2_min": self.chi2_min,
                "interval_68": [self.low["68"], self.high["68"]], "interval_95": [self.low["95"], self.high["95"]],
                "runs_to_bound_68": [self.low_at_bound["68"], self.high_at_bound["68"]],
                "runs_to_bound_95": [self.low_at_bound["95"], self.high_at_bound["95"]],
                "determined_68": self.determined("68"), "determined_95": self.determined("95"),
                "scale": self.scale, "interval_95_scaled": [self.low["95s"], self.high["95s"]],
                "runs_to_bound_95_scaled": [self.low_at_bound["95s"], self.high_at_bound["95s"]],
                "determined_95_scaled": self.determined("95s"),
                "bounds": list(self.bounds), "nfev": self.nfev, "jagged": self.jagged,
                "held_by_bounds_95": {side: list(v) for side, v in self.held.items() if v},
                "profile": [{"value": v, "chi2": c} for v, c in self.grid],
                **({"alternatives": self.alternatives, "gaps": self.gaps} if self.alternatives else {})}


#: a profile that lowers the best fit's chi2 by more than this (a tenth of the 68 % level) has every
#: profile walked again from the new best fit, at most REPROFILE_ROUNDS times in all
REPROFILE_GAIN = 0.1
REPROFILE_ROUNDS = 3


def profile(problem: CaseProblem, name: str, fit: BestFit, *, step: float | None = None, max_steps: int = 24,
            refit_evals: int = 1500, stop_delta: float = 6.0, scale: float | None = None,
            xtol: float | None = None, jag_tol: float = 0.5,
            extra_levels: dict[str, float] | None = None) -> SpeedProfile:
    """The profile chi-square of parameter ``name`` around the best fit, walked outwards both ways.

    Each side walks from the estimate with a step that starts at ``step``
    (default 2 % of the range) and doubles while the profile rises by less
    than 0.5 per step (at most 16 x), until the profile exceeds chi2_min +
    ``stop_delta``, the bound is reached, or ``max_steps`` points were made; a side
    still inside the widest level then goes on at 16 x the step until it leaves it
    or meets the bound (so the grid ends inside the band only at a bound).
    Points are then refitted from better neighbours' solutions (neighbour
    restarts), the crossings of the 68 % and 95 % thresholds are bisected down
    to ``xtol`` (default 0.25 % of the range) and to :data:`BRACKET_FRACTION` of their
    distance from the minimum (interpolation on the coarse grid is far off where the
    profile is steep or curved; :func:`hull` interpolates in sqrt(delta chi2)), and the profile is
    flagged ``jagged`` where it still falls by more than ``jag_tol`` walking
    away from its minimum on either side. ``extra_levels`` (name -> delta chi-square) are further
    thresholds to bisect and report (the shifted levels of a discrete alternative,
    :mod:`workbench.fit.alternatives`).
    """
    names = problem.names
    j = names.index(name)
    lo_b, hi_b = problem.model.bounds()[j]
    levels = dict(LEVELS)
    levels["95s"] = LEVELS["95"] * scale if scale is not None else None
    levels.update({k: v for k, v in (extra_levels or {}).items() if v is not None and v >= 0})
    if scale is not None:
        stop_delta = max(stop_delta, 1.5 * levels["95s"])
    step0 = step or 0.02 * (hi_b - lo_b)
    x_best = fit.x.copy()
    free_best = np.delete(x_best, j)
    points = {float(x_best[j]): (fit.chi2, free_best)}
    nfev = 0
    chi2_min = fit.chi2
    # the search's other valleys that reach the band: each its own point, and a start of every refit
    near = [(c, xb) for c, xb in fit.basins if c - fit.chi2 <= stop_delta]
    basin_frees = tuple(np.delete(xb, j) for _, xb in near)
    for c, xb in near:
        if float(xb[j]) not in points or c < points[float(xb[j])][0]:
            points[float(xb[j])] = (float(c), np.delete(xb, j))

    def refit(v, starts):
        nonlocal nfev
        sub = _Fixed(problem, {j: v})
        best = None
        for x0 in starts:
            r = _local(sub.bounded(x0), refit_evals)
            nfev += r.nfev
            if best is None or r.fun < best.fun:
                best = r
        return float(best.fun), best.x

    for direction in (-1.0, 1.0):
        v, h = float(x_best[j]), step0
        prev_free, prev_chi2 = free_best, fit.chi2
        above = 0
        for _ in range(max_steps):
            if (direction < 0 and v <= lo_b) or (direction > 0 and v >= hi_b):
                break
            v = float(np.clip(v + direction * h, lo_b, hi_b))
            chi2, xf = refit(v, (prev_free, free_best) + basin_frees)
            points[v] = (chi2, xf)
            chi2_min = min(chi2_min, chi2)
            # stop after two points in a row above the band (one can be a refit stuck in a local minimum)
            above = above + 1 if chi2 - chi2_min > stop_delta else 0
            if above >= 2:
                break
            if abs(chi2 - prev_chi2) < 0.5:
                h = min(2 * h, 16 * step0)
            if chi2 - chi2_min <= stop_delta:
                prev_free, prev_chi2 = xf, chi2
    widest = max(t for t in levels.values() if t is not None)

    def to_the_band_edge():
        """``max_steps`` caps the walk, not the band: a side whose outermost point is still inside the
        widest level goes on at the largest step until it leaves the band or meets the bound (at most
        ~4 refits more at the default step). Why (session 30's probe): with profile_steps = 2 a walk
        that stopped at 24 km/h was reported as running to the bound 100, and a measured 50.7 km/h
        counted as inside the 95 % interval; so the grid ends inside the band only at a bound."""
        nonlocal chi2_min
        for direction in (-1.0, 1.0):
            v = min(points) if direction < 0 else max(points)
            while points[v][0] - chi2_min <= widest and not (v <= lo_b if direction < 0 else v >= hi_b):
                start = points[v][1]
                v = float(np.clip(v + direction * 16 * step0, lo_b, hi_b))
                points[v] = refit(v, (start, free_best) + basin_frees)
                chi2_min = min(chi2_min, points[v][0])

    to_the_band_edge()
    # neighbour restarts: a point refitted from a better neighbour's solution, both ways, repeated
    # while that lowers a point by more than 0.1 (a tenth of the 68 % level; at most 3 rounds), so
    # that a refit stuck in a local minimum neither cuts the interval short nor makes it jagged
    for _ in range(3):
        changed = False
        for order in (1, -1):
            vs = sorted(points)[::order]
            for a, b in zip(vs[:-1], vs[1:]):
                ca, xa = points[a]
                cb, _ = points[b]
                if ca < cb - 1e-6:
                    c, xf = refit(b, (xa,))
                    if c < cb - 1e-6:
                        points[b] = (c, xf)
                        changed = changed or c < cb - 0.1
        if not changed:
            break
    chi2_min = min(c for c, _ in points.values())   # (the restarts lower points: the band is theirs)
    to_the_band_edge()   # (a restart can bring the outermost point back inside the band)
    # the crossings of each level, refined by bisection between the outermost point inside the
    # band and the next one outside, down to ``xtol``; each midpoint refitted from both ends
    xtol = xtol if xtol is not None else 0.0025 * (hi_b - lo_b)
    for level, thr in levels.items():
        if thr is None:
            continue
        for side in (-1, 1):
            for _ in range(BISECTIONS):
                vs = sorted(points)
                c0 = min(c for c, _ in points.values())
                v_min = min(points, key=lambda v: points[v][0])
                inside = [k for k, v in enumerate(vs) if points[v][0] - c0 <= thr]
                k = inside[0] if side < 0 else inside[-1]
                if not 0 <= k + side < len(vs):
                    break
                v_in, v_out = vs[k], vs[k + side]
                # down to xtol and to a tenth of the distance from the minimum (a speed pinned to hundredths
                # of a km/h had its 68 % interval 3 x too narrow: session 31's probe), not below xtol / 100
                # (beside a cliff every midpoint lies outside: the relative rule alone bisects for ever)
                if abs(v_out - v_in) <= max(min(xtol, BRACKET_FRACTION * abs(v_out - v_min)), 0.01 * xtol):
                    break
                mid = 0.5 * (v_in + v_out)
                points[mid] = refit(mid, (points[v_in][1], points[v_out][1]))
    grid = sorted((v, c) for v, (c, _) in points.items())
    values = np.array([g[0] for g in grid])
    chi2s = np.array([g[1] for g in grid])
    k_min = int(np.argmin(chi2s))
    # a flat minimum (chi2 1e-27 over 44-76 km/h: session 39's probe) is read at the best fit, as best_fit says it
    k_min = next((k for k, v in enumerate(values) if v == x_best[j] and chi2s[k] - chi2s[k_min] <= 1e-6), k_min)
    estimate = float(values[k_min])
    chi2_min = float(chi2s[k_min])
    jagged = _jagged(values, chi2s, k_min, jag_tol)
    low, high, low_b, high_b = {}, {}, {}, {}
    for level, thr in levels.items():
        if thr is None:
            low[level] = high[level] = low_b[level] = high_b[level] = None
            continue
        low[level], high[level], low_b[level], high_b[level] = hull(values, chi2s - chi2_min, thr)
    vehicle = name.split(".", 1)[0]
    x_min = np.insert(np.asarray(points[estimate][1], dtype=float), j, estimate)
    # the other parameters at their bounds at each end of the 95 % band: its outermost point and the next
    # one out (the bisection put them within xtol of the crossing; a cliff where a bound stops a refit
    # lies between them: the single-car slide's friction reached 1 just outside, at 0.9996 inside)
    others, b_others = [n for k, n in enumerate(names) if k != j], np.delete(problem.model.bounds(), j, axis=0)
    inside = np.flatnonzero(chi2s - chi2_min <= LEVELS["95"])
    held = {}
    for side, k, out, runs_out in (("low", inside[0], -1, low_b["95"]), ("high", inside[-1], 1, high_b["95"])):
        if not runs_out:   # (`out`, not `step`: that is this function's own argument)
            held[side] = sorted({n for kk in (k, k + out) if 0 <= kk < len(values)
                                 for n in at_bounds(others, points[float(values[kk])][1], b_others, points[estimate][1])})
    return SpeedProfile(name=name, vehicle=vehicle, estimate=estimate, chi2_min=chi2_min, low=low, high=high,
                        low_at_bound=low_b, high_at_bound=high_b, bounds=(float(lo_b), float(hi_b)), grid=grid,
                        nfev=nfev, scale=scale, scale_chi2=fit.chi2 if scale is not None else None, x_min=x_min,
                        jagged=jagged, held=held)


#: a crossing's bracket is bisected down to xtol and to this fraction of its distance from the minimum
BRACKET_FRACTION = 0.1
#: ... in at most this many bisections per level and side
BISECTIONS = 24


@dataclass
class SpeedResult:
    case: Case
    tire: str
    estimator: str
    fit: BestFit
    profiles: dict[str, SpeedProfile]
    n_residuals: int
    n_parameters: int
    wall_time_s: float
    problem: CaseProblem
    #: a case with [[alternatives]]: one entry per member (the case first), and the best member's
    #: name; ``fit`` and ``problem`` are then the best member's
    alternatives: list[dict] = field(default_factory=list)
    chosen: str | None = None
    #: the tyre models compared as discrete alternatives (``--tire gim,sakai``); ``tire`` is the best one
    tires: list[str] = field(default_factory=list)
    #: the profiles still found a better best fit in their last round (REPROFILE_ROUNDS): no minimum settled
    unsettled: bool = False

    @property
    def chi2_min(self) -> float:
        return min([self.fit.chi2] + [p.chi2_min for p in self.profiles.values()])

    @cached_property
    def warnings_of_fit(self) -> list[str]:
        """:func:`fit_warnings` of the finished result (read after it is built), once (as_dict asked it
        twice and summary_lines again, each simulating the best fit at dt and dt/2: session 36's review)."""
        return fit_warnings(self)

    @cached_property
    def approach_warnings(self) -> list[str]:
        """Each interval end no approach reaches (adequacy.interval_approach_warnings)."""
        from workbench.fit.adequacy import interval_approach_warnings

        case = getattr(self.problem, "case", None)   # (the best member's, with [[alternatives]]: its fit's)
        return [] if case is None else interval_approach_warnings(case, self.problem.names, self.fit.x, self.profiles)

    @cached_property
    def still_moving(self) -> list[str]:
        """Cars of the best fit moving at t_max whose rest is observed: no interval is reliable (session 38's probe:
        t_max 1 s, a 'reliable' [52.1, 56.3] for a true 50; `estimate` calls it no success, Estimate.verdict)."""
        case = getattr(self.problem, "case", None)
        return [] if case is None else moving_where_rest_observed(case, self.problem.model.simulate(self.fit.x[None, :]))

    @cached_property
    def held_by_range(self) -> list[str]:   # (adequacy.held_by_range; asked once per speed)
        model = getattr(self.problem, "model", None)
        return [] if model is None or self.case is None else _held_by_range(self.problem.names, self.fit.x, model.bounds(), self.case)

    @property
    def model_adequate(self) -> bool:
        """chi2_min within the 99 % range for the number of residuals (a generous test: dof unknown)."""
        from workbench.fit.adequacy import chi2_adequate

        return chi2_adequate(self.chi2_min, self.n_residuals)

    def x_best(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.problem.names, self.fit.x)}

    def as_dict(self) -> dict:
        from workbench import io

        case = self.case
        out = {
            "case": case.name, "tire_model": self.tire, "estimator": self.estimator, "objective": "wls",
            "method": "profile likelihood: chi2 refitted over the other parameters at each speed (scipy.least_squares); "
                      "68 % where delta chi2 <= 1, 95 % where <= 3.84",
            "provenance": io.provenance(case.sha256),
            "chi2_min": self.chi2_min, "n_residuals": self.n_residuals, "n_parameters": self.n_parameters,
            "model_adequate": self.model_adequate, "still_moving_at_t_max": self.still_moving,
            "held_by_range": self.held_by_range,
            "best_fit": self.x_best(), "fit_message": self.fit.message,
            "wall_time_s": self.wall_time_s,
            "speed_is": case.speed_is,
            "speeds": {},
            **({"alternatives": self.alternatives, "best_alternative": self.chosen,
                "alternatives_method": "discrete profiling: D(v) = min over alternatives of chi2_k(v) + 2 sum ln sigma_k - 2 ln p_k; "
                                       "intervals from D as for one case (workbench.fit.alternatives)"}
               if self.alternatives else {}),
            **({"tire_models_compared": self.tires} if len(self.tires) > 1 else {}),
            "fit_warnings": list(self.warnings_of_fit), "approach_warnings": list(self.approach_warnings),
            "warnings": self.warnings_of_fit + [w for p in self.profiles.values() for w in profile_warnings(p, self.case and self.case.priors)] + self.approach_warnings,
        }
        for name, p in self.profiles.items():
            d = p.as_dict()
            unit = "km/h" if name.endswith("_kmh") else "mph"   # (as posterior.json writes it)
            m = case.measured_value(name)
            if m is not None:
                d["measured"] = m
                d["error"] = p.estimate - m
                d["measured_in_95"] = bool((p.low["95"] is None or p.low["95"] <= m)
                                           and (p.high["95"] is None or m <= p.high["95"]))
            d["unit"] = unit
            # reliable: determined, smooth, settled, fitting, no end or minimum held by a range (sessions 28, 38)
            d["reliable_95"] = bool(p.determined("95") and not p.jagged and not self.unsettled and not self.still_moving
                                    and self.model_adequate and not any(p.held.values()) and not self.held_by_range)
            d["scale_of_chi2"] = p.scale_chi2   # the fit it was walked from
            out["speeds"][name] = d
        out["settled"] = not self.unsettled
        return out


def reconstruct_speeds(case: Case, tire: str | list[str] = "gim", estimator: str = "box_complex", seed: int = 0,
                       max_evals: int = 3000, options: dict | None = None, *, profile_steps: int = 24,
                       refit_evals: int = 1500, starts: int = 8, names: list[str] | None = None,
                       scan_values: int = 8, progress=None) -> SpeedResult:
    """Best fit (wls) and the profile interval of every speed parameter of ``case``.

    ``tire``: a tyre model, or a list of them compared as discrete alternatives (workbench.fit.alternatives).
    ``progress``: called with a line of text as each fit and each profile ends (a case with
    alternatives and every tyre model takes 12-23 minutes: RICSAC, docs/measured-data.md).
    """
    t0 = time.perf_counter()
    names = speed_names(case) if names is None else list(names)
    tires = [tire] if isinstance(tire, str) else list(tire)
    if (case.alternatives or len(tires) > 1) and names:
        from workbench.fit.alternatives import reconstruct_with_alternatives

        return reconstruct_with_alternatives(case, tires, estimator, seed, max_evals, options,
                                             profile_steps=profile_steps, refit_evals=refit_evals, starts=starts,
                                             scan_values=scan_values, progress=progress)
    if not names:
        what = "initial speed (a one-vehicle case has no impact)" if case.one_vehicle else "impact speed"
        raise InputError(f"the case estimates no {what}: list '<id>.speed_kmh' under [parameters]",
                         file=str(case.path), key="parameters")
    tire = tires[0]
    problem = CaseProblem(case, tire, "wls")
    say = progress or (lambda msg: None)
    say(f"{tire}: best fit ({estimator} polished by least squares, and least squares from {starts} starts) ...")
    fit = best_fit(problem, estimator, seed, max_evals, options, n_starts=starts, scan_values=scan_values,
                   staged=True)
    check_usable(problem, fit)
    say(f"{tire}: best fit chi2 {fit.chi2:.2f} for {problem.n_residuals} residuals ({time.perf_counter() - t0:.0f} s)")
    dof = problem.n_residuals - len(problem.names)
    profiles = {}
    for _round in range(REPROFILE_ROUNDS):
        # a profile that finds a better point than the best fit makes it the best fit; every profile is
        # then walked again from it (the others' levels were measured from the old minimum, their refits
        # started from its parameters, and the Birge scale was the old chi2's: RICSAC-3 had a 95 %
        # interval that excluded a speed fitting better than its own minimum, and "chi2/dof 36.66"
        # beside "scaled x37.6")
        scale = max(1.0, fit.chi2 / dof) if dof > 0 else None
        improved = False
        for name in names:
            p = profile(problem, name, fit, max_steps=profile_steps, refit_evals=refit_evals, scale=scale)
            profiles[name] = p
            say(f"{tire}: profile of {name} ({len(p.grid)} points), 95 % {format_interval(p)} "
                f"({time.perf_counter() - t0:.0f} s)")
            if p.chi2_min < fit.chi2 - 1e-6:   # the profile found a better point: it is the best fit now
                improved = improved or p.chi2_min < fit.chi2 - REPROFILE_GAIN
                fit = dataclasses.replace(fit, x=p.x_min, chi2=p.chi2_min, nfev=fit.nfev + p.nfev,
                                          message=fit.message + f"; improved by the profile of {name}")
        if not improved:
            break
    unsettled = improved
    n_res = problem.n_residuals
    return SpeedResult(case=case, tire=tire, estimator=estimator, fit=fit, profiles=profiles, n_residuals=n_res,
                       n_parameters=len(problem.names), wall_time_s=time.perf_counter() - t0, problem=problem,
                       unsettled=unsettled)


def check_usable(problem: CaseProblem, fit: BestFit) -> None:
    """InputError (exit 2) when the best fit is a penalised candidate: no point of the search gave a
    usable simulation, so nothing can be profiled. Why: the case's bounds can exclude every impact
    (speeds between which the cars never close on each other at the impact centre); this ended in
    a RuntimeError (exit 1) after every profile had been walked on the penalty."""
    if penalised(problem.residuals(fit.x[None, :])[0]):
        raise InputError("no candidate within the bounds under [parameters] gives a usable simulation (every "
                         "residual at the penalty: the vehicles do not approach at the impact centre, or the "
                         "impact is unphysical, wherever the search looked); check the speed bounds and the "
                         "impact geometry", file=str(problem.case.path), key="parameters")


def speed_command(case_path: str, tire: str = "gim", estimator: str = "box_complex", seed: int = 0,
                  max_evals: int = 3000, out: str | None = None, force: bool = False,
                  data_root: str | None = None, impact_model: str | None = None, progress=None):
    """``workbench speed``: writes DIR/speed.json; ``progress`` as in :func:`reconstruct_speeds`."""
    from pathlib import Path

    import impact_models
    from workbench import io
    from workbench.cases.case import load_case
    from workbench.fit.estimate import check_estimate_options

    case = load_case(case_path, data_root=data_root)
    if impact_model is not None and case.alternatives:
        # the members are read as they are written (workbench.fit.alternatives): an override of one
        # would compare members under different impact models
        raise InputError("--impact-model cannot be combined with [[alternatives]]: set [impact] model in the "
                         "case and in each alternative's file", file=str(case.path), key="alternatives")
    case = impact_models.use(case, impact_model)
    outs = io.output_set(Path(out) if out else Path("results") / case.name / "speed", ["speed.json"], force=force,
                         command="speed")
    tires = tire_list(tire)
    registry.load("estimators", estimator)
    check_estimate_options(seed, max_evals)
    res = reconstruct_speeds(case, tires if len(tires) > 1 else tires[0], estimator, seed, max_evals,
                             progress=progress)
    with outs:
        outs.write_json("speed.json", res.as_dict())
    return outs.out_dir, res


def tire_list(text: str) -> list[str]:
    """``--tire`` of ``workbench speed``: one tyre model, several separated by commas, or ``all``."""
    from workbench.cases.schema import listed_once

    names = registry.loadable("tire_models") if text.strip() == "all" else [t.strip() for t in text.split(",")]
    if not all(names):
        raise InputError(f"{text!r}: an empty name in the list (tyre models separated by commas, or 'all')",
                         key="--tire")
    repeat = listed_once(names)
    if repeat:
        raise InputError(repeat, key="--tire")
    for t in names:
        try:
            registry.load("tire_models", t)
        except InputError as e:
            raise InputError(str(e), key="--tire") from None
    return names


def profile_warnings(p: SpeedProfile, priors: dict | None = None) -> list[str]:
    """What a reader must know before reading this speed's interval (``priors``: the case's)."""
    from workbench.fit.adequacy import prior_share_warning

    out = [w] if (w := prior_share_warning(p.name, (priors or {}).get(p.name), p.low["95"], p.high["95"])) else []
    sides = [s for s, b in (("low", p.low_at_bound["95"]), ("high", p.high_at_bound["95"])) if b]
    if sides:
        out.append(f"{p.name}: the 95 % interval runs to the {' and '.join(sides)} bound of "
                   f"[{p.bounds[0]:g}, {p.bounds[1]:g}]: the data do not determine the speed on that side")
    for side, names in p.held.items():
        if names:
            out.append(f"{p.name}: the 95 % interval's {side} end is held by {', '.join(names)} at "
                       f"{'its bound' if len(names) == 1 else 'their bounds'}, not by the data: that end is the "
                       "[parameters] range read through the model (narrow it only with evidence, or add data)")
    if any(p.gaps.values()):
        out.append(f"{p.name}: the alternatives' bands do not join at the " + " and ".join(
            f"{lv} %" for lv, g in p.gaps.items() if g) + " level: the interval is the hull of separate pieces")
    if p.jagged:
        out.append(f"{p.name}: the profile is jagged (it falls again walking away from its minimum, after "
                   "neighbour restarts): refits end in different local minima, the interval is rough")
    return out


def fit_warnings(res: SpeedResult) -> list[str]:
    """Model adequacy (chi2_min against the residuals' count and the degrees of freedom), the
    best fit's parameters that sit on a bound of their range (workbench.fit.adequacy), and a
    fitted impact centre off the cars' outlines (plausibility.geometry_warnings)."""
    from workbench.fit.adequacy import bound_warnings, fit_adequacy_warnings

    out = fit_adequacy_warnings(res.chi2_min, res.n_residuals, res.n_parameters, "the intervals are too narrow",
                                n_priors=len(res.case.priors) if res.case is not None else 0,
                                problem=res.problem, x=None if res.problem is None else res.fit.x)
    if getattr(res, "unsettled", False):
        out.append(f"the profiles kept finding better fits than the best one ({REPROFILE_ROUNDS} rounds, each walked "
                   "again from the better point): the chi-square surface is rough and no minimum settled, so the "
                   "intervals are not to be read as such")
    if res.problem is not None:
        out += bound_warnings(res.problem.names, res.fit.x, res.problem.model.bounds(), res.case)
        # the best fit's values and motion as `simulate` would say them (plausibility, a car still
        # moving at t_max, an impact centre fitted as a nuisance that wandered off the cars)
        from workbench.fit.adequacy import answer_warnings

        if res.case is not None:
            out += answer_warnings(res.problem, res.fit.x)
    return out


def summary_lines(res: SpeedResult) -> tuple[list[str], list[str]]:
    """The terminal summary of ``workbench speed`` (each speed with its intervals) and its warnings,
    as the other commands' summaries (workbench/summary.py): the lines for stdout, the warnings for
    stderr."""
    dof = res.n_residuals - res.n_parameters
    which = " (initial speeds at t = 0: one vehicle, no impact)" if res.case.one_vehicle else ""
    compared = f" (the best fit of the tyre models {', '.join(res.tires)}, compared as alternatives)" if len(res.tires) > 1 else ""
    lines = [f"{res.case.name}, {res.tire} tyres{compared}{which}: chi2_min {res.chi2_min:.2f} for {res.n_residuals} residuals, "
             f"{res.n_parameters} parameters" + (f" (chi2/dof {res.chi2_min / dof:.2f})" if dof > 0 else "")]
    warnings = list(res.warnings_of_fit)
    if res.alternatives:
        lines.append(f"  discrete alternatives (best: {res.chosen}; delta = chi2_min + sigma term - 2 ln prior above "
                     "the best; profiled where delta <= 6):")
        for a in res.alternatives:
            lines.append(f"    {a['name']:<46} prior {a['prior']:.3f}  chi2_min {a['chi2_min']:9.2f}  sigma term "
                         f"{a['sigma_term']:+8.2f}  delta {a['delta']:8.2f}" + ("" if a["profiled"] else "  (not profiled)"))
        lines.append("  speeds: the envelope over the alternatives (their chi2 for the fit line above is the best one's)")
    for name, p in res.profiles.items():
        line = f"  {name}: {p.estimate:.1f}   68 % {format_interval(p, '68')}   95 % {format_interval(p, '95')}"
        if p.scale is not None and p.scale > 1:
            line += f"   95 % scaled x{p.scale:.1f} {format_interval(p, '95s')}"
            if dof > 0 and not math.isclose(p.scale, max(1.0, res.chi2_min / dof), rel_tol=1e-9):
                # unsettled: the last round's profile found a better fit than the one it was walked from
                line += f" (the scale of chi2 {p.scale * dof:.2f}, the fit this profile was walked from)"
        if p.jagged or res.unsettled:   # (RICSAC-3: 68 % [51.9902, 52.0475], 50x too narrow: session 40's probe)
            line += f"   NOT RELIABLE: the profile is {'jagged' if p.jagged else 'unsettled'} (warnings below)"
        if (m := res.case.measured_value(name)) is not None:
            line += f"   measured {m:.1f}"
        lines.append(line)
        for a in p.alternatives:
            if a["profiled"] and a["delta"] <= LEVELS["95"]:
                (lo, hi), d = a["interval_95_given_it"], interval_digits(*a["interval_95_given_it"])   # (0.1 hid narrow ones)
                lines.append(f"    given {a['alternative']}: {a['estimate']:.{d}f}, 95 % [{'bound' if lo is None else f'{lo:.{d}f}'}, "
                             f"{'bound' if hi is None else f'{hi:.{d}f}'}] (delta {a['delta']:.2f})")
        warnings += profile_warnings(p, res.case.priors)
    warnings += res.approach_warnings
    if len(res.tires) <= 1:
        # ten noise seeds of a second simulator's data: Gim's 95 % covered 0 of 20, the best model's 14 (benchmarks/foreign_seeds.py)
        lines.append(f"  (the intervals hold for the {res.tire} tyre model; `--tire all` profiles the choice of "
                     "tyre model too)")
    return lines, warnings

