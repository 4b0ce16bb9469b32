"""Evidence that survives model mismatch, for the diagnosis (``workbench diagnose``).

Owns: where each residual is (:func:`residual_blocks`: vehicle, channel), the effective
sample size of each tracked channel (:func:`ess_weights`), the correlation-corrected
chi-square test (:func:`noise_test`) and delta-BIC (:func:`delta_bic`), and where a fit's
residual is (:func:`residual_location`: vehicle, time window, channel). docs/diagnosis.md,
"Evidence under mismatch", says why.

Why: the residual of a fit of the wrong model is smooth in time (lag-1 autocorrelation 0.9
and more), and counting each tracked point as independent evidence overstated delta-BIC by
orders of magnitude for sub-km/h "curb strikes" (issue 11).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

#: chi-square test level: the residual is "consistent with the noise" when its
#: correlation-corrected chi2 (:func:`effective_chi2`) is below this quantile of
#: chi2(n_eff - k)
CHI2_LEVEL = 0.99
#: the lag-1 autocorrelation of a tracked channel is clipped to [0, RHO_MAX] before it
#: sets that channel's effective sample size: a negative estimate would count points as
#: more than independent, and rho -> 1 would leave no information at all
RHO_MAX = 0.98
#: fewer tracked points than this in a channel: no autocorrelation is estimated (weight 1)
RHO_MIN_POINTS = 5
#: a channel counts as correlated only when its lag-1 autocorrelation exceeds RHO_Z / sqrt(n):
#: for white residuals the estimate has sd 1 / sqrt(n) (Bartlett), so white noise passes as
#: white (weight exactly 1) in all but about 0.1 % of channels, and the threshold of
#: verdict.DELTA_BIC_THRESHOLD, calibrated with every residual counted, holds unchanged there
RHO_Z = 3.0


def residual_blocks(problem: CaseProblem) -> list[tuple[str, str, np.ndarray]]:
    """Where each part of a residual vector is: (vehicle, channel, indices), in vector order.

    Channels: ``rest`` (x, y, yaw of one rest position), ``delta_v``, the tracked ``x``, ``y``
    and ``yaw`` of one vehicle (indices in time order), ``priors`` (one per prior; the vehicle is
    the prior name's prefix where that is a vehicle id, else "").
    """
    case = problem.case
    obs = case.observations
    out, k = [], 0
    for ro in obs.rest:
        out.append((ro.vehicle, "rest", np.arange(k, k + 3)))
        k += 3
    for dv in problem.dv:
        out.append((dv.vehicle, "delta_v", np.array([k])))
        k += 1
    tr = problem.traj
    if tr is not None:
        t = len(tr.t)
        for j, ch in enumerate(("x", "y", "yaw")):
            for vid in case.vehicle_ids:
                m = np.flatnonzero(tr.vehicle == vid)
                if m.size:
                    out.append((vid, ch, k + j * t + m))  # rows are in time order (refit.time_ordered)
        k += 3 * t
    for j in problem.prior_index:
        name = problem.names[j]
        vid = name.split(".", 1)[0] if name.split(".", 1)[0] in case.vehicle_ids else ""
        out.append((vid, "priors", np.array([k])))
        k += 1
    return out


def ess_weights(fit: "ModelFit") -> tuple[np.ndarray, dict]:
    """Per residual, the weight n_eff / n of its tracked channel; and rho per vehicle and channel.

    Each tracked channel (one vehicle's position, or its yaw, in time order) is taken as an AR(1)
    series with the lag-1 autocorrelation rho of this fit's residuals; its n points carry
    the information of n_eff = n / tau independent ones, tau = 1 + 2 sum_k rho^k =
    (1 + rho) / (1 - rho) the integrated autocorrelation time of an AR(1) series (the
    asymptotic variance of its mean is gamma_0 (1 + rho) / (1 - rho) / n: C. J. Geyer, "AR(1)
    time series", Stat 8054 notes, University of Minnesota,
    http://www.stat.umn.edu/geyer/8054/old_notes/ar1.html).
    The position channel is the 2-vector (x, y): rho = sum r_t . r_(t-1) / sum |r_t|^2, the same
    in any orientation of the axes, and its weight is given to both the x and the y residuals.
    Why not x and y apart: they are the components along axes the user happened to lay, and a
    scene turned by 45 deg changed n_eff from 16 to 40 with chi2 unchanged, putting a candidate's
    delta-BIC on the other side of its threshold (session 28's invariance probe).
    Rest positions, delta-v and priors are single numbers: weight 1. A channel whose rho is
    within what white noise gives by chance (below :data:`RHO_Z` / sqrt(m), m the products summed:
    2 n for a position, n for a yaw) keeps weight 1.
    """
    w = np.ones(fit.n)
    rho = {}
    tracked: dict[tuple[str, str], list[np.ndarray]] = {}
    for vid, ch, idx in residual_blocks(fit.problem):
        if ch in ("x", "y", "yaw") and idx.size >= RHO_MIN_POINTS:
            tracked.setdefault((vid, "yaw" if ch == "yaw" else "position"), []).append(idx)
    for (vid, ch), blocks in tracked.items():
        num = sum(float(fit.r[i][1:] @ fit.r[i][:-1]) for i in blocks)
        den = sum(float(fit.r[i] @ fit.r[i]) for i in blocks)
        r = float(np.clip(num / den if den > 0 else 0.0, 0.0, RHO_MAX))
        if r < RHO_Z / math.sqrt(sum(i.size for i in blocks)):
            r = 0.0
        for i in blocks:
            w[i] = (1.0 - r) / (1.0 + r)
        rho[f"{vid}.{ch}"] = r
    return w, rho


def effective_chi2(fit: "ModelFit", w: np.ndarray | None = None) -> tuple[float, float]:
    """(sum w r^2, sum w): chi2 and number of residuals, each tracked point counted as n_eff / n of one.

    ``w`` may be longer than the fit's residual vector: the weights of a model that frees nuisance
    parameters with priors (their residuals last, workbench/loop/base_model.py); this fit is that
    model with them at their prior means, where those residuals are 0."""
    if w is None:
        w = ess_weights(fit)[0]
    r2 = fit.r * fit.r
    return float(w[:r2.size] @ r2), float(w.sum())


def effective_bic(fit: "ModelFit", w: np.ndarray) -> float:
    """BIC = chi2_eff + k ln n_eff with the weights ``w`` (those of the model compared against)."""
    chi2, n = effective_chi2(fit, w)
    return chi2 + fit.k * math.log(max(n, 2.0))


def delta_bic(current: "ModelFit", other: "ModelFit") -> float:
    """BIC(current) - BIC(other), both with the effective-sample-size weights of ``other``, the
    model with what is added: the evidence for it, without counting correlated residuals as
    independent.

    Why the richer model's weights: the error model (here each channel's correlation) is
    estimated from the residual of the model that has the effect, as an F test estimates the
    noise variance from the unrestricted model. The residual of the model without it holds
    the missing effect's own smooth signature, so its weights would discount exactly the
    channels a real effect explains (a 6 km/h curb strike: rho 0.98, weight 0.01) and count
    rest positions and priors in full: a refit that explains the tracks and moves a rest
    residual by a few sigma then came out "worse" than the base (issue 11: delta-BIC -24 and
    -7 for a friction zone and a locked wheel the data hold). A real effect leaves white
    residuals (weight 1: the plain BIC); a stand-in for a mismatch leaves correlated ones and
    keeps its discount.

    ``other`` may have more residuals than ``current``: the priors of nuisance parameters it frees
    (:func:`effective_chi2`); each freed parameter costs ln n_eff through k."""
    w = ess_weights(other)[0]
    return effective_bic(current, w) - effective_bic(other, w)


def chi2_critical(dof: float) -> float | None:
    """The CHI2_LEVEL quantile of chi2(dof), the limit of pure noise (None without degrees of freedom)."""
    return float(stats.chi2.ppf(CHI2_LEVEL, dof)) if dof > 0 else None


def noise_test(fit: "ModelFit") -> dict:
    """Is the residual consistent with the stated noise? chi2_eff <= the CHI2_LEVEL quantile of
    chi2(n_eff - k) (each tracked channel counted with its effective sample size)."""
    w, rho = ess_weights(fit)
    chi2, n = effective_chi2(fit, w)
    dof = n - fit.k
    crit = chi2_critical(dof)
    return {"chi2_eff": chi2, "n_eff": n, "dof_eff": dof, "chi2_eff_critical": crit,
            "p_value_eff": float(stats.chi2.sf(chi2, dof)) if dof > 0 else None,
            "consistent": bool(chi2 <= crit) if crit is not None else None, "lag1_rho": rho}


def plain_test(fit: "ModelFit") -> bool:
    """The plain chi-square test: chi2 <= the CHI2_LEVEL quantile of chi2(n - k), every residual
    counted as independent (False without degrees of freedom)."""
    crit = chi2_critical(fit.dof)
    return crit is not None and fit.chi2 <= crit


def is_the_noise(fit: "ModelFit") -> bool:
    """Does the residual pass as the noise itself, by the correlation-corrected test AND the plain
    one? Asked of a model claimed to be the data's world: a base-model change adopted alone, a joint
    step and the final model of an `explained` verdict. The corrected test alone discounts a
    correlated residual, which is what a compensating stand-in leaves (a grade and a friction zone
    for a deflated tyre, stiffness x1.3: chi2_eff 164.6 for a critical 167.7, chi2 282 for 151 dof,
    plain critical 194; car A's yaw residual lag-1 autocorrelation 0.76)."""
    return bool(noise_test(fit)["consistent"]) and plain_test(fit)




#: the time window of a tracked channel's residual: where its cumulative chi2 goes from
#: this share to 1 minus it
WINDOW_SHARE = 0.1
#: residual_location lists the parts that carry at least this share of chi2 (and the largest)
LOCATION_MIN_SHARE = 0.05


def sample_times(problem, idx: np.ndarray) -> np.ndarray:
    """The tracked sample times of residuals ``idx`` of a tracked channel's block (residual_blocks:
    the rest and delta-v residuals first, then x, y and yaw, each over every tracked row)."""
    t_all = np.asarray(problem.traj.t, dtype=float)
    n_before = 3 * len(problem.case.observations.rest) + len(problem.dv)
    return t_all[(np.asarray(idx) - n_before) % len(t_all)]


def residual_location(fit: "ModelFit") -> dict:
    """Where a fit's chi2 is: per vehicle and channel (x, y, yaw, rest, delta_v, priors) its chi2
    and share, for tracked channels the time window holding the middle 80 % of it and the time of
    the largest residual, for priors how many sd the fit is off; and one line of text."""
    problem = fit.problem
    r = fit.r
    r2 = r * r
    total = float(r2.sum())
    parts = []
    for vid, ch, idx in residual_blocks(problem):
        e = {"vehicle": vid, "channel": ch, "chi2": float(r2[idx].sum())}
        if ch in ("x", "y", "yaw"):
            t = sample_times(problem, idx)
            c = np.cumsum(r2[idx])
            if c[-1] > 0:
                lo = t[int(np.searchsorted(c, WINDOW_SHARE * c[-1]))]
                hi = t[min(int(np.searchsorted(c, (1 - WINDOW_SHARE) * c[-1])), len(t) - 1)]
                e.update(window_s=[float(lo), float(hi)], peak_t_s=float(t[int(np.argmax(r2[idx]))]))
        elif ch == "priors":
            j = problem.prior_index[int(idx[0]) - (fit.n - len(problem.prior_index))]
            e.update(name=problem.names[j], sd_off=float(r[idx[0]]))
        parts.append(e)
    for e in parts:
        e["share"] = e["chi2"] / total if total > 0 else 0.0
    parts.sort(key=lambda e: -e["chi2"])
    shown = [e for i, e in enumerate(parts) if i == 0 or e["share"] >= LOCATION_MIN_SHARE]
    return {"chi2": total, "parts": parts, "dominant": parts[0] if parts else None,
            "text": "; ".join(_part_text(e) for e in shown[:5])}


def _part_text(e: dict) -> str:
    if e["channel"] == "priors":
        where = f"prior on {e['name']} ({e['sd_off']:+.1f} sd off)"
    else:
        where = f"{e['vehicle']} {e['channel']}" + (" position" if e["channel"] == "rest" else "")
    s = f"{where} {100 * e['share']:.0f} %"
    if "window_s" in e:
        s += f" ({_time(e['window_s'][0])}-{_time(e['window_s'][1])} s, largest at {_time(e['peak_t_s'])} s)"
    return s


def _time(t: float) -> str:
    """A sample time as written, to the ms: "0.25", "2.5", "1.0" (one decimal at least). At 0.1 s,
    samples at 0.25 s read "0.2" and 3.75 s "3.8", times no sample has (session 33's probe)."""
    text = f"{t:.3f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


#: a tracked residual beyond the two-sided level OUTLIER_LEVEL, Bonferroni-corrected for the fit's count
#: of residuals (4.0 sigma for 167), while its neighbours in the channel are within it, is an isolated
#: spike: one bad sample rather than motion the model lacks (a missing effect's residual persists)
OUTLIER_LEVEL = 0.01


def isolated_spikes(fit: "ModelFit") -> list[dict]:
    """Tracked samples of ``fit`` beyond the Bonferroni limit whose neighbours are within it and which stand
    out from them by more than the limit too (|r_k - mean of its neighbours| > limit): vehicle, channel,
    time, residual (sd) and share of chi2. Why: session 35's probe put one 40 cm glitch into a clean track;
    it held 60 % of chi2, the verdict was `unexplained` with a 1 km/h curb strike at the bad sample as the
    best suggestion, and nothing said that one observation carried it. Why the jump too: a smooth misfit
    near the limit, noise on top, has lone samples beyond it (session 40's probe: B x at -6.5 sd between
    -3.7 and -4.0 in a missing grade's residual was called a tracking glitch, eight such warnings in a run
    that ended `explained` at the noise); a glitch jumps from its neighbours' level, a misfit does not."""
    r = fit.r
    total = float(r @ r)
    tr = fit.problem.traj
    if tr is None or total <= 0.0:
        return []
    limit = float(stats.norm.isf(OUTLIER_LEVEL / (2 * r.size)))
    out = []
    for vid, ch, idx in residual_blocks(fit.problem):
        if ch not in ("x", "y", "yaw") or idx.size < 3:
            continue
        v = r[idx]
        beyond = np.abs(v) > limit
        lone = beyond & ~np.r_[False, beyond[:-1]] & ~np.r_[beyond[1:], False]
        # the neighbours' level (one neighbour at either end of the block)
        level = np.r_[v[1], 0.5 * (v[:-2] + v[2:]), v[-2]]
        lone &= np.abs(v - level) > limit
        for k in np.flatnonzero(lone):   # (few: the loop is over flagged samples only)
            out.append({"vehicle": vid, "channel": ch, "t_s": float(sample_times(fit.problem, idx[k])),
                        "sd": float(r[idx[k]]), "share": float(r[idx[k]] ** 2 / total), "limit_sd": limit})
    return out
