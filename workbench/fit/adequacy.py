"""What a reader must know about a best fit before trusting it: does the model explain the data,
does a bound hold a parameter, is an observation missed by far.

Shared by ``workbench estimate`` (workbench/fit/estimate.py) and ``workbench speed``
(workbench/fit/speed.py), which print these as warnings on the terminal and list them under
``warnings`` in their JSON.
"""

from __future__ import annotations

import math

import numpy as np

from workbench.params import span

#: a fit is inadequate when its weighted chi2 exceeds this quantile of the chi-square distribution
#: with as many degrees of freedom as residuals: a generous test (the parameters' count is not
#: subtracted, since how many of them the data determine is not known)
ADEQUACY_LEVEL = 0.99
#: a rest position missed by more than this many of its sigmas (position or yaw) is named: at 5
#: sigma a Gaussian error is a one-in-a-million event, so the model (or the sigma) is wrong there
MISS_SIGMAS = 5.0


def chi2_adequate(chi2: float, n_residuals: int) -> bool:
    """chi2 within the :data:`ADEQUACY_LEVEL` quantile for ``n_residuals`` degrees of freedom."""
    from scipy.stats import chi2 as chi2_dist

    return bool(chi2 <= chi2_dist.ppf(ADEQUACY_LEVEL, max(n_residuals, 1)))


def inadequacy_warning(chi2: float, n_residuals: int, n_parameters: int,
                       consequence: str = "the answer is not to be trusted as it stands") -> str | None:
    """A warning where :func:`chi2_adequate` fails (saying ``consequence``), else None."""
    if chi2_adequate(chi2, n_residuals):
        return None
    dof = n_residuals - n_parameters
    ratio = f", chi2/dof {chi2 / dof:.1f}" if dof > 0 else ""
    return (f"model inadequate: chi2 {chi2:.1f} for {n_residuals} residuals{ratio} (above the "
            f"{100 * ADEQUACY_LEVEL:g} % point): the model does not explain the data at the stated sigmas, "
            f"{consequence}")


def fit_adequacy_warnings(chi2: float, n_residuals: int, n_parameters: int, consequence: str,
                          n_priors: int = 0, problem=None, x=None) -> list[str]:
    """What `speed` and `posterior` say of a best fit before its intervals: no degrees of freedom
    left (chi2 then tests nothing), :func:`inadequacy_warning` (saying ``consequence``, and, given
    the fit's ``problem`` and point ``x``, where its chi2 lies: :func:`chi2_location`), or a chi2
    too small for its sigmas (:func:`too_good_warning`). ``n_priors``: the Gaussian priors among
    the residuals (what the intervals then rest on; without any, the bounds)."""
    out = []
    if n_residuals - n_parameters <= 0:   # session 28's probe: RICSAC-7, 12 parameters for 12 residuals
        rest_on = "the priors and the [parameters] bounds" if n_priors else "the [parameters] bounds (the case has no priors)"
        out.append(f"{n_parameters} parameters for {n_residuals} residuals{' (priors counted)' if n_priors else ''}: no "
                   f"degrees of freedom are left, so chi2 cannot test the model and the intervals rest on {rest_on}")
    bad = inadequacy_warning(chi2, n_residuals, n_parameters, consequence)
    if bad and problem is not None:
        bad += f"; the chi2 lies in: {chi2_location(problem, x)}"
    return out + ([bad] if bad else []) + ([low] if (low := too_good_warning(chi2, n_residuals, n_parameters)) else [])


def chi2_location(problem, x) -> str:
    """Where the chi2 of ``problem`` at ``x`` lies, by vehicle and channel (a rest position, the
    tracked x, y, yaw with their time window, a prior and how many sd the fit is off it): the
    diagnosis's residual_location (workbench.loop.evidence). Why: `speed` said "model inadequate:
    chi2 ..." alone, and a prior the data contradict read as a model the data reject."""
    from types import SimpleNamespace

    from workbench.loop.evidence import residual_location

    r = problem.residuals(np.asarray(x, dtype=float)[None, :])[0]
    return residual_location(SimpleNamespace(problem=problem, r=r, n=r.size))["text"]


