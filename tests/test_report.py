"""The reporting layer: tables checked against numbers worked out by hand, figures checked for labels.

Every reference value below is computed by hand from the synthetic rows the test
builds (stated next to it); quartiles follow numpy's default linear
interpolation. Tolerances are for float rounding only (rel 1e-12).
"""

import math
import re

import matplotlib
import numpy as np
import pandas as pd
import pytest

from workbench.studies import figures, report
from workbench.studies import tables as report_tables

matplotlib.use("Agg")

TIRES = ("sakai", "gim", "modified_sakai")      # deliberately not in the seed's order
ESTIMATORS = ("nlopt_bobyqa", "box_complex")
SEEDS = (0, 1, 2, 3)
PARAMS = ("e_n", "e_t", "A.friction", "A.steer_deg", "A.slip_front", "A.slip_rear",
          "B.friction", "B.steer_deg", "B.slip_front", "B.slip_rear")
REL = 1e-12

# the group whose numbers are set by hand: truth gim, estimated with gim, box_complex
HAND = dict(case="front-to-rear", truth_tire_model="gim", tire_model="gim", estimator="box_complex")
HAND_E_N = [0.1, -0.2, 0.3, 0.4]             # error.e_n per seed
HAND_DIST_A = [1.0, 2.0, 3.0, 10.0]          # rest_distance_error_m.A per seed
HAND_YAW_B = [-5.0, 3.0, -1.0, 7.0]          # rest_yaw_error_deg.B per seed (signed)
HAND_FUN = [1e-7, 5e-3, 2e-7, 1.0]           # fun per seed
HAND_HISTORY = ["1:1.0;10:1e-3;50:1e-5", "1:0.5;20:5e-3", "", None]  # seeds 2, 3: no history
HAND_NFEV = [100, 100, 80, 100]


def _row(case, truth, tire, est, seed, *, artificial=True):
    """One run with smooth made-up numbers (not physics): enough for the tables to have content."""
    k = TIRES.index(tire) + 1
    mismatch = 0.0 if truth in ("", tire) else 1.0
    row = {"case": case, "truth_tire_model": truth if artificial else np.nan, "tire_model": tire,
           "estimator": est, "seed": seed, "max_evals": 1000, "objective": "paper",
           "fun": 10.0 ** -(2 + seed) * k * (1 + 10 * mismatch), "nfev": 1000, "wall_time_s": 0.5 + seed,
           "success": seed % 2 == 0, "message": "ok", "impact_physical": True,
           "energy_loss_J": 1e4, "impulse_ratio": 0.3}
    for i, v in enumerate("AB"):
        row[f"rest_distance_error_m.{v}"] = 0.01 * k * (i + 1) * (1 + seed) * (1 + 50 * mismatch)
        row[f"rest_yaw_error_deg.{v}"] = (-1) ** seed * 0.5 * k * (i + 1)
    row["rest_distance_error_m"] = (row["rest_distance_error_m.A"] + row["rest_distance_error_m.B"]) / 2
    row["rest_yaw_error_deg"] = (abs(row["rest_yaw_error_deg.A"]) + abs(row["rest_yaw_error_deg.B"])) / 2
    for j, p in enumerate(PARAMS):
        row[f"x.{p}"] = 0.1 * j + 0.01 * seed + 0.001 * k
        if artificial:
            row[f"error.{p}"] = (0.01 * (j + 1) * (seed - 1.5) * k) * (10 if p.endswith("steer_deg") else 1)
    for i in range(1, 11):
        row[f"jac_sv.{i}"] = 10.0 ** (1 - i) if i <= 6 else 0.0   # rank 6: rest positions give 6 numbers
    row["jac_rank"], row["jac_cond"] = 6, 1e5
    row["history"] = f"1:1.0;{100 * (seed + 1)}:{row['fun'] * 10:.6g};1000:{row['fun']:.6g}"
    return row


def _hand(frame):
    m = np.ones(len(frame), bool)
    for k, v in HAND.items():
        m &= (frame[k] == v).to_numpy()
    return m


