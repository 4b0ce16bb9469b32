"""Tables of an experiment, made from its ``runs.csv`` alone (docs/interface.md, "workbench run").

One row of ``runs.csv`` is one finished run (case x truth tyre model x estimating
tyre model x estimator x seed x budget). Everything here is a function of those
rows: compute, write the rows, then tabulate and plot from the rows.

Tables (:func:`make_tables`, tidy, units in the column names or in a ``unit`` column):

``parameter_error``
    the seed's Fig. 4 analogue: estimated minus assumed parameters over seeds.
``rest_error``
    Figs. 5-6 (artificial data) and 8-9 (observed data): rest-position distance
    and yaw errors per vehicle and over the vehicles.
``cross_tire``
    truth tyre model x estimating tyre model, median rest distance error: the
    full cross, of which the seed shows only the estimating models.
``cross_impact``
    truth impact model x estimating impact model: rest error, delta-V and
    impact speed, fitted against true (:mod:`workbench.studies.impact_cross`).
``estimates``
    the seed's Table 1 analogue: the best run's estimate and the median over seeds.
``estimator_summary``
    the estimator benchmark: best and median objective, cost, success, and the
    evaluations to reach absolute objective targets (COCO's runtimes to targets).
``identifiability``
    the spread of equally good estimates across seeds and estimators, and the
    singular values, rank and condition number of the observation Jacobian
    (docs/physics.md, "Identifiability").

Every table is grouped by the keys of :data:`GROUP_KEYS` that runs.csv has:
``objective`` and ``max_evals`` are keys too, because runs with another objective
or another budget are not replicates of one another; only seeds are. The
identifiability table pools estimators and budgets (equally good solutions are
equally good whichever search found them). ``truth_tire_model`` is empty for
observed (not artificial) data.

Runtimes (Hansen et al., "COCO: a platform for comparing continuous optimizers in
a black-box setting", Optim. Methods Softw. 36, 2021, and the COCO performance
assessment, arXiv:1605.03560): the runtime of a run to a target is the number of
objective evaluations when the best objective value so far first reaches
``fun <= target``; undefined (NaN) if the run never did. The runtime ECDF is, at
each evaluation count, the fraction of all (run, target) pairs whose runtime is
at most that count, pooled over the problems an estimator ran, leaving out a problem
on which no run of any estimator reached the loosest target (there the targets say
nothing of the estimators: a wls optimum above them); pairs never reached keep it below 1. With evaluations measured in simplex gradients
(evaluations / (n + 1), n parameters) the same curve is Moré and Wild's data
profile (SIAM J. Optim. 20:172-191, 2009), with absolute targets in place of their
relative decrease test. The runs' ``history`` ("nfev:fun;...", improvements only)
gives the first hit; the run's final ``(nfev, fun)`` is added to it, and a run
without a history has only that point, so its runtime is an upper bound.

Quartiles are numpy's default (linear interpolation between order statistics).
Statistics are over the runs where the value is not NaN.

The figures are drawn by :mod:`workbench.studies.figures` and both are written by
:mod:`workbench.studies.report`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
import pandas as pd

from workbench.studies import impact_cross


#: absolute targets on the objective for runtimes (the paper objective, seed eq. 30, is 0 at an exact
#: fit; so is a wls chi-square of noise-free data): a problem whose optimum lies above them (a wls
#: chi-square of noisy data stays near its number of residuals) shows 0 reached in estimator_summary;
#: the ECDF leaves out a problem no run reached and says so
DEFAULT_TARGETS = (1e-2, 1e-4, 1e-6)
#: "equally good" runs for the identifiability table: fun <= factor * min fun + atol
GOOD_FACTOR = 10.0
GOOD_ATOL = 1e-12

#: the seed's order of tyre models (Table 1 rows); others follow alphabetically
TIRE_ORDER = ("gim", "modified_sakai", "sakai")
TIRE_LABELS = {"gim": "Gim", "modified_sakai": "modified Sakai", "sakai": "Sakai"}
TIRE_COLUMNS = ("truth_tire_model", "tire_model")
STRING_KEYS = ("case", "truth_tire_model", "tire_model", "truth_impact_model", "impact_model", "estimator", "objective")
#: the keys a group of replicate runs (seeds) shares, in table column order (impact models where crossed)
GROUP_KEYS = ("case", "truth_tire_model", "tire_model", "truth_impact_model", "impact_model", "estimator", "objective",
              "max_evals")
#: the seed's parameters in Table 1 order: impact first, then per vehicle
IMPACT_PARAMS = ("e_n", "e_t")
VEHICLE_PARAMS = ("friction", "steer_deg", "slip_front", "slip_rear")
DIMENSIONLESS = "dimensionless"

_NUMERIC = ("seed", "max_evals", "fun", "nfev", "wall_time_s", "energy_loss_J", "impulse_ratio",
            "jac_rank", "jac_cond")
_NUMERIC_PREFIXES = ("x.", "error.", "rest_distance_error_m", "rest_yaw_error_deg", "jac_sv.")
_BOOLEAN = ("success", "usable", "impact_physical")
_INTEGER_KEYS = ("seed", "max_evals")
_TRUE = {"true", "1", "1.0", "yes"}
_FALSE = {"false", "0", "0.0", "no"}


# ---------------------------------------------------------------- preparing the rows

def prepare_runs(runs: pd.DataFrame) -> pd.DataFrame:
    """A copy of ``runs`` with NaN-safe types.

    String keys: NaN becomes "" (observed data has no truth tyre model); numbers
    are coerced (an unreadable cell becomes NaN); ``success`` and
    ``impact_physical`` become 1.0 / 0.0 / NaN so their means are rates.
    """
    df = runs.copy()
    for c in STRING_KEYS:
        if c in df:
            # (read as written, report.read_keyed_csv: a case may be called "nan")
            df[c] = df[c].astype(object).where(df[c].notna(), "").astype(str)
    for c in df.columns:
        if (c in _NUMERIC or c.startswith(_NUMERIC_PREFIXES)) and c not in _INTEGER_KEYS:
            df[c] = pd.to_numeric(df[c], errors="coerce").astype(float)
    for c in _INTEGER_KEYS:
        if c in df:
            # exactly, never through a float: seed 9007199254740993 became ...992 in estimates.csv, and
            # 2**63 - 1 a cast error after the runs (session 32's probe)
            df[c] = _exact_integers(df[c])
    for c in _BOOLEAN:
        if c in df:
            df[c] = df[c].map(_boolean).astype(float)
    return df


def _exact_integers(s: pd.Series) -> pd.Series:
    """A column of whole numbers as nullable Int64, each exactly as written where the column reads as
    integers (runs.csv's seeds do); with a NaN among them through floats; else floats, as the other
    numbers (an unreadable cell: NaN)."""
    num = pd.to_numeric(s, errors="coerce")
    if pd.api.types.is_integer_dtype(num):
        return num.astype("Int64")
    return num.astype("Int64") if _integral(num) else num.astype(float)


def _integral(s: pd.Series) -> bool:
    v = s.dropna().to_numpy(float)
    return bool(np.all(np.isfinite(v) & (v == np.round(v))))


def _boolean(v) -> float:
    if isinstance(v, (bool, np.bool_)):
        return float(v)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return math.nan
    s = str(v).strip().lower()
    return 1.0 if s in _TRUE else 0.0 if s in _FALSE else math.nan


def tire_order(values: Iterable[str]) -> list[str]:
    """Tyre models in the seed's order (gim, modified_sakai, sakai), then the rest alphabetically; "" last."""
    vals = {str(v) for v in values}
    known = [t for t in TIRE_ORDER if t in vals]
    rest = sorted(v for v in vals if v not in TIRE_ORDER and v != "")
    return known + rest + ([""] if "" in vals else [])


def tire_label(name: str) -> str:
    return TIRE_LABELS.get(name, name) if name else "observed"


def present_keys(df: pd.DataFrame, wanted: Sequence[str] = GROUP_KEYS) -> list[str]:
    return [k for k in wanted if k in df.columns]


def _sort(frame: pd.DataFrame, by: Sequence[str], orders: dict[str, list] | None = None) -> pd.DataFrame:
    """Sort by ``by``: tyre models in :func:`tire_order`, columns in ``orders`` by that list, others naturally."""
    orders = dict(orders or {})
    for c in TIRE_COLUMNS:
        if c in frame and c not in orders:
            orders[c] = tire_order(frame[c])
    by = [c for c in by if c in frame.columns]
    if frame.empty or not by:
        return frame.reset_index(drop=True)

    def key(s: pd.Series):
        if s.name in orders:
            rank = {v: i for i, v in enumerate(orders[s.name])}
            return s.map(lambda v: rank.get(v, len(rank)))
        return s

    return frame.sort_values(list(by), key=key, kind="stable", na_position="last").reset_index(drop=True)


def _groups(df: pd.DataFrame, keys: Sequence[str]):
    """(dict of key values, sub-frame) for each group, NaN keys kept."""
    if not keys:
        yield {}, df
        return
    for vals, g in df.groupby(list(keys), dropna=False, sort=False):
        yield dict(zip(keys, vals)), g


def sorted_groups(df: pd.DataFrame, keys: Sequence[str]) -> list[tuple[dict, pd.DataFrame]]:
    """:func:`_groups` in the order of :func:`_sort` of their keys."""
    groups = list(_groups(df, keys))
    if len(groups) < 2:
        return groups
    order = _sort(pd.DataFrame([kv for kv, _ in groups]).reset_index(), keys)["index"].tolist()
    return [groups[i] for i in order]


def has_values(df: pd.DataFrame, col: str) -> bool:
    return col in df.columns and df[col].notna().any()


# ---------------------------------------------------------------- parameters

def vehicle_order(names: Iterable[str]) -> list[str]:
    """Vehicle ids in order of first appearance in ``names`` (``<ID>.<param>`` or ``<quantity>.<ID>``)."""
    out: list[str] = []
    for n in names:
        if n not in out:
            out.append(n)
    return out


def order_params(names: Sequence[str]) -> list[str]:
    """e_n, e_t, then per vehicle friction, steer_deg, slip_front, slip_rear, then the rest as given."""
    names = list(dict.fromkeys(names))
    vehicles = vehicle_order(n.rsplit(".", 1)[0] for n in names
                             if "." in n and n.rsplit(".", 1)[1] in VEHICLE_PARAMS)
    head = [p for p in IMPACT_PARAMS if p in names]
    head += [f"{v}.{s}" for v in vehicles for s in VEHICLE_PARAMS if f"{v}.{s}" in names]
    return head + [n for n in names if n not in head]


def param_unit(name: str) -> str:
    """The unit a parameter's name says (docs/case-format.md "Parameter names"; addressing.py)."""
    suffix = name.rsplit(".", 1)[-1]
    if suffix.endswith("_deg_s"):
        return "deg/s"
    if suffix.endswith("_deg"):
        return "deg"
    if suffix.endswith("_kmh"):
        return "km/h"
    if suffix.endswith("_mph"):
        return "mph"
    if name in ("impact.x", "impact.y") or suffix.endswith("_m"):
        return "m"
    if name == "trajectory.time_offset" or suffix.endswith("_s"):
        return "s"
    if suffix in IMPACT_PARAMS or suffix in ("friction", "slip_front", "slip_rear"):
        return DIMENSIONLESS
    return "unit not stated"


def prefixed_names(df: pd.DataFrame, prefix: str) -> list[str]:
    """Names after ``prefix`` of the columns that have at least one value."""
    return [c[len(prefix):] for c in df.columns if c.startswith(prefix) and df[c].notna().any()]


def _vehicles(df: pd.DataFrame) -> list[str]:
    return vehicle_order(prefixed_names(df, "rest_distance_error_m.") + prefixed_names(df, "rest_yaw_error_deg."))


def _sv_columns(df: pd.DataFrame) -> list[str]:
    cols = [c for c in df.columns if c.startswith("jac_sv.") and df[c].notna().any()]
    return sorted(cols, key=lambda c: int(c.split(".", 1)[1]) if c.split(".", 1)[1].isdigit() else 10**9)


def quartiles(v: np.ndarray) -> tuple[float, float, float]:
    if not len(v):
        return math.nan, math.nan, math.nan
    q25, q50, q75 = np.percentile(v, [25, 50, 75])
    return float(q25), float(q50), float(q75)


def column_values(g: pd.DataFrame, col: str) -> np.ndarray:
    return g[col].dropna().to_numpy(float) if col in g else np.empty(0)


def _median(g: pd.DataFrame, col: str) -> float:
    v = column_values(g, col)
    return float(np.median(v)) if len(v) else math.nan


# ---------------------------------------------------------------- runtimes to targets

def parse_history(text) -> tuple[np.ndarray, np.ndarray]:
    """``"nfev:fun;nfev:fun;..."`` -> (nfev (K,), fun (K,)), sorted by nfev; unreadable entries dropped."""
    if text is None or (isinstance(text, float) and math.isnan(text)):
        return np.empty(0), np.empty(0)
    pairs = []
    for item in str(text).split(";"):
        a, sep, b = item.partition(":")
        if not sep:
            continue
        try:
            n, f = float(a), float(b)
        except ValueError:
            continue
        if math.isfinite(n) and not math.isnan(f):
            pairs.append((n, f))
    if not pairs:
        return np.empty(0), np.empty(0)
    arr = np.array(sorted(pairs, key=lambda p: p[0]))
    return arr[:, 0], arr[:, 1]


def run_trace(row: pd.Series) -> tuple[np.ndarray, np.ndarray, bool]:
    """(nfev, best fun so far) of a run: its history plus its final (nfev, fun); and whether it had a history."""
    n, f = parse_history(row.get("history"))
    had = len(n) > 0
    nfev, fun = row.get("nfev", math.nan), row.get("fun", math.nan)
    if pd.notna(nfev) and pd.notna(fun):
        n, f = np.append(n, float(nfev)), np.append(f, float(fun))
        order = np.argsort(n, kind="stable")
        n, f = n[order], f[order]
    return n, np.minimum.accumulate(f) if len(f) else f, had


def evals_to_target(nfev: np.ndarray, best: np.ndarray, target: float) -> float:
    """First evaluation count at which the best value so far is <= target; NaN if never."""
    hit = np.flatnonzero(best <= target)
    return float(nfev[hit[0]]) if len(hit) else math.nan


def _target_name(t: float) -> str:
    return f"{t:.0e}"


# ---------------------------------------------------------------- tables

def parameter_error_table(runs: pd.DataFrame) -> pd.DataFrame | None:
    """Per group and parameter: median, mean |.|, quartiles and IQR of estimate - truth over seeds."""
    df = prepare_runs(runs)
    params = order_params(prefixed_names(df, "error."))
    if not params:
        return None
    keys = present_keys(df)
    rows = []
    for kv, g in _groups(df, keys):
        for p in params:
            v = column_values(g, f"error.{p}")
            if not len(v):
                continue
            q25, q50, q75 = quartiles(v)
            rows.append({**kv, "parameter": p, "unit": param_unit(p), "n_runs": len(v),
                         "median_error": q50, "mean_abs_error": float(np.mean(np.abs(v))),
                         "q25_error": q25, "q75_error": q75, "iqr_error": q75 - q25})
    if not rows:
        return None
    return _sort(pd.DataFrame(rows), keys + ["parameter"], {"parameter": params})


def rest_error_table(runs: pd.DataFrame) -> pd.DataFrame | None:
    """Per group and vehicle ("all" = the run's mean over the vehicles): distance and yaw error statistics."""
    df = prepare_runs(runs)
    vehicles = _vehicles(df)
    overall = has_values(df, "rest_distance_error_m") or has_values(df, "rest_yaw_error_deg")
    if not vehicles and not overall:
        return None
    keys = present_keys(df)
    rows = []
    for kv, g in _groups(df, keys):
        targets = [(v, f"rest_distance_error_m.{v}", f"rest_yaw_error_deg.{v}") for v in vehicles]
        if overall:
            targets.append(("all", "rest_distance_error_m", "rest_yaw_error_deg"))
        for vehicle, dcol, ycol in targets:
            d, y = column_values(g, dcol), column_values(g, ycol)
            if not len(d) and not len(y):
                continue
            rows.append({**kv, "vehicle": vehicle, "n_runs": max(len(d), len(y)),
                         "median_distance_error_m": float(np.median(d)) if len(d) else math.nan,
                         "max_distance_error_m": float(np.max(d)) if len(d) else math.nan,
                         "median_abs_yaw_error_deg": float(np.median(np.abs(y))) if len(y) else math.nan,
                         "max_abs_yaw_error_deg": float(np.max(np.abs(y))) if len(y) else math.nan,
                         # signed only per vehicle: the overall column is already a mean of |yaw error|
                         "median_yaw_error_deg": float(np.median(y)) if len(y) and vehicle != "all" else math.nan})
    if not rows:
        return None
    return _sort(pd.DataFrame(rows), keys + ["vehicle"], {"vehicle": vehicles + ["all"]})


def cross_tire_table(runs: pd.DataFrame) -> pd.DataFrame | None:
    """Truth tyre model (rows) x estimating tyre model (columns ``median_rest_distance_error_m.<tyre>``).

    One matrix per case, objective, budget and estimator; only artificial data
    (a truth tyre model) and only when there is more than one truth tyre model. ``n_runs`` counts
    the row's runs, ``n_runs.<tyre>`` each cell's (its median's: session 39's probe read the row's
    6 as each median's count, which was 3).
    """
    df = prepare_runs(runs)
    if not {"truth_tire_model", "tire_model"} <= set(df.columns) or not has_values(df, "rest_distance_error_m"):
        return None
    df = df[df["truth_tire_model"] != ""]
    if df["truth_tire_model"].nunique() < 2:
        return None
    keys = present_keys(df, ("case", "truth_impact_model", "impact_model", "objective", "max_evals", "estimator",
                                 "truth_tire_model"))
    tires = tire_order(df["tire_model"])
    rows = []
    for kv, g in _groups(df, keys):
        row = {**kv, "n_runs": int(g["rest_distance_error_m"].notna().sum())}
        for t in tires:
            cell = g[g["tire_model"] == t]
            row[f"median_rest_distance_error_m.{t}"] = _median(cell, "rest_distance_error_m")
            row[f"n_runs.{t}"] = int(cell["rest_distance_error_m"].notna().sum())
        rows.append(row)
    return _sort(pd.DataFrame(rows), keys)


def estimates_table(runs: pd.DataFrame) -> pd.DataFrame | None:
    """The seed's Table 1 analogue: per group, the best run's estimate (lowest fun) and the median over seeds.

    Two rows per group, ``statistic`` = "best" (with that run's seed and fun; ties
    go to the lowest seed) and "median" (the median of fun and of each parameter, separately: no
    run's estimate, and where the seeds scatter the vector need not fit the data). Parameters are columns in
    Table 1 order (e_n, e_t, then per vehicle friction, steer_deg, slip_front,
    slip_rear), named as in the case with their unit in the name (``A.steer_deg``).
    """
    df = prepare_runs(runs)
    params = order_params(prefixed_names(df, "x."))
    if not params:
        return None
    keys = present_keys(df, GROUP_KEYS)
    rows = []
    for kv, g in _groups(df, keys):
        med = {"statistic": "median", "n_runs": len(g), "seed": pd.NA, "fun": _median(g, "fun")}
        med.update({p: _median(g, f"x.{p}") for p in params})
        best = {"statistic": "best", "n_runs": len(g), "seed": pd.NA, "fun": math.nan}
        best.update({p: math.nan for p in params})
        if "fun" in g and g["fun"].notna().any():
            by = [c for c in ("fun", "seed") if c in g]
            r = g[g["fun"].notna()].sort_values(by, kind="stable").iloc[0]
            best.update({"seed": r.get("seed", math.nan), "fun": r["fun"]})
            best.update({p: r[f"x.{p}"] for p in params})
        rows += [{**kv, **best}, {**kv, **med}]
    table = pd.DataFrame(rows)
    seeds = table["seed"].tolist()   # Python ints and NA (a float column would round 2**53 + 1)
    if all(pd.isna(v) or isinstance(v, (int, np.integer)) or float(v).is_integer() for v in seeds):
        table["seed"] = pd.array([pd.NA if pd.isna(v) else int(v) for v in seeds], dtype="Int64")
    return _sort(table, keys + ["statistic"], {"statistic": ["best", "median"]})


def estimator_summary_table(runs: pd.DataFrame, targets: Sequence[float] = DEFAULT_TARGETS) -> pd.DataFrame | None:
    """Per group: objective reached, cost, success and evaluations to each target.

    ``median_nfev_to_fun_le_<t>``: median over the runs that reached ``fun <= t``
    of their first evaluation count there (NaN when none did): conditional on success, so
    an estimator that reaches a target in 2 runs of 5, quickly, can show fewer than one that
    reaches it in every run; read it with the fraction, or use the aRT;
    ``fraction_reached_fun_le_<t>``: the fraction of the runs that reached it;
    ``art_nfev_to_fun_le_<t>``: COCO's average runtime (aRT; Hansen et al., the COCO
    performance assessment, arXiv:1605.03560): the evaluations of every run until it reached the target or ended (a run that
    never reached it is charged all its evaluations), summed, divided by the number of runs that
    reached it; NaN when none did (COCO: infinite). Complex_rf at 2 of 5 runs showed a median of
    567 against Box's 540 at 5 of 5; their aRTs are 1767 and 541.
    """
    df = prepare_runs(runs)
    if not has_values(df, "fun"):
        return None
    keys = present_keys(df)
    rows = []
    for kv, g in _groups(df, keys):
        row = {**kv, "n_runs": len(g), "best_fun": float(g["fun"].min()) if g["fun"].notna().any() else math.nan,
               "median_fun": _median(g, "fun"), "median_nfev": _median(g, "nfev"),
               "median_wall_time_s": _median(g, "wall_time_s"),
               "success_rate": float(g["success"].mean()) if has_values(g, "success") else math.nan,
               "median_rest_distance_error_m": _median(g, "rest_distance_error_m"),
               "median_rest_yaw_error_deg": _median(g, "rest_yaw_error_deg")}
        if has_values(g, "impact_physical"):
            row["physical_impact_rate"] = float(g["impact_physical"].mean())
        if has_values(g, "usable"):   # no estimate at all: the best candidate penalised (its fun is the penalty)
            row["n_unusable"] = int((g["usable"] == 0.0).sum())
        traces = [run_trace(r) for _, r in g.iterrows()]
        row["n_runs_with_history"] = sum(t[2] for t in traces)
        # a run with no evaluation on record (an estimator's fault ended it: no fun, nfev, history) is an
        # unsuccessful run, as in benchmarking (and in the ECDF figure), charged its whole budget: what it
        # spent is unknown, and it gave nothing for it (session 35's probe: leaving it out of both made an
        # estimator that crashed on one seed of three score 0.5 reached against 0.33 for the same one intact)
        # (max_evals is a group key: one budget per group; an empty cell, a budget unknown, is NaN)
        cap = float(kv["max_evals"]) if "max_evals" in kv and pd.notna(kv["max_evals"]) else math.nan
        spent = np.array([float(n[-1]) if len(n) else cap for n, _, _ in traces])
        for t in targets:
            hits = np.array([evals_to_target(n, b, t) for n, b, _ in traces])
            reached = hits[~np.isnan(hits)]
            row[f"median_nfev_to_fun_le_{_target_name(t)}"] = float(np.median(reached)) if len(reached) else math.nan
            row[f"fraction_reached_fun_le_{_target_name(t)}"] = len(reached) / len(hits) if len(hits) else math.nan
            # a run charged a budget not on record leaves the aRT unknown (NaN), not summed without it
            charged = np.where(np.isnan(hits), spent, hits)
            row[f"art_nfev_to_fun_le_{_target_name(t)}"] = (
                float(charged.sum()) / len(reached) if len(reached) and not np.isnan(charged).any() else math.nan)
        rows.append(row)
    return _sort(pd.DataFrame(rows), keys)


def equally_good(g: pd.DataFrame, factor: float = GOOD_FACTOR, atol: float = GOOD_ATOL) -> pd.DataFrame:
    """The runs of ``g`` with fun <= factor * min fun + atol."""
    if "fun" not in g or not g["fun"].notna().any():
        return g.iloc[0:0]
    threshold = factor * float(g["fun"].min()) + atol
    return g[g["fun"] <= threshold]


def identifiability_table(runs: pd.DataFrame, factor: float = GOOD_FACTOR,
                          atol: float = GOOD_ATOL) -> pd.DataFrame | None:
    """Per case, truth and estimating tyre model and objective, pooling seeds, estimators and budgets.

    ``n_equally_good`` runs have fun <= ``factor`` x ``min_fun`` + ``atol`` (the
    threshold is ``fun_threshold``), ``n_distinct_equally_good`` of them with parameter
    vectors of their own (a deterministic estimator's seeds repeat one run: counted
    once, session 39's probe read 3 "equally good solutions" with no spread that were
    one run three times); ``std.<P>`` (sample standard deviation over the distinct
    ones, NaN for one) and ``range.<P>`` (max - min) are the spread of their estimates
    of parameter P, in P's unit; ``median_jac_sv.<i>``, ``median_jac_rank`` and
    ``median_jac_cond`` are medians over the same distinct runs of the observation
    Jacobian's singular values (parameters scaled to their bound ranges), rank and
    condition number.
    """
    df = prepare_runs(runs)
    params = order_params(prefixed_names(df, "x."))
    svs = _sv_columns(df)
    jac = [c for c in ("jac_rank", "jac_cond") if has_values(df, c)]
    if "fun" not in df or not (params or svs or jac):
        return None
    keys = present_keys(df, ("case", "truth_tire_model", "tire_model", "truth_impact_model", "impact_model", "objective"))
    rows = []
    if has_values(df, "usable"):   # a penalised run's x is the start, not an estimate: never "equally good"
        df = df[df["usable"] != 0.0]
    for kv, g in _groups(df, keys):
        good = equally_good(g, factor, atol)
        min_fun = float(g["fun"].min()) if g["fun"].notna().any() else math.nan
        distinct = good.drop_duplicates(subset=[f"x.{p}" for p in params]) if params else good
        row = {**kv, "n_runs": len(g), "min_fun": min_fun, "fun_threshold": factor * min_fun + atol,
               "n_equally_good": len(good), "n_distinct_equally_good": len(distinct)}
        for p in params:
            v = column_values(distinct, f"x.{p}")
            row[f"std.{p}"] = float(np.std(v, ddof=1)) if len(v) > 1 else math.nan
            row[f"range.{p}"] = float(np.ptp(v)) if len(v) else math.nan
        for c in svs + jac:   # over the distinct ones too (a repeated run counted once per seed: session 40's probe)
            row[f"median_{c}"] = _median(distinct, c)
        rows.append(row)
    return _sort(pd.DataFrame(rows), keys)


#: every table a report can make (tables/<name>.csv), in make_tables' order
TABLE_NAMES = ("parameter_error", "rest_error", "cross_tire", "cross_impact", "estimates", "estimator_summary",
               "identifiability")


def make_tables(runs: pd.DataFrame, *, targets: Sequence[float] = DEFAULT_TARGETS,
                good_factor: float = GOOD_FACTOR, good_atol: float = GOOD_ATOL) -> dict[str, pd.DataFrame]:
    """Every table the rows support, by name (module docstring); a table the data cannot fill is left out."""
    made = {
        "parameter_error": parameter_error_table(runs),
        "rest_error": rest_error_table(runs),
        "cross_tire": cross_tire_table(runs),
        "cross_impact": impact_cross.cross_impact_table(runs),
        "estimates": estimates_table(runs),
        "estimator_summary": estimator_summary_table(runs, targets),
        "identifiability": identifiability_table(runs, good_factor, good_atol),
    }
    return {k: v for k, v in made.items() if v is not None and not v.empty}
