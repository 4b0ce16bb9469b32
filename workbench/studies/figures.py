"""Figures of an experiment, drawn from its ``runs.csv`` rows alone (docs/interface.md, "workbench run").

Owns :func:`make_plots` and the figure of each table of :mod:`workbench.studies.tables`
(parameter errors, rest errors, the tyre-model cross, runtime ECDFs, convergence,
identifiability); the statistics, groupings and units come from that module, so a
figure always shows what its table says.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from workbench.studies import impact_cross  # noqa: E402
from workbench.studies.impact_cross import PAIR as IMPACT_PAIR  # noqa: E402
from workbench.studies.tables import (DEFAULT_TARGETS, DIMENSIONLESS, GOOD_ATOL, GOOD_FACTOR,  # noqa: E402
                                      column_values, cross_tire_table, evals_to_target, has_values,
                                      identifiability_table, param_unit, parameter_error_table, parse_history,
                                      prefixed_names, prepare_runs, present_keys, quartiles, run_trace,
                                      sorted_groups, tire_label, tire_order, vehicle_order)


def _grid(n: int, ncols: int, size=(5.0, 3.4), width_ratios: Sequence[float] | None = None):
    ncols = max(1, min(ncols, n))
    nrows = math.ceil(n / ncols)
    width = size[0] * ncols if width_ratios is None else size[0] * sum(width_ratios)
    fig = Figure(figsize=(width, size[1] * nrows + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False,
                                      width_ratios=width_ratios if ncols > 1 else None)).ravel()
    for ax in axes[n:]:
        ax.remove()
    return fig, list(axes[:n])


def _budget(v) -> str:
    return f"budget {float(v):g}" if pd.notna(v) else "budget not recorded"


def _problem_label(kv: dict, varying: Iterable[str]) -> str:
    """A panel title from the keys that vary across the figure."""
    parts = []
    for k in varying:
        v = kv.get(k)
        if k == "truth_tire_model":
            parts.append(f"truth: {tire_label(v)}" if v else "observed data")
        elif k == "tire_model":
            parts.append(f"estimated with {tire_label(v)}")
        elif k in IMPACT_PAIR:
            parts.append(f"{'data' if k == 'truth_impact_model' else 'fit'}: {v or 'case'} impact")
        elif k == "max_evals":
            parts.append(_budget(v))
        elif k == "objective":
            parts.append(f"{v} objective")
        else:
            parts.append(str(v))
    return ", ".join(parts)


def _varying(df: pd.DataFrame, keys: Sequence[str], always: Sequence[str] = ()) -> list[str]:
    return [k for k in keys if k in always or df[k].nunique(dropna=False) > 1]


def _series_colours(names: Sequence) -> dict:
    """One colour per series: tab10, or tab20 beyond ten series (the estimator benchmark has 20, and
    tab10's repeats made box_complex and nlopt.ln_neldermead the same blue)."""
    names = list(names)
    cmap = matplotlib.colormaps["tab10" if len(names) <= 10 else "tab20"]
    return {n: cmap(i % cmap.N) for i, n in enumerate(names)}


def _series_dashes(names: Sequence) -> dict:
    """A line style per series to go with :func:`_series_colours`: beyond ten series tab20 pairs a dark
    and a light shade of one hue, told apart here by solid against dashed (and curves that coincide,
    two estimators alike, still show both: session 31's probe)."""
    names = list(names)
    return {n: "-" if len(names) <= 10 or i % 2 == 0 else (0, (4, 2)) for i, n in enumerate(names)}


def _legend(ax) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if labels:   # one series named too (session 34: a single estimator's line said nothing of whose it was)
        ax.legend(fontsize=7, framealpha=0.85)


def _figure_legend(fig, axes) -> None:
    """One legend for the whole figure, below the panels: the bar figures' series are the same in every
    panel (colours by series), and a legend inside each panel covered bars and whiskers (session 32's
    probe: rest_yaw_error.png, vehicle A's first bar)."""
    seen: dict = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    if len(seen) > 1:
        fig.legend(list(seen.values()), list(seen), loc="outside lower center", ncols=min(len(seen), 4),
                   fontsize=8, frameon=False, title="estimated with", title_fontsize=8)


def _outside_legend(ax) -> None:
    """The legend right of the axes, in as many columns as keep it no taller than them: with many
    series (the estimator benchmark's 20) a legend inside would cover the curves."""
    handles, labels = ax.get_legend_handles_labels()
    if len(labels) > 1:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                  ncols=1 if len(labels) <= 16 else 2, frameon=False)
    else:   # one series is named too, inside (the study's runtime ECDF did not say whose it was: session 34)
        _legend(ax)