@pytest.fixture(scope="module")
def runs():
    rows = [_row("front-to-rear", truth, tire, est, s)
            for truth in ("gim", "sakai") for tire in TIRES for est in ESTIMATORS for s in SEEDS]
    rows += [_row("sapporo-side-impact", "", tire, "box_complex", s, artificial=False) for tire in TIRES for s in SEEDS]
    df = pd.DataFrame(rows)
    m = _hand(df)
    assert m.sum() == 4
    df.loc[m, "error.e_n"] = HAND_E_N
    df.loc[m, "rest_distance_error_m.A"] = HAND_DIST_A
    df.loc[m, "rest_yaw_error_deg.B"] = HAND_YAW_B
    df.loc[m, "fun"] = HAND_FUN
    df.loc[m, "history"] = HAND_HISTORY
    df.loc[m, "nfev"] = HAND_NFEV
    # seed 1 of the hand group has the best estimate of e_n in a spread of equally good runs
    df.loc[m, "x.e_n"] = [0.30, 0.10, 0.50, 0.90]
    return df


@pytest.fixture(scope="module")
def tables(runs):
    return report_tables.make_tables(runs)


def _one(table, **keys):
    m = np.ones(len(table), bool)
    for k, v in keys.items():
        m &= (table[k] == v).to_numpy()
    assert m.sum() == 1, (keys, m.sum())
    return table[m].iloc[0]


def test_all_tables_made(tables):
    assert set(tables) <= set(report_tables.TABLE_NAMES)   # (the names run checks before its first run)
    assert set(tables) == {"parameter_error", "rest_error", "cross_tire", "estimates", "estimator_summary",
                           "identifiability"}


def test_parameter_error_median_mean_abs_iqr(tables):
    r = _one(tables["parameter_error"], **HAND, parameter="e_n")
    # sorted [-0.2, 0.1, 0.3, 0.4]: median (0.1 + 0.3) / 2; mean |.| 1.0 / 4;
    # q25 at position 0.75: -0.2 + 0.75 * 0.3 = 0.025; q75 at 2.25: 0.3 + 0.25 * 0.1 = 0.325
    assert r["median_error"] == pytest.approx(0.2, rel=REL)
    assert r["mean_abs_error"] == pytest.approx(0.25, rel=REL)
    assert r["q25_error"] == pytest.approx(0.025, rel=REL)
    assert r["q75_error"] == pytest.approx(0.325, rel=REL)
    assert r["iqr_error"] == pytest.approx(0.3, rel=REL)
    assert r["n_runs"] == 4 and r["unit"] == "dimensionless"
    assert _one(tables["parameter_error"], **HAND, parameter="A.steer_deg")["unit"] == "deg"
    # observed data has no error columns filled: no rows for it
    assert "sapporo-side-impact" not in set(tables["parameter_error"]["case"])


def test_parameter_order_and_tyre_order(tables):
    t = tables["parameter_error"]
    g = t[_hand(t)]
    assert list(g["parameter"]) == list(PARAMS)          # e_n, e_t, then per vehicle as Table 1
    est = tables["estimates"]
    assert [c for c in est.columns if c in PARAMS] == list(PARAMS)
    one = est[(est["case"] == "sapporo-side-impact") & (est["statistic"] == "best")]
    assert list(one["tire_model"]) == ["gim", "modified_sakai", "sakai"]


def test_rest_error_per_vehicle_and_overall(runs, tables):
    t = tables["rest_error"]
    a = _one(t, **HAND, vehicle="A")
    assert a["median_distance_error_m"] == pytest.approx(2.5, rel=REL)   # median of 1, 2, 3, 10
    assert a["max_distance_error_m"] == pytest.approx(10.0, rel=REL)
    b = _one(t, **HAND, vehicle="B")
    assert b["median_abs_yaw_error_deg"] == pytest.approx(4.0, rel=REL)  # median of 5, 3, 1, 7
    assert b["max_abs_yaw_error_deg"] == pytest.approx(7.0, rel=REL)
    assert b["median_yaw_error_deg"] == pytest.approx(1.0, rel=REL)      # median of -5, -1, 3, 7
    overall = _one(t, **HAND, vehicle="all")
    expected = np.median(runs.loc[_hand(runs), "rest_distance_error_m"])
    assert overall["median_distance_error_m"] == pytest.approx(expected, rel=REL)
    assert list(t[_hand(t)]["vehicle"]) == ["A", "B", "all"]


