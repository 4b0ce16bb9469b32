"""Bayesian evidence by nested sampling for the diagnosis' final comparison (``workbench diagnose
--evidence nested``; issue 11, point 2).

delta-BIC (workbench/loop/evidence.py) is the Laplace approximation of the evidence ratio at
large n with a unit-information prior; it ignores how wide the effect's plausible range is and
how curved the likelihood is around the fit. Nested sampling (J. Skilling, "Nested sampling for
general Bayesian computation", Bayesian Analysis 1(4), 2006) integrates the likelihood over the
prior: Z = int L(theta) pi(theta) dtheta. Here dynesty does it (J. S. Speagle, "dynesty: a
dynamic nested sampling package for estimating Bayesian posteriors and evidences", MNRAS 493,
2020), over the base model and over each of the few best candidates.

The likelihood is the objective's, with the error model the BIC uses under mismatch: ln L =
-chi2_w / 2, chi2_w = sum w_i r_i^2, each tracked point weighted by its channel's n_eff / n
(:func:`workbench.loop.evidence.ess_weights`) so that correlated residuals are not counted as
independent evidence. The same weights (the best candidate's, as delta-BIC takes the richer
model's) are used for every model compared, so that their ln Z differ by the models alone. The
Gaussian normalisation (the sigmas) is the same for all models and is left out.

The prior is uniform: each base parameter within its case bounds (a case's ``[priors]`` are
residuals of the objective and so part of L, the same in every model), each effect parameter
within the region its scan and global refit search (:func:`workbench.loop.global_refit.search_box`:
an event time within the time to rest, a line within the paths' box, a size in its plausible
range). That prior width is what the evidence charges an effect for; the ln Z differences depend
on it, and the report says so.

dynesty evaluates one point per call during the run (its random walks are sequential), so this is
an option for the final comparison, not a step inside the search: each model costs up to
:data:`MAX_CALLS` simulations.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

#: live points: enough for a unimodal posterior in ~10-15 dimensions (dynesty's guidance is
#: of order 50 x ndim for multimodal ones; the diagnosis asks ln Z to ~0.5, not the posterior)
NLIVE = 150
#: stop when the live points can add at most this much to ln Z (dynesty's dlogz)
DLOGZ = 0.5
#: the budget per model; a run that reaches it is reported as not converged
MAX_CALLS = 300_000


def log_evidence(residuals, box: np.ndarray, weights: np.ndarray | None, seed: int,
                 nlive: int | None = None, max_calls: int | None = None) -> dict:
    """ln Z of ln L(theta) = -sum(w r(theta)^2) / 2 under a uniform prior on ``box`` (P, 2).

    ``residuals``: a batched residual function, (m, P) -> (m, n). Returns ln Z, its error
    (dynesty's estimate), the number of calls, the information H (nats) and whether it
    converged (reached :data:`DLOGZ` within ``max_calls``)."""
    import dynesty

    nlive = NLIVE if nlive is None else int(nlive)
    max_calls = MAX_CALLS if max_calls is None else int(max_calls)
    box = np.asarray(box, dtype=float)
    lo, width = box[:, 0], box[:, 1] - box[:, 0]
    if np.any(width <= 0.0):
        raise ValueError("every prior range must have a positive width")

    def loglike(theta):
        r = residuals(np.asarray(theta, dtype=float)[None, :])[0]
        chi2 = float(r @ r) if weights is None else float(np.sum(weights[: r.size] * r * r))
        return -0.5 * chi2 if math.isfinite(chi2) else -1e300

    def transform(u):
        return lo + u * width

    sampler = dynesty.NestedSampler(loglike, transform, box.shape[0], nlive=nlive, bound="multi",
                                    sample="rwalk", rstate=np.random.default_rng(seed))
    with warnings.catch_warnings():
        # dynesty warns when it stops at the budget; the record says so itself (``converged``)
        warnings.filterwarnings("ignore", message="The sampling was stopped short")
        sampler.run_nested(dlogz=DLOGZ, maxcall=max_calls, print_progress=False)
    res = sampler.results
    ncall = int(np.sum(res.ncall))
    # dynesty stops at DLOGZ or at the budget: below the budget it stopped converged
    return {"ln_z": float(res.logz[-1]), "ln_z_err": float(res.logzerr[-1]), "calls": ncall,
            "information_nats": float(res.information[-1]), "max_ln_l": float(np.max(res.logl)),
            "converged": bool(ncall < max_calls)}


def compare(current, candidates: list, seed: int) -> dict:
    """ln Z of the model ``current`` (a ModelFit) and of each candidate (loop.candidates.Candidate
    with a fit), with the weights of the first candidate's fit. Returns the ``nested_evidence``
    record of diagnosis.json: per model ln Z, its error, ln Bayes factor against ``current``."""
    from workbench.loop.evidence import ess_weights
    from workbench.loop.global_refit import search_box

    if not candidates:
        return {}
    w = ess_weights(candidates[0].fit)[0]
    models = [("base model", None, current.problem, current.problem.model.bounds(), None)]
    for c in candidates:
        models.append((c.name, c.variant, c.problem, search_box(current, c), float(c.delta_bic)))
    rows = []
    for i, (name, variant, problem, box, dbic) in enumerate(models):
        # a model that frees nuisances with priors has their residuals last: weight 1 each
        wm = np.ones(problem.n_residuals)
        m = min(wm.size, w.size)
        wm[:m] = w[:m]
        z = log_evidence(problem.residuals, box, wm, seed + i)
        rows.append({"model": name, "variant": variant, **z, **({} if dbic is None else {"delta_bic": dbic})})
    base = rows[0]
    for r in rows[1:]:
        r["ln_bayes_factor"] = r["ln_z"] - base["ln_z"]
        r["ln_bayes_factor_err"] = math.hypot(r["ln_z_err"], base["ln_z_err"])
    best = max(rows, key=lambda r: r["ln_z"])
    return {"method": "nested sampling (dynesty, rwalk, multi-ellipsoid bounds)", "nlive": NLIVE,
            "dlogz": DLOGZ, "max_calls": MAX_CALLS,
            "weights": "effective-sample-size weights of the best candidate's fit, for every model",
            "prior": "uniform: base parameters within the case bounds, effect parameters within the "
                     "region the diagnosis searches (time to rest, the paths' box, plausible sizes)",
            "models": rows, "best": best["model"]}
