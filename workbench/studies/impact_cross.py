"""Crossing impact models in an experiment: data made with one impact model, estimated with another.

The experiment file (docs/experiments.md) names ``truth_impact_models`` (the
models that make the artificial data) and ``impact_models`` (the models that
estimate it); ``[impact_truth.<model>]`` gives a truth model's parameter values
(default: the case's own values for the case's model, the declared defaults for
another) and ``[impact_fit.<model>]`` how a model's parameters are estimated
(``name = [low, high]`` bounds, ``name = value`` held fixed; default: every
declared parameter over its declared bounds). :func:`truth_case` and
:func:`fit_case` turn a case into the run's two variants
(``impact_models.use``); :func:`outcome_columns` adds to a run's row what the
impact models are compared on: each vehicle's delta-V and impact speed, fitted
and true. :func:`cross_impact_table` and :func:`cross_impact_figure` tabulate
and draw them per (truth model, fit model) pair from runs.csv alone.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from workbench.cases.case import Case

KMH = 3.6
#: the columns a run adds per vehicle (km/h): fitted and true delta-V, fitted and true impact speed
OUTCOMES = ("delta_v_kmh", "true_delta_v_kmh", "speed_kmh", "true_speed_kmh")


def _spec(model_name: str, fit: dict) -> tuple[dict, dict]:
    """(bounds of the estimated parameters, values of the held ones) from an ``[impact_fit.<model>]`` table."""
    from workbench import registry

    model = registry.load("impact_models", model_name)
    bounds, held = {}, {}
    for p in model.params:   # (one that moves nothing, smac's crush share, is held unless the table says:
        # as --impact-model does, impact_models.use; session 33's review)
        v = fit.get(p.name, p.default if p.reported_only else list(p.bounds))
        if isinstance(v, (list, tuple)):
            bounds[p.name] = (float(v[0]), float(v[1]))
        else:
            held[p.name] = float(v)
    return bounds, held


def truth_case(case: Case, model: str, truth: dict, fit: dict) -> Case:
    """The case whose [truth] makes data with impact model ``model`` (parameters ``truth``, else defaults).

    The case's own model with no ``truth`` and no ``fit`` given is the case itself (bit for bit).
    """
    import impact_models
    from workbench import registry

    if not model or (model == case.impact.model and not truth and not fit):
        return case
    bounds, held = _spec(model, fit)
    own = {n: case.truth.get(n, v) for n, v in case.impact.params.items()} if model == case.impact.model else {}
    values = {**registry.load("impact_models", model).defaults, **own, **held, **truth}
    return impact_models.use(case, model, values=values, bounds=bounds, truth=values)


def fit_case(case: Case, model: str, fit: dict) -> Case:
    """The case estimated with impact model ``model``; its own model (unless ``fit`` is given) keeps the case."""
    import impact_models

    if not model or (model == case.impact.model and not fit):
        return case
    bounds, held = _spec(model, fit)
    return impact_models.use(case, model, values=held, bounds=bounds)


def _outcomes(case: Case, tire: str, x: np.ndarray, names: list[str]) -> dict[str, tuple[float, float]]:
    """Per vehicle: (delta-V, impact speed) in km/h of one candidate ``x`` over ``names``."""
    from workbench.physics.model import CaseModel

    model = CaseModel(case, tire, names)
    sim = model.simulate(np.atleast_2d(x))
    values = model.values(np.atleast_2d(x))
    out = {}
    for i, vid in enumerate(case.vehicle_ids):
        speed, course = values[f"{vid}.speed_kmh"][0], values[f"{vid}.course_deg"][0]
        pre = speed * np.array([math.cos(course), math.sin(course)])
        out[vid] = (float(np.hypot(*(sim.post_impact[0, i, 3:5] - pre))) * KMH, float(speed) * KMH)
    return out


def outcome_columns(fit, truth: Case | None, tire: str | None) -> dict[str, float]:
    """The row's OUTCOMES columns: from the fit, and from ``truth`` (the truth case at its [truth]) where given.

    Without a truth case (measured data) the true impact speed is the case's [measured] one and the true
    delta-V its observed one, where it has them (an observed delta-V is fitted where the objective uses it;
    a [measured] speed never is).
    """
    case = fit.problem.case
    observed = {d.vehicle: d.delta_v * KMH for d in case.observations.delta_v}
    row = {}
    for vid, (dv, speed) in _outcomes(case, fit.problem.model.tire.name, fit.result.x, fit.problem.names).items():
        row[f"delta_v_kmh.{vid}"], row[f"speed_kmh.{vid}"] = dv, speed
        row[f"true_delta_v_kmh.{vid}"] = observed.get(vid, math.nan)
        row[f"true_speed_kmh.{vid}"] = case.measured.get(f"{vid}.speed_kmh", math.nan)
    if truth is not None:
        names = list(truth.parameters)
        x = np.array([truth.truth[n] for n in names])
        for vid, (dv, speed) in _outcomes(truth, tire, x, names).items():
            row[f"true_delta_v_kmh.{vid}"], row[f"true_speed_kmh.{vid}"] = dv, speed
    return row


# --------------------------------------------------------------------------- the table and the figure

PAIR = ("truth_impact_model", "impact_model")


def cross_impact_table(runs: pd.DataFrame) -> pd.DataFrame | None:
    """Per case, truth impact model, fit impact model (and tyre models, estimator, budget): over the seeds,
    the success rate, the fraction of fits whose impact is physical, the median rest error (m), and per
    vehicle the median fitted and true delta-V and impact speed, the median fitted-minus-true error and the
    spread (largest minus smallest fitted value over the seeds), km/h."""
    from workbench.studies.tables import _groups, _sort, prepare_runs, present_keys

    df = prepare_runs(runs)
    if not set(PAIR) <= set(df.columns):
        return None
    for c in df.columns:
        if c.startswith(OUTCOMES):
            df[c] = pd.to_numeric(df[c], errors="coerce").astype(float)
    vehicles = [c.split(".", 1)[1] for c in df.columns if c.startswith("delta_v_kmh.")]
    keys = present_keys(df, ("case", "truth_tire_model", "tire_model", "estimator", "objective", "max_evals")
                        + PAIR)
    rows = []
    for kv, g in _groups(df, keys):
        row = {**kv, "n_runs": len(g), "success_rate": float(g["success"].mean()),
               "physical_rate": float(g["impact_physical"].mean()),
               "median_rest_distance_error_m": float(g["rest_distance_error_m"].median())}
        for v in vehicles:
            for q in ("delta_v_kmh", "speed_kmh"):
                fitted, true = g[f"{q}.{v}"], g[f"true_{q}.{v}"]
                row[f"median_{q}.{v}"] = float(fitted.median())
                row[f"true_{q}.{v}"] = float(true.median())
                row[f"median_{q}_error.{v}"] = float((fitted - true).median())
                row[f"spread_{q}.{v}"] = float(fitted.max() - fitted.min())  # over the seeds: how well pinned
        rows.append(row)
    order = {c: _model_order(df[c]) for c in PAIR}
    return _sort(pd.DataFrame(rows), keys, order)


def _model_order(values) -> list[str]:
    from impact_models import ORDER

    vals = {str(v) for v in values}
    return [m for m in ORDER if m in vals] + sorted(vals - set(ORDER))


def cross_impact_figure(runs: pd.DataFrame, title: str):
    """Per case: median delta-V error and rest error per (truth, fit) impact-model pair, as heatmaps."""
    from matplotlib.figure import Figure

    from workbench.studies.figures import _problem_label, _varying
    from workbench.studies.tables import present_keys, sorted_groups

    table = cross_impact_table(runs)
    if table is None or table.empty or table["truth_impact_model"].eq("").all():
        return None
    quantities = [("median_rest_distance_error_m", "median rest error (m)")]
    vehicles = [c.split(".", 1)[1] for c in table.columns if c.startswith("median_delta_v_kmh_error.")]
    # delta-V of the first vehicle (the other's follows from momentum); every impact speed that was estimated
    quantities.append((f"median_delta_v_kmh_error.{vehicles[0]}", f"delta-V error of {vehicles[0]} (km/h)"))
    quantities += [(f"median_speed_kmh_error.{v}", f"impact speed error of {v} (km/h)") for v in vehicles
                   if table[f"spread_speed_kmh.{v}"].abs().max() > 0]
    # one row of panels per case and per value of every other key that varies (tyre models, estimator,
    # objective, budget): a pair's cell holds one table row (session 41's probe: with two estimators each
    # cell showed the last row's, the other estimator's drawn over, and nothing said which)
    keys = present_keys(table, ("case", "truth_tire_model", "tire_model", "estimator", "objective", "max_evals"))
    varying = [k for k in _varying(table, keys) if k != "case"]
    panels = sorted_groups(table, keys)
    fig = Figure(figsize=(4.2 * len(quantities), 3.6 * len(panels)), layout="constrained")
    axes = fig.subplots(len(panels), len(quantities), squeeze=False)
    for r, (kv, t) in enumerate(panels):
        case = kv["case"] + (f"\n{_problem_label(kv, varying)}" if varying else "")
        truths, fits = _model_order(t["truth_impact_model"]), _model_order(t["impact_model"])
        for c, (col, label) in enumerate(quantities):
            grid = np.full((len(truths), len(fits)), np.nan)
            for _, row in t.iterrows():
                grid[truths.index(row["truth_impact_model"]), fits.index(row["impact_model"])] = row[col]
            ax = axes[r, c]
            signed = "error." in col
            lim = np.nanmax(np.abs(grid)) if np.isfinite(grid).any() else 1.0
            im = ax.imshow(grid, cmap="RdBu_r" if signed else "viridis", vmin=-lim if signed else 0.0,
                           vmax=lim or 1.0, aspect="auto")
            for (i, j), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.2g}", ha="center", va="center", fontsize=8,
                            color="k" if signed or v > 0.5 * lim else "w")
            ax.set_xticks(range(len(fits)), fits)
            ax.set_yticks(range(len(truths)), truths)
            ax.set_xlabel("estimating impact model")
            ax.set_ylabel("impact model that made the data")
            ax.set_title(f"{case}\n{label}", fontsize=9)
            fig.colorbar(im, ax=ax, label=label)
    fig.suptitle(f"{title}\nmedians over seeds per (data, estimating) impact-model pair; errors are fitted minus "
                 "true", fontsize=10)
    return fig


# --------------------------------------------------------------------------- the experiment file's keys

def check_keys(d: dict, file: str, cases: dict[str, Case]) -> list:
    """Problems with an experiment's impact-model keys (``d``: the walked file; ``cases``: loaded, by index key)."""
    from workbench import registry
    from workbench.cases.schema import near
    from workbench.errors import Problem, have_none

    problems = []
    known = registry.names("impact_models")
    used = []
    for key in ("truth_impact_models", "impact_models"):
        for name in d[key] or []:
            if name not in known:
                problems.append(Problem(file, key, f"unknown impact model {name!r}" + registry.suggest(name, known)))
            else:
                used.append(name)
    # a one-vehicle case has no impact (session 30's probe: impact_models on one gave an
    # AttributeError, exit 1, and a lock file left in a new folder)
    lone = [f"cases[{key}] ({c.name})" for key, c in cases.items() if c.impact is None]
    for key in ("truth_impact_models", "impact_models", "impact_truth", "impact_fit"):
        if d[key] and lone:
            problems.append(Problem(file, key, f"{', '.join(lone)} is a one-vehicle case and has no impact; "
                                    "cross impact models in an experiment of two-car cases only"))
    if d["truth_impact_models"] and not d["truth_tire_models"]:
        problems.append(Problem(file, "truth_impact_models", "data made with an impact model are artificial: "
                                "give truth_tire_models too (the case's [truth] is simulated with both)"))
    for table, allowed in (("impact_truth", d["truth_impact_models"] or []), ("impact_fit", used)):
        for name, values in (d[table] or {}).items():
            where = f"{table}.{name}"
            if name not in allowed:
                problems.append(Problem(file, where, "a table for an impact model the experiment does not "
                                        + ("make data with" if table == "impact_truth" else "use")
                                        + near(name, allowed, "impact models in " + ("truth_impact_models"
                                                                     if table == "impact_truth" else "impact_models"))))
                continue
            if not isinstance(values, dict):
                problems.append(Problem(file, where, "must be a table of parameter = value"))
                continue
            specs = {p.name: p for p in registry.load("impact_models", name).params}
            for k, v in values.items():
                if k not in specs:
                    problems.append(Problem(file, f"{where}.{k}", f"not a parameter of impact model {name!r}"
                                            + registry.suggest(k, list(specs))))
                    continue
                pair = table == "impact_fit" and isinstance(v, list)
                items = v if pair else [v]
                msg = next((m for x in items if (m := specs[k].check(x))), None)
                if pair and not msg and not (len(v) == 2 and v[0] < v[1]):
                    msg = f"bounds must be [low, high] with low < high, not {v!r}"
                if msg:
                    problems.append(Problem(file, f"{where}.{k}", msg))
    for i, case in cases.items():
        for name in used:
            model = registry.load("impact_models", name)
            lacking = [v.id for v in case.vehicles for attr in model.requires if getattr(v, attr) is None]
            if lacking:
                problems.append(Problem(file, f"cases[{i}]", f"impact model {name!r} needs every vehicle's "
                                        f"[vehicles.{model.requires[0]}] table; in {case.path.name} "
                                        f"{have_none(lacking)}"))
    return problems


