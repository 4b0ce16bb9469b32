"""The band of a profile chi-square and its shape: the interval's ends on the grid (:func:`hull`),
whether the profile is one clean valley (:func:`_jagged`), which other parameters sit at their
bounds at an end (:func:`at_bounds`), and the ends as printed (:func:`format_interval`). Pure
functions of the profile's points, shared by ``workbench.fit.speed`` and ``workbench.fit.alternatives``."""

from __future__ import annotations

import math

import numpy as np


def hull(values: np.ndarray, delta: np.ndarray, thr: float) -> tuple[float | None, float | None, bool, bool]:
    """The hull of {v : delta(v) <= thr} on a profile grid (``delta`` = profile minus its minimum):
    from the outermost points inside the band, interpolated to the next point outside (which the
    bisection put within xtol; a jagged profile can leave the band and come back, the hull keeps
    the returning part). Returns (low, high, low runs to the grid's end, high runs to it); low and
    high are None where the band reaches the end of the grid (the parameter's bound)."""
    inside = np.flatnonzero(delta <= thr)
    k_lo, k_hi = int(inside[0]), int(inside[-1])
    # interpolated in sqrt(delta - its lowest point), linear on each side for a quadratic profile (exact on
    # any grid; in delta a bracket from the minimum put the crossing at thr / delta_out of the way, not
    # sqrt(thr / delta_out)); an envelope member's profile lies above the best minimum (union_of_bands)
    base = float(delta.min())
    root = np.sqrt(np.maximum(delta - base, 0.0))
    r_thr = math.sqrt(thr - base)

    def cross(k_in: int, k_out: int) -> float:
        a, b = root[k_out], root[k_in]
        frac = (r_thr - b) / (a - b) if a > b else 0.0   # (equal roots: rounding, at the inside point)
        return float(values[k_in] + (values[k_out] - values[k_in]) * frac)

    lo_val, lo_bound = None, True
    if k_lo > 0:
        lo_val, lo_bound = cross(k_lo, k_lo - 1), False
    hi_val, hi_bound = None, True
    if k_hi < len(values) - 1:
        hi_val, hi_bound = cross(k_hi, k_hi + 1), False
    return lo_val, hi_val, lo_bound, hi_bound


def _jagged(values: np.ndarray, chi2s: np.ndarray, k_min: int, tol: float) -> bool:
    """Whether the profile falls by more than ``tol`` anywhere walking outwards from its minimum.
    A single-valley profile rises on both sides; one that falls again has refits ended in other
    local minima, or a second valley: either way the interval is not one clean interval."""
    right, left = chi2s[k_min:], chi2s[:k_min + 1][::-1]
    return bool(any(np.any(np.maximum.accumulate(side) - side > tol) for side in (left, right)))


def at_bounds(names: list[str], x: np.ndarray, bounds: np.ndarray, x_min: np.ndarray) -> list[str]:
    """The parameters at a bound of their range in ``x`` (a profile point's refit) that are not at it
    in ``x_min`` (the profile's minimum; adequacy.at_bound, the fit's own rule): the bound, not the data,
    holds them there, and with them the profiled speed. Why (session 33's probe): a single-car slide
    with one rest position has a 95 % interval of [54, 102] km/h because friction runs to its bounds
    0.3 and 1 at its two ends, and speed.json said the interval was determined and reliable."""
    from workbench.fit.adequacy import at_bound

    return [n for n, v, v_min, (lo, hi) in zip(names, np.asarray(x, float), np.asarray(x_min, float), bounds)
            if at_bound(v, lo, hi) is not None and at_bound(v_min, lo, hi) is None]


def interval_digits(lo: float | None, hi: float | None) -> int:
    """Decimals to print an interval [lo, hi] with: 1, or to 0.01 of the width where that is under 1
    ([50.0, 50.0] read as no width: session 38; the posterior's and the alternatives' lines too, session 41)."""
    w = (hi - lo) if lo is not None and hi is not None else 1.0
    return 1 if w >= 1.0 else min(6, 2 - math.floor(math.log10(max(w, 1e-12))))


def format_interval(p, level: str = "95") -> str:
    """A profile's (speed.SpeedProfile) [lo, hi] at ``level``, to :func:`interval_digits`."""
    d = interval_digits(p.low[level], p.high[level])
    lo = "bound" if p.low_at_bound[level] else (f"{p.low[level]:.{d}f}" if p.low[level] is not None else "?")
    hi = "bound" if p.high_at_bound[level] else (f"{p.high[level]:.{d}f}" if p.high[level] is not None else "?")
    return f"[{lo}, {hi}]"
