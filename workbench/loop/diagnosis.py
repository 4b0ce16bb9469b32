"""Closing the loop with measured data (``workbench diagnose``; docs/diagnosis.md).

Fit the case's own model to every observation (wls: residuals over their
sigmas), look at what is left, trace it to an effect the model lacks, add what
the data supports and report the error before and after.

1. **Base fit.** The chosen estimator (default ``box_complex``) from the case's
   written values, then least squares (``scipy.least_squares``, trf on the
   residual vector) from its best point, from the written values and from
   :data:`BASE_RANDOM_STARTS` seeded random points, raced (:func:`least_squares`).
   Deterministic for a seed.
2. **Residual.** chi2 = sum of squared residuals (priors included), dof = n - p,
   a chi-square test at :data:`CHI2_LEVEL`; RMS position error over tracked
   points and rest positions together; rest distance per vehicle. Where the base fit is not
   at the noise, the base model is questioned first (:mod:`workbench.loop.base_model`: tyre
   models, a stiffness scale, the masses as nuisances); a change that alone reaches the noise
   is weighed against the effects refitted on the written base model
   (:func:`effect_against_change`).
3. **Signatures.** For every registered effect the model lacks, switched on at
   each of its ``fit_starts`` (several grade directions), the change of the
   residual vector and its Jacobian in the effect's free parameters, at the base
   fit (finite differences, one batch). What the base parameters can mimic is
   projected out: the linearised chi2 drop (one Gauss-Newton step in the base
   AND effect parameters) ranks the candidates and gives each a start for its
   refit; a sparse fit (cvxpy, non-negative L1) of the residual over the
   projected signatures of all candidates at once is reported beside it.
4. **Refit and decide.** Every candidate is refitted (least squares from each
   start and from its linearised estimate), delta-BIC = BIC(without) -
   BIC(with), BIC = chi2_eff + k ln n_eff (:mod:`workbench.loop.evidence`: each
   tracked point weighed by its channel's effective sample size; with white
   residuals chi2 + k ln n). Before a candidate is accepted the base model
   is refitted from the candidate's base parameters, so that an effect never
   gets the credit for a base fit that had stopped in a local minimum. The best
   candidate is selected when its delta-BIC exceeds :data:`DELTA_BIC_THRESHOLD`
   (calibrated on clean simulated data, docs/diagnosis.md) and no other
   candidate comes within :data:`AMBIGUITY_GAP` of it; then, while the residual
   is still above the noise level, the rest are re-scored against the model
   with it (greedy forward selection). Where no candidate of the first round
   reaches the noise, the best effects' variants are refitted globally, base and
   effect parameters together (:mod:`workbench.loop.global_refit`): a base fit
   bent by the missing effect can hold a local refit in another basin. Where
   still none does (with a base-model change or without), the best effects are
   asked on each other tyre model's own base fit (:mod:`workbench.loop.tyre_round`).
5. **Verdict.** ``none``, ``explained`` or ``unexplained`` (docs/interface.md), with
   "cannot tell" (two candidates alike) and "cannot detect" (no more
   observations than unknowns, e.g. rest positions only) said plainly.

The steps live in their own modules: fitting in :mod:`workbench.loop.refit`, the
candidates in :mod:`workbench.loop.candidates`, the rounds of candidates and the joint and
provisional steps in :mod:`workbench.loop.rounds`, the verdict and diagnosis.json in
:mod:`workbench.loop.verdict`, figures and report.md in :mod:`workbench.loop.diagnosis_report`;
this module runs them in order (:func:`diagnose_case`) and writes the files (:func:`diagnose`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from workbench import io, registry
from workbench.cases.case import Case, load_case
from workbench.errors import InputError
from workbench.fit.estimate import check_estimate_options
from workbench.loop.base_model import adequate_base, base_record
from workbench.loop.candidates import Candidate, best_variants, candidate_effects, path_anchors, rank_key, \
    lacking_data, restart_from_bases, score_candidates, situational_starts, variant_key, variants
from workbench.loop.evidence import delta_bic, is_the_noise, residual_location
from workbench.loop.nested_evidence import compare as compare_evidence
from workbench.loop.diagnosis_report import report_markdown, residual_figure
from workbench.loop.rounds import GUARD_TOL, candidate_round, joint_round, provisional_round, stand_for
from workbench.loop.tyre_round import on_other_tyres
from workbench.loop.refit import ModelFit, effect_params, fit_base, fit_summary, least_squares, time_ordered
from workbench.loop.verdict import AMBIGUITY_GAP, DELTA_BIC_THRESHOLD, Diagnosis, decide_verdict

#: at most this many effects are added
MAX_ADDED = 3
#: the best this many unflagged candidates of a round are refitted once more from the case's written
#: base values and the other candidates' fitted base parameters (candidates.restart_from_bases)
RESTARTS_TOP = 2
#: the best candidates of the first round listed as suggestions when nothing is kept
SUGGESTIONS = 3
#: where no base-model change alone reached the noise: at most this many candidates flagged only for
#: their size are refitted with the base step's JOINT_ALTERNATIVES best changes (by delta-BIC)
JOINT_SIZED = 3
JOINT_ALTERNATIVES = 2


#: the evidence methods of ``workbench diagnose --evidence``
EVIDENCE_METHODS = ("bic", "nested")
#: with ``--evidence nested``, this many of the first round's best candidates get a ln Z
NESTED_TOP = 2


def check_evidence(evidence: str) -> None:
    if evidence not in EVIDENCE_METHODS:
        raise InputError(f"unknown evidence method {evidence!r}; one of {', '.join(EVIDENCE_METHODS)}",
                         key="--evidence")


def diagnose_case(case: Case, tire: str = "gim", estimator: str = "box_complex", seed: int = 0,
                  max_evals: int = 3000, threshold: float | None = None, candidates: list[str] | None = None,
                  log=None, evidence: str = "bic") -> Diagnosis:
    """The whole diagnosis of one case (no files written).

    ``candidates``: the registered effects to try (default all that the case does not declare).
    ``evidence``: ``"bic"`` (the selection rule), or ``"nested"``: besides it, the Bayesian evidence
    of the base model and of the first round's :data:`NESTED_TOP` best candidates by nested
    sampling (workbench/loop/nested_evidence.py), reported beside delta-BIC.
    """
    t0 = time.perf_counter()
    check_evidence(evidence)
    threshold = DELTA_BIC_THRESHOLD if threshold is None else float(threshold)
    check_estimate_options(seed, max_evals)
    registry.load("tire_models", tire)
    registry.load("estimators", estimator)
    say = log or (lambda msg: None)
    case = time_ordered(case)
    known = registry.names("effects")
    if candidates is not None:
        from workbench.cases.schema import listed_once

        if not candidates or not all(candidates):
            # an empty list would try nothing and still report a verdict
            raise InputError(f"{','.join(candidates)!r}: an empty effect name (effects separated by commas; "
                             "leave the option out to try every registered one)", key="--candidates")
        repeat = listed_once(candidates)
        if repeat:
            raise InputError(repeat, key="--candidates")
        unknown = [n for n in candidates if n not in known]
        if unknown:
            raise InputError(f"unknown effect {unknown[0]!r}" + registry.suggest(unknown[0], known),
                             key="--candidates")
        declared = {e.name for e in case.effects}
        if all(n in declared for n in candidates):   # nothing left to try: a verdict from no candidate at all
            raise InputError(f"{', '.join(candidates)}: the case declares {'it' if len(candidates) == 1 else 'them'} "
                             "already (fitted with the base model), so there is nothing to try; name effects the "
                             "case lacks, or leave the option out", key="--candidates")
    base, info = fit_base(case, tire, estimator, seed, max_evals)
    original = base
    say(f"base fit: chi2 {base.chi2:.1f} for {base.n} residuals, {base.k} parameters")
    notes: list[str] = []
    exclude = set() if candidates is None else set(known) - set(candidates)
    effects, skip_notes = candidate_effects(case, exclude)
    notes += skip_notes
    if candidates is not None and not effects:
        raise InputError("none of the effects named can be tried on this case: " + "; ".join(skip_notes),
                         key="--candidates")
    if candidates is not None:
        notes.append("candidates restricted to " + ", ".join(f"`{n}`" for n in candidates))
    obs = case.observations
    n_obs = base.n - len(base.problem.prior_index)
    detectable = base.dof > 0
    if not detectable:
        # (a fit far from its data was said to "fit exactly": session 32's probe, chi2 7e4, rests 5 m off)
        reach = (f": yet the fit does not reach them (chi2 {base.chi2:.3g}, more than one sigma per number): the "
                 "model cannot reproduce them within its bounds (check the observations and the bounds)"
                 if base.chi2 > base.n else ": every parameter vector that fits them fits exactly")
        notes.append(f"the case has {n_obs} observed numbers"
                     + (f" (and {len(base.problem.prior_index)} priors)" if len(base.problem.prior_index) else "")
                     + f" for {base.k} unknowns{reach}, so no missing effect can be detected from these data"
                     + ("" if obs.trajectory is not None else
                        # (what the case has, named: "rest positions only" was said of a case with delta-v too)
                        f" ({_observed_kinds(obs)} only: tracked positions over time"
                        + ("" if obs.delta_v else ", delta-v") + " or measured friction would add the information)"))
    before = fit_summary(base)
    if detectable and before["consistent_with_noise"]:
        notes.append("the base fit is consistent with the noise (correlation-corrected chi-square test): "
                     "there is nothing to explain, so no effect was refitted (their signatures are only scored)")
    base_model = base_record(base, threshold)
    if detectable and not before["consistent_with_noise"]:
        base, base_model = adequate_base(base, seed, threshold, log=say)
    current = base
    rounds: list[list[Candidate]] = []
    path: list[Candidate] = []
    ambiguous: list[tuple[str, str, float]] = []
    restarts = 0
    ambiguous_fits: dict[str, Candidate] = {}
    tyre_memo: dict = {}   # the tyre round's fits on the other tyre models, kept across the guard's restarts
    adequate = bool(fit_summary(base)["consistent_with_noise"])
    ids = case.vehicle_ids
    pending = None   # the first round of effects, where the contest below has already run it
    if detectable and adequate and base_model["chosen"] is not None:
        pending, note = effect_against_change(original, base_model, effects, ids, seed, threshold, estimator,
                                              max_evals, say)
        notes.append(note)
        if base_model["chosen"] is None:   # an effect beat the change: the case's own base model
            base = current = original
            adequate = False
        else:
            rounds.append(pending)
            pending = None
    remaining = list(effects) if detectable and not adequate else []
    if detectable and adequate and not rounds:
        # nothing to explain; the signatures alone (no refit, nothing kept) still say what these
        # data could hide: effects the base parameters mimic almost entirely
        anchors = {v: path_anchors(base, vehicle=v) for v in [None] + list(ids)}
        cands = [Candidate(e, fixed=fixed, vehicle=veh, fit_starts=situational_starts(e, starts, anchors[veh]))
                 for e in effects for fixed, starts, veh in variants(e, ids, lacking_data(e, case))]
        score_candidates(base, cands, threshold, scan=False)
        for c in cands:
            c.note = "not refitted: the base fit is consistent with the noise"
        rounds.append(best_variants(cands))
    while remaining and len(path) < MAX_ADDED:
        if path and fit_summary(current)["consistent_with_noise"]:
            # the threshold is calibrated for the first step, against a model without missing
            # effects; once one is added and the residual is at the noise level, what a further
            # candidate finds is the first one's imperfect fit (in the study: a friction zone
            # followed by a spurious steering change at 10 cm noise), so stop
            notes.append(f"stopped after `{path[-1].name}`: the residual is at the noise level")
            break
        # the contest's round, where an effect won it, is this first round itself: its global search was
        # skipped, but global_choice runs none once an unflagged candidate is at the noise, as the winner is
        cands = pending or candidate_round(current, remaining, ids, seed, threshold, not path, estimator, max_evals, say)
        pending = None
        tested = sorted((c for c in cands if c.fit is not None), key=rank_key)
        for c in [c for c in tested if not c.flags][:RESTARTS_TOP]:
            bases = [o.fit.x[:current.k] for o in tested if o is not c]
            # the effect's other unflagged variants too, then the best by chi2 stands for it: a variant
            # that the scan from the written values fitted well must not keep the restarts from the
            # right one (spinning cars, both cars' steering changed: "on B" 268 kept them from "on
            # both", which the restarts bring to 125)
            group = [c] + [v for v in c.variant_cands if v.fit is not None and not v.flags]
            for v in group:
                restart_from_bases(current, v, bases, seed)
            stand_for(c, min(group, key=variant_key), tested, cands)
        tested.sort(key=rank_key)
        usable = [c for c in tested if not c.flags]
        if not path and usable and base_model["tried"] and base_model["chosen"] is None \
                and not fit_summary(usable[0].fit)["consistent_with_noise"]:
            # another tyre AND an effect: neither alone reaches the noise (base_model.py)
            # a candidate flagged only for its size (at a bound, outside its plausible range) may be
            # the right effect sized wrong by the mismatch (drag in Sakai-made data fitted with Gim:
            # cd_area 2.03 for 1.5): asked with the base step's JOINT_ALTERNATIVES best changes
            sized = [c for c in tested if c.flags and c.delta_bic > threshold
                     and not any(f.startswith("changes nothing") for f in c.flags)][:JOINT_SIZED]
            best_changes = sorted(base_model["tried"], key=lambda t: -t["delta_bic"])[:JOINT_ALTERNATIVES]
            joint_round(current, [(c, None) for c in usable[:RESTARTS_TOP]] + [(c, best_changes) for c in sized],
                        tested, cands, seed, threshold, say)
            tested.sort(key=rank_key)
            usable = [c for c in tested if not c.flags]
        if not path and base_model["tried"] and not (usable and fit_summary(usable[0].fit)["consistent_with_noise"]):
            # neither the base change nor an effect alone reaches the noise: the effects on the changed base
            cands, tested = provisional_round(current, base_model, remaining, ids, cands, tested, seed,
                                              threshold, estimator, max_evals, say)
            usable = [c for c in tested if not c.flags]
            if not (usable and fit_summary(usable[0].fit)["consistent_with_noise"]):
                # nor on the changed base: the best effects on each other tyre model's own base fit
                cands, tested, base_model["tyre_round"] = on_other_tyres(current, remaining, ids, cands, tested,
                                                                         seed, threshold, estimator, max_evals, say,
                                                                         tyre_memo)
                usable = [c for c in tested if not c.flags]
        if tested:
            first = tested[0]
            # guard: the base model from the candidate's base parameters
            gx, gr, gn = least_squares(current.problem, [first.fit.x[:current.k]], seed)
            if float(gr @ gr) < current.chi2 - GUARD_TOL and restarts < 3:
                restarts += 1
                refitted = ModelFit(current.case, current.problem, gx, gr, current.nfev + gn, current.added)
                held = held_by_the_better_base(first, tested, current, refitted, threshold)
                say(f"base refit from the {first.name} fit's base parameters improved chi2 "
                    f"{current.chi2:.1f} -> {float(gr @ gr):.1f}; "
                    + (f"{first.name} still at the noise, delta-BIC {first.delta_bic:.1f} against it: the round "
                       "judged against the better base" if held else "re-scoring"))
                current = refitted
                if not path:
                    base = current
                    if base_model["chosen"] is None:   # a better fit of the case's own model: `before`
                        original = current
                else:  # the last effect added now has a better fit: its evidence, against the model before it
                    path[-1].fit = current
                    path[-1].delta_bic = delta_bic(path[-1].prior_fit, current)
                if fit_summary(current)["consistent_with_noise"] and not path:
                    notes.append("the refitted base model is consistent with the noise: no effect is needed")
                    break
                if not held:
                    continue
                tested.sort(key=rank_key)
                usable = [c for c in tested if not c.flags]
        rounds.append(cands)
        for c in tested:
            say(f"  {c.name} ({c.variant or 'one variant'}): linearised drop {c.score:.1f}, "
                f"delta-BIC {c.delta_bic:.1f}" + (f"; FLAGGED: {'; '.join(c.flags)}" if c.flags else ""))
        if not usable or usable[0].delta_bic <= threshold:
            break
        best = usable[0]
        # a rival that leaves a residual above the noise is no rival for one that brings it there
        at_noise = fit_summary(best.fit)["consistent_with_noise"]
        rivals = [c for c in usable[1:] if c.delta_bic > threshold and best.delta_bic - c.delta_bic < AMBIGUITY_GAP
                  and (not at_noise or fit_summary(c.fit)["consistent_with_noise"])]
        if rivals:
            for c in rivals:
                ambiguous.append((best.name, c.name, float(best.delta_bic - c.delta_bic)))
                ambiguous_fits[best.name] = best
                ambiguous_fits[c.name] = c
            break
        best.prior_bic = current.bic
        best.prior_fit = current
        path.append(best)
        current = best.fit
        remaining = [e for e in remaining if e.name != best.name]

    # honest verdicts (issue 11, point 5): effects are kept only when they bring the residual to
    # the noise; otherwise nothing is kept and what was tried is listed as suggestions. "The noise"
    # as for a base-model change adopted alone: by the correlation-corrected AND the plain test
    # (evidence.is_the_noise); the search above stops at the corrected one
    explained = bool(path) and not ambiguous and is_the_noise(current)
    selected = path if explained else []
    final = current if explained else base
    suggestions = [] if explained else suggestion_list(path, rounds, ambiguous_fits)
    if path and not explained:
        s_cur = fit_summary(current)
        plain_only = s_cur["consistent_with_noise"] and not ambiguous
        notes.append("nothing kept: " + " + ".join(f"`{c.name}`" for c in path)
                     + " would leave a residual above the noise"
                     + (f" (it passes the correlation-corrected test but not the plain chi-square test: chi2 "
                        f"{current.chi2:.1f} for {current.dof} dof, critical {s_cur['chi2_critical']:.1f}; a "
                        "correlated residual is what a stand-in for something else leaves)" if plain_only else "")
                     + (" (and the candidates are ambiguous)" if ambiguous else "")
                     + "; listed as suggestions")
    after = fit_summary(final)
    verdict = decide_verdict(detectable, ambiguous, selected, fit_summary(base), after)
    nested = {}
    if evidence == "nested":
        first_round = [c for c in rounds[0] if c.fit is not None and not c.flags] if rounds and not adequate else []
        top = sorted(first_round, key=rank_key)[:NESTED_TOP]
        if top:
            say(f"nested sampling: ln Z of the base model and of {len(top)} candidate(s)")
            nested = compare_evidence(base, top, seed)
            for r in nested["models"]:
                say(f"  {r['model']}{' (' + r['variant'] + ')' if r.get('variant') else ''}: ln Z "
                    f"{r['ln_z']:.1f} +- {r['ln_z_err']:.1f} ({r['calls']} calls"
                    + ("" if r["converged"] else ", NOT converged") + ")")
        else:   # said in diagnosis.json and on the terminal too (session 31's probe: an empty {} alone)
            why = "no refitted, unflagged candidate to compare with the base model"
            nested = {"models": [], "skipped": why}
            notes.append(f"nested evidence: {why}")
    return Diagnosis(case=case, tire=tire, estimator=estimator, seed=seed, base=base, final=final, base_info=info,
                     rounds=rounds, selected=selected, verdict=verdict, notes=notes, ambiguous=ambiguous,
                     detectable=detectable, wall_time_s=time.perf_counter() - t0, threshold=threshold,
                     base_refits=restarts, ambiguous_fits=ambiguous_fits, suggestions=suggestions,
                     base_model=base_model, original_base=original, nested_evidence=nested,
                     path=[c.name for c in path], restricted=candidates is not None)


def effect_against_change(original: ModelFit, base_model: dict, effects: list, ids, seed: int, threshold: float,
                          estimator: str, max_evals: int, say) -> tuple[list[Candidate], str]:
    """A base-model change that alone brings the fit to the noise, weighed against the effects.

    The change has parameters of its own (four masses and yaw inertias, a stiffness scale) and
    can absorb a real effect where the noise is high: in the own-simulator effects study at
    10 cm (f88fe2a) the masses freed as nuisances took 3 % and 6 % grades and a steering change,
    a stiffness x0.7 a 0.7 m^2 drag (9 of 48 effects ended `none`). So the first round of effects
    is run on the case's own base model (``original``; local refits, no global search: an effect
    that needs one is no rival for a change already at the noise), and the best unflagged
    candidate takes the change's place when it too is the noise (the corrected and the plain
    test, evidence.is_the_noise) and its delta-BIC against ``original`` beats the change's by
    :data:`AMBIGUITY_GAP` (both against the same model, each with its own fit's weights, as the
    candidates of a round are compared). Then ``base_model["chosen"]`` is set to None (the change
    moved to ``set_aside``) and the round is returned for the loop to go on from; otherwise the
    change stays and the round is what the report lists as tried. ``base_model["contest"]``
    records the comparison. Returns (the round, a note)."""
    ch = base_model["chosen"]
    say(f"base model: the {ch['change']} reaches the noise alone (delta-BIC {ch['delta_bic']:.1f}); "
        "the effects on the case's own base model, against it")
    cands = candidate_round(original, effects, ids, seed, threshold, True, estimator, max_evals, say,
                            global_search=False)
    usable = sorted((c for c in cands if c.fit is not None and not c.flags), key=rank_key)
    contest = {"change": ch["change"], "change_delta_bic": ch["delta_bic"], "change_chi2": ch["chi2"],
               "effect": None, "rule": f"an effect takes the change's place when its fit is consistent with "
                                       f"the noise (corrected and plain test) and its delta-BIC beats the "
                                       f"change's by {AMBIGUITY_GAP:g}", "winner": "change"}
    base_model["contest"] = contest
    if not usable:
        return cands, (f"with the base model's {ch['change']} the fit is consistent with the noise; no effect "
                       "refitted on the case's own base model rivals it")
    best = usable[0]
    at_noise = is_the_noise(best.fit)
    gap = float(best.delta_bic - ch["delta_bic"])
    contest.update(effect=best.name, variant=best.variant, vehicle=best.vehicle, effect_delta_bic=float(best.delta_bic),
                   effect_chi2=best.fit.chi2, effect_consistent_with_noise=bool(at_noise))
    what = f"`{best.name}`{' (' + best.variant + ')' if best.variant else ''}"
    if at_noise and best.delta_bic > threshold and gap >= AMBIGUITY_GAP:
        contest["winner"] = "effect"
        base_model.update(set_aside=ch, chosen=None, tire_model=base_model["tire_model_before"], parameters_freed=[],
                          chi2_after=original.chi2)
        say(f"  {best.name} ({best.variant or 'one variant'}) beats it: delta-BIC {best.delta_bic:.1f}")
        return cands, (f"the base model's {ch['change']} alone brings the fit to the noise (delta-BIC "
                       f"{ch['delta_bic']:.1f}), but {what} on the case's own base model does too with delta-BIC "
                       f"{best.delta_bic:.1f}, better by more than {AMBIGUITY_GAP:g}: the change is set aside and "
                       "the effects are tried on the case's own base model")
    why = (f"it leaves a residual above the noise (chi2 {best.fit.chi2:.1f})" if not at_noise else
           f"its delta-BIC {best.delta_bic:.1f} is not {AMBIGUITY_GAP:g} above the change's {ch['delta_bic']:.1f}"
           + (" (the two cannot be told apart from these data)" if abs(gap) < AMBIGUITY_GAP else ""))
    return cands, (f"with the base model's {ch['change']} the fit is consistent with the noise; the best effect "
                   f"on the case's own base model, {what}, does not take its place: {why}")


def held_by_the_better_base(first: Candidate, tested: list[Candidate], current: ModelFit, refitted: ModelFit,
                            threshold: float) -> bool:
    """Whether the round stands once the guard has found a better base fit (``refitted``, from
    ``first``'s base parameters), judged against it, instead of being run again on it.

    The round is run again so that no effect gets the credit for a base fit that had stopped in
    a local minimum, and so that every candidate starts from the better base. Neither matters
    when ``first``, unflagged, already brings the residual to the noise (both tests) and still
    beats the better base by more than the threshold: its evidence is then measured against the
    better base, and a rival the ambiguity rule must weigh is one at the noise too, which the
    round has already fitted. Running it again is not only slow: on a base that moved a little
    the global refits and the tyre round can choose other effects (the mismatch study's rolling
    car crossing a friction zone in modified-Sakai data: the zone with the modified Sakai tyres
    at the noise, 347.8 for 344 residuals, then the guard improved the Gim base by 7.3 of 45,801
    and the round run again asked other effects of the tyre round; verdict `unexplained`). So
    there every fitted candidate's delta-BIC is moved by what the better base changes in it
    (each with its own fit's weights, evidence.delta_bic; a joint model's too, as each is
    measured against the base) and True returned; otherwise nothing is changed and False."""
    if first.flags or first.fit is None or not is_the_noise(first.fit):
        return False
    if first.delta_bic + delta_bic(refitted, first.fit) - delta_bic(current, first.fit) <= threshold:
        return False
    for c in tested:
        if c.fit is not None and math.isfinite(c.delta_bic):
            c.delta_bic += delta_bic(refitted, c.fit) - delta_bic(current, c.fit)
    return True


def suggestion_list(path: list[Candidate], rounds: list[list[Candidate]], ambiguous_fits: dict) -> list[dict]:
    """What was tried and not kept, with what it would leave: the effects chosen step by step (each
    with those before it), the ambiguous pair, and the best of the first round."""
    out, seen = [], set()
    pool = list(path) + list(ambiguous_fits.values()) + (sorted((c for c in rounds[0] if c.fit is not None),
                                                               key=rank_key)[:SUGGESTIONS] if rounds else [])
    for c in pool:
        if id(c) in seen:
            continue
        seen.add(id(c))
        s = fit_summary(c.fit)
        out.append({"effect": c.name, "variant": c.variant, "vehicle": c.vehicle,
                    "with": [a.name for a in c.fit.added[:-1]], "params": effect_params(c.fit, c.added),
                    "delta_bic": float(c.delta_bic) if math.isfinite(c.delta_bic) else None, "flags": c.flags,
                    "rms_position_m": s["rms_position_m"], "chi2_per_dof": s["chi2_per_dof"],
                    "consistent_with_noise": s["consistent_with_noise"],
                    "leaves": residual_location(c.fit)})
    return out


def diagnose(case_path: str, tire: str = "gim", estimator: str = "box_complex", seed: int = 0,
             max_evals: int = 3000, out: str | None = None, quiet: bool = False,
             candidates: list[str] | None = None, force: bool = False, data_root: str | None = None,
             evidence: str = "bic") -> Path:
    """``workbench diagnose``: the diagnosis, then diagnosis.json, report.md and the two figures."""
    import sys

    case = load_case(case_path, data_root=data_root)
    registry.load("tire_models", tire)
    registry.load("estimators", estimator)
    check_estimate_options(seed, max_evals)
    check_evidence(evidence)
    outs = io.output_set(Path(out) if out else Path("results") / case.name / "diagnose",
                         ["residual_before.png", "residual_after.png", "diagnosis.json", "report.md"],
                         force=force, command="diagnose")
    log = None if quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    d = diagnose_case(case, tire, estimator, seed, max_evals, candidates=candidates, log=log, evidence=evidence)
    data = d.to_json()
    # before: the case's own model, as diagnosis.json's `before` (a changed base is the final fit's)
    fig_b = residual_figure(d.case_fit, f"{case.name}: base model fit")
    change = (d.base_model.get("chosen") or {}).get("change") if d.final is d.base else None
    fig_a = residual_figure(d.final, f"{case.name}: after the diagnosis ({d.final.label}"
                            + (f", {change}" if change else "") + ")")
    text = report_markdown(d, data)
    with outs:
        outs.save_figure("residual_before.png", fig_b)
        outs.save_figure("residual_after.png", fig_a)
        outs.write_json("diagnosis.json", data)
        outs.write_text("report.md", text)
    return outs.out_dir


def _observed_kinds(obs) -> str:
    """The kinds of observation a case without tracked positions has, for the note on detectability."""
    kinds = [k for k, have in (("rest positions", obs.rest), ("delta-v values", obs.delta_v)) if have]
    return " and ".join(kinds) or "priors"   # (a case with no observations at all is refused before)
