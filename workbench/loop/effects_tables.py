"""The effects study's tables and figures, made from its ``runs.csv`` alone (``workbench effects-study``).

Split from :mod:`workbench.loop.effects_study` (the study file, its runs and the running): a
finished study's tables can be made again from its rows without running anything.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workbench import io

#: columns read as written (a scenario called "007" or "NA" kept so: report.read_keyed_csv)
TEXT_COLUMNS = ("role", "scenario", "effect", "selected", "best_candidate")

#: the detection figure's bar colours, read by its legend too (one place for each)
SMALLEST_NOISE, LARGER_NOISE = "tab:blue", "tab:orange"


def _bool(s):
    return s.astype(str).str.lower().isin(["true", "1"])


#: the files write_tables makes (patterns of an io.output_set)
#: the files the tables make, by name (globs refused a file of the user's in tables/ that the study
#: never writes, saying it would be replaced: session 32's probe)
TABLE_FILES = ["tables/false_positives.csv", "tables/threshold_calibration.csv", "tables/detection.csv",
               "tables/confusion.csv", "plots/clean_max_delta_bic.png", "plots/detection_rate.png",
               "plots/rms_before_after.png", "plots/parameter_error.png", "plots/confusion.png"]
#: what a row of the detection table (and a bar of its figure) is of
EFFECT_ROW = ["effect", "size", "scenario", "noise_xy", "noise_yaw_deg"]


def write_tables(runs_csv: Path, out_dir: Path, force: bool = False, title: str = "") -> None:
    """The study's tables and figures from runs.csv alone, moved into place together (io.output_set).
    ``title``: the study's, under every figure's own (the key was read and shown nowhere, so a smoke
    run's figures looked like the study's: session 33's probe)."""
    outs = io.output_set(out_dir, TABLE_FILES, force=force, command="effects-study")
    with outs:
        _write_tables(runs_csv, outs, title)


def _write_tables(runs_csv: Path, outs, title: str = "") -> None:
    import pandas as pd

    from workbench.studies.report import read_keyed_csv   # (pandas and matplotlib when the tables are made)

    df = read_keyed_csv(Path(runs_csv).read_text(encoding="utf-8"), TEXT_COLUMNS)
    if df.empty:
        return
    # rows arrive as runs finish (another order with --workers 2 or on resuming): the tables' means are
    # summed in the order of the runs' keys, so one study gives one set of tables to the last digit
    df = df.sort_values(["role", "scenario", "effect", "size", "noise_xy", "noise_yaw_deg", "seed"], kind="mergesort",
                        na_position="first").reset_index(drop=True)
    df["selected"] = df["selected"].astype(object).fillna("")   # (all empty: read as float, and pandas 4 refuses "")
    df["n_selected"] = df["n_selected"].fillna(0).astype(int)
    clean = df[df.role.isin(["clean", "calibration"])]
    eff = df[df.role == "effect"].copy()

    # false positives (clean data)
    if not clean.empty:
        # (by yaw noise too: two yaw noises of one xy noise were one row, session 32's probe)
        g = clean.groupby(["role", "scenario", "noise_xy", "noise_yaw_deg"], dropna=False)
        fp = g.apply(lambda x: pd.Series({
            "runs": len(x),
            "false_positive_rate": float((x.n_selected > 0).mean()),
            "verdict_not_none_rate": float((x.verdict != "none").mean()),
            "verdict_unexplained_rate": float((x.verdict == "unexplained").mean()),
            "refitted_runs": int(x.max_delta_bic.notna().sum()),   # the quantiles below are over these
            "max_delta_bic_q50": float(x.max_delta_bic.quantile(0.5)),
            "max_delta_bic_q95": float(x.max_delta_bic.quantile(0.95)),
            "max_delta_bic_max": float(x.max_delta_bic.max()),
            "chi2dof_before_mean": float(x.chi2dof_before.mean()),
            "base_fit_missed_rate": float((x.chi2_before > x.chi2_true_model + 1.0).mean()),
            "wall_time_s_mean": float(x.wall_time_s.mean()),
        }), include_groups=False).reset_index()
        fp[["runs", "refitted_runs"]] = fp[["runs", "refitted_runs"]].astype(int)   # (a mixed Series gave 1.0)
        outs.write_csv("tables/false_positives.csv", fp)
        grid = np.arange(0.0, 40.5, 1.0)
        cal = []
        for role, x in clean.groupby("role"):
            m = x.max_delta_bic.to_numpy(dtype=float)
            for t in grid:
                cal.append({"role": role, "threshold": t, "runs": len(m), "rate_above": float(np.mean(m > t))})
        outs.write_csv("tables/threshold_calibration.csv", pd.DataFrame(cal))

    if not eff.empty:
        eff["detected_b"] = _bool(eff["detected"])
        eff["correct_b"] = _bool(eff["correct"])
        eff["wrong_b"] = _bool(eff["wrong_effect"])
        rows = []
        # one row per effect, size, scenario and noise (a label is unique per effect and scenario only: an
        # oblique grade found and an along-street one not identifiable were one row, session 32's probe)
        for (e, size, scen, nxy, nyaw), x in eff.groupby(EFFECT_ROW, dropna=False):
            r = {"effect": e, "size": size, "scenario": scen, "params": x.params.iloc[0], "noise_xy": nxy,
                 "noise_yaw_deg": nyaw, "runs": len(x),
                 "detection_rate": float(x.detected_b.mean()), "correct_only_rate": float(x.correct_b.mean()),
                 "wrong_effect_rate": float(x.wrong_b.mean()),
                 "explained_rate": float((x.verdict == "explained").mean()),
                 "unexplained_rate": float((x.verdict == "unexplained").mean()),
                 "none_rate": float((x.verdict == "none").mean()),
                 "true_delta_bic_median": float(pd.to_numeric(x[f"delta_bic.{e}"], errors="coerce").median()),
                 "rms_before_m": float(x.rms_before_m.mean()), "rms_after_m": float(x.rms_after_m.mean()),
                 "noise_rms_m": float(x.noise_rms_m.mean()),
                 "rest_truth_error_before_m": float(pd.to_numeric(x.rest_truth_error_before_m,
                                                                  errors="coerce").mean()),
                 "rest_truth_error_after_m": float(pd.to_numeric(x.rest_truth_error_after_m,
                                                                 errors="coerce").mean())}
            for col in x.columns:
                if col.startswith("err.") and x[col].notna().any():
                    r[f"abs_{col}_median"] = float(x[col].abs().median())
            rows.append(r)
        outs.write_csv("tables/detection.csv", pd.DataFrame(rows))

    # confusion: true effect (or clean) against what was selected
    conf_rows = []
    for _, r in df.iterrows():
        truth = r.effect if isinstance(r.effect, str) and r.effect else "(clean)"
        sel = r.selected if r.selected else ("(ambiguous)" if isinstance(r.get("ambiguous"), str)
                                             and r.get("ambiguous") else "(none)")
        conf_rows.append({"true": truth, "selected": sel})
    conf = pd.crosstab(pd.DataFrame(conf_rows)["true"], pd.DataFrame(conf_rows)["selected"])
    outs.write_csv("tables/confusion.csv", conf.reset_index())
    _plots(df, eff, clean, conf, outs, title)


def _plots(df, eff, clean, conf, outs, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not eff.empty:
        labels, rates, colours, counts = [], [], [], []
        scenarios, yaws = eff.scenario.nunique() > 1, eff.noise_yaw_deg.nunique() > 1
        for (e, size, scen, nxy, nyaw), x in eff.groupby(EFFECT_ROW):
            labels.append(f"{e} {size}" + (f" ({Path(str(scen)).stem})" if scenarios else "") + f" @{nxy:g} m"
                          + (f", {nyaw:g} deg" if yaws else ""))
            rates.append(x.correct_b.mean())
            counts.append((int(x.correct_b.sum()), len(x)))
            colours.append(SMALLEST_NOISE if nxy == eff.noise_xy.min() else LARGER_NOISE)
        fig, ax = plt.subplots(figsize=(8, 0.3 * len(labels) + 1.5))
        ax.barh(range(len(labels)), rates, color=colours)
        for k, (hit, n) in enumerate(counts):   # the runs behind each bar (a rate of 1 run reads like one of 20)
            ax.text(1.01, k, f"{hit}/{n}", va="center", fontsize=7, clip_on=False)
        ax.set_yticks(range(len(labels)), labels, fontsize=7)
        ax.set_xlim(0, 1)
        ax.set_xlabel("rate: the true effect, and only it, selected (right of each bar: found / runs)")
        ax.set_title("Detection of an undeclared effect (per effect, size, noise)" + (f"\n{title}" if title else ""))
        ax.grid(True, axis="x", alpha=0.4)
        from matplotlib.patches import Patch   # what the colours mean (they had no legend: session 33's probe)

        ax.legend(handles=[Patch(color=SMALLEST_NOISE, label=f"noise {eff.noise_xy.min():g} m (the smallest)"),
                           Patch(color=LARGER_NOISE, label="larger noise")][:1 + (eff.noise_xy.nunique() > 1)],
                  fontsize=7, loc="lower right")
        outs.save_figure("plots/detection_rate.png", fig)

        fig, ax = plt.subplots(figsize=(6, 5))
        for e, x in eff.groupby("effect"):
            ax.loglog(x.rms_before_m, x.rms_after_m, "o", ms=4, label=e)
        lim = [min(eff.rms_after_m.min(), eff.noise_rms_m.min()) * 0.8, eff.rms_before_m.max() * 1.2]
        ax.plot(lim, lim, "k:", lw=0.8, label="no change")
        ax.axhline(eff.noise_rms_m.min(), color="0.5", lw=0.8, ls="--", label="noise level (smallest)")
        ax.set_xlabel("RMS position error before the diagnosis (m)")
        ax.set_ylabel("RMS position error after the diagnosis (m)")
        from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

        span = max(float(eff.rms_before_m.max()), float(eff.noise_rms_m.max())) / max(lim[0], 1e-12)
        subs = (1.0, 2.0, 5.0) if span > 10.0 else (1.0, 1.5, 2.0, 3.0, 5.0, 7.0)   # (under a decade: more labels)
        for axis in (ax.xaxis, ax.yaxis):   # labels at a few plain values per decade: the minor ones overlapped
            axis.set_major_locator(LogLocator(base=10.0, subs=subs))
            axis.set_major_formatter(FormatStrFormatter("%g"))
            axis.set_minor_formatter(NullFormatter())
        ax.set_title("Error before and after the diagnosis" + (f"\n{title}" if title else ""))
        ax.legend(fontsize=7)
        outs.save_figure("plots/rms_before_after.png", fig)

        errs = [c for c in eff.columns if c.startswith("err.")]
        if errs:
            fig, axes = plt.subplots(1, len(errs), figsize=(2.6 * len(errs), 3.2), squeeze=False)
            for ax, col in zip(axes[0], errs):
                x = eff[["effect", col]].dropna()
                groups = [g[col].to_numpy() for _, g in x.groupby("effect")]
                if groups:
                    ax.boxplot(groups, tick_labels=[e for e, _ in x.groupby("effect")])
                ax.set_title(col[4:], fontsize=8)
                ax.set_ylabel(f"estimate - truth{_unit_label(col[4:])}", fontsize=7)
                ax.tick_params(labelsize=6, rotation=45)
                ax.axhline(0, color="0.5", lw=0.6)
            fig.suptitle("Parameter recovery error (estimate - truth), where the effect was selected"
                         + (f"\n{title}" if title else ""), fontsize=9)
            fig.tight_layout()
            outs.save_figure("plots/parameter_error.png", fig)

    if not clean.empty:
        fig, ax = plt.subplots(figsize=(6, 4))
        for role, x in clean.groupby("role"):
            # a run with nothing refitted (the base fit at the noise) has no delta-BIC: below every threshold,
            # as threshold_calibration.csv counts it (np.sort put those NaN last: drawn as the largest)
            all_m = x.max_delta_bic.to_numpy(dtype=float)
            m, above = exceedance(all_m)
            label = f"{role} ({len(all_m)} runs, {len(all_m) - len(m)} with nothing refitted)"
            if len(m):
                ax.step(m, above, where="post", label=label)
            else:
                ax.plot([], [], label=label + ": no delta-BIC to draw")
        # the threshold the clean (validation) runs were judged with; calibration runs may predate it
        thr = df[df.role != "calibration"].threshold.dropna()
        thr = thr if len(thr) else df.threshold.dropna()
        if len(thr):
            ax.axvline(float(thr.iloc[0]), color="crimson", lw=1, label=f"threshold {float(thr.iloc[0]):g}")
        ax.axhline(0.05, color="0.5", ls=":", lw=0.8, label="5 %")
        ax.set_xlabel("largest delta-BIC over all candidates, clean data")
        ax.set_ylabel("fraction of runs above")
        ax.set_ylim(0.0, 1.05)   # a fraction (with no delta-BIC to draw it autoscaled to -0.04..0.05)
        ax.set_title("Clean data: how large delta-BIC gets without an effect" + (f"\n{title}" if title else ""))
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.4)
        outs.save_figure("plots/clean_max_delta_bic.png", fig)

    fig, ax = plt.subplots(figsize=(1.0 + 0.7 * conf.shape[1], 1.0 + 0.45 * conf.shape[0]))
    ax.imshow(conf.to_numpy(), cmap="Blues")
    ax.set_xticks(range(conf.shape[1]), conf.columns, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(conf.shape[0]), conf.index, fontsize=7)
    for i in range(conf.shape[0]):
        for j in range(conf.shape[1]):
            ax.text(j, i, int(conf.iat[i, j]), ha="center", va="center", fontsize=7)
    ax.set_xlabel("selected")
    ax.set_ylabel("in the data")
    ax.set_title("Confusion between effects" + (f"\n{title}" if title else ""), fontsize=9)
    outs.save_figure("plots/confusion.png", fig)


def exceedance(values) -> tuple[np.ndarray, np.ndarray]:
    """The finite values sorted, and at each the fraction of ALL runs above it (a step drawn "post"):
    a NaN (nothing refitted) is below every threshold, as in threshold_calibration.csv."""
    v = np.asarray(values, dtype=float)
    m = np.sort(v[np.isfinite(v)])
    return m, (len(m) - np.arange(1, len(m) + 1)) / max(len(v), 1)


def _unit_label(param: str) -> str:
    """" (unit)" of an effect parameter by its name, from the registry (the one place for units)."""
    from workbench import registry

    for name in registry.names("effects"):
        try:
            spec = next((p for p in registry.load("effects", name).params if p.name == param), None)
        except Exception:  # noqa: BLE001 - a plugin that does not load has no unit to give
            continue
        if spec is not None:
            return f" ({spec.unit})" if spec.unit not in ("", "1", "-") else ""
    return ""


def summary_lines(runs_csv: Path) -> list[str]:
    """What `workbench effects-study` found, for the terminal (docs/interface.md: every command ends
    with a short summary of what it found): per role, the runs and the rate the tables give."""
    import pandas as pd

    from workbench.studies.report import read_keyed_csv   # (pandas and matplotlib when the tables are made)

    df = read_keyed_csv(Path(runs_csv).read_text(encoding="utf-8"), TEXT_COLUMNS)
    if not {"role", "n_selected", "correct"} <= set(df.columns):   # rows of another writer: no rates to give
        return []
    out = []
    for role in ("clean", "calibration"):
        x = df[df.role == role]
        if len(x):
            k = int((x.n_selected.fillna(0) > 0).sum())
            out.append(f"{role} data: an effect claimed in {k} of {len(x)} runs ({100 * k / len(x):.1f} %)")
    x = df[df.role == "effect"]
    if len(x):
        k = int(_bool(x["correct"]).sum())
        out.append(f"effects in the data: the true effect, and only it, selected in {k} of {len(x)} runs "
                   f"({100 * k / len(x):.1f} %; per effect and size: tables/detection.csv)")
    return out