def unidentified_warning(problem, x) -> str | None:
    """A warning where the residuals (priors included) at ``x`` do not change along some direction of the
    parameters: their Jacobian (central differences, parameters in range units: identifiability's steps)
    has rank below the parameters' count, so ``x`` is one of a line (or more) of answers that fit equally
    well. Why: a locked skid to one rest position fixes v^2 / (2 mu g) only; `estimate` returned 73.5, 42.8
    or 77.3 km/h by its start, each "success: yes" with no warning (session 39's probe)."""
    from workbench.fit.identifiability import observation_jacobian, singular_values

    jac = observation_jacobian(problem, np.asarray(x, dtype=float), priors=True)      # (R, P), range units
    if not np.all(np.isfinite(jac)) or not np.any(jac):   # (no residual moves at all: a penalised answer)
        return None
    sv = singular_values(jac)
    rank, p = sv["rank"], jac.shape[1]
    if rank >= p:
        return None
    weak = np.abs(sv["flattest"])
    names = [problem.names[j] for j in np.argsort(-weak) if weak[j] >= 0.1 * weak.max()]
    return (f"the data do not determine every parameter: the residuals do not change along a direction mostly of "
            f"{', '.join(names)} (their Jacobian at the answer has rank {rank} of {p}), so this answer is one of many "
            "that fit equally well, chosen by where the search started; `workbench speed` gives the speeds' "
            "intervals, and a prior or more observations determine it")


#: a speed's interval is its prior's rather than the data's when the prior gives more than this share
#: of its information: for Gaussians 1/s^2 = 1/sd_prior^2 + 1/s_data^2, so the share is s^2 / sd_prior^2,
#: with s the interval's half-width over its normal quantile (1.96 at 95 %)
PRIOR_SHARE = 0.5


def prior_share_warning(name: str, prior: tuple[float, float] | None, lo: float | None, hi: float | None,
                        what: str = "95 % interval") -> str | None:
    """A warning where the 95 % interval [lo, hi] of ``name`` owes more than :data:`PRIOR_SHARE` of
    its information to the case's prior (mean, sd) on it. Why: session 38's probe gave the impact
    speed a prior of sd 0.01 and got a "reliable" [50.0, 50.0] with no word that it restates the prior."""
    if prior is None or lo is None or hi is None or not prior[1] > 0:
        return None
    share = min(1.0, ((hi - lo) / (2 * 1.959964)) ** 2 / prior[1] ** 2)
    if share <= PRIOR_SHARE:
        return None
    return (f"{name}: its {what} [{lo:.4g}, {hi:.4g}] is mostly its prior's ({prior[0]:g} +- {prior[1]:g} in "
            f"[priors]: {100 * share:.0f} % of its information), not the data's: it restates the assumption")


#: a fit whose chi2 is below this quantile for its degrees of freedom fits better than its sigmas allow
TOO_GOOD_LEVEL = 0.01


#: what a fit far below its noise means for an interval (the default consequence said)
WIDE_INTERVALS = "so the intervals, which scale with the sigmas, are wider than the data support"


def too_good_warning(chi2: float, n_residuals: int, n_parameters: int, consequence: str = WIDE_INTERVALS
                     ) -> str | None:
    """A warning where chi2 lies below the :data:`TOO_GOOD_LEVEL` point of the chi-square distribution
    with n - p degrees of freedom, saying ``consequence``. Why: noise-free data (or sigmas far above the scatter) fitted to
    chi2 0.005 for 93 residuals was reported as an ordinary fit (session 31's probe), while its
    intervals, which scale with the stated sigmas, are then wider than the data's scatter supports."""
    from scipy.stats import chi2 as chi2_dist

    dof = n_residuals - n_parameters
    if dof <= 0 or chi2 >= chi2_dist.ppf(TOO_GOOD_LEVEL, dof):
        return None
    return (f"chi2 {chi2:.3g} for {dof} degrees of freedom is below the {100 * TOO_GOOD_LEVEL:g} % point "
            f"({chi2_dist.ppf(TOO_GOOD_LEVEL, dof):.3g}): the data scatter far less than their stated sigmas "
            f"(noise-free data, or sigmas overstated), {consequence}")