def test_cross_tire_matrix(runs, tables):
    t = tables["cross_tire"]
    assert list(t[(t["estimator"] == "box_complex")]["truth_tire_model"]) == ["gim", "sakai"]
    r = _one(t, estimator="nlopt_bobyqa", truth_tire_model="sakai")
    # sakai (k = 1) on its own data: mean over A, B of 0.01 * 1 * (1, 2) * (1 + seed) -> 0.015 * (1 + seed),
    # median over seeds 0..3 = 0.015 * 2.5
    assert r["median_rest_distance_error_m.sakai"] == pytest.approx(0.015 * 2.5, rel=REL)
    # gim (k = 2) on sakai's data, mismatch factor 51
    assert r["median_rest_distance_error_m.gim"] == pytest.approx(0.03 * 2.5 * 51, rel=REL)
    assert [c.split(".", 1)[1] for c in t.columns if c.startswith("median_rest")] == ["gim", "modified_sakai", "sakai"]
    # each median is over seeds 0..3 of its cell (4 runs); the row holds every estimating tyre model's
    assert r["n_runs.sakai"] == 4 and r["n_runs.gim"] == 4 and r["n_runs"] == sum(
        r[c] for c in t.columns if c.startswith("n_runs."))


def test_cross_tire_needs_two_truths(runs):
    assert report_tables.cross_tire_table(runs[runs["truth_tire_model"] == "gim"]) is None
    assert "cross_tire" not in figures.make_plots(runs[runs["case"] == "sapporo-side-impact"], "t")


def test_estimates_best_and_median(tables):
    t = tables["estimates"]
    best = _one(t, **HAND, statistic="best")
    assert best["seed"] == 0 and best["fun"] == pytest.approx(1e-7, rel=REL)   # lowest of HAND_FUN
    assert best["e_n"] == pytest.approx(0.30, rel=REL)
    med = _one(t, **HAND, statistic="median")
    assert med["e_n"] == pytest.approx(0.40, rel=REL)                         # median of .3 .1 .5 .9
    assert med["fun"] == pytest.approx((2e-7 + 5e-3) / 2, rel=REL)


def test_estimator_summary_runtimes_to_targets(tables):
    r = _one(tables["estimator_summary"], **HAND)
    # seed 0: history 1:1, 10:1e-3, 50:1e-5, final 100:1e-7 -> 1e-2 at 10, 1e-4 at 50, 1e-6 at 100
    # seed 1: history 1:0.5, 20:5e-3, final 100:5e-3      -> 1e-2 at 20, never 1e-4
    # seed 2: no history, final 80:2e-7                    -> every target at 80 (an upper bound)
    # seed 3: no history, final 100:1.0                    -> none
    assert r["median_nfev_to_fun_le_1e-02"] == pytest.approx(20.0, rel=REL)    # median of 10, 20, 80
    assert r["fraction_reached_fun_le_1e-02"] == pytest.approx(0.75, rel=REL)
    assert r["median_nfev_to_fun_le_1e-04"] == pytest.approx(65.0, rel=REL)    # median of 50, 80
    assert r["fraction_reached_fun_le_1e-04"] == pytest.approx(0.5, rel=REL)
    assert r["median_nfev_to_fun_le_1e-06"] == pytest.approx(90.0, rel=REL)    # median of 100, 80
    # COCO's aRT: runs that never reached the target are charged all their evaluations (seed 1: 100,
    # seed 3: 100), the sum divided by the runs that did
    assert r["art_nfev_to_fun_le_1e-02"] == pytest.approx((10 + 20 + 80 + 100) / 3, rel=REL)
    assert r["art_nfev_to_fun_le_1e-04"] == pytest.approx((50 + 100 + 80 + 100) / 2, rel=REL)
    assert r["art_nfev_to_fun_le_1e-06"] == pytest.approx((100 + 100 + 80 + 100) / 2, rel=REL)
    assert r["n_runs_with_history"] == 2
    assert r["best_fun"] == pytest.approx(1e-7, rel=REL)
    assert r["median_fun"] == pytest.approx((2e-7 + 5e-3) / 2, rel=REL)
    assert r["median_nfev"] == pytest.approx(100.0, rel=REL)
    assert r["median_wall_time_s"] == pytest.approx(2.0, rel=REL)               # 0.5 + median(0..3)
    assert r["success_rate"] == pytest.approx(0.5, rel=REL)                     # seeds 0 and 2


