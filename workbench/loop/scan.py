"""The global scan of a candidate's parameters (issue 11, point 3): the grid, its best points
from the current fit, and from the case's written values (docs/diagnosis.md, "Global scan").
Split from :mod:`workbench.loop.candidates`, which scores and refits the candidates."""

from __future__ import annotations

import math

import numpy as np

from workbench.fit.objective import PENALTY_RESIDUAL
from workbench.loop.candidates import (SCAN_DIRECTIONS, SCAN_KEEP, SCAN_MAX, SCAN_PATH_FRACTIONS, SCAN_TIMES,
                                       Candidate, path_anchors, place_bound)
from workbench.loop.flags import periodic
from workbench.loop.refit import ModelFit, effect_start


def scan_values(p, t_end: float) -> list[float] | None:
    """Grid values of one free parameter for the global scan (``t_end``: the time to rest): None
    where it is not scanned."""
    if p.name == "time_s":
        return list(np.linspace(0.05, max(0.1, 0.95 * t_end), SCAN_TIMES))
    if periodic(p):
        return list(np.arange(SCAN_DIRECTIONS) * 360.0 / SCAN_DIRECTIONS)
    return None


def scan_grid(current: ModelFit, c: Candidate) -> list[dict]:
    """The grid of :func:`scan_starts` (free effect parameters; empty where nothing is scanned)."""
    effect = c.effect
    free = [p for p in effect.params if p.name not in effect.fit_fixed]
    t_rest = current.problem.model.simulate(current.x[None, :]).t_rest[0]
    t_end = float(np.nanmax(np.where(np.isfinite(t_rest), t_rest, current.case.t_max)))
    axes, scanned = [], False
    for p in free:
        if place_bound(effect) and p.name in ("x", "y"):
            continue
        vals = scan_values(p, t_end)
        if vals is None:
            lo, hi = p.plausible_range()
            seen = {float(st[p.name]) for st in (c.effect.fit_starts or ()) if p.name in st} or {float(p.default)}
            vals = sorted(seen | {lo + 0.25 * (hi - lo), lo + 0.75 * (hi - lo)})
        else:
            scanned = True
        axes.append((p.name, vals))
    points = [{}]
    if place_bound(effect):
        anchors = path_anchors(current, SCAN_PATH_FRACTIONS, c.vehicle)
        points = [{"x": float(ax), "y": float(ay)} for ax, ay in anchors]
        scanned = True
    if not scanned:
        return []
    grid = points
    for name, vals in axes:
        grid = [{**g, name: v} for g in grid for v in vals]
    if len(grid) > SCAN_MAX:   # a seeded, even thinning: every k-th point
        grid = grid[::int(math.ceil(len(grid) / SCAN_MAX))]
    return grid


def written_base(current: ModelFit) -> np.ndarray | None:
    """The current fit with the case's own parameters at their written values (the effects already
    in the model at their fits); None where that is the current fit itself."""
    k0 = current.k - sum(len(a.free) for a in current.added)
    xb = current.x.copy()
    xb[:k0] = np.clip(current.problem.model.x0[:k0], *current.problem.model.bounds()[:k0].T)
    return None if np.allclose(xb, current.x) else xb


def scan_starts(current: ModelFit, c: Candidate, grid: list[dict]) -> tuple[list[dict], list[np.ndarray]]:
    """The global scan of a candidate's event time, direction and line (issue 11, point 3), from
    the current fit and from the case's written values, in one batch of the batched model.

    Times over (0, time to rest), directions over the full circle, for a place-bound effect
    lines through points along the fitted paths (of the candidate's vehicle), sizes at the
    values of its fit starts and at the quarter points of its plausible range (:func:`scan_grid`).
    Returns (1) the :data:`SCAN_KEEP` best grid points (lowest chi2) with the base parameters at
    the current fit, below its chi2: fit starts, where the signatures, the linearised steps and
    then least squares go on from; (2) the :data:`SCAN_KEEP` best full points with the base at
    the written values (:func:`written_base`), a refit race of their own.

    Why the second: a model without the effect bends its base parameters to mimic it, and then
    the effect added on top changes little. Measured (issue 11, rolling cars, data with Gim tyres
    30 % stiffer than the fit's and car B's steering changed to 15 deg at 1.0 s): the base fit had
    moved B's constant steering to 15.3 deg, so every scan point from it ranked a change late in
    the slide best and the refit of "on B" ended at chi2 about 28,000; from the written values
    (steer 0) the scan's best point at 0.63 s, 20 deg leads least squares to 0.99 s, 15.0 deg and
    chi2 323 for 323 residuals with the stiffness freed (2,656 without)."""
    if not grid:
        return [], []
    b = c.problem.model.bounds()[current.k:]
    th = np.array([np.clip(effect_start(c.effect, c.added, g), b[:, 0], b[:, 1]) for g in grid])
    bases = [current.x] + [xb for xb in [written_base(current)] if xb is not None]
    X = np.vstack([np.hstack([np.repeat(xb[None, :], len(grid), axis=0), th]) for xb in bases])
    r = c.problem.residuals(X)
    chi2 = np.einsum("ij,ij->i", r, r)
    c.scanned = len(grid)
    n = len(grid)
    best = np.argsort(chi2[:n])[:SCAN_KEEP]
    starts = [dict(grid[i]) for i in best if chi2[i] < current.chi2]
    if len(bases) == 1:
        return starts, []
    ok = ~np.all(r[n:] == PENALTY_RESIDUAL, axis=1)     # rows the objective refused (not large residuals)
    written = [X[n + i] for i in np.argsort(chi2[n:]) if ok[i]][:SCAN_KEEP]
    return starts, written
