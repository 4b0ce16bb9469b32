"""A global refit of a candidate effect with the base parameters (``workbench diagnose``, issue 11 point 3).

The candidates' scan and refits (workbench/loop/candidates.py) start at the base fit, and a
base model that lacks the effect has bent its base parameters to mimic it. On data it did
not make, that bend can be a different basin altogether: in the mismatch study's spinning
cars with a friction zone beyond y = 6 m (data at dt 0.001 s), the base fit put car A's
steering at -28 deg (truth 4) and its friction at 0.62 (0.75); least squares from there with
the zone at its TRUE values stopped at chi2 6010, from ten base starts (the base fit's own)
at 5997, while the model reaches 250 (the noise) from the truth. No scan that holds the base
parameters there, or moves them by a local step, sees the zone's improvement. A rolling car
whose steering changed (stiffness x1.3 data): the steering change on the right car refitted
to chi2 2654 only this way, and with the tyre stiffness then fitted beside it to 323 (the
noise), while the diagnosis had kept the one on the wrong car.

So the first round's best effects, where no candidate reaches the noise, are refitted as the
base model was first fitted: the chosen estimator (Box's complex by default, a global search)
over the base AND effect parameters together, then least squares from its best point, the
written values and seeded random points, raced (refit.fit_base), all with the effect's
parameters in the region its scan covers (:func:`search_box`; an event time or a zone line's normal window by window,
:func:`search_windows`, one such fit each); then least squares in the full bounds from there and
from the candidate's fit. Kept only where it lowers chi2. The estimator
started from the candidate's fit, with least squares from its best point and that fit alone,
was not enough (the zone: 3394).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from workbench.errors import InputError
from workbench.loop.candidates import SCAN_PATH_FRACTIONS, Candidate, fit_flags, path_anchors, place_bound
from workbench.loop.evidence import delta_bic
from workbench.loop.refit import ModelFit, fit_base, least_squares

#: a zone's line is searched within the fitted paths' bounding box widened by this (m) each side
PATH_MARGIN_M = 2.0


def search_box(current: ModelFit, c: Candidate) -> np.ndarray:
    """The bounds of the global search (P, 2): the base parameters within their own bounds, the
    effect's where its scan looks (scan.scan_starts): an event time within the time to rest,
    a direction over one turn, a place within the fitted paths' bounding box (widened by
    :data:`PATH_MARGIN_M`), a size within its plausible range. Each within the parameter's bounds."""
    b = c.problem.model.bounds().copy()
    t_rest = current.problem.model.simulate(current.x[None, :]).t_rest[0]
    t_end = float(np.nanmax(np.where(np.isfinite(t_rest), t_rest, current.case.t_max)))
    pts = path_anchors(current, SCAN_PATH_FRACTIONS) if place_bound(c.effect) else None
    specs = {p.name: p for p in c.effect.params}
    for j, name in enumerate(c.added.free, start=current.k):
        p = specs[name.split(".", 1)[1]]
        if p.name == "time_s":
            lo, hi = 0.0, t_end
        elif p.unit == "deg" and p.bounds[1] - p.bounds[0] >= 360.0:
            lo, hi = -180.0, 180.0
        elif pts is not None and p.name in ("x", "y"):
            col = pts[:, 0 if p.name == "x" else 1]
            lo, hi = float(col.min()) - PATH_MARGIN_M, float(col.max()) + PATH_MARGIN_M
        else:
            lo, hi = p.plausible_range()
        b[j] = [max(lo, b[j, 0]), min(hi, b[j, 1])]
    return b


#: an event time is searched in this many windows of the time to rest, one global fit each
TIME_WINDOWS = 3
#: a zone line's normal is searched in this many windows of the full turn, one global fit each
DIRECTION_WINDOWS = 4


def _windows(c: Candidate, box: np.ndarray, j: int, param: str,
             spans: list[tuple[float, float, float]]) -> list[tuple[np.ndarray, tuple]]:
    """A copy of ``box`` per (low, high, written) span: row ``j`` (the effect's ``param``) within
    [low, high], the effect's written ``param`` (the estimator's start) at ``written``."""
    out = []
    for lo, hi, at in spans:
        w = box.copy()
        w[j] = [lo, hi]
        written = tuple(dataclasses.replace(e, params={**e.params, param: at})
                        if e.id == c.added.decl.id else e for e in c.case.effects)
        out.append((w, written))
    return out