def _suptitle(fig: Figure, text: str, fontsize: float = 10) -> None:
    """A figure title wrapped to the figure's width (a long experiment title would otherwise run past
    both edges and into the panels' titles), each given line kept as a line."""
    import textwrap

    from workbench.io import MAX_FIGURE_TEXT

    chars = max(40, int(fig.get_figwidth() * 72 / (0.55 * fontsize)))
    # each given line cut before it is wrapped (a title of a million characters would wrap into thousands)
    lines = [w for line in text.split("\n") for w in textwrap.wrap(
        line if len(line) <= MAX_FIGURE_TEXT else line[: MAX_FIGURE_TEXT - 1] + "\u2026", chars)]
    fig.suptitle("\n".join(lines), fontsize=fontsize)


def _spans_decades(values: np.ndarray, decades: float = 2.0) -> bool:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return len(v) > 0 and bool(np.all(v > 0)) and np.log10(v.max() / v.min()) >= decades


def _grouped_bars(ax, categories: list[str], series: list[tuple[str, object, np.ndarray, np.ndarray, np.ndarray]]):
    """Bars of ``centre`` with whiskers from ``lo`` to ``hi`` per category; one colour and label per series."""
    width = 0.8 / max(1, len(series))
    x = np.arange(len(categories))
    for i, (label, colour, centre, lo, hi) in enumerate(series):
        pos = x - 0.4 + width * (i + 0.5)
        ax.bar(pos, centre, width, color=colour, label=label, alpha=0.85)
        err = np.vstack([np.clip(centre - lo, 0, None), np.clip(hi - centre, 0, None)])
        ok = np.isfinite(centre)
        if ok.any():
            ax.errorbar(pos[ok], centre[ok], yerr=err[:, ok], fmt="none", ecolor="0.2", elinewidth=1, capsize=2)
    ax.set_xticks(x, categories, rotation=30 if len(categories) > 4 else 0,
                  ha="right" if len(categories) > 4 else "center")


def _series_of(df: pd.DataFrame) -> tuple[list[tuple], dict, callable]:
    """The bar series of a figure: estimating tyre models (and estimators where more than one)."""
    tires = tire_order(df["tire_model"]) if "tire_model" in df else [""]
    ests = sorted(df["estimator"].unique()) if "estimator" in df else [""]
    combos = [(t, e) for t in tires for e in ests]
    colours = _series_colours(combos)

    def label(t, e):
        return tire_label(t) if len(ests) == 1 else f"{tire_label(t)}, {e}"
    return combos, colours, label


def _select(df: pd.DataFrame, tire: str, est: str) -> pd.DataFrame:
    m = np.ones(len(df), bool)
    if "tire_model" in df:
        m &= (df["tire_model"] == tire).to_numpy()
    if "estimator" in df:
        m &= (df["estimator"] == est).to_numpy()
    return df[m]