def test_a_run_ended_by_an_estimators_fault_is_an_unsuccessful_run_charged_its_budget(runs):
    """A row of a run an estimator's fault ended (no fun, nfev, history; usable false) is a run that
    reached no target, charged its whole budget (max_evals): session 29's review found it lowered the
    fraction reached but was charged nothing in aRT, and the fix then left it out of both, which
    session 35's probe found ranks an estimator that crashes on a seed above the same one intact (and
    disagrees with the ECDF figure, which counts it as a failure). Reference, by COCO's definitions
    from the table without the row: fraction k / n -> k / (n + 1), aRT (sum of evaluations) / k ->
    (sum + max_evals) / k, conditional medians unchanged."""
    sel = (runs["estimator"] == HAND["estimator"]) & (runs["seed"] == 0) & (runs["case"] == HAND["case"]) \
        & (runs["tire_model"] == HAND["tire_model"]) & (runs["truth_tire_model"] == HAND["truth_tire_model"])
    fault = runs[sel].iloc[[0]].copy()
    fault[["fun", "nfev", "history"]] = [math.nan, math.nan, ""]
    fault["seed"], fault["usable"], fault["message"] = 99, False, "estimator fault: made up"
    budget = float(fault["max_evals"].iloc[0])
    plain = _one(report_tables.estimator_summary_table(runs), **HAND)
    with_fault = _one(report_tables.estimator_summary_table(pd.concat([runs, fault], ignore_index=True)), **HAND)
    n = plain["n_runs"]
    assert with_fault["n_runs"] == n + 1
    checked = 0
    for col in plain.index:
        if col.startswith("fraction_reached"):
            assert with_fault[col] == pytest.approx(plain[col] * n / (n + 1), rel=REL), col
        elif col.startswith("art_nfev") and np.isfinite(plain[col]):
            k = plain[col.replace("art_nfev_to", "fraction_reached")] * n
            assert with_fault[col] == pytest.approx((plain[col] * k + budget) / k, rel=REL), col
            checked += 1
        elif col.startswith("median_nfev_to"):
            assert with_fault[col] == pytest.approx(plain[col], rel=REL, nan_ok=True), col
    assert checked >= 1   # a target the group reached, so the charge shows in its aRT
    # the budget not on record (an empty max_evals cell: a hand-made or older runs.csv): the table is made
    # (it raised "boolean value of NA is ambiguous": session 36's review) and the aRT that would have to
    # charge the unknown budget is unknown, NaN, not the sum without that run; the fractions are as above
    blank = pd.concat([runs, fault], ignore_index=True)
    blank["max_evals"] = math.nan
    unknown = _one(report_tables.estimator_summary_table(blank), **{k: v for k, v in HAND.items() if k != "max_evals"})
    for col in plain.index:
        if col.startswith("art_nfev"):
            assert np.isnan(unknown[col]), col
        elif col.startswith("fraction_reached"):
            assert unknown[col] == pytest.approx(with_fault[col], rel=REL, nan_ok=True), col


def test_targets_keyword(runs):
    t = report_tables.estimator_summary_table(runs, targets=(0.5,))
    assert "median_nfev_to_fun_le_5e-01" in t and "median_nfev_to_fun_le_1e-02" not in t
    r = _one(t, **HAND)
    # seed 0 first <= 0.5 at 10 (1:1.0 is above), seed 1 at 1, seed 2 at 80: median 10
    assert r["median_nfev_to_fun_le_5e-01"] == pytest.approx(10.0, rel=REL)


def test_identifiability_spread_of_equally_good_runs(runs, tables):
    t = tables["identifiability"]
    r = _one(t, case="front-to-rear", truth_tire_model="gim", tire_model="gim")
    g = runs[(runs["case"] == "front-to-rear") & (runs["truth_tire_model"] == "gim") & (runs["tire_model"] == "gim")]
    # min fun 1e-7 (hand group seed 0): threshold 1e-6 + 1e-12 keeps hand seeds 0 and 2 (1e-7, 2e-7);
    # bobyqa's funs are 2e-2 ... 2e-5 (k = 2): none kept
    assert r["min_fun"] == pytest.approx(1e-7, rel=REL)
    assert r["n_equally_good"] == 2 and r["n_distinct_equally_good"] == 2
    assert r["std.e_n"] == pytest.approx(np.std([0.30, 0.50], ddof=1), rel=REL)
    assert r["range.e_n"] == pytest.approx(0.20, rel=REL)
    assert r["median_jac_sv.1"] == pytest.approx(1.0, rel=REL)
    assert r["median_jac_rank"] == 6
    assert len(g) == 8 and r["n_runs"] == 8