def bound_warnings(names, x, bounds, case=None) -> list[str]:
    """One warning per parameter of the fit ``x`` at a bound (within :func:`_end_tolerance`). With
    ``case``, a bound that is the parameter's physical limit (a slip of 0, a friction of 0) is
    said to be one: there the model, not the range, is what stops the fit."""
    out = []
    for name, v, (lo, hi), low, physical, _ in _at_bounds(names, x, bounds, case):
        what = f"{name} = {v:.4g} is at the {'low' if low else 'high'} end of its range {span(lo, hi)} in the best fit"
        if physical:
            out.append(f"{what}, its physical limit: the data push it there and the model cannot follow "
                       "(an effect it lacks, or an observation it cannot explain), or the search stopped "
                       "there (another seed or estimator tells which)")
        else:
            out.append(f"{what}: the data push it there and the bound, not the data, holds it")
    return out


def _at_bounds(names, x, bounds, case=None):
    """(name, value, (lo, hi), at the low end, that end the physical limit, that end the plausible range's end) of
    each parameter of ``x`` at a bound."""
    from workbench.cases.plausibility import physical_limits, plausible_limits

    for name, v, (lo, hi) in zip(names, np.asarray(x, dtype=float), np.asarray(bounds, dtype=float)):
        side = at_bound(v, lo, hi)
        if side is not None:
            low = side == "low"
            yield (name, float(v), (float(lo), float(hi)), low,
                   _is_end(physical_limits(case, name) if case is not None else None, low, lo, hi),
                   _is_end(plausible_limits(case, name) if case is not None else None, low, lo, hi))


def _is_end(limits, low: bool, lo: float, hi: float) -> bool:
    """Whether the bound at that end of [lo, hi] is the same end of ``limits`` (within :func:`_end_tolerance`)."""
    end = lo if low else hi
    return limits is not None and abs(end - (limits[0] if low else limits[1])) <= _end_tolerance(lo, hi, end)


def held_by_range(names, x, bounds, case=None) -> list[str]:
    """The parameters of ``x`` at a bound that is neither their physical limit nor an end of their plausible
    range (e_n 0 of [0, 0.5], a plastic impact, is the physics' too): the case author's range, not the data,
    holds them there (:func:`bound_warnings` says so), so an interval resting on that fit rests on it
    (session 38's probe: B.friction at its bound 0.5 left a speed's interval 'reliable')."""
    return [name for name, _, _, _, physical, plausible in _at_bounds(names, x, bounds, case)
            if not (physical or plausible)]


def at_bound(v: float, lo: float, hi: float) -> str | None:
    """"low" or "high" where ``v`` is at that end of [lo, hi] (within :func:`_end_tolerance`), else None:
    the one rule of "at its bound" (the fit's warnings, and the ends of a speed's profile band)."""
    if v <= lo + _end_tolerance(lo, hi, lo):
        return "low"
    if v >= hi - _end_tolerance(lo, hi, hi):
        return "high"
    return None


def _end_tolerance(lo: float, hi: float, end: float) -> float:
    """How near ``end`` of [lo, hi] a value is "at" it: 1e-6 of the range, but at most 1e-3 of a
    non-zero end itself. Why (session 30's probe): over [1, 1e9] the range's share is 1000, and a yaw
    inertia of 312 was said to sit at its bound 1, "its physical limit"."""
    tol = 1e-6 * (hi - lo)
    return min(tol, 1e-3 * abs(end)) if end != 0 else tol


def start_warnings(names, x0, bounds) -> list[str]:
    """One warning per parameter whose value written in the case (the estimators' start) lies outside
    its [parameters] range: the start is put on the nearest bound without a word otherwise, and a value
    typed into the wrong table or unit is often what it shows."""
    out = []
    for name, v, (lo, hi) in zip(names, np.asarray(x0, dtype=float), np.asarray(bounds, dtype=float)):
        if not lo <= v <= hi:
            out.append(f"{name}: the case's value {v:g}, the estimators' start, is outside its range {span(lo, hi)} "
                       f"under [parameters]; the start was {min(max(v, lo), hi):g}, the nearest bound")
    return out