def parameter_error_figure(runs: pd.DataFrame, title: str) -> Figure | None:
    """Fig. 4 analogue: median (bar) and interquartile range (whiskers) of estimated minus assumed, over seeds.

    One row of panels per case and truth tyre model (the model that made the
    observations: the diagonal of the cross is the seed's experiment), one column
    per unit, so degrees and dimensionless values never share an axis.
    """
    table = parameter_error_table(runs)
    if table is None:
        return None
    panel_keys = present_keys(table, ("case", "truth_tire_model", *IMPACT_PAIR, "objective", "max_evals"))
    params = list(dict.fromkeys(table["parameter"]))
    units = list(dict.fromkeys(param_unit(p) for p in params))
    units.sort(key=lambda u: (u != DIMENSIONLESS, u != "deg", u))
    combos, colours, label = _series_of(table)
    problems = sorted_groups(table, panel_keys)
    per_unit = [sum(param_unit(p) == u for p in params) for u in units]
    ratios = [max(n, 2) + 1.5 for n in per_unit]   # panel width follows its number of parameters
    fig, axes = _grid(len(problems) * len(units), len(units), size=(0.75 * (1 + 0.15 * len(combos)), 3.4),
                      width_ratios=ratios)
    varying = _varying(table, panel_keys, always=("truth_tire_model",))
    for r, (kv, g) in enumerate(problems):
        own = set(g.loc[g["median_error"].notna(), "parameter"])   # this case's parameters (the table's rows
        for c, unit in enumerate(units):                           # hold every case's: session 30's probe)
            ax = axes[r * len(units) + c]
            ps = [p for p in params if param_unit(p) == unit and p in own]
            if not ps:
                ax.axis("off")
                ax.text(0.5, 0.5, f"{_problem_label(kv, varying) or 'all runs'}:\nno parameter in {unit}",
                        ha="center", va="center", fontsize=8, transform=ax.transAxes)
                continue
            series = []
            for t, e in combos:
                s = _select(g, t, e).set_index("parameter")
                if s.empty:
                    continue
                s = s.reindex(ps)
                series.append((label(t, e), colours[(t, e)], s["median_error"].to_numpy(float),
                               s["q25_error"].to_numpy(float), s["q75_error"].to_numpy(float)))
            _grouped_bars(ax, ps, series)
            ax.axhline(0.0, color="0.3", lw=0.8)
            ax.set_xlabel("parameter")
            ax.set_ylabel(f"estimated − assumed ({unit})")
            ax.set_title(_problem_label(kv, varying) or "all runs", fontsize=9)
            ax.grid(axis="y", alpha=0.3)
    _figure_legend(fig, axes)
    _suptitle(fig, f"{title}: parameter errors (estimated − assumed) by estimating tyre model\n"
                 "bars: median over seeds; whiskers: interquartile range; one row per tyre model that made the "
                 "observations (the seed's Fig. 4 is the bar of that same model in each row)", fontsize=10)
    return fig


