"""The first round's best effects on another tyre model's own base fit (``workbench diagnose``,
issue 11 points 1 and 3).

The base step (:mod:`workbench.loop.base_model`) and the joint step ask each other tyre model
by a local refit from the fit under the case's tyre model. Where data made with another tyre
model hold an effect that changes the motion a lot, that start is in the wrong basin: a rolling
car crossing a friction zone in Sakai-made data (the mismatch study, seed 7000), fitted with Gim
tyres: base chi2 102,205; the Sakai model refitted locally from it 2,306,689, fitted as the base
model is (the estimator, then least squares raced from several starts, refit.fit_base) 79,096.
No candidate on the Gim base reached the noise (the zone's best 24,479 with the masses freed),
while the diagnosis run with ``--tire sakai`` found the zone alone, at the noise, from its scan
and local refits in 16 s. The same in modified-Sakai data: the zone on the Gim base at best
chi2 3,498; with ``--tire modified_sakai`` found after the base was refitted from the zone
fit's base parameters (1,580,214 -> 87,169: without the zone no tyre model fits those data).

So where neither the base step, the joint step nor the provisional round brought a candidate
of the first round to the noise, the best :data:`TYRE_TOP` effects of that round are asked on
each other registered tyre model as the diagnosis would ask them with ``--tire``: the base model
fitted as the first base fit was, the effects' variants scored and refitted locally (no global
search), the base refitted from the best candidate's base parameters where that lowers its chi2
(then scored again). A candidate found so is judged as a joint model (an effect AND a tyre
model, base_model.judge_joint): against the case's base (neither), against the same effect on
the case's tyre model (the tyre model earns its place), the effect against the other tyre
model's base (the effect earns its place), and its residual the noise by both tests.
"""

from __future__ import annotations

from workbench import registry
from workbench.errors import InputError
from workbench.loop.candidates import rank_key
from workbench.loop.refit import ModelFit, fit_base, least_squares
from workbench.loop.rounds import GUARD_TOL, candidate_round

#: the first round's best this many effects (unflagged, above the threshold) asked on each other tyre model
TYRE_TOP = 2


