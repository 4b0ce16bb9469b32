"""Why a refitted candidate may not be kept (``workbench diagnose``, step 4; docs/diagnosis.md, "Plausibility").

Owns :func:`fit_flags`: an effect parameter at a bound or outside its plausible range, an event no
observation separates from the impact, an effect that changes nothing observable; with the wrapping of
full-turn directions first (:func:`wrap_turns`). Split from :mod:`workbench.loop.candidates`, which
calls it for every refit.
"""

from __future__ import annotations

import numpy as np

from workbench.loop.refit import ModelFit, effect_start
from workbench.params import span, unit_suffix

# (``Candidate`` in the annotations is workbench.loop.candidates.Candidate, not imported: that module imports this one)

#: a fitted effect parameter within this fraction of its range from a bound is "at its bound"
BOUND_FRACTION = 0.01
#: an effect whose fit changes the residual vector by less than this (chi2 units, the squared
#: change in sigmas) against the same base parameters without it changes nothing observable
NO_EFFECT_CHI2 = 1.0


def periodic(p) -> bool:
    """A direction over the full turn (unit deg, bounds spanning 360 deg or more): the model is the
    same at theta and theta +- 360, so its bounds are room for a search, not a limit."""
    return p.unit == "deg" and p.bounds[1] - p.bounds[0] >= 360.0


def wrap_turns(current: ModelFit, c: Candidate) -> None:
    """Every full-turn direction of the candidate's fit (:func:`periodic`) wrapped into [-180, 180),
    where the residual is the same there (it is: the effects take a direction through cos and
    sin; checked, and left as it is otherwise). Why: least squares from a start near +-180 can walk
    to the +-360 bound (a grade towards 30 deg with the masses freed, in mass-mismatched data: at
    360 deg, chi2 146.6 for 158 residuals, at the noise), and a fit at a bound is flagged and not
    kept, although 360 deg is 0 deg, nowhere near a limit. The chi2 and so the evidence are
    unchanged; a fit the bound held short of its optimum stays a little conservative."""
    if c.fit is None or c.problem is None:
        return
    specs = {p.name: p for p in c.effect.params}
    x = c.fit.x.copy()
    for j, name in enumerate(c.added.free, start=current.k):
        if periodic(specs[name.split(".", 1)[1]]) and not -180.0 <= x[j] < 180.0:
            x[j] = (x[j] + 180.0) % 360.0 - 180.0
    if np.array_equal(x, c.fit.x):
        return
    r = c.problem.residuals(x[None, :])[0]
    if abs(float(r @ r) - c.fit.chi2) <= 1e-6 * max(1.0, c.fit.chi2):
        c.fit = ModelFit(c.fit.case, c.fit.problem, x, r, c.fit.nfev, c.fit.added)


#: the parameter that places an effect's event in time (curb_strike, steering_change), and the length of its pulse
EVENT_TIME, EVENT_DURATION = "time_s", "duration_s"


def unseen_event(current: ModelFit, c: Candidate) -> list[str]:
    """A flag where the candidate's event ends before the first tracked sample of every car it acts on: no
    observation lies between the impact and the event, so the data cannot tell it from another outcome of
    the impact itself (an early curb strike is a post-impact velocity the impact model, masses or geometry
    got wrong). Why: once an event within 0.2 s of the impact was no longer "at its bound" (session 41),
    nothing else kept such a stand-in for an impact mismatch out (the review)."""
    tr = current.case.observations.trajectory if current.case.observations is not None else None
    names = [n.split(".", 1)[1] for n in c.added.free]
    if tr is None or EVENT_TIME not in names:
        return []
    value = dict(c.added.decl.params)
    value.update(zip(names, c.fit.x[current.k:current.k + len(names)]))
    end = float(value[EVENT_TIME]) + float(value.get(EVENT_DURATION, 0.0))
    cars = [c.vehicle] if c.vehicle else list(current.case.vehicle_ids)
    firsts = [float(np.min(tr.t[tr.vehicle == v])) for v in cars if np.any(tr.vehicle == v)]
    if not firsts or end >= min(firsts):
        return []
    return [f"{EVENT_TIME} = {value[EVENT_TIME]:.3g} s: the event ends ({end:.3g} s) before the first tracked sample of "
            f"{' and '.join(cars)} ({min(firsts):.3g} s), so the data cannot tell it from the impact's own outcome"]


def fit_flags(current: ModelFit, c: Candidate) -> list[str]:
    """Why a refitted candidate may not be kept: an effect parameter at (within
    :data:`BOUND_FRACTION` of the range of) a bound, outside its plausible range
    (ParamSpec.plausible), or an effect that changes nothing observable (the residual with the
    same base parameters and without the effect differs by less than :data:`NO_EFFECT_CHI2`:
    e.g. a friction zone with the car's own friction, or one no car reaches). Full-turn
    directions are first wrapped into [-180, 180) (:func:`wrap_turns`): their bounds are no limit."""
    wrap_turns(current, c)
    flags = []
    specs = {p.name: p for p in c.effect.params}
    bounds = c.problem.model.bounds()[current.k:]
    for (lo, hi), name, v in zip(bounds, c.added.free, c.fit.x[current.k:]):
        p = specs[name.split(".", 1)[1]]
        # an event time is resolved to one integration step: a strike 0.15 s after the impact (the bound 0)
        # is an event, not a fit held by its bound (1 % of [0, 20] s flagged every event in the first 0.2 s,
        # and the right curb strike, delta-BIC 1340, was set aside: session 41's probe)
        tol = min(BOUND_FRACTION * (hi - lo), current.case.dt) if p.name == EVENT_TIME else BOUND_FRACTION * (hi - lo)
        if v <= lo + tol or v >= hi - tol:
            flags.append(f"{p.name} = {v:.4g}{unit_suffix(p.unit)} is at its bound {span(lo, hi)}")
        elif p.plausible is not None and not p.plausible[0] <= v <= p.plausible[1]:
            flags.append(f"{p.name} = {v:.4g}{unit_suffix(p.unit)} is outside its plausible range "
                         f"[{p.plausible[0]:g}, {p.plausible[1]:g}]")
    flags += unseen_event(current, c)
    if c.effect.null:    # the same model with the effect switched off (Effect.null)
        ke = slice(current.k, current.k + len(c.added.free))   # nuisances a base change freed come after
        b = c.problem.model.bounds()[ke]
        x = c.fit.x.copy()
        x[ke] = np.clip(effect_start(c.effect, c.added, c.effect.null), b[:, 0], b[:, 1])
        without = c.fit.problem.residuals(x[None, :])[0]
    else:
        without = current.problem.residuals(c.fit.x[None, :current.k])[0]
    change = float(np.sum((c.fit.r - without) ** 2))
    if change < NO_EFFECT_CHI2:
        flags.append(f"changes nothing observable (the residual moves by chi2 {change:.2g} < {NO_EFFECT_CHI2:g} "
                     "when it is switched off)")
    return flags