def test_tables_the_data_does_not_support_are_left_out(runs):
    minimal = runs[["case", "tire_model", "estimator", "seed", "fun", "nfev"]]
    t = report_tables.make_tables(minimal)
    assert set(t) == {"estimator_summary"}
    p = figures.make_plots(minimal, "minimal")
    assert set(p) == {"ecdf_runtime"}   # two estimators, final points only
    one = minimal[minimal["estimator"] == "box_complex"]
    assert figures.make_plots(one, "one estimator, no history") == {}
    assert report_tables.make_tables(runs.drop(columns=[c for c in runs if c.startswith("error.")])).keys() \
        == {"rest_error", "cross_tire", "estimates", "estimator_summary", "identifiability"}


def test_nan_and_strings_are_safe(runs):
    df = runs.copy().astype({"success": object})
    df["success"] = df["success"].map({True: "True", False: "False"})
    df.loc[df.index[:5], "fun"] = np.nan
    df.loc[df.index[:5], "history"] = "garbage;;3:x"
    made = report_tables.make_tables(df)
    assert made["estimator_summary"]["success_rate"].between(0, 1).all()


_UNIT = re.compile(r"\([^)]+\)\s*$")


def _check_figure(fig, name):
    assert fig._suptitle is not None and fig._suptitle.get_text().strip(), name
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            assert _UNIT.search(ax.get_ylabel()), (name, "colorbar", ax.get_ylabel())
            continue
        assert ax.get_title().strip(), name
        assert ax.get_xlabel().strip() and ax.get_ylabel().strip(), name
        if name != "cross_tire":   # heatmap axes are categories; its colorbar carries the unit
            assert _UNIT.search(ax.get_ylabel()), (name, ax.get_ylabel())
            assert _UNIT.search(ax.get_xlabel()) or ax.get_xlabel() in ("parameter", "vehicle") \
                or "index" in ax.get_xlabel(), (name, ax.get_xlabel())
        _, labels = ax.get_legend_handles_labels()
        if labels:   # its own legend, or the figure's one below the panels (the bar figures); one series too
            # (the study's runtime ECDF named no estimator: session 34's probe)
            assert ax.get_legend() is not None or any(set(labels) <= {t.get_text() for t in lg.get_texts()}
                                                      for lg in ax.figure.legends), name


def test_figures_have_titles_labels_units_and_legends(runs):
    figs = figures.make_plots(runs, "synthetic study")
    assert set(figs) == {"parameter_error", "rest_distance_error", "rest_yaw_error", "cross_tire", "ecdf_runtime",
                         "convergence", "identifiability"}
    for name, fig in figs.items():
        _check_figure(fig, name)
    # degrees and dimensionless values on separate panels of the Fig. 4 analogue
    ylabels = {ax.get_ylabel() for ax in figs["parameter_error"].axes}
    assert ylabels == {"estimated − assumed (dimensionless)", "estimated − assumed (deg)"}
    # the distance errors span more than two decades (mismatch x 51): log scale
    assert figs["rest_distance_error"].axes[0].get_yscale() == "log"
    assert figs["ecdf_runtime"].axes[0].get_xscale() == "log"
    lines = [ln for ln in figs["ecdf_runtime"].axes[0].get_lines() if not ln.get_label().startswith("_")]
    assert sorted(ln.get_label() for ln in lines) == ["box_complex", "nlopt_bobyqa"]
    for line in lines:
        y = line.get_ydata()
        assert np.all(np.diff(y) >= 0) and 0 <= y.min() and y.max() <= 1


def test_write_report_writes_every_table_and_figure(runs, tmp_path):
    csv = tmp_path / "runs.csv"
    text = runs.to_csv(index=False)
    csv.write_text(text + "front-to-rear,gim,gim,box_compl", encoding="utf-8")   # a torn last line
    small = runs[runs["case"] == "sapporo-side-impact"]
    csv_small = tmp_path / "small.csv"
    small.to_csv(csv_small, index=False)
    paths = report.write_report(csv_small, tmp_path / "out", "observed side impact")
    names = {p.relative_to(tmp_path / "out").as_posix() for p in paths}
    assert names == {"tables/rest_error.csv", "tables/estimates.csv", "tables/estimator_summary.csv",
                     "tables/identifiability.csv", "plots/rest_distance_error.png", "plots/rest_yaw_error.png",
                     "plots/convergence.png", "plots/identifiability.png",
                     "plots/ecdf_runtime.png"}   # one estimator, but with a history
    for p in paths:
        assert p.exists() and p.stat().st_size > 0
    back = pd.read_csv(tmp_path / "out" / "tables" / "estimates.csv")
    assert back["truth_tire_model"].isna().all()   # observed data: no truth tyre model
    assert math.isclose(report.read_runs(csv)["fun"].notna().sum(), len(runs))
    assert len(report.read_runs(csv)) == len(runs)