def _time_spans(box: np.ndarray, j: int, n: int) -> list[tuple[float, float, float]]:
    """Row ``j``'s range cut into ``n`` equal windows, each written at its middle."""
    edges = np.linspace(box[j, 0], box[j, 1], n + 1)
    return [(a, b, 0.5 * (a + b)) for a, b in zip(edges[:-1], edges[1:])]


def _direction_spans(c: Candidate, j: int, n: int) -> list[tuple[float, float, float]]:
    """``n`` windows of 360 / n degrees that tile the turn, centred on the candidate's fitted
    normal and its turns by 360 / n (wrapped to [-180, 180)), each written at its centre, within
    the parameter's bounds. Why centred on the fit: fixed windows of [-180, 180] put a
    road-aligned normal (90 deg) on an edge between two windows, where neither fit starts near it
    (the spinning cars' zone at dt 0.001 was then missed); the fit's own normal, and its turns,
    lie in a window's middle."""
    lo, hi = {p.name: p for p in c.effect.params}["normal_deg"].bounds
    half = 180.0 / n
    centres = [(float(c.fit.x[j]) + k * 2.0 * half + 180.0) % 360.0 - 180.0 for k in range(n)]
    return [(max(ck - half, lo), min(ck + half, hi), ck) for ck in centres]


def search_windows(c: Candidate, box: np.ndarray) -> list[tuple[np.ndarray, tuple]]:
    """(search box, the case's effect declarations): the box as it is; for an effect with an
    event time :data:`TIME_WINDOWS` copies of it, each with the time in one of that many equal
    windows of its range and the effect's written time in that window's middle; for a
    place-bound effect with a free line normal (a friction zone) :data:`DIRECTION_WINDOWS`
    copies, the normal in windows that tile the turn around the candidate's fitted normal
    (:func:`_direction_spans`).

    Why time windows: a rolling car whose steering changed at 1 s (dt 0.001 data) rests after 8 s;
    one global fit over 0-8 s ended at chi2 21785 (base fit 22715), while least squares from the
    truth reaches 314 for 320 residuals (the x1.3-stiffness case of the module docstring: 323
    within 0-3 s, 14195 within 0-8 s). The estimator's budget is spent over the whole range and
    the narrow basin of the event time is missed. Why direction windows: the same rolling cars
    crossing a zone beyond y = 6 m (normal 90 deg, dt 0.001 data): one global fit with the normal
    over the whole turn ended on a line through (3.8, -1.3) m with normal 18 deg at chi2 2195,
    while least squares from the truth reaches 367 for 365 residuals."""
    names = c.problem.names
    free = set(c.added.free)
    j = [k for k, n in enumerate(names) if n.endswith(".time_s") and n in free]
    if j:
        return _windows(c, box, j[0], "time_s", _time_spans(box, j[0], TIME_WINDOWS))
    if place_bound(c.effect):
        j = [k for k, n in enumerate(names) if n.endswith(".normal_deg") and n in free]
        if j:
            return _windows(c, box, j[0], "normal_deg", _direction_spans(c, j[0], DIRECTION_WINDOWS))
    return [(box, c.case.effects)]


def global_refit(current: ModelFit, c: Candidate, estimator: str, seed: int, max_evals: int) -> bool:
    """The candidate's model fitted as the base model was (:func:`~workbench.loop.refit.fit_base`:
    ``estimator`` with ``max_evals`` evaluations from the written values, then least squares from
    its best point, the written values and seeded random points, raced), all within
    :func:`search_box`; then least squares within the full bounds from there and from the
    candidate's fit. The candidate's fit is replaced where that lowers chi2. Returns whether it did."""
    if c.fit is None or c.problem is None:
        return False
    box = search_box(current, c)
    starts, used = [], 0
    for window, written in search_windows(c, box):
        params = dict(c.case.parameters)
        for name, (lo, hi) in zip(c.problem.names, window):
            if name in params:
                params[name] = (float(lo), float(hi))
        case = dataclasses.replace(c.case, parameters=params, effects=written)
        try:
            inside, _ = fit_base(case, c.problem.model.tire.name, estimator, seed, max_evals)
        except InputError:   # e.g. a written value outside the narrowed box that the case cannot take
            continue
        starts.append(inside.x)
        used += inside.nfev
    if not starts:
        return False
    x, r, nfev = least_squares(c.problem, starts + [c.fit.x], seed)
    if float(r @ r) >= c.fit.chi2:
        return False
    c.fit = ModelFit(c.case, c.problem, x, r, c.fit.nfev + used + nfev, current.added + [c.added])
    c.delta_bic = delta_bic(current, c.fit)
    c.flags = fit_flags(current, c)
    return True