def rest_miss_warnings(case, rest_error: dict[str, dict[str, float]]) -> list[str]:
    """A warning per observed rest position the fit misses by more than :data:`MISS_SIGMAS` of its
    sigma in position or in yaw. ``rest_error``: vehicle -> distance_m, yaw_deg (Fit.rest_error)."""
    out = []
    for r in case.observations.rest if case.observations is not None else ():
        e = rest_error.get(r.vehicle)
        if e is None:
            continue
        n_xy, n_yaw = e["distance_m"] / r.sigma_xy, abs(math.radians(e["yaw_deg"])) / r.sigma_yaw
        if max(n_xy, n_yaw) > MISS_SIGMAS:
            default = "" if case.observations.has_sigmas else "; the defaults, the case writes none"
            out.append(f"{r.vehicle}: the fitted rest position is {e['distance_m']:.3g} m and {e['yaw_deg']:+.3g} deg "
                       f"from the observed one, {n_xy:.3g} and {n_yaw:.3g} times its sigmas "
                       f"({r.sigma_xy:g} m, {math.degrees(r.sigma_yaw):g} deg{default}): the fit does not reach "
                       "it: the model within its bounds cannot, or the search stopped short (another seed or "
                       "estimator tells which)")
    return out


def answer_warnings(problem, x) -> list[str]:
    """What `simulate` and `estimate` say of a point and `speed`, `posterior` did not: the values
    outside their plausible ranges (workbench.cases.plausibility) and the motion itself (a car that
    never comes to rest before t_max, whose "rest position" is where it happens to be then; an impact
    that gains energy; a rest position that moves beyond its tolerance when the step is halved;
    workbench.physics.checks). Why: on RICSAC-3 `speed`'s best fit had car B still driving in circles
    at 20 km/h at t_max, with no word, and the dt/2 check ran in `simulate` and `estimate` only
    (session 35's validate probe: that best fit's B moves 1.81 m at dt/2)."""
    from workbench.cases import addressing, plausibility
    from workbench.physics import checks

    case = problem.case
    x = np.asarray(x, dtype=float)
    sim = problem.model.simulate(x[None, :])
    values = addressing.values_used(case, dict(zip(problem.names, map(float, x))))
    _, step = checks.step_size_check(case, problem.model, x, sim, case.dt)
    return plausibility.warnings(case, values) + checks.outcome_warnings(case, sim, model=problem.model) + step


def interval_approach_warnings(case, names, x, profiles: dict) -> list[str]:
    """Each 95 % interval end of the speed profiles (name -> fit.speed.SpeedProfile) that no approach
    reaches (:func:`end_approach_warnings`): per side the plain end, else the scaled one (it lies
    further out, so the plain end unreachable makes it so too: said once)."""
    out = []
    for name, p in profiles.items():
        for side, ends in (("low", p.low), ("high", p.high)):
            for label, key in (("95 %", "95"), ("scaled 95 %", "95s")):
                said = end_approach_warnings(case, names, x, name, {f"{label} interval's {side}": ends.get(key)})
                if said:
                    out += said
                    break
    return out


def end_approach_warnings(case, names, x, name: str, ends: dict[str, float | None]) -> list[str]:
    """Each interval end of the speed ``name`` (``ends``: label -> value, in the name's unit) that no
    approach reaches: the best fit ``x`` (over ``names``) with the speed set to that end, its
    ``pre_impact`` line (approach_checks.approach_problems: a uniform change of speed from the start's
    speed over the line from the start to the car's impact position, both as the case writes them)
    needing more than a tyre's friction can give. Why: an interval read off the chi2 alone ran to
    speeds the case's own approach rules out, with nothing said (session 35's probe 3). (An approach
    line at 90 deg or more to the fitted course is refused before the speed is judged: no end is then.)"""
    from workbench.cases import addressing
    from workbench.cases.approach_checks import approach_problems

    vid = name.split(".", 1)[0]
    if case is None or not any(v.id == vid and v.pre_impact is not None for v in case.vehicles):
        return []
    key = f"vehicles[{case.vehicle_ids.index(vid)}].pre_impact.speed_kmh"   # (approach_problems' key)
    base = dict(zip(names, map(float, np.asarray(x, dtype=float))))
    out = []
    for label, value in ends.items():
        if value is None or not np.isfinite(value):
            continue
        hard, _ = approach_problems(addressing.with_values(case, {**base, name: float(value)}))
        why = [msg for where, msg in hard if where == key]
        if why:
            out.append(f"{name}: the {label} end {value:.1f} is a speed no approach reaches ({why[0]}): the "
                       "interval runs past what the case's pre_impact start allows")
    return out