def unpaired(d: dict, file: str, walker=None) -> list:
    """Models an experiment lists that ``cross = "same"`` pairs with nothing: a truth tyre (impact)
    model not among the estimating ones, or an estimating one not among the truth models, gives no run.
    Why: truth gim estimated with sakai alone made 0 runs and exit 0, a folder written (session 31's
    probe); a partial overlap dropped the unpaired models without a word. ``walker``: keys it refused
    hold placeholders and are not judged again."""
    from workbench import registry
    from workbench.errors import Problem

    if d.get("cross") != "same" or (walker is not None and not walker.clean("cross")):
        return []
    problems = []
    for truth_key, fit_key, what in (("truth_tire_models", "tire_models", "tyre"),
                                     ("truth_impact_models", "impact_models", "impact")):
        known = registry.names(f"{'tire' if what == 'tyre' else 'impact'}_models")   # unknown ones: said elsewhere
        truth, fit = [n for n in d.get(truth_key) or [] if n in known], [n for n in d.get(fit_key) or [] if n in known]
        if not truth or not fit or (walker is not None and not (walker.clean(truth_key) and walker.clean(fit_key))):
            continue   # no truth models: the cases' own data; no estimating impact models: the case's own
        for key, names, other, others in ((truth_key, truth, fit_key, fit), (fit_key, fit, truth_key, truth)):
            lone = [n for n in dict.fromkeys(names) if n not in others]
            if lone:
                problems.append(Problem(file, key, f"{', '.join(map(repr, lone))} not in {other}: with cross = "
                                        f"\"same\" each {what} model is paired with itself only, so "
                                        f"{'it gives' if len(lone) == 1 else 'they give'} no run; add "
                                        f"{'it' if len(lone) == 1 else 'them'} to {other} or set cross = \"full\""))
    return problems