def test_figures_drawn_in_worker_processes_equal_the_serial_ones(runs, tmp_path):
    """``workbench run --workers 2`` draws the report's figures in the run's process pool; the
    files must be the same set and the same bytes as drawn serially (an independent path:
    make_plots in this process). Matplotlib's PNG output carries no time stamp, so equal
    inputs give equal bytes."""
    from concurrent.futures import ProcessPoolExecutor

    csv = tmp_path / "runs.csv"
    runs[runs["case"] == "sapporo-side-impact"].to_csv(csv, index=False)
    serial = report.write_report(csv, tmp_path / "serial", "observed side impact")
    with ProcessPoolExecutor(max_workers=2) as pool:
        parallel = report.write_report(csv, tmp_path / "parallel", "observed side impact", pool=pool)
    rel = lambda paths, root: sorted(p.relative_to(root).as_posix() for p in paths)  # noqa: E731
    assert rel(serial, tmp_path / "serial") == rel(parallel, tmp_path / "parallel")
    for p in serial:
        if p.suffix == ".png":
            assert p.read_bytes() == (tmp_path / "parallel" / p.relative_to(tmp_path / "serial")).read_bytes(), p.name


def test_missing_key_columns_and_history_column(runs, tmp_path):
    for dropped in (["truth_tire_model"], ["estimator", "history"], ["tire_model", "objective", "max_evals"]):
        part = runs.drop(columns=dropped)
        assert "estimator_summary" in report_tables.make_tables(part)
        for name, fig in figures.make_plots(part, "partial").items():
            _check_figure(fig, name)
    csv = tmp_path / "no_history.csv"
    runs.drop(columns=["history"]).to_csv(csv, index=False)
    assert "history" not in report.read_runs(csv)


def test_tables_do_not_depend_on_the_order_the_rows_arrived_in(runs, tmp_path):
    """Rows arrive as runs finish (another order with --workers 2 or after --resume), and a mean summed
    in arrival order differed in its last digit between two runs of one experiment (session 27's
    probe: 0.22275763643927451 against ...745). read_runs puts the rows in the order of their keys,
    so the same rows in reversed and shuffled order give the same tables bit for bit."""
    paths = []
    for k, order in enumerate((np.arange(len(runs)), np.arange(len(runs))[::-1],
                               np.random.default_rng(0).permutation(len(runs)))):
        p = tmp_path / f"runs{k}.csv"
        runs.iloc[order].to_csv(p, index=False)
        paths.append(p)
    made = [report_tables.make_tables(report.read_runs(p)) for p in paths]
    for other in made[1:]:
        assert list(other) == list(made[0])
        for name in made[0]:
            pd.testing.assert_frame_equal(other[name], made[0][name], check_exact=True)