def _rest_figure(runs: pd.DataFrame, title: str, which: str) -> Figure | None:
    df = prepare_runs(runs)
    prefix, overall = ("rest_distance_error_m", "rest_distance_error_m") if which == "distance" \
        else ("rest_yaw_error_deg", "rest_yaw_error_deg")
    vehicles = vehicle_order(prefixed_names(df, prefix + "."))
    if vehicles:
        cols = [(v, f"{prefix}.{v}") for v in vehicles]
    elif has_values(df, overall):
        cols = [("mean over vehicles", overall)]
    else:
        return None
    panel_keys = present_keys(df, ("case", "truth_tire_model", *IMPACT_PAIR, "objective", "max_evals"))
    combos, colours, label = _series_of(df)
    problems = sorted_groups(df, panel_keys)
    fig, axes = _grid(len(problems), 2, size=(max(4.5, 1.6 * len(cols) + 2), 3.4))
    varying = _varying(df, panel_keys, always=("truth_tire_model",))
    centres = []
    for ax, (kv, g) in zip(axes, problems):
        # this case's vehicles only (a one-vehicle case beside a two-car one showed an empty "B": an empty
        # slot reads as no error; session 30's probe)
        mine = [(v, c) for v, c in cols if has_values(g, c)] or cols
        series = []
        for t, e in combos:
            s = _select(g, t, e)
            if s.empty:
                continue
            q = np.array([quartiles(np.abs(column_values(s, c))) for _, c in mine]).reshape(-1, 3)
            series.append((label(t, e), colours[(t, e)], q[:, 1], q[:, 0], q[:, 2]))
            centres.append(q[:, 1])
        _grouped_bars(ax, [v for v, _ in mine], series)
        ax.set_xlabel("vehicle")
        ax.set_ylabel("rest distance error (m)" if which == "distance" else "|rest yaw error| (deg)")
        ax.set_title(_problem_label(kv, varying) or "all runs", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    _figure_legend(fig, axes)
    if which == "distance" and centres and _spans_decades(np.concatenate(centres)):
        for ax in axes:
            ax.set_yscale("log")
    # one scale for every panel: the panels are one quantity, and heights read across them (each its own
    # scale made a 0.5 mm bar look like a 1.5 mm one: session 34's probe)
    lows, highs = zip(*(ax.get_ylim() for ax in axes))
    for ax in axes:
        ax.set_ylim(min(lows), max(highs))
    what = ("distance between simulated and observed rest positions" if which == "distance"
            else "|yaw difference| between simulated and observed rest positions")
    _suptitle(fig, f"{title}: {what}, per vehicle and estimating tyre model\n"
                 "bars: median over seeds; whiskers: interquartile range", fontsize=10)
    return fig


def cross_tire_figure(runs: pd.DataFrame, title: str) -> Figure | None:
    """Heatmap of :func:`cross_tire_table`, one panel per case, objective, budget and estimator."""
    table = cross_tire_table(runs)
    if table is None:
        return None
    cols = [c for c in table.columns if c.startswith("median_rest_distance_error_m.")]
    tires = [c.split(".", 1)[1] for c in cols]
    panel_keys = present_keys(table, ("case", *IMPACT_PAIR, "objective", "max_evals", "estimator"))
    problems = sorted_groups(table, panel_keys)
    values = table[cols].to_numpy(float)
    finite = values[np.isfinite(values)]
    log = _spans_decades(finite, 1.0)
    norm = LogNorm(finite.min(), finite.max()) if log else \
        Normalize(finite.min() if len(finite) else 0.0, finite.max() if len(finite) else 1.0)
    fig, axes = _grid(len(problems), 2, size=(1.3 * len(tires) + 3.2, 1.0 * table["truth_tire_model"].nunique() + 2.2))
    varying = _varying(table, panel_keys, always=("case", "estimator"))
    image = None
    for ax, (kv, g) in zip(axes, problems):
        truths = tire_order(g["truth_tire_model"])
        g = g.set_index("truth_tire_model").reindex(truths)
        m = g[cols].to_numpy(float)
        image = ax.imshow(np.ma.masked_invalid(m), cmap="viridis", norm=norm, aspect="auto")
        for i in range(m.shape[0]):
            for j in range(m.shape[1]):
                if np.isfinite(m[i, j]):
                    bright = norm(m[i, j]) > 0.6
                    ax.text(j, i, f"{m[i, j]:.3g}", ha="center", va="center", fontsize=8,
                            color="black" if bright else "white")
                else:   # a blank cell said as one (cross = "same" fits each truth with its own model only)
                    ax.text(j, i, "not run", ha="center", va="center", fontsize=7, color="0.5")
        ax.set_xticks(range(len(tires)), [tire_label(t) for t in tires])
        ax.set_yticks(range(len(truths)), [tire_label(t) for t in truths])
        ax.set_xlabel("estimating tyre model")
        ax.set_ylabel("tyre model of the observations (truth)")
        ax.set_title(_problem_label(kv, varying), fontsize=9)
    if image is not None:
        cb = fig.colorbar(image, ax=axes, shrink=0.9)
        cb.set_label("median rest distance error (m)")
    _suptitle(fig, f"{title}: median rest distance error, truth x estimating tyre model (over seeds)", fontsize=10)
    return fig


def _line_groups(df: pd.DataFrame) -> tuple[list[str], list[tuple[dict, pd.DataFrame]]]:
    """Lines of the runtime figures: per estimator, and per budget where there is more than one."""
    keys = ["estimator"] if "estimator" in df else []
    if "max_evals" in df and df["max_evals"].nunique() > 1:
        keys.append("max_evals")
    return keys, sorted_groups(df, keys)


def _line_label(kv: dict) -> str:
    parts = [str(kv.get("estimator", "all runs"))]
    if "max_evals" in kv:
        parts.append(_budget(kv["max_evals"]))
    return ", ".join(parts)


def _n_params(df: pd.DataFrame) -> int | None:
    """The number of unknowns where every run that has an estimate has the same (a run that ended in a
    fault has none: it took the axis away, session 38's probe)."""
    cols = [c for c in df.columns if c.startswith("x.")]
    if not cols:
        return None
    n = df[cols].notna().sum(axis=1)
    n = n[n > 0]
    return int(n.iloc[0]) if len(n) and n.nunique() == 1 else None


def ecdf_runtime_figure(runs: pd.DataFrame, title: str, targets: Sequence[float] = DEFAULT_TARGETS) -> Figure | None:
    """COCO-style ECDF of runtimes to ``targets``, one line per estimator (and budget), pooled over problems.

    The targets are absolute objective values. A problem whose optimum lies above them (a ``wls``
    chi-square of noisy data stays near its number of residuals; a ``paper`` objective under model
    mismatch) is reached by no run, and pooled in it would cap every line at the other problems'
    share (0.5 with one of each, session 28's benchmark probe). So the figure leaves out each problem
    (case, tyre models, impact models, objective) on which no run of any estimator reached the loosest
    target, and says how many; the table keeps them. The rule is the data's, not the objective's:
    session 35's probe found a noise-free ``wls`` problem, reached to 3e-26 by least squares and
    missed at 4.0 by BOBYQA, left out for being ``wls``. Without any problem left, there is no figure."""
    df = prepare_runs(runs)
    left_out = 0
    if has_values(df, "fun"):
        problem_keys = present_keys(df, ("case", "truth_tire_model", "tire_model", *IMPACT_PAIR, "objective"))
        hit = df["fun"] <= max(targets)   # (per problem: any run of it at the loosest target)
        reachable = (hit.groupby([df[k] for k in problem_keys], dropna=False).transform("any") if problem_keys
                     else pd.Series(bool(hit.any()), index=df.index)).astype(bool)
        if not reachable.all():
            left_out = len(df[~reachable].drop_duplicates(problem_keys)) if problem_keys else 1
            df = df[reachable]
            if df.empty:
                return None
    has_history = "history" in df and any(len(parse_history(h)[0]) for h in df["history"])
    n_est = df["estimator"].nunique() if "estimator" in df else 1
    if not has_history and not (n_est > 1 and has_values(df, "fun") and has_values(df, "nfev")):
        return None
    keys, groups = _line_groups(df)
    colours = _series_colours([_line_label(kv) for kv, _ in groups])
    dashes = _series_dashes([_line_label(kv) for kv, _ in groups])
    fig = Figure(figsize=(8.4 if len(groups) > 16 else 7.4, 4.6), layout="constrained")
    ax = fig.subplots()
    upper_bound, no_result = False, 0
    xmax = 1.0
    for kv, g in groups:
        runtimes, budget = [], 1.0
        for _, r in g.iterrows():
            n, b, had = run_trace(r)
            # (a run that saw no finite value has no history either: it reached nothing, no bound to note)
            upper_bound |= not had and len(n) > 0 and bool(np.isfinite(b).any())
            no_result += not len(n)   # (an estimator's fault: no nfev, no fun; it reaches no target)
            runtimes += [evals_to_target(n, b, t) for t in targets]
            if len(n):
                budget = max(budget, float(n[-1]))
        rt = np.array(runtimes)
        pairs = len(rt)
        hit = np.sort(rt[np.isfinite(rt)])
        x = np.concatenate([[1.0], hit, [budget]])
        y = np.concatenate([[0.0], np.arange(1, len(hit) + 1) / pairs, [len(hit) / pairs]])
        lab = _line_label(kv)
        ax.step(x, y, where="post", color=colours[lab], linestyle=dashes[lab], label=lab)
        ax.plot([budget], [len(hit) / pairs], "x", color=colours[lab], ms=7)
        xmax = max(xmax, budget)
    ax.set_xscale("log")
    ax.set_xlim(1.0, xmax * 1.3)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("objective evaluations (count)")
    ax.set_ylabel("fraction of (run, target) pairs reached (0–1)")
    ax.grid(alpha=0.3, which="both")
    n = _n_params(df)
    if n:
        sec = ax.secondary_xaxis("top", functions=(lambda e: e / (n + 1), lambda s: s * (n + 1)))
        sec.set_xlabel(f"simplex gradients, evaluations / (n + 1), n = {n} (count)")
    targets_text = ", ".join(f"{t:.0e}" for t in targets)
    note = "; runs without history: final nfev (upper bound)" if upper_bound else ""
    if no_result:
        note += f"; {no_result} run{'s' if no_result > 1 else ''} without a result (a fault): counted as reaching no target"
    if left_out:
        note += (f"; {left_out} problem{'s' if left_out > 1 else ''} left out: no run reached "
                 f"{max(targets):.0e} there")
    ax.set_title(f"targets fun ≤ {targets_text}; ×: largest evaluation count of the runs{note}", fontsize=8,
                 pad=4)
    _outside_legend(ax)
    _suptitle(fig, f"{title}: runtime ECDF to objective targets (COCO), pooled over problems and seeds")
    return fig


def convergence_figure(runs: pd.DataFrame, title: str) -> Figure | None:
    """Best objective so far vs evaluations, median (line) and quartiles (band) over seeds, log-log.

    One panel per problem (case, truth and estimating tyre model, objective);
    needs the runs' history. Before a run's first recorded point its best value is
    unknown and counts as +inf, so the median line starts once half the runs have one.
    """
    df = prepare_runs(runs)
    if "history" not in df or not any(len(parse_history(h)[0]) for h in df["history"]):
        return None
    panel_keys = present_keys(df, ("case", "truth_tire_model", "tire_model", *IMPACT_PAIR, "objective"))
    problems = sorted_groups(df, panel_keys)
    _, all_lines = _line_groups(df)
    colours = _series_colours([_line_label(kv) for kv, _ in all_lines])
    dashes = _series_dashes([_line_label(kv) for kv, _ in all_lines])
    fig, axes = _grid(len(problems), 3, size=(4.6, 3.4))
    varying = _varying(df, panel_keys, always=("tire_model",))
    for ax, (kv, g) in zip(axes, problems):
        _, lines = _line_groups(g)
        for lkv, lg in lines:
            traces = [run_trace(r)[:2] for _, r in lg.iterrows()]
            traces = [t for t in traces if len(t[0])]
            if not traces:
                continue
            top = max(float(t[0][-1]) for t in traces)
            grid = np.unique(np.geomspace(1.0, max(top, 1.0), 200).round())
            best = np.full((len(traces), len(grid)), np.inf)
            for i, (n, b) in enumerate(traces):
                k = np.searchsorted(n, grid, side="right") - 1
                ok = k >= 0
                best[i, ok] = b[k[ok]]
            with np.errstate(invalid="ignore"):   # inf - inf between unrecorded runs: NaN, not drawn
                q25, q50, q75 = np.percentile(best, [25, 50, 75], axis=0)
            lab = _line_label(lkv)
            show = np.isfinite(q50) & (q50 > 0)
            ax.plot(grid[show], q50[show], color=colours[lab], linestyle=dashes[lab], label=lab)
            band = np.isfinite(q75) & (q25 > 0)
            ax.fill_between(grid[band], q25[band], q75[band], color=colours[lab], alpha=0.15, lw=0)
        ax.set_xscale("log")
        ax.set_yscale("log", nonpositive="mask")
        ax.set_xlabel("objective evaluations (count)")
        ax.set_ylabel("best objective so far (dimensionless)")
        ax.set_title(_problem_label(kv, varying) or "all runs", fontsize=9)
        ax.grid(alpha=0.3, which="both")
    # the series are the same in every panel (colours by series): one legend below them; inside, the
    # benchmark's 20 entries covered the first decades of every curve (session 40's probe)
    if len(colours) > 1:
        _figure_legend(fig, axes)
    else:
        for ax in axes:
            _legend(ax)
    _suptitle(fig, f"{title}: convergence, best objective vs evaluations\n"
                 "line: median over seeds; band: interquartile range", fontsize=10)
    return fig


def identifiability_figure(runs: pd.DataFrame, title: str, factor: float = GOOD_FACTOR,
                           atol: float = GOOD_ATOL) -> Figure | None:
    """Median singular values of the observation Jacobian (log) over the equally good runs, per tyre model."""
    table = identifiability_table(runs, factor, atol)
    if table is None:
        return None
    svs = [c for c in table.columns if c.startswith("median_jac_sv.")]
    if not svs or not table[svs].notna().any().any():
        return None
    panel_keys = present_keys(table, ("case", "truth_tire_model", *IMPACT_PAIR, "objective"))
    problems = sorted_groups(table, panel_keys)
    tires = tire_order(table["tire_model"]) if "tire_model" in table else [""]
    colours = _series_colours(tires)
    fig, axes = _grid(len(problems), 2, size=(4.8, 3.4 + 0.15 * len(tires)))
    varying = _varying(table, panel_keys, always=("case",))
    index = np.array([int(c.rsplit(".", 1)[1]) for c in svs])
    for ax, (kv, g) in zip(axes, problems):
        zeros = []
        for t in tires:
            s = g[g["tire_model"] == t] if "tire_model" in g else g
            if s.empty:
                continue
            sv = s.iloc[0][svs].to_numpy(float)
            extra = []
            if "median_jac_rank" in s and pd.notna(s.iloc[0]["median_jac_rank"]):
                # of this problem's singular values (its parameters), not the experiment's widest problem's
                extra.append(f"rank {s.iloc[0]['median_jac_rank']:g} of {int(np.isfinite(sv).sum())}")
            if "median_jac_cond" in s and pd.notna(s.iloc[0]["median_jac_cond"]):
                extra.append(f"cond {s.iloc[0]['median_jac_cond']:.2g}")
            lab = tire_label(t) + (f" ({', '.join(extra)})" if extra else "")
            ok = np.isfinite(sv) & (sv > 0)
            ax.plot(index[ok], sv[ok], "o-", color=colours[t], label=lab)
            zeros.append((t, index[np.isfinite(sv) & (sv <= 0)]))
        ax.set_yscale("log")
        if any(len(z) for _, z in zeros):   # a zero singular value has no place on a log axis: mark it at the bottom
            bottom = ax.get_ylim()[0]
            for k, (t, z) in enumerate(zeros):   # side by side: at one place only the last model's showed
                shift = (k - (len(zeros) - 1) / 2) * 0.2 if len(zeros) > 1 else 0.0
                ax.plot(z + shift, np.full(len(z), bottom), "v", color=colours[t], ms=7, clip_on=False)
            ax.plot([], [], "v", color="0.4", label="singular value 0 (marked at the axis)")
            ax.set_ylim(bottom=bottom)
        ax.set_xticks(index)
        ax.set_xlabel("singular value index i (1 = largest)")
        # on two lines: on one it was taller than the panel and ran into the titles above it
        ax.set_ylabel("median singular value\n(residual per bound range)")
        ax.set_title(_problem_label(kv, varying) or "all runs", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        # below the panel: a legend inside would cover singular values or the zero markers
        if ax.get_legend_handles_labels()[1]:
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False)
    _suptitle(fig, f"{title}: singular values of the observation Jacobian at the equally good solutions\n"
                   f"(fun ≤ {factor:g} × best + {atol:g}; parameters scaled to their bound ranges)")
    return fig


#: the report's figures, in drawing order
PLOT_NAMES = ("parameter_error", "rest_distance_error", "rest_yaw_error", "cross_tire", "cross_impact",
              "ecdf_runtime", "convergence", "identifiability")


def make_plot(name: str, runs: pd.DataFrame, title: str, *,
              targets: Sequence[float] = DEFAULT_TARGETS) -> Figure | None:
    """The report's figure ``name`` (one of PLOT_NAMES); None when the data cannot fill it."""
    makers = {
        "parameter_error": lambda: parameter_error_figure(runs, title),
        "rest_distance_error": lambda: _rest_figure(runs, title, "distance"),
        "rest_yaw_error": lambda: _rest_figure(runs, title, "yaw"),
        "cross_tire": lambda: cross_tire_figure(runs, title),
        "cross_impact": lambda: impact_cross.cross_impact_figure(runs, title),
        "ecdf_runtime": lambda: ecdf_runtime_figure(runs, title, targets),
        "convergence": lambda: convergence_figure(runs, title),
        "identifiability": lambda: identifiability_figure(runs, title),
    }
    fig = makers[name]()
    if fig is not None:
        _thin_log_ticks(fig)
    return fig


def make_plots(runs: pd.DataFrame, title: str, *, targets: Sequence[float] = DEFAULT_TARGETS) -> dict[str, Figure]:
    """Every figure the rows support, by name; a figure the data cannot fill is left out."""
    made = {name: make_plot(name, runs, title, targets=targets) for name in PLOT_NAMES}
    return {k: v for k, v in made.items() if v is not None}


def _thin_log_ticks(fig: Figure, decades: float = 3.0) -> None:
    """No minor ticks on a log axis that spans more than ``decades`` decades (a major tick each decade).

    Why: with constrained layout every tick's extent is measured on every layout pass, and
    the 8 minor ticks per decade made the convergence figure of the paper study take
    11 s to draw instead of 1.6 s (benchmarks/bench_figures.py); over a few decades
    they carry no reading the decade ticks do not.
    """
    from matplotlib.ticker import NullLocator

    for ax in fig.axes:
        for axis, lim in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            lo, hi = sorted(lim)
            if axis.get_scale() == "log" and lo > 0 and np.log10(hi / lo) > decades:
                axis.set_minor_locator(NullLocator())