def on_other_tyres(current: ModelFit, effects: list, ids, cands: list, tested: list, seed: int, threshold: float,
                   estimator: str, max_evals: int, say, memo: dict | None = None) -> tuple[list, list, list[dict]]:
    """The tyre round (module docstring). Returns the round and the tested list, with each effect's
    candidate replaced by its best passing one on another tyre model (``base_change`` set), both
    unchanged where none passed, and what was tried (diagnosis.json ``base_model.tyre_round``: per
    tyre model its base fit's chi2 and each candidate's fit and judgement).

    ``memo`` (one dict per diagnosis): the other tyre models' fits, which do not depend on
    ``current``, kept for the round's next run after the guard has refitted the case's base: per
    tyre model its base fit, and per set of effects asked the round on it. Without it every guard
    restart fitted them all again."""
    from workbench.loop.base_model import change_text, judge_joint

    top = [c for c in tested if c.fit is not None and not c.flags and c.delta_bic > threshold][:TYRE_TOP]
    names = {c.name for c in top}
    chosen = [e for e in effects if e.name in names]
    if not chosen:
        return cands, tested, []
    tire = current.problem.model.tire.name
    alone = {c.name: c for c in tested}
    memo = {} if memo is None else memo
    found: dict[str, object] = {}
    record: list[dict] = []
    for other in registry.names("tire_models"):
        if other == tire:
            continue
        if other not in memo:
            try:
                memo[other] = fit_base(current.case, other, estimator, seed, max_evals)[0]
            except InputError:   # a case this tyre model cannot take (e.g. a parameter it lacks)
                memo[other] = None
        if memo[other] is None:
            continue
        key = (other, tuple(sorted(names)))
        if key not in memo:
            memo[key] = round_on(memo[other], chosen, ids, seed, threshold, estimator, max_evals, say)
        base_chi2, refitted_chi2, round_t = memo[key]
        for c, given_tyre in round_t:   # as the round left them: a pass before may have judged them
            c.delta_bic, c.base_change = given_tyre, None
        say(f"tyre round: the base model with {other} tyres, fitted as the base fit: chi2 {base_chi2:.1f} "
            f"(with {tire} tyres {current.chi2:.1f}); {', '.join(sorted(names))} on it")
        entry = {"tire_model": other, "effects": sorted(names), "base_chi2": base_chi2, "candidates": []}
        if refitted_chi2 is not None:
            entry["base_chi2_refitted"] = refitted_chi2
        record.append(entry)
        for c, _ in round_t:
            if c.flags:
                entry["candidates"].append({"effect": c.name, "variant": c.variant, "chi2": c.fit.chi2,
                                            "flags": list(c.flags), "compared": False})
                continue
            # the same effect on the case's tyre model (the case's base where it was not refitted)
            own = alone[c.name].fit if c.name in alone and alone[c.name].fit is not None else current
            db, db_change, ok = judge_joint(current, own, c.fit, 0, threshold)
            ok = ok and c.delta_bic > threshold      # the effect, given the other tyre model
            entry["candidates"].append({"effect": c.name, "variant": c.variant, "chi2": c.fit.chi2,
                                        "delta_bic": float(db), "delta_bic_effect_given_tyre_model": float(c.delta_bic),
                                        "delta_bic_tyre_model_given_effect": float(db_change), "compared": bool(ok)})
            say(f"  {c.name} ({c.variant or 'one variant'}) with {other} tyres: chi2 {c.fit.chi2:.1f}, delta-BIC "
                f"{db:.1f} (the effect given the tyre model {c.delta_bic:.1f}, the tyre model given the effect "
                f"{db_change:.1f})" + ("" if ok else "; not kept"))
            if not ok:
                continue
            what = {"tire_model": other, "stiffness_scale": 1.0, "parameters_freed": []}
            c.base_change = {**what, "change": change_text(what, tire), "delta_bic_given_effect": float(db_change),
                             "chi2_before": own.chi2,
                             "chi2_after": c.fit.chi2, "base_fit": "global"}
            c.delta_bic = float(db)
            if c.name not in found or c.delta_bic > found[c.name].delta_bic:
                found[c.name] = c
    if not found:
        return cands, tested, record
    cands = [o for o in cands if o.name not in found] + list(found.values())
    tested = sorted([o for o in tested if o.name not in found] + list(found.values()), key=rank_key)
    return cands, tested, record


def round_on(base_t: ModelFit, chosen: list, ids, seed: int, threshold: float, estimator: str, max_evals: int,
             say) -> tuple[float, float | None, list]:
    """The chosen effects on another tyre model's base fit ``base_t``, as the diagnosis's first
    round with that tyre model (no global search). Returns the base's chi2, its chi2 refitted
    from the best candidate's base parameters (None where that did not lower it), and the fitted
    candidates, each with its delta-BIC against that base (the effect given the tyre model)."""
    round_t = candidate_round(base_t, chosen, ids, seed, threshold, True, estimator, max_evals, say,
                              global_search=False)
    base_chi2, refitted_chi2 = base_t.chi2, None
    fitted = [c for c in round_t if c.fit is not None]
    if fitted:
        # the base model without the effect bends to mimic it: from the best candidate's base
        # parameters the base can fit better, and the effect is then scored against that base
        best = min(fitted, key=lambda c: c.fit.chi2)
        gx, gr, gn = least_squares(base_t.problem, [best.fit.x[:base_t.k]], seed)
        if float(gr @ gr) < base_t.chi2 - GUARD_TOL:
            say(f"  the {base_t.problem.model.tire.name} base refitted from the {best.name} fit's base "
                f"parameters: chi2 {base_t.chi2:.1f} -> {float(gr @ gr):.1f}; scored again")
            base_t = ModelFit(base_t.case, base_t.problem, gx, gr, base_t.nfev + gn, base_t.added)
            refitted_chi2 = base_t.chi2
            round_t = candidate_round(base_t, chosen, ids, seed, threshold, True, estimator, max_evals, say,
                                      global_search=False)
    return base_chi2, refitted_chi2, [(c, c.delta_bic) for c in round_t if c.fit is not None]