def test_identifiability_legend_counts_each_problems_own_parameters():
    """Session 28's benchmark probe: with a 10-parameter case beside an 11-parameter one, the legend
    said "rank 6 of 11" for the first (the count of the experiment's widest singular-value set). The
    reference is each case's own parameter count, its number of singular values (10 and 11 here)."""
    from workbench.studies.figures import identifiability_figure

    rows = []
    for s in SEEDS:
        a = _row("front-to-rear", "gim", "gim", "box_complex", s)
        b = _row("wider", "gim", "gim", "box_complex", s)
        b["jac_sv.11"], b["jac_rank"] = 1e-7, 7
        b["jac_sv.7"] = 1e-6
        rows += [a, b]
    fig = identifiability_figure(pd.DataFrame(rows), "t")
    labels = {ax.get_title(): [t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes
              if ax.get_legend() is not None}
    texts = [t for ts in labels.values() for t in ts]
    assert any("rank 6 of 10" in t for t in texts) and any("rank 7 of 11" in t for t in texts), labels


def test_runs_without_an_estimate_are_counted_and_left_out_of_identifiability():
    """Session 28's benchmark probe: runs whose best candidate was penalised (no usable simulation in
    the bounds) showed the penalty as their best objective with nothing to say so, and the
    identifiability table counted them 6 of 6 "equally good" with zero spread (their x is the start).
    Here two of four seeds are such runs (usable false, fun the penalty 6e6, x the start): the summary
    counts 2 unusable and the identifiability table keeps only the other two."""
    rows = []
    for s in SEEDS:
        r = _row("front-to-rear", "gim", "gim", "box_complex", s)
        r["usable"] = s < 2
        if s >= 2:
            r["fun"], r["history"] = 6e6, "1:6000000.0"
            for p in PARAMS:
                r[f"x.{p}"] = 0.5
        rows.append(r)
    t = report_tables.make_tables(pd.DataFrame(rows))
    assert t["estimator_summary"].iloc[0]["n_unusable"] == 2
    assert t["identifiability"].iloc[0]["n_runs"] == 2


def test_ecdf_leaves_out_the_problems_no_run_reached_and_says_so():
    """Session 28's benchmark probe: with a wls problem of noisy data (a chi-square near 130, never
    near the absolute targets) pooled beside a paper-objective one, every ECDF line was capped at 0.5
    and nothing said why; session 35's found the fix, leaving out every wls problem, hid a noise-free
    one that least squares reached and BOBYQA did not. The rule now: a problem no run reached the
    loosest target on is left out, whatever its objective. References: the same figure drawn from the
    paper-objective rows alone gives the same lines, and the title names the one problem left out; a
    wls problem that one estimator reaches stays in (its lines differ from the paper rows' alone); an
    experiment no run reached anything on has no ECDF."""
    from workbench.studies.figures import ecdf_runtime_figure

    paper = [_row("front-to-rear", "gim", "gim", est, s) for est in ESTIMATORS for s in SEEDS]
    wls = [{**_row("tracked", "gim", "gim", est, s), "objective": "wls", "fun": 130.0 + s,
            "history": "1:900.0;1000:130.0"} for est in ESTIMATORS for s in SEEDS]
    mixed = ecdf_runtime_figure(pd.DataFrame(paper + wls), "t")
    alone = ecdf_runtime_figure(pd.DataFrame(paper), "t")

    def lines(fig):
        return {ln.get_label(): ln.get_ydata().tolist() for ln in fig.axes[0].get_lines()
                if not ln.get_label().startswith("_")}
    assert lines(mixed) == lines(alone) and max(max(v) for v in lines(mixed).values()) > 0
    assert "1 problem left out: no run reached 1e-02 there" in mixed.axes[0].get_title()
    assert "left out" not in alone.axes[0].get_title()
    assert ecdf_runtime_figure(pd.DataFrame(wls), "t") is None
    # noise-free wls data: the first estimator reaches 1e-30 at 200 evaluations, the others stay at 4
    clean = [{**w, "fun": 1e-30 if w["estimator"] == ESTIMATORS[0] else 4.0,
              "history": "1:900.0;200:1e-30" if w["estimator"] == ESTIMATORS[0] else "1:900.0;1000:4.0"}
             for w in wls]
    both = ecdf_runtime_figure(pd.DataFrame(paper + clean), "t")
    assert "left out" not in both.axes[0].get_title()
    assert lines(both) != lines(alone)


def test_an_ecdf_with_a_faulted_run_names_it_and_keeps_the_simplex_axis():
    """Session 38's probe: a run that ended in an estimator's fault (no fun, no nfev, no history, no x)
    set off the note "runs without history: final nfev (upper bound)", which it is not, and took away
    the simplex-gradient axis (n read as the count of estimates in every row). Now the note says a run
    without a result counts as reaching no target, and n is the unknowns of the runs that have them."""
    from workbench.studies.figures import ecdf_runtime_figure

    rows = [_row("front-to-rear", "gim", "gim", est, s) for est in ESTIMATORS for s in SEEDS]
    fault = {**rows[0], "seed": 99, "fun": float("nan"), "nfev": float("nan"), "history": "",
             "message": "estimator fault: raised ValueError"}
    for p in PARAMS:
        fault[f"x.{p}"] = float("nan")
    fig = ecdf_runtime_figure(pd.DataFrame(rows + [fault]), "t")
    title = fig.axes[0].get_title()
    assert "1 run without a result (a fault): counted as reaching no target" in title, title
    assert "upper bound" not in title
    assert any(f"n = {len(PARAMS)}" in a.get_xlabel() for a in fig.axes[0].child_axes), "no simplex axis"


def test_beyond_ten_series_the_paired_shades_differ_in_line_style():
    """Session 31's probe: in the 20-estimator benchmark's ECDF the dark and light shade of one tab20
    hue could not be told apart. Each pair (2k, 2k + 1) now differs in colour AND line style; ten or
    fewer series stay solid, their tab10 colours distinct."""
    from workbench.studies.figures import _series_colours, _series_dashes

    many = [f"e{i}" for i in range(20)]
    colours, dashes = _series_colours(many), _series_dashes(many)
    assert all(dashes[many[2 * k]] != dashes[many[2 * k + 1]] for k in range(10))
    assert len({(colours[n], str(dashes[n])) for n in many}) == 20
    few = ["a", "b", "c"]
    assert set(_series_dashes(few).values()) == {"-"} and len(set(_series_colours(few).values())) == 3


def test_rest_error_panels_share_one_scale(runs):
    """Session 34's probe: each panel of the rest-error figures had its own y scale, so bars of 0.5 mm
    and 1.5 mm looked alike across panels. Every panel of both figures now has the same y limits."""
    figs = figures.make_plots(runs, "synthetic study")
    for name in ("rest_distance_error", "rest_yaw_error"):
        limits = {tuple(ax.get_ylim()) for ax in figs[name].axes}
        assert len(limits) == 1, (name, limits)


def test_identifiability_counts_a_run_repeated_by_seeds_once(runs):
    """Session 39's probe: a deterministic estimator's three seeds (one run three times) were 3 "equally good
    solutions" with a spread of 0, read as a well-determined parameter. The hand group's seed 0 row copied
    twice under other seeds (identical x): n_equally_good counts the copies, n_distinct_equally_good and the
    spread do not (the std of the two distinct solutions, 0.30 and 0.50, as in the test above)."""
    g = runs[(runs["case"] == "front-to-rear") & (runs["truth_tire_model"] == "gim") & (runs["tire_model"] == "gim")]
    best = g.loc[[g["fun"].idxmin()]]
    copies = pd.concat([best.assign(seed=100), best.assign(seed=101)])
    t = report_tables.identifiability_table(pd.concat([runs, copies], ignore_index=True))
    r = _one(t, case="front-to-rear", truth_tire_model="gim", tire_model="gim")
    assert r["n_equally_good"] == 4 and r["n_distinct_equally_good"] == 2
    assert r["std.e_n"] == pytest.approx(np.std([0.30, 0.50], ddof=1), rel=REL)
    # ... and the Jacobian medians are over the distinct ones too (session 40's probe: the copies outvoted
    # the other solution): the other solution's first singular value set to 3, the best's is 1: median 2
    other = g[(g["fun"] <= 10 * g["fun"].min()) & (g.index != best.index[0])].index
    assert len(other) == 1
    more = runs.copy()
    more.loc[other, "jac_sv.1"] = 3.0
    t = report_tables.identifiability_table(pd.concat([more, copies], ignore_index=True))
    r = _one(t, case="front-to-rear", truth_tire_model="gim", tire_model="gim")
    assert r["median_jac_sv.1"] == pytest.approx(2.0, rel=REL)


def test_case_names_that_look_like_numbers_or_na_are_kept_as_written(tmp_path):
    """Session 41's probe: pandas read a case "007" as the integer 7 (pooled with a case "7": one group of
    8 runs, exit 0) and a case "NA" as NaN (an empty name in every table). The reference: the names as the
    rows hold them, so each of the four cases keeps its own four seeds' group of the estimates table."""
    names = ["7", "007", "NA", "nan"]
    rows = [_row(n, "gim", "gim", "box_complex", s) for n in names for s in SEEDS]
    path = tmp_path / "runs.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    df = report.read_runs(path)
    assert sorted(df["case"].unique()) == sorted(names)
    est = report_tables.make_tables(df)["estimator_summary"]
    assert sorted(est["case"]) == sorted(names) and (est["n_runs"] == len(SEEDS)).all(), est[["case", "n_runs"]]
    # an empty key cell (observed data: no truth tyre model) stays an empty name, not "nan"
    rows[0]["truth_tire_model"] = np.nan
    pd.DataFrame(rows).to_csv(path, index=False)
    assert report.read_runs(path)["truth_tire_model"].tolist().count("") == 1
