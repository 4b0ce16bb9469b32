"""Discrete alternatives of a case's assumptions, profiled out of the speed intervals.

What a case assumes is not always a number with a spread. Which side of a car was struck,
whether the table's angle is between the axes or the paths, in which frame tabulated
displacements are read: each is a choice among a few readings. A case lists them as
``[[alternatives]]`` (docs/case-format.md): each alternative is a complete case file with a
prior probability p_k, and the case itself keeps 1 - sum p_k.

The speed v of interest is profiled over every continuous parameter and over the choice k:

    D(v) = min_k [ chi2_k(v) + 2 sum_i ln sigma_ik - 2 ln p_k ],

chi2_k the profile chi-square of alternative k (:func:`workbench.fit.speed.profile`), sigma_ik
its residuals' sigmas: -2 ln of the Gaussian likelihood up to a common constant, so that
members which differ in their sigmas (a rest-position survey read as 3 cm or as 30 cm) are
compared fairly; where the sigmas are the same the term is common and drops out. This is the
"envelope" of the discrete profiling method (Dauncey, Kenzie, Wardle and Davies, "Handling
uncertainties in background shapes: the discrete profiling method", JINST 10 (2015) P04015),
with the prior as a penalised likelihood; with equal priors the penalty is common and drops out.
Intervals are {v : D(v) - min D <= 1} (68 %) and <= 3.84 (95 %), as for a single case. That set
is the union over alternatives of {v : chi2_k(v) <= min D + t + 2 ln p_k}: alternative k
contributes only where it fits nearly as well as the best one. Its own profile is walked only
if its best fit is within 6 of min D (the profile's stop band); its shifted thresholds are
bisected like the ordinary ones.

The tyre model is a discrete alternative of the same kind (``workbench speed --tire
gim,sakai`` or ``--tire all``): every member is fitted with every listed tyre model, the prior
of each split equally among them. The tyre models differ in their force law, not in what is
fitted (the same case parameters, the same residuals and sigmas), so their chi-squares are
compared as they are; on tracked data from a second simulator the Gim intervals missed both true
speeds while the best-fitting model's covered them (docs/measured-data.md), so an interval
conditional on a tyre model the data do not choose is not the answer to give.

Alternatives must pose the same problem: the same speed parameters, the same free parameters
and the same number of residuals (a comparison between models with different counts would need
a complexity correction; Dauncey et al. add one per parameter, this module refuses instead and
says which file differs). The reported interval is the hull of the union;
``gaps`` says where the union is not one interval.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from workbench.cases.case import Case, load_case
from workbench.errors import InputError, Problem
from workbench.fit.objective import CaseProblem
from workbench.fit.search import best_fit, speed_names

#: an alternative whose best fit is further than this above the best penalised minimum is not profiled:
#: above the 95 % level (3.84) plus room for a profile that finds a lower point than its best fit
PROFILE_BAND = 6.0


def members(case: Case, tires: list[str] | None = None) -> list[tuple[str, Case, float, str | None]]:
    """(name, case, prior, tyre model) of the case itself and of each alternative, each with every
    tyre model of ``tires`` (its prior split equally among them; one tyre model: its name is not
    added to the member's), checked to pose the same problem."""
    tires = list(tires or [None])
    out = []
    for name, c, prior in _case_members(case):
        for t in tires:
            label = name if len(tires) == 1 else (t if not case.alternatives else f"{name} / {t}")
            out.append((label, c, prior / len(tires), t))
    return out


def _case_members(case: Case) -> list[tuple[str, Case, float]]:
    """(name, case, prior) of the case itself and of each of its [[alternatives]]."""
    out = [(case.name, case, case.own_prior)]
    names = speed_names(case)
    for i, alt in enumerate(case.alternatives):
        where = f"alternatives[{i}].case"
        other = load_case(alt.path)
        if other.alternatives:
            raise InputError(Problem(str(case.path), where, f"{alt.path.name} lists alternatives of its own; an "
                                     "alternative must be a plain case (list every alternative in one file)"))
        if speed_names(other) != names:
            raise InputError(Problem(str(case.path), where, f"{alt.path.name} estimates the speeds "
                                     f"{speed_names(other)}, this case {names}: alternatives must estimate the same"))
        out.append((alt.name, other, alt.prior))
    return out


def check_same_problem(case: Case, problems: list[CaseProblem], tires: list[str] | None = None) -> None:
    first = problems[0]
    n_tires = len(tires or [None])
    for j, p in enumerate(problems[1:], start=1):
        i = j // n_tires - 1  # the alternative's index ([[alternatives]] after the case), -1: the case itself
        if p.n_residuals != first.n_residuals or sorted(p.names) != sorted(first.names):
            extra = sorted(set(p.names) ^ set(first.names))
            if i < 0:  # the case itself with another tyre model
                raise InputError(Problem(str(case.path), "--tire",
                                         f"with the {tires[j % n_tires]} tyre model the case has {p.n_residuals} "
                                         f"residuals and {len(p.names)} free parameters, with {tires[0]} "
                                         f"{first.n_residuals} and {len(first.names)}: tyre models compared must "
                                         "pose the same problem"))
            raise InputError(Problem(str(case.path), f"alternatives[{i}].case",
                                     f"{p.case.path.name} has {p.n_residuals} residuals and {len(p.names)} free "
                                     f"parameters, this case {first.n_residuals} and {len(first.names)}"
                                     + (f" (not in both: {', '.join(extra)})" if extra else "")
                                     + ": the likelihoods of alternatives are compared, so they must pose the same "
                                     "problem"))


def reconstruct_with_alternatives(case: Case, tires: list[str], estimator: str, seed: int, max_evals: int,
                                  options: dict | None, *, profile_steps: int, refit_evals: int, starts: int,
                                  scan_values: int, progress=None):
    """Best fit of every member (each [[alternatives]] case with each tyre model of ``tires``),
    profiles of those near the best, the envelope intervals."""
    import time

    from workbench.fit.objective import penalised
    from workbench.fit.speed import LEVELS, REPROFILE_GAIN, REPROFILE_ROUNDS, SpeedResult, check_usable, profile

    t0 = time.perf_counter()
    mem = members(case, tires)
    problems = [CaseProblem(c, t, "wls") for _, c, _, t in mem]
    check_same_problem(case, problems, tires)
    names = speed_names(case)
    say = progress or (lambda msg: None)
    say(f"{len(mem)} members (the case and its alternatives x {len(tires)} tyre model(s)): best fit of each "
        f"({estimator} and least squares from {starts} starts), then the profiles of those within "
        f"{PROFILE_BAND:g} of the best ...")
    fits = []
    for k, ((name, *_), problem) in enumerate(zip(mem, problems)):
        fits.append(best_fit(problem, estimator, seed, max_evals, options, n_starts=starts,
                             scan_values=scan_values, staged=True))
        say(f"member {k + 1}/{len(mem)} {name}: best fit chi2 {fits[-1].chi2:.2f} ({time.perf_counter() - t0:.0f} s)")
    if all(penalised(p.residuals(f.x[None, :])[0]) for f, p in zip(fits, problems)):
        check_usable(problems[0], fits[0])      # every member penalised: exit 2, naming the case
    # -2 ln p_k, plus the members' Gaussian normalisation relative to the case's own
    sigma_term = [2.0 * (pr.log_sigma_sum() - problems[0].log_sigma_sum()) for pr in problems]
    penalty = [-2.0 * math.log(p) + st for (_, _, p, _), st in zip(mem, sigma_term)]
    for _round in range(REPROFILE_ROUNDS):
        # as for one model (speed.reconstruct_speeds): a profile that finds a better point than its
        # member's best fit makes it that member's best fit, and the members near the best are walked
        # again from there (their levels and gaps were measured from the old minima)
        d_best = min(f.chi2 + pen for f, pen in zip(fits, penalty))
        profiles: list[dict | None] = []
        near = sum(f.chi2 + pen - d_best <= PROFILE_BAND for f, pen in zip(fits, penalty))
        for (name, *_), problem, fit, pen in zip(mem, problems, fits, penalty):
            gap = fit.chi2 + pen - d_best
            if gap > PROFILE_BAND:
                profiles.append(None)
                continue
            extra = {f"{lv}@": LEVELS[lv] - gap for lv in ("68", "95")}
            profiles.append({n: profile(problem, n, fit, max_steps=profile_steps, refit_evals=refit_evals,
                                        extra_levels=extra) for n in names})
            say(f"profiled {len(profiles) - profiles.count(None)}/{near} {name} (delta {gap:.2f}) "
                f"({time.perf_counter() - t0:.0f} s)")
        improved = False
        for k, pr in enumerate(profiles):
            for p in (pr or {}).values():
                if p.chi2_min < fits[k].chi2 - REPROFILE_GAIN:
                    fits[k] = dataclasses.replace(fits[k], x=p.x_min, chi2=p.chi2_min, nfev=fits[k].nfev + p.nfev,
                                                  message=fits[k].message + f"; improved by the profile of {p.name}")
                    improved = True
        if not improved:
            break
    # the penalised minima again: a profile can find a lower point than its member's best fit
    d_min = [min([f.chi2] + [p.chi2_min for p in (pr or {}).values()]) + pen
             for f, pr, pen in zip(fits, profiles, penalty)]
    k_best = int(np.argmin(d_min))
    d_best = d_min[k_best]
    combined = {n: combine(n, mem, profiles, penalty, d_best, k_best) for n in names}
    summary = [{"name": name, "file": str(c.path), "tire_model": t, "prior": prior, "sigma_term": st, "penalty": pen,
                "chi2_min": dm - pen, "delta": dm - d_best, "profiled": pr is not None, "best": k == k_best}
               for k, ((name, c, prior, t), st, pen, dm, pr) in enumerate(zip(mem, sigma_term, penalty, d_min,
                                                                              profiles))]
    best_problem, best = problems[k_best], fits[k_best]
    for p in (profiles[k_best] or {}).values():     # the best member's own best point
        if p.chi2_min < best.chi2 - 1e-6:
            best = type(best)(x=p.x_min, chi2=p.chi2_min, nfev=best.nfev + p.nfev, estimator=best.estimator,
                              message=best.message + f"; improved by the profile of {p.name}")
    return SpeedResult(case=case, tire=mem[k_best][3], estimator=estimator, fit=best, profiles=combined,
                       n_residuals=best_problem.n_residuals, n_parameters=len(best_problem.names),
                       wall_time_s=time.perf_counter() - t0, problem=best_problem, alternatives=summary,
                       chosen=mem[k_best][0], tires=list(tires), unsettled=improved)


def union_of_bands(grids: list[tuple[np.ndarray, np.ndarray]], thr: float):
    """The hull of the union of the bands {v : delta_k(v) <= thr} of profiles k, each ``(values,
    delta)`` on a common scale (delta 0 at the reference point): (low, high, low runs to a bound,
    high runs to a bound, the union is not one interval). low / high are None where a band runs
    to the bound. Used by :func:`combine` and by ``workbench validate``'s profiled rows."""
    from workbench.fit.speed import hull

    pieces = sorted((hull(values, delta, thr) for values, delta in grids if delta.min() <= thr),
                    key=lambda h: -math.inf if h[0] is None else h[0])
    low_b, high_b = any(h[2] for h in pieces), any(h[3] for h in pieces)
    low = None if low_b else min(h[0] for h in pieces)
    high = None if high_b else max(h[1] for h in pieces)
    # the union is one interval when each piece starts before the previous ones end
    reach, split = None, False
    for lo, hi, lb, hb in pieces:
        if reach is not None and not lb and lo > reach:
            split = True
        reach = math.inf if hb else max(reach if reach is not None else -math.inf, hi)
    return low, high, low_b, high_b, split


def combine(name: str, mem, profiles, penalty, d_best: float, k_best: int):
    """The envelope profile of one speed: per level the hull of the union of the members' bands."""
    from workbench.fit.speed import LEVELS, SpeedProfile, hull

    low, high, low_b, high_b, gaps = {}, {}, {}, {}, {}
    per = []
    # the bands are read from this speed's lowest penalised profile point, which is d_best unless the
    # best point of all lies on another speed's profile only (a jagged fit): then d_best would leave
    # this speed's bands narrower, or empty (min() of no pieces), where a single profile reads its own
    ref = max(d_best, min(min(c for _, c in pr[name].grid) + penalty[k] for k, pr in enumerate(profiles)
                          if pr is not None))
    grids = [(np.array([v for v, _ in pr[name].grid]), np.array([c for _, c in pr[name].grid]) + penalty[k] - ref)
             for k, pr in enumerate(profiles) if pr is not None]
    for level, thr in LEVELS.items():
        low[level], high[level], low_b[level], high_b[level], gaps[level] = union_of_bands(grids, thr)
    low["95s"] = high["95s"] = low_b["95s"] = high_b["95s"] = None     # no common Birge scale
    for k, ((mname, _, prior, *_), pr) in enumerate(zip(mem, profiles)):
        entry = {"alternative": mname, "prior": prior, "profiled": pr is not None}
        if pr is not None:
            p = pr[name]
            c = np.array([c for _, c in p.grid])
            lo, hi, _, _ = hull(np.array([v for v, _ in p.grid]), c - c.min(), LEVELS["95"])
            entry.update(estimate=p.estimate, chi2_min=p.chi2_min, jagged=p.jagged,
                         delta=p.chi2_min + penalty[k] - d_best, interval_95_given_it=[lo, hi], grid=p.grid)
        per.append(entry)
    best = profiles[k_best][name]
    # the envelope on the best member's scale: at each grid value the lowest member there
    grid_vals = sorted({v for pr in profiles if pr is not None for v, _ in pr[name].grid})
    env = []
    for v in grid_vals:
        cs = []
        for k, pr in enumerate(profiles):
            if pr is None:
                continue
            vs = [a for a, _ in pr[name].grid]
            if vs[0] <= v <= vs[-1]:
                cs.append(float(np.interp(v, vs, [c for _, c in pr[name].grid])) + penalty[k] - penalty[k_best])
        env.append((v, min(cs)))
    # each end of the 95 % envelope is a member's end: the parameters that member's bounds hold there
    held, live = {}, [pr[name] for pr in profiles if pr is not None]
    ends = [(hull(v, dl, LEVELS["95"]), p) for (v, dl), p in zip(grids, live) if dl.min() <= LEVELS["95"]]
    for side, pick, outer, runs_out in (("low", 0, min, low_b["95"]), ("high", 1, max, high_b["95"])):
        at = [(e[pick], p) for e, p in ends if e[pick] is not None]
        if at and not runs_out:   # (an end at the speed's own bound is said as that, not as held)
            held[side] = list(outer(at, key=lambda t: t[0])[1].held.get(side, []))
    out = SpeedProfile(name=name, vehicle=best.vehicle, estimate=best.estimate, chi2_min=best.chi2_min, low=low,
                       high=high, low_at_bound=low_b, high_at_bound=high_b, bounds=best.bounds, grid=env,
                       nfev=sum(pr[name].nfev for pr in profiles if pr is not None), scale=None,
                       x_min=best.x_min, jagged=any(pr[name].jagged for pr in profiles if pr is not None),
                       held=held)
    out.alternatives = per
    out.gaps = gaps
    return out
