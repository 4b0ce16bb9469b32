"""The diagnosis's outcome (``workbench diagnose``, step 5).

Owns: the selection thresholds (:data:`DELTA_BIC_THRESHOLD`, :data:`AMBIGUITY_GAP`), the
verdict rule (:func:`decide_verdict`: ``none``, ``explained`` or ``unexplained``,
docs/interface.md) and the :class:`Diagnosis` with its JSON form (diagnosis.json).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from workbench import io
from workbench.cases.case import Case
from workbench.fit.adequacy import bound_warnings
from workbench.loop.candidates import Candidate, candidate_json, rank_key
from workbench.loop.evidence import effective_chi2, ess_weights, residual_location
from workbench.loop.refit import (CHI2_LEVEL, ModelFit, effect_params, fit_summary, jacobian, parameter_sd,
                                  residual_structure)

#: delta-BIC a candidate needs to be selected. Calibrated on clean simulated data
#: (docs/diagnosis.md, "Calibration"): on 72 clean cases (3 scenarios x 2 noise levels
#: x 12 seeds) the largest delta-BIC over all candidates never exceeded 0.36 (upper 95 %
#: bound of the exceedance rate 4.1 %); the chi-bar-square law of a bounded one-parameter
#: candidate and a union bound over the registered effects give at most about 3 % false
#: positives at 2; 120 further clean cases gave 0 (largest 1.62).
DELTA_BIC_THRESHOLD = 2.0
#: two candidates whose delta-BIC differ by less than this cannot be told apart
#: (Kass and Raftery 1995: a BIC difference below 2 is "not worth more than a bare
#: mention", 2-6 "positive"; we ask for more than "positive" before we name one)
AMBIGUITY_GAP = 6.0


def decide_verdict(detectable: bool, ambiguous: list, selected: list, before: dict, after: dict) -> str:
    """``none`` (the base model fits to the noise), ``explained`` (effects were added and the
    residual is then at the noise level) or ``unexplained`` (anything else: nothing detectable,
    two candidates alike, or a residual left above the noise)."""
    if not detectable or ambiguous:
        return "unexplained"
    if selected:
        return "explained" if after["consistent_with_noise"] else "unexplained"
    return "none" if before["consistent_with_noise"] else "unexplained"


@dataclass
class Diagnosis:
    case: Case
    tire: str
    estimator: str
    seed: int
    base: ModelFit
    final: ModelFit
    base_info: dict
    rounds: list[list[Candidate]]
    selected: list[Candidate]
    verdict: str
    notes: list[str]
    ambiguous: list[tuple[str, str, float]]
    detectable: bool
    wall_time_s: float
    threshold: float
    base_refits: int = 0
    ambiguous_fits: dict = field(default_factory=dict)
    #: what was tried and not kept (verdict not ``explained``), with what each leaves
    suggestions: list = field(default_factory=list)
    #: base-model adequacy: tyre models and stiffness scales tried (workbench.loop.base_model)
    base_model: dict = field(default_factory=dict)
    #: the case's own model's fit, before any base-model change (``before``)
    original_base: ModelFit | None = None
    #: ``--evidence nested``: ln Z of the base model and the best candidates (nested_evidence.py)
    nested_evidence: dict = field(default_factory=dict)
    #: the forward selection's effects in order, kept or not (round k was fitted against the first k)
    path: list[str] = field(default_factory=list)
    #: the candidates were restricted (``--candidates``)
    restricted: bool = False

    @property
    def case_fit(self) -> ModelFit:
        """The fit of the case's own model (``before``): the base fit itself when no base-model
        change was written into it."""
        return self.original_base or self.base

    def to_json(self) -> dict:
        first = self.rounds[0] if self.rounds else []
        sel = []
        if self.selected:
            sd = parameter_sd(jacobian(self.final.problem, self.final.x))
            names = self.final.names
        for c in self.selected:
            w = ess_weights(c.fit)[0]          # the weights delta_bic uses: the model with the effect
            evidence = {"chi2_eff_without": effective_chi2(c.prior_fit, w)[0], "chi2_eff_with": effective_chi2(c.fit, w)[0],
                        "n_eff": float(w.sum()), "k_added": c.fit.k - c.prior_fit.k}
            unc = {}
            for n in c.added.free:
                v = sd[names.index(n)]
                unc[n.split(".", 1)[1]] = float(v) if math.isfinite(v) else None
            sel.append({"effect": c.name, "id": c.added.decl.id,
                        "params": effect_params(self.final, c.added), "uncertainty": unc,
                        "delta_bic": float(c.delta_bic), "evidence": evidence, "variant": c.variant,
                        "vehicle": c.vehicle, "base_model_change": c.base_change,
                        "other_variants": c.other_variants})
        return {
            "case": self.case.name, "tire_model": self.tire, "estimator": self.estimator, "seed": self.seed,
            "provenance": io.provenance(self.case.sha256),
            "before": fit_summary(self.case_fit),
            "base_model": self.base_model,
            "candidates": [candidate_json(c) for c in sorted(first, key=rank_key)],
            "selected": sel,
            "suggestions": self.suggestions,
            "residual_location": {"before": residual_location(self.case_fit),
                                  "after": residual_location(self.final)},
            "after": fit_summary(self.final),
            "residual_verdict": self.verdict,
            "detectable": self.detectable,
            "ambiguous": [{"effects": [a, b], "delta_bic_gap": g,
                           "fits": {n: {"params": effect_params(self.ambiguous_fits[n].fit, self.ambiguous_fits[n].added),
                                        "delta_bic": float(self.ambiguous_fits[n].delta_bic),
                                        "rms_position_m": fit_summary(self.ambiguous_fits[n].fit)["rms_position_m"],
                                        "chi2_per_dof": fit_summary(self.ambiguous_fits[n].fit)["chi2_per_dof"]}
                                    for n in (a, b)}} for a, b, g in self.ambiguous],
            "delta_bic_threshold": self.threshold,
            "chi2_level": CHI2_LEVEL,
            "rounds": [[candidate_json(c) for c in sorted(rd, key=rank_key)] for rd in self.rounds],
            "residual_structure": residual_structure(self.case_fit),
            "evidence": {"rule": "delta-BIC = BIC(without) - BIC(with), BIC = chi2_eff + k ln n_eff: each "
                                 "tracked channel (a vehicle's position, the (x, y) residual as one 2-vector, or its "
                                 "yaw) counted with its effective sample size n (1 - rho) / (1 + rho), rho its "
                                 "lag-1 autocorrelation in the model with the effect (clipped to [0, 0.98]; 0 when "
                                 "below 3 / sqrt(m), m the products summed, what white noise gives)",
                         "noise_test": f"chi2_eff <= the {CHI2_LEVEL:g} quantile of chi2(n_eff - k)",
                         "kept_only_if": "the final residual passes the noise test, and no kept effect "
                                         "parameter is at a bound, implausible or without effect"},
            "nested_evidence": self.nested_evidence,
            "base_fit": self.base_info,
            "notes": self.notes,
            # the final fit's parameters held by a bound (verdict `none` with B.friction at 1.0 for a truth
            # of 0.75 said nothing): the base model at the noise, but bent to get there
            "warnings": self._case_warnings() + bound_warnings(self.final.problem.names, self.final.x,
                                                               self.final.problem.model.bounds(), self.case)
                        + self._too_good() + self._data_warnings(),
            "wall_time_s": self.wall_time_s,
        }

    def _case_warnings(self) -> list[str]:
        """What `simulate` and `estimate` say of the case at the values used (the final fit's): plausibility of
        its values, sigmas, step and span, and the alternatives it lists. Why: with 5 m sigmas `diagnose` said
        `none`, "fits to the stated noise", where `estimate` warned "centimetres typed as metres?" (session 40's
        probe); a case's [[alternatives]] were fitted as its own configuration alone without a word."""
        from workbench.cases import addressing, plausibility

        values = dict(zip(self.final.problem.names, (float(v) for v in self.final.x)))
        out = plausibility.warnings(self.case, addressing.values_used(self.case, values))
        if alts := self.case.alternatives:
            out.append(f"the case lists {len(alts)} discrete alternative{'s' * (len(alts) != 1)} ([[alternatives]]): "
                       "the diagnosis fits the "
                       "case's own configuration only; `workbench speed` profiles the choice among them")
        return out

    def _data_warnings(self) -> list[str]:
        """What the data themselves may hold (session 35's probe of odd tracking data): an isolated bad
        sample in the base fit's residual (evidence.isolated_spikes); and, where the verdict is `none`,
        the tracked channels whose residual is correlated beyond what white noise gives, which the
        corrected noise test discounts (a 6 cm offset on every sample of one car passed as noise)."""
        from workbench.loop.evidence import OUTLIER_LEVEL, _time, isolated_spikes, noise_test

        out = [f"{s['vehicle']} {s['channel']} at t = {_time(s['t_s'])} s is {s['sd']:+.1f} sigma off the base fit while "
               f"its neighbours are within {s['limit_sd']:.1f} (the {100 * OUTLIER_LEVEL:g} % limit, Bonferroni, for "
               f"{self.case_fit.n} residuals): an isolated bad sample (a tracking glitch?) holding "
               f"{100 * s['share']:.0f} % of chi2; check that observation before reading the verdict"
               for s in isolated_spikes(self.case_fit)]
        if self.verdict == "none":
            rho = {k: v for k, v in noise_test(self.final).get("lag1_rho", {}).items() if v > 0.0}
            if rho:
                out.append("the residual of " + ", ".join(f"{k} (lag-1 rho {v:.2f})" for k, v in rho.items())
                           + " is correlated beyond what white noise gives: the noise test counts it as fewer "
                           "points, so a systematic error of the data there (an offset between survey and "
                           "tracking, a time shift) or a small effect can pass as noise")
        return out

    def _too_good(self) -> list[str]:
        """The base fit far below the noise (noise-free data, sigmas overstated): said, since the noise
        tests judge against the stated sigmas and an effect smaller than they are passes as noise
        (chi2/dof 6.5e-5 was reported as plainly "consistent with the noise": session 32's probe)."""
        from workbench.fit.adequacy import too_good_warning

        before = self.case_fit   # the `before` fit the report shows (not a changed base model)
        w = too_good_warning(before.chi2, before.n, before.k, "so the noise tests, which judge against the "
                             "stated sigmas, let an effect smaller than they are pass as noise (the base fit)")
        return [] if w is None else [w]

