"""Candidate effects for the diagnosis (``workbench diagnose``, steps 3 and 4).

Owns: which registered effects are tried (:func:`candidate_effects`) and in which variants
and starts (:func:`variants`, :func:`situational_starts`), their signatures and linearised
chi2 drops against the current fit with the sparse L1 fit beside them
(:func:`score_candidates`), each candidate's refit (:func:`refit_candidate`) and its ranking
and JSON form (:func:`candidate_json`, the ``candidates`` and ``rounds`` keys of
diagnosis.json, docs/interface.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from workbench import registry
from workbench.cases.case import Case
from workbench.errors import InputError
from workbench.fit.objective import PENALTY_RESIDUAL, CaseProblem
from workbench.loop.evidence import delta_bic, is_the_noise, noise_test
from workbench.loop.flags import fit_flags
from workbench.loop.refit import (RACE_ITERATIONS, RACE_KEEP, AddedEffect, ModelFit, effect_params, effect_start,
                                  jacobian, least_squares, with_effect)

#: finite-difference step (a fraction of each parameter's range) of the signatures'
#: effect-parameter derivatives (forward, from each start)
SIG_REL_STEP = 1e-3
#: a candidate's refit races the best REFIT_STARTS of its starting points (its fit starts and
#: where one linearised step leads from each, ranked by their chi2)
REFIT_STARTS = 6
#: singular values of the range-scaled base Jacobian below this fraction of the
#: largest span nothing (rank for the projection)
RANK_RTOL = 1e-8
#: per effect, at most this many of its variants (vehicle, fixed choice) are refitted: the
#: best by their best starting chi2 (all are scored)
VARIANT_REFITS = 3
#: the global scan: at most this many grid points per candidate, in one batch, and the best
#: SCAN_KEEP of them become fit starts (issue 11, point 3)
SCAN_MAX = 600
SCAN_KEEP = 3
#: grid of the scan: event times, directions, and points along the fitted paths for a line
SCAN_TIMES = 14
SCAN_DIRECTIONS = 12
SCAN_PATH_FRACTIONS = tuple(np.linspace(0.05, 0.95, 10))


def place_bound(effect) -> bool:
    """An effect tied to a place on the road (parameters ``x`` and ``y`` in m: a friction zone)."""
    names = {p.name: p for p in effect.params}
    return {"x", "y"} <= set(names) and names["x"].unit == "m" and names["y"].unit == "m"


def vehicle_choices(effect, vehicle_ids, lacking=()) -> list[str | None]:
    """On which vehicles a variant of the effect acts: every vehicle (None), and each one alone
    for what happens to one car (``per_vehicle``) and for a place on the road (a zone that only
    one car's data show). With one vehicle (a one-vehicle case) "every" and "each alone" are the same.
    ``lacking``: vehicles without data the effect needs (:func:`lacking_data`): not "every" then, and
    not those alone."""
    alone = (effect.per_vehicle or place_bound(effect)) and len(vehicle_ids) > 1
    if lacking:
        return [v for v in vehicle_ids if v not in lacking] if alone else []
    return [None] + list(vehicle_ids) if alone else [None]


def lacking_data(effect, case: Case) -> dict[str, list[str]]:
    """The case's vehicles without an attribute the effect ``requires`` (e.g. ``cg_height``): id -> those
    attributes."""
    missing = {v.id: [a for a in effect.requires if getattr(v, a) is None] for v in case.vehicles}
    return {vid: attrs for vid, attrs in missing.items() if attrs}


def variants(effect, vehicle_ids=(), lacking=()) -> list[tuple[dict, list[dict], str | None]]:
    """The effect's fit starts grouped by the values they give its fixed parameters, and by
    the vehicle it acts on (:func:`vehicle_choices`).

    A fixed parameter that a start sets (``locked_wheel``'s ``wheel``: a category) makes
    one model per value: each is declared and refitted on its own, and the best one
    stands for the effect.
    """
    starts = list(effect.fit_starts) or [{}]
    groups: dict[tuple, tuple[dict, list[dict]]] = {}
    for st in starts:
        fixed = {k: float(v) for k, v in st.items() if k in effect.fit_fixed}
        key = tuple(sorted(fixed.items()))
        groups.setdefault(key, (fixed, []))[1].append({k: v for k, v in st.items() if k not in effect.fit_fixed})
    return [(fixed, starts, veh) for fixed, starts in groups.values()
            for veh in vehicle_choices(effect, vehicle_ids, lacking)]


def situational_starts(effect, starts: list[dict], anchors: np.ndarray) -> list[dict]:
    """Starts of an effect tied to a place (parameters ``x`` and ``y`` in m, e.g. a friction zone's
    boundary) put where the vehicles went: each start at each anchor point of the fitted paths.
    A place on the road far from both paths changes nothing, and its signature would be zero."""
    if not place_bound(effect) or not len(anchors):
        return starts
    if effect.fit_fixed and {"x", "y"} & set(effect.fit_fixed):
        return starts
    return [{**st, "x": float(ax), "y": float(ay)} for st in starts for ax, ay in anchors]


def path_anchors(fit: "ModelFit", fractions=(0.25, 0.5, 0.75), vehicle: str | None = None) -> np.ndarray:
    """Points on the fitted CG paths at fractions of each vehicle's time to rest (of ``vehicle``
    alone where given), (M, 2)."""
    case = fit.case
    t_rest = fit.problem.model.simulate(fit.x[None, :]).t_rest[0]
    t_rest = np.where(np.isfinite(t_rest), t_rest, case.t_max)
    times = np.array(sorted({round(f * t, 3) for t in t_rest for f in fractions}))
    sim = fit.problem.model.simulate(fit.x[None, :], times)
    pts = []
    for i, v in enumerate(case.vehicles):
        if vehicle is not None and v.id != vehicle:
            continue
        for f in fractions:
            k = int(np.argmin(np.abs(times - f * t_rest[i])))
            pts.append(sim.samples[0, i, k, :2])
    return np.array(pts)



@dataclass
class Candidate:
    """One effect tried against the current model."""

    effect: object
    fixed: dict = field(default_factory=dict)            # the variant: values of fixed parameters it sets
    vehicle: str | None = None                           # ... and the vehicle it acts on (None: all)
    fit_starts: list[dict] = field(default_factory=list)  # its starts (free parameters)
    case: Case | None = None
    added: AddedEffect | None = None
    problem: CaseProblem | None = None
    score: float = math.nan            # linearised chi2 drop (best start)
    l1_weight: float = 0.0             # its share of the sparse fit (sigma units)
    lin_start: np.ndarray | None = None
    starts: list[dict] = field(default_factory=list)      # per fit start: linearised step and where it leads
    start_label: str = ""
    absorbed: list[dict] = field(default_factory=list)   # per start: how much the base model mimics
    fit: ModelFit | None = None
    delta_bic: float = math.nan
    note: str = ""
    other_variants: list[dict] = field(default_factory=list)
    prior_bic: float = math.nan                          # BIC of the model it was added to
    prior_fit: ModelFit | None = None                    # ... and that model's fit
    flags: list[str] = field(default_factory=list)       # why it may not be kept (fit_flags)
    scanned: int = 0                                     # grid points of the global scan
    raced_x: np.ndarray | None = None                    # where the variant race got to (race_variants)
    base_change: dict | None = None                      # a tyre change fitted with it (base_model)
    raced_chi2: float = math.nan
    #: the global scan's best points with the case's own parameters at their written values
    #: (:func:`workbench.loop.scan.scan_starts`), a race of their own in the refit
    written_starts: list[np.ndarray] = field(default_factory=list)
    #: on the best variant of an effect (best_variants): its other variants, as refitted
    variant_cands: list = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.effect.name

    @property
    def variant(self) -> str:
        has_vehicles = (self.effect.per_vehicle or place_bound(self.effect)) and not (
            self.case is not None and self.case.one_vehicle)
        on = [f"on {self.vehicle}" if self.vehicle is not None else "on both"] if has_vehicles else []
        return ", ".join(on + [f"{k}={v:g}" for k, v in self.fixed.items()])


def candidate_effects(case: Case, exclude: set[str]) -> tuple[list, list[str]]:
    """Registered effects the model lacks, loadable and with what they need; and notes on the rest."""
    declared = {e.name for e in case.effects}
    out, notes = [], []
    for name in registry.names("effects"):
        if name in declared or name in exclude:
            continue
        try:
            effect = registry.load("effects", name)
        except (ImportError, InputError) as exc:
            # (registry.load says an import failure, a broken contract and a name two distributions
            # register as InputError: session 41's probe, one broken plugin ended every diagnosis, exit 2)
            notes.append(f"`{name}` is registered but does not load ({exc}); not tried")
            continue
        lacking = lacking_data(effect, case)
        if lacking:
            need = ", ".join(a for a in effect.requires if any(a in attrs for attrs in lacking.values()))
            tried = vehicle_choices(effect, case.vehicle_ids, lacking)
            if not tried:
                notes.append(f"`{name}` not tried: it needs {'every' if len(case.vehicles) > 1 else 'the'} "
                             f"vehicle's {need}, which the case does not give for {', '.join(sorted(lacking))}")
                continue
            notes.append(f"`{name}` tried on {', '.join(tried)} alone: it needs the vehicle's {need}, which the "
                         f"case does not give for {', '.join(sorted(lacking))}")
        if not [p for p in effect.params if p.name not in effect.fit_fixed]:
            notes.append(f"`{name}` not tried: it has no free parameter to fit")
            continue
        out.append(effect)
    return out, notes


def base_projector(problem: CaseProblem, jac: np.ndarray):
    """Orthonormal basis Q of what the base parameters can do to the residual (range-scaled SVD)."""
    b = problem.model.bounds()
    scaled = jac * (b[:, 1] - b[:, 0])[None, :]
    u, s, _ = np.linalg.svd(scaled, full_matrices=False)
    keep = s > RANK_RTOL * (s[0] if s.size else 1.0)
    return u[:, keep]


def score_candidates(current: ModelFit, cands: list[Candidate], threshold: float, scan: bool = True) -> np.ndarray:
    """Signatures, linearised chi2 drops and the sparse fit, for every candidate (in place).

    Returns the base Jacobian's orthonormal basis Q used for the projections.
    """
    jac_b = jacobian(current.problem, current.x)
    q = base_projector(current.problem, jac_b)
    b_base = current.problem.model.bounds()
    r0 = current.r
    chi2_0 = current.chi2
    columns, owners = [], []
    for c in cands:
        case_e, added = with_effect(current.case, c.effect, c.fixed, c.vehicle)
        c.case, c.added = case_e, added
        try:
            c.problem = CaseProblem(case_e, current.problem.model.tire.name, "wls")
        except InputError as exc:
            c.note = f"could not be set up: {exc}"
            continue
        b = c.problem.model.bounds()[current.k:]
        h = SIG_REL_STEP * (b[:, 1] - b[:, 0])
        declared = c.fit_starts or [{}]
        from workbench.loop.scan import scan_grid, scan_starts

        scanned, c.written_starts = scan_starts(current, c, scan_grid(current, c)) if scan else ([], [])
        c.fit_starts = declared + scanned
        starts = c.fit_starts
        k = len(added.free)
        rows = []
        thetas = []
        for s in starts:
            th = np.clip(effect_start(c.effect, added, s), b[:, 0], b[:, 1])
            thetas.append(th)
            hh = np.where(th + h <= b[:, 1], h, -h)
            rows.append(np.concatenate([current.x, th]))
            for j in range(k):
                t2 = th.copy()
                t2[j] += hh[j]
                rows.append(np.concatenate([current.x, t2]))
        R = c.problem.residuals(np.array(rows))
        best = None
        for i, (s, th) in enumerate(zip(starts, thetas)):
            rs = R[i * (k + 1)]
            hh = np.where(th + h <= b[:, 1], h, -h)
            je = ((R[i * (k + 1) + 1:(i + 1) * (k + 1)] - rs) / hh[:, None]).T
            # unusable: a simulation the objective refused (every residual of its row set to the
            # penalty), here or at a step. Not a test on the size: a start that sends a rolling car
            # 50 m off its path has real residuals above 1000 sigma (3 cm data), and treating them as
            # penalties dropped every start of a steering change under the Sakai models (issue 11)
            rows_k = R[i * (k + 1):(i + 1) * (k + 1)]
            if np.all(rows_k == PENALTY_RESIDUAL, axis=1).any() or not np.isfinite(je).all():
                continue
            d = rs - r0
            pd = d - q @ (q.T @ d)
            dd = float(d @ d)
            c.absorbed.append({"start": {n.split(".", 1)[1]: float(v) for n, v in zip(added.free, th)},
                               "signature_chi2": dd, "projected_chi2": float(pd @ pd),
                               "absorbed_fraction": 1.0 - float(pd @ pd) / dd if dd > 0 else None})
            if dd > 0:
                columns.append(pd / math.sqrt(float(pd @ pd)) if pd @ pd > 0 else pd)
                owners.append(c)
            # one Gauss-Newton step in base and effect parameters together, from this start
            a = np.hstack([jac_b, je])
            span = np.concatenate([b_base[:, 1] - b_base[:, 0], b[:, 1] - b[:, 0]])
            step, *_ = np.linalg.lstsq(a * span, -rs, rcond=None)
            step = step * span
            rl = rs + a @ step
            chi2_lin = float(rl @ rl)
            xb = np.clip(current.x + step[:current.k], b_base[:, 0], b_base[:, 1])
            te = np.clip(th + step[current.k:], b[:, 0], b[:, 1])
            label = ", ".join(f"{n.split('.', 1)[1]}={v:g}" for n, v in zip(added.free, th))
            c.starts.append({"chi2_lin": chi2_lin, "chi2_start": float(rs @ rs), "x_lin": np.concatenate([xb, te]),
                             "x_start": np.concatenate([current.x, th]), "label": label,
                             "scan": i >= len(declared)})
            if best is None or chi2_lin < best[0]:
                best = (chi2_lin, np.concatenate([xb, te]), label)
        if best is None:
            c.note = c.note or "every start gave an unusable simulation"
            continue
        c.score = chi2_0 - best[0]
        c.lin_start, c.start_label = best[1], best[2]
        # where the linearised steps really lead (one batch): the refit starts from the best points
        rl = c.problem.residuals(np.array([st["x_lin"] for st in c.starts]))
        for st, r in zip(c.starts, rl):
            st["chi2_at_lin"] = float(r @ r)
    _sparse_weights(r0 - q @ (q.T @ r0), columns, owners)
    return q


def _sparse_weights(res: np.ndarray, columns: list[np.ndarray], owners: list[Candidate]) -> None:
    """Non-negative L1 fit of -residual over the unit-norm projected signatures (cvxpy).

    lambda = sqrt(2 ln m) for m columns, the universal threshold at unit noise:
    a coefficient survives only where the signature explains more than noise would.
    """
    if not columns:
        return
    import cvxpy as cp

    s = np.column_stack(columns)
    m = s.shape[1]
    lam = math.sqrt(2.0 * math.log(max(m, 2)))
    c = cp.Variable(m, nonneg=True)
    prob = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(s @ c + res) + lam * cp.sum(c)))
    try:
        prob.solve()
    except Exception:  # noqa: BLE001 - a solver failure only loses the ranking aid
        return
    if c.value is None:
        return
    for w, owner in zip(np.asarray(c.value), owners):
        owner.l1_weight += float(max(w, 0.0))


def start_pool(starts: list[dict], n: int) -> list[np.ndarray]:
    """The best ``n`` distinct points among the starts and where one linearised step leads from
    each, ranked by their actual chi2."""
    pool = [(st["chi2_start"], st["x_start"]) for st in starts] + [(st["chi2_at_lin"], st["x_lin"]) for st in starts]
    pool.sort(key=lambda p: p[0])
    unique: list[np.ndarray] = []
    for _, x in pool:
        if len(unique) == n:
            break
        if not any(np.allclose(x, u, rtol=0, atol=1e-12) for u in unique):
            unique.append(x)
    return unique


def null_start(current: ModelFit, c: Candidate) -> np.ndarray | None:
    """The current fit with the effect switched off (``Effect.null``), where that really gives the
    current residual (a case whose cars still move 20 s after the impact would not): a start
    from which the refit cannot end worse than the model without the effect."""
    if not c.effect.null:
        return None
    b = c.problem.model.bounds()[current.k:]
    x = np.concatenate([current.x, np.clip(effect_start(c.effect, c.added, c.effect.null), b[:, 0], b[:, 1])])
    r = c.problem.residuals(x[None, :])[0]
    return x if np.allclose(r, current.r, rtol=1e-9, atol=1e-9) else None


def refit_candidate(current: ModelFit, c: Candidate, seed: int) -> None:
    """Least squares with the effect added; the best of two races (docs/diagnosis.md, step 4):

    - from the best :data:`REFIT_STARTS` points among its declared fit starts and where one
      linearised step leads from each (ranked by their actual chi2: a linearisation can
      mislead for a step-like effect, a raw start can be far off for a smooth one), and the
      point a variant race got to (``raced_x``);
    - from the global scan's best points (and their linearised steps) and the current fit with
      the effect switched off (:func:`null_start`);
    - from the scan's best points with the case's own parameters at their written values
      (:func:`workbench.loop.scan.scan_starts`).

    Separate races: the scan's points have the lowest chi2 at the start, and in one pool they
    displaced the declared starts whose basins held the truth (issue 11: a friction zone, a
    steering change). The null start makes the refit never worse than the model without it."""
    if c.problem is None or c.lin_start is None or not c.starts:
        return
    declared = start_pool([st for st in c.starts if not st["scan"]], REFIT_STARTS) + (
        [c.raced_x] if c.raced_x is not None else [])
    other = start_pool([st for st in c.starts if st["scan"]], SCAN_KEEP)
    null = null_start(current, c)
    if null is not None:
        other.append(null)
    best, nfev = None, 0
    for pool, keep in ((declared, RACE_KEEP), (other, 1), (c.written_starts, 1)):   # scan races: the best goes on
        if pool:
            x, r, n = least_squares(c.problem, pool, seed, keep=keep)
            nfev += n
            if best is None or float(r @ r) < float(best[1] @ best[1]):
                best = (x, r)
    c.fit = ModelFit(c.case, c.problem, best[0], best[1], nfev, current.added + [c.added])
    c.delta_bic = delta_bic(current, c.fit)
    c.flags = fit_flags(current, c)


def both_from_single(current: ModelFit, cands: list[Candidate], seed: int) -> None:
    """The "on both" variant of an effect refitted once more from the best one-vehicle variant's
    fit (the same parameters): where both cars cross a zone, the one-car fit finds the line and
    the two-car refit from its own starts can stop short of it (issue 11 test: a zone found on A
    with delta-BIC 2594, its "on both" variant stuck at 1336)."""
    groups: dict[tuple, list[Candidate]] = {}
    for c in cands:
        if c.fit is not None:
            groups.setdefault((c.name, tuple(sorted(c.fixed.items()))), []).append(c)
    for group in groups.values():
        both = [c for c in group if c.vehicle is None]
        single = [c for c in group if c.vehicle is not None]
        if not both or not single or len(group) < 2:
            continue
        b, s = both[0], min(single, key=lambda c: c.fit.chi2)
        if s.fit.chi2 >= b.fit.chi2:
            continue
        x, r, nfev = least_squares(b.problem, [s.fit.x], seed)
        if float(r @ r) < b.fit.chi2:
            b.fit = ModelFit(b.case, b.problem, x, r, b.fit.nfev + nfev, current.added + [b.added])
            b.delta_bic = delta_bic(current, b.fit)
            b.flags = fit_flags(current, b)


def restart_from_bases(current: ModelFit, c: Candidate, bases: list[np.ndarray], seed: int) -> None:
    """One more least-squares race for a candidate: its effect as fitted, the base parameters from
    the case's written values and from each other candidate's fit (``bases``); kept where better.

    The base fit of a model that lacks the effect has bent its base parameters to mimic it, and
    a refit from there can stay in that basin although the effect itself is found: in the
    steering-change test a refit from the bent base parameters ended at 1.26 s with chi2 153
    (at the noise), the truth's basin (1.0 s) has 125 and was reached only from the base
    parameters of the curb strike's fit; in the issue-11 friction-zone test car B's parameters
    stayed bent. Each candidate's fit has explored the base parameters its own way; the others'
    are starts the refit would not find from its own."""
    if c.fit is None:
        return
    x0 = [c.problem.model.x0[:current.k]] + list(bases)
    starts = [np.concatenate([xb, c.fit.x[current.k:]]) for xb in x0]
    x, r, nfev = least_squares(c.problem, starts, seed)
    if float(r @ r) < c.fit.chi2:
        c.fit = ModelFit(c.case, c.problem, x, r, c.fit.nfev + nfev, current.added + [c.added])
        c.delta_bic = delta_bic(current, c.fit)
        c.flags = fit_flags(current, c)


def race_variants(group: list[Candidate], seed: int, keep: int = VARIANT_REFITS) -> list[Candidate]:
    """The ``keep`` variants of one effect that are refitted: each gets a short least-squares run
    (:data:`~workbench.loop.refit.RACE_ITERATIONS` Jacobians' worth) from its two best starting
    points, and the best by where they got go on (from there, among their starts). The same
    race as between the starts of one refit: a variant's starting chi2 alone chose three
    locked-wheel variants out of twelve and left out the true one (on both cars, wheel 2)."""
    if len(group) <= keep:
        return list(group)
    for c in group:
        short = RACE_ITERATIONS * (c.problem.model.bounds().shape[0] + 2)
        x, r, _ = least_squares(c.problem, start_pool(c.starts, RACE_KEEP), seed, max_evals=short)
        c.raced_x, c.raced_chi2 = x, float(r @ r)
    return sorted(group, key=lambda c: c.raced_chi2)[:keep]


def start_chi2(c: Candidate) -> float:
    return min(min(st["chi2_start"], st["chi2_at_lin"]) for st in c.starts)


def best_variants(cands: list[Candidate]) -> list[Candidate]:
    """One candidate per effect: its best variant, the others listed on it."""
    by_effect: dict[str, list[Candidate]] = {}
    for c in cands:
        by_effect.setdefault(c.name, []).append(c)
    out = []
    for group in by_effect.values():
        group.sort(key=variant_key)
        best = group[0]
        best.variant_cands = group[1:]
        best.other_variants = [variant_entry(c) for c in group[1:]]
        out.append(best)
    return out


def variant_entry(c: Candidate) -> dict:
    """How a variant that does not stand for its effect is listed on the one that does."""
    return {"variant": c.variant, "vehicle": c.vehicle, "flags": c.flags, "note": c.note,
            "delta_bic": float(c.delta_bic) if math.isfinite(c.delta_bic) else None}


def variant_key(c: Candidate):
    """The order of one effect's variants: unflagged first, then those at the noise, then by chi2.
    Not by delta-BIC as between effects (:func:`rank_key`): variants of one effect have the same
    number of parameters, so their chi-squares on the same data compare directly, while each
    delta-BIC counts the residual with its own fit's effective sample size. Measured (spinning
    cars, both cars' steering changed at 1.0 s, own simulator): "on B" at chi2 268 out-ranked
    "on both" at 125 by delta-BIC."""
    at_noise = c.fit is not None and bool(noise_test(c.fit)["consistent"])
    return (bool(c.flags), not at_noise, c.fit.chi2 if c.fit is not None else math.inf,
            -(c.score if math.isfinite(c.score) else -math.inf))


def rank_key(c: Candidate):
    """Unflagged first, then those whose fit passes the noise test (each candidate's delta-BIC
    uses its own fit's weights, so two are not on one scale; one that brings the residual to the
    noise is the better model whatever its number), then by delta-BIC."""
    at_noise = c.fit is not None and bool(noise_test(c.fit)["consistent"])
    return (bool(c.flags), not at_noise, -(c.delta_bic if math.isfinite(c.delta_bic) else -math.inf),
            -(c.score if math.isfinite(c.score) else -math.inf))


def candidate_json(c: Candidate) -> dict:
    ok = c.fit is not None
    return {
        "effect": c.name,
        "score": float(c.score) if math.isfinite(c.score) else None,
        "params": effect_params(c.fit, c.added) if ok else {},
        "delta_bic": float(c.delta_bic) if math.isfinite(c.delta_bic) else None,
        "l1_weight": float(c.l1_weight),
        "chi2": c.fit.chi2 if ok else None,
        "consistent_with_noise": is_the_noise(c.fit) if ok else None,   # both tests (evidence.is_the_noise)
        "k": len(c.added.free) if c.added else None,
        "absorbed": c.absorbed,
        "variant": c.variant,
        "vehicle": c.vehicle,
        "other_variants": c.other_variants,
        "flags": c.flags,
        "scanned": c.scanned,
        "base_model_change": c.base_change,
        "note": c.note,
    }


