"""Base-model adequacy before effects (``workbench diagnose``, issue 11 point 1).

When the base fit is not consistent with the noise, what the base model itself may have wrong
comes first: the tyre model (every registered one; the seed's own question, which tyre model,
answered from the data) and the tyres' stiffness (one scale on every stiffness parameter of
the tyre model, both vehicles). Each is refitted by least squares from the base fit's
parameters and judged with the same evidence as an effect (:func:`workbench.loop.evidence.delta_bic`:
effective sample sizes; a stiffness scale costs one parameter, ln n_eff). The best change with
delta-BIC above the threshold replaces the base model; diagnosis.json reports every try under
``base_model``.

The vehicles' masses and yaw inertias, written as known, are assumptions too: a reconstruction
takes the mass from the registration papers plus occupants and load, the yaw inertia from an
empirical formula. Freed per vehicle as nuisance parameters (``<id>.mass``, ``<id>.yaw_inertia``,
addressable, docs/case-format.md) with Gaussian priors of :data:`MASS_PRIOR_REL_SD` around the
written values, they are a further alternative (:func:`with_mass_nuisances`). Their priors are
residuals, so the fit gains as many residuals as parameters; the model without them is the one
with them held at their prior means (those residuals 0, :func:`workbench.loop.evidence.delta_bic`),
and each costs ln n_eff like any parameter.

The stiffness scale is not an addressable case parameter (the kernel's tyre parameters are
per-vehicle constants, workbench/cases/addressing.py), so it is fitted on a grid,
:data:`STIFFNESS_SCALES`, each value a case whose vehicles' ``[vehicles.tires.<model>]``
stiffnesses are scaled: the least invasive way, no kernel change.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from workbench import registry
from workbench.errors import InputError
from workbench.fit.objective import CaseProblem
from workbench.loop.evidence import delta_bic, ess_weights, is_the_noise
from workbench.loop.refit import ModelFit, fit_summary, least_squares

#: stiffness scales tried (a grid: the scale is not an addressable parameter)
STIFFNESS_SCALES = (0.7, 0.85, 1.15, 1.3)
#: sd of the priors on each vehicle's mass and yaw inertia as nuisances, as a fraction of the
#: written value: the +-5 % class of a mass from the papers plus an unknown load (the mismatch
#: study's, experiments/undeclared-effects-mismatch.toml); the bounds are MASS_PRIOR_BOUND_SD sd
#: either side, wide enough not to cut the prior (docs/case-format.md, "Priors")
MASS_PRIOR_REL_SD = 0.05
MASS_PRIOR_BOUND_SD = 4.0


def with_mass_nuisances(case):
    """``case`` with every vehicle's mass and yaw inertia freed under [parameters] with a prior
    N(written, MASS_PRIOR_REL_SD x written) (those already parameters of the case left as they
    are), and the written values in the order of the new parameters; None when there is none to free."""
    params, priors, added = dict(case.parameters), dict(case.priors), []
    for v in case.vehicles:
        for attr in ("mass", "yaw_inertia"):
            name, value = f"{v.id}.{attr}", float(getattr(v, attr))
            if name in params:
                continue
            sd = MASS_PRIOR_REL_SD * value
            params[name] = (value - MASS_PRIOR_BOUND_SD * sd, value + MASS_PRIOR_BOUND_SD * sd)
            priors[name] = (value, sd)
            added.append(value)
    if not added:
        return None, []
    return dataclasses.replace(case, parameters=params, priors=priors), added


def scaled_tyres(case, tire, scale: float):
    """``case`` with every ``*stiffness*`` parameter of tyre model ``tire`` times ``scale`` on both
    vehicles (front and rear as resolved for the vehicle's static axle loads)."""
    model = registry.load("tire_models", tire)
    names = [p.name for p in model.params if "stiffness" in p.name]
    if not names:
        return None
    vehicles = []
    for v in case.vehicles:
        resolved = model.resolve(v.tires.get(tire, {}), tuple(v.static_axle_loads(case.gravity)))
        over = dict(v.tires.get(tire, {}))
        for n in names:
            j = model.param_names.index(n)
            over[n] = [float(scale * resolved[0, j]), float(scale * resolved[1, j])]
        vehicles.append(dataclasses.replace(v, tires={**v.tires, tire: over}))
    return dataclasses.replace(case, vehicles=tuple(vehicles))


def _try(base: ModelFit, case, tire: str, seed: int, k_extra: int, extra=()) -> ModelFit | None:
    """``case`` (a changed base model) fitted by least squares from ``base``'s parameters (and
    ``extra``, the start of parameters ``case`` adds after them)."""
    try:
        problem = CaseProblem(case, tire, "wls")
    except InputError:
        return None
    x0 = np.concatenate([base.x, np.asarray(extra, dtype=float)])
    x, r, nfev = least_squares(problem, [x0], seed)   # a local change of the base model: from its fit
    fit = ModelFit(case, problem, x, r, nfev, list(base.added))
    fit.k_extra = k_extra
    return fit


def same_change(a: dict, b: dict) -> bool:
    return all(a.get(k) == b.get(k) for k in ("tire_model", "stiffness_scale", "mass_nuisances"))


def alternatives(base: ModelFit, seed: int, only: list[dict] | None = None) -> list[tuple[ModelFit, dict]]:
    """``base`` refitted with every other registered tyre model, each stiffness scale and the masses
    and yaw inertias as nuisances (its added effects kept): (fit, what changed) for each that could
    be set up; ``only``: just these changes (records of :func:`adequate_base`'s tries)."""
    tire = base.problem.model.tire.name
    fits = []

    def wanted(what: dict) -> bool:
        return only is None or any(same_change(what, o) for o in only)

    for name in registry.names("tire_models"):
        if name == tire or not wanted({"tire_model": name, "stiffness_scale": 1.0}):
            continue
        fit = _try(base, base.case, name, seed, 0)
        if fit is not None:
            fits.append((fit, {"tire_model": name, "stiffness_scale": 1.0, "parameters_freed": []}))
    for scale in STIFFNESS_SCALES:
        if not wanted({"tire_model": tire, "stiffness_scale": scale}):
            continue
        case = scaled_tyres(base.case, tire, scale)
        fit = None if case is None else _try(base, case, tire, seed, 1)
        if fit is not None:
            fits.append((fit, {"tire_model": tire, "stiffness_scale": scale,
                               "parameters_freed": [f"{tire} stiffness scale (grid {list(STIFFNESS_SCALES)})"]}))
    case, start = with_mass_nuisances(base.case) if wanted(
        {"tire_model": tire, "stiffness_scale": 1.0, "mass_nuisances": True}) else (None, [])
    fit = None if case is None else _try(base, case, tire, seed, 0, start)   # k counts them (delta_bic)
    if fit is not None:
        freed = list(case.parameters)[base.k:]
        fits.append((fit, {"tire_model": tire, "stiffness_scale": 1.0, "mass_nuisances": True,
                           "parameters_freed": [f"{n} (prior +-{100 * MASS_PRIOR_REL_SD:g} %)" for n in freed]}))
    return fits


def change_text(rec: dict, tire: str) -> str:
    return ((f"{rec['tire_model']} tyre model" if rec["tire_model"] != tire else "")
            + (f"tyre stiffness x{rec['stiffness_scale']:g}" if rec["stiffness_scale"] != 1.0 else "")
            + ("masses and yaw inertias as nuisances" if rec.get("mass_nuisances") else ""))


def adequate_base(base: ModelFit, seed: int, threshold: float, log=None) -> tuple[ModelFit, dict]:
    """The base model with the best tyre model and stiffness scale, and the ``base_model`` record."""
    say = log or (lambda msg: None)
    tire = base.problem.model.tire.name
    tried = []
    fits = alternatives(base, seed)
    best = None
    for fit, what in fits:
        n_eff = max(float(ess_weights(fit)[0].sum()), 2.0)     # the weights delta_bic uses
        db = delta_bic(base, fit) - fit.k_extra * math.log(n_eff)
        s = fit_summary(fit)
        rec = {**what, "chi2": fit.chi2, "chi2_per_dof": s["chi2_per_dof"], "delta_bic": float(db),
               "consistent_with_noise": s["consistent_with_noise"]}
        tried.append(rec)
        say(f"base model: {what['tire_model']} tyres, stiffness x{what['stiffness_scale']:g}"
            f"{', masses and yaw inertias free' if what.get('mass_nuisances') else ''}: chi2 "
            f"{fit.chi2:.1f} (base {base.chi2:.1f}), delta-BIC {db:.1f}")
        # a change is adopted only when it alone brings the fit to the noise: a base-model change
        # that only reduces chi2 would absorb part of a missing effect (the mystery case: a
        # stiffness x1.3 took part of a road grade's signature, delta-BIC 46)
        # ... and, like a joint change (with_effect_and_base_change), passes the plain chi-square
        # test too: a change adopted here ends the diagnosis with `none`, a claim that the changed
        # base is the data's world, whose residual is the noise alone (mass nuisances passed only
        # the correlation-corrected test on data holding a steering change: chi2 424 for 154 dof,
        # critical 198, and no effect was tried)
        if db > threshold and is_the_noise(fit) and (best is None or db > best[2]):
            best = (fit, rec, db)
    record = base_record(base, threshold, tried)
    if best is None:
        return base, record
    fit, rec, _ = best
    change = change_text(rec, tire)
    record.update(chosen={**rec, "change": change}, tire_model=rec["tire_model"],
                  parameters_freed=rec["parameters_freed"], chi2_after=fit.chi2)
    return fit, record


def base_record(base: ModelFit, threshold: float, tried: list | None = None) -> dict:
    """diagnosis.json's ``base_model`` with nothing chosen: every key of docs/interface.md, ``tried``
    empty where the step did not run (the base fit at the noise, nothing detectable). Why one place:
    that case wrote ``{"tried": [], "chosen": null}`` alone, and a script reading ``tire_model`` or
    ``chi2_before`` failed (session 31's probe)."""
    tire = base.problem.model.tire.name
    return {"tire_model_before": tire, "chi2_before": base.chi2, "tried": list(tried or []), "chosen": None,
            "tire_model": tire, "parameters_freed": [], "chi2_after": base.chi2,
            "rule": f"delta-BIC (effective sample sizes) > {threshold:g}, a stiffness scale costing ln n_eff, "
                    "masses and yaw inertias costing ln n_eff each, and the refitted base model consistent with the noise"}


def judge_joint(current: ModelFit, alone: ModelFit, joint: ModelFit, k_extra: int,
                threshold: float) -> tuple[float, float, bool]:
    """A joint model (an effect AND a base-model change) judged as both joint steps judge it
    (:func:`with_effect_and_base_change`, rounds.provisional_round): delta-BIC against
    ``current`` (neither) and against ``alone`` (the effect alone: the change, given the effect),
    each less ``k_extra`` ln n_eff (a stiffness scale) with the joint fit's weights; passing when
    both exceed ``threshold`` and the joint residual is consistent with the noise by the
    correlation-corrected AND the plain chi-square test. Returns (delta-BIC, delta-BIC given the
    effect, passes)."""
    n_eff = max(float(ess_weights(joint)[0].sum()), 2.0)
    penalty = k_extra * math.log(n_eff)
    db = delta_bic(current, joint) - penalty
    db_change = delta_bic(alone, joint) - penalty
    return db, db_change, bool(db > threshold and db_change > threshold and is_the_noise(joint))


def with_effect_and_base_change(current: ModelFit, c, seed: int, threshold: float,
                                only: list[dict] | None = None) -> dict | None:
    """The base-model question asked again, for the model with candidate ``c``'s effect, where that
    leaves a residual above the noise: data made with another tyre AND holding an effect need
    both, and neither alone brings the fit to the noise (the step before adopts a base-model
    change only when it alone does). Each alternative (:func:`alternatives`, from the
    candidate's fit; ``only``: just these) is judged with the same evidence (a stiffness scale
    costing ln n_eff more) twice: against ``current`` (the model with neither) and against the
    candidate's own fit (the effect alone): each part of the joint model must earn its place,
    or a change that only tips an effect's residual over the noise line would be adopted (a
    road grade with the masses freed for a deflated tyre: chi2 351.5 -> 299.7, four parameters
    for a drop the correlated residual barely supports). And the joint model claims to be the
    data's world, whose residual is the noise alone: it must pass the plain chi-square test
    (every residual independent, ``chi2_critical``), not only the correlation-corrected one
    that lets a stand-in through (that grade left chi2 299.7 for 155 dof, critical 196; the
    rolling resistance and drag the smoke subset found this way left 328 for 314 dof, critical
    375, and 312 for 308, critical 369). The best that passes
    all three replaces the candidate's fit. Returns what was adopted, or None."""
    from workbench.loop.candidates import fit_flags

    tire = c.fit.problem.model.tire.name
    best = None
    for fit, what in alternatives(c.fit, seed, only):
        db, db_change, ok = judge_joint(current, c.fit, fit, fit.k_extra, threshold)
        if ok and (best is None or db > best[2]):
            best = (fit, {**what, "delta_bic_given_effect": float(db_change)}, db)
    if best is None:
        return None
    fit, what, db = best
    c.base_change = {**what, "change": change_text(what, tire), "chi2_before": c.fit.chi2, "chi2_after": fit.chi2}
    c.fit, c.problem, c.case, c.delta_bic = fit, fit.problem, fit.case, float(db)
    c.flags = fit_flags(current, c)
    return c.base_change
