"""The experiment runner crosses impact models (workbench/studies/impact_cross.py, docs/experiments.md).

A small cross (two truth impact models x two estimating ones, one seed, a budget
of 60 evaluations) on the front-to-rear study case: what is checked is that the
data are made with the truth model and estimated with the fit model, and that
the cross_impact table is written; the estimates themselves are not judged (60
evaluations are far from converged; the study is experiments/impact-models.toml).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import impact_models
from workbench.cases.case import load_case
from workbench.cli import main
from workbench.physics.model import CaseModel
from workbench.studies.experiment import load_experiment, run_experiment

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "experiments" / "cases" / "impact-study" / "front-to-rear.toml"
EXPERIMENT = f"""format = 1
name = "impact-cross-test"
cases = ["{CASE}"]
truth_tire_models = ["gim"]
tire_models = ["gim"]
truth_impact_models = ["ishikawa", "impulse"]
impact_models = ["ishikawa", "impulse"]
cross = "full"
seeds = [0]
budgets = [60]
objective = "paper"
identifiability = false

[impact_truth.impulse]
restitution = 0.3
contact_friction = 0.4
"""


def _delta_v_kmh(case, names, x) -> np.ndarray:
    """|v_after - v_before| of each vehicle's CG (km/h), by CaseModel: an independent path to the runner's."""
    model = CaseModel(case, "gim", names)
    sim = model.simulate(np.atleast_2d(x))
    out = []
    for i, v in enumerate(case.vehicles):
        s = v.impact_state
        pre = np.array([s.speed * math.cos(s.course), s.speed * math.sin(s.course)])
        out.append(np.hypot(*(sim.post_impact[0, i, 3:5] - pre)) * 3.6)
    return np.array(out)


def test_runner_crosses_impact_models_and_writes_the_table(tmp_path):
    """Every (truth, fit) pair runs once; a fit model estimates its own parameters (x.e_n or x.restitution,
    never both); the true delta-V of each truth model equals an independent simulation of the case's [truth]
    with that model's parameters (ishikawa: e_n 0.2, e_t 0.1 of the case; impulse: the experiment's 0.3/0.4),
    to 1e-9 relative (the same arithmetic by another path); the two truth models' delta-V differ (so the data
    were made with different models); tables/cross_impact.csv has one row per pair; --resume reruns nothing."""
    path = tmp_path / "exp.toml"
    path.write_text(EXPERIMENT)
    out = run_experiment(path, tmp_path / "out", progress=False, plots=False)   # --no-plots: tables only
    assert (out / "tables" / "cross_impact.csv").exists() and not list(out.glob("plots/*.png"))
    runs = pd.read_csv(out / "runs.csv")
    assert sorted(zip(runs["truth_impact_model"], runs["impact_model"])) == sorted(
        [(t, f) for t in ("ishikawa", "impulse") for f in ("ishikawa", "impulse")])
    for _, row in runs.iterrows():
        own, other = ("x.e_n", "x.restitution") if row["impact_model"] == "ishikawa" else ("x.restitution", "x.e_n")
        assert np.isfinite(row[own]) and np.isnan(row[other]), row["impact_model"]
    case = load_case(CASE)
    names = list(case.parameters)
    truth = np.array([case.truth[n] for n in names])
    expected = {"ishikawa": _delta_v_kmh(case, names, truth)}
    imp = impact_models.use(case, "impulse", values={"restitution": 0.3, "contact_friction": 0.4})
    imp_names = [n for n in names if n not in ("e_n", "e_t")]
    expected["impulse"] = _delta_v_kmh(imp, imp_names, np.array([case.truth[n] for n in imp_names]))
    assert abs(expected["ishikawa"][0] - expected["impulse"][0]) > 0.1
    for _, row in runs.iterrows():
        got = [row["true_delta_v_kmh.A"], row["true_delta_v_kmh.B"]]
        np.testing.assert_allclose(got, expected[row["truth_impact_model"]], rtol=1e-9)
        assert row["true_speed_kmh.A"] == pytest.approx(50.0)
    table = pd.read_csv(out / "tables" / "cross_impact.csv")
    assert len(table) == 4 and {"median_delta_v_kmh_error.A", "median_speed_kmh_error.A",
                                "median_rest_distance_error_m"} <= set(table.columns)
    before = (out / "runs.csv").read_bytes()  # --resume knows every (truth, fit) pair as done: nothing reruns
    run_experiment(path, out, resume=True, force=True, progress=False)   # ... and draws the figures
    assert (out / "runs.csv").read_bytes() == before
    assert (out / "plots" / "cross_impact.png").exists()


def test_same_cross_pairs_each_truth_model_with_itself(tmp_path):
    """cross = "same": the diagonal only (2 runs for 2 models), as for tyre models."""
    path = tmp_path / "exp.toml"
    path.write_text(EXPERIMENT.replace('cross = "full"', 'cross = "same"'))
    tasks = load_experiment(path).tasks()
    assert [(t["truth_impact_model"], t["impact_model"]) for t in tasks] == [("ishikawa", "ishikawa"),
                                                                            ("impulse", "impulse")]


@pytest.mark.parametrize("edit, key", [
    (('impact_models = ["ishikawa", "impulse"]', 'impact_models = ["ishikawa", "impuls"]'), "impact_models"),
    (("contact_friction = 0.4", "friction = 0.4"), "impact_truth.impulse.friction"),
    (("restitution = 0.3", "restitution = 3.0"), "impact_truth.impulse.restitution"),
    (("[impact_truth.impulse]", "[impact_truth.smac]"), "impact_truth.smac"),
    (('impact_models = ["ishikawa", "impulse"]', 'impact_models = ["crash3"]'), "cases[0]"),
])
def test_bad_impact_keys_exit_2(tmp_path, capsys, edit, key):
    """An unknown impact model, a parameter the model does not have or out of its range, a truth table for a
    model that makes no data, crash3 on a case without crush tables: exit 2 naming the key, nothing run."""
    text = EXPERIMENT.replace(*edit)
    if key == "cases[0]":
        text = text.replace(str(CASE), str(ROOT / "experiments" / "cases" / "front-to-rear.toml"))
    path = tmp_path / "exp.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {key}:" in err and "Traceback" not in err, err
    assert not (tmp_path / "out" / "runs.csv").exists()


def test_the_figure_draws_each_estimators_pairs_in_panels_of_their_own():
    """Session 41's probe: with two estimators each heatmap cell held the last table row of its pair, the
    other estimator's values drawn over and nothing on the figure naming which. Made-up rows (not physics):
    each estimator's median rest error per pair is set by hand (box 0.5 + 0.1 i, bobyqa 0.01 + 0.001 i over
    the pairs i), and each row of panels must show its own estimator's four values, its title naming it."""
    from workbench.studies.impact_cross import cross_impact_figure

    rows = []
    pairs = [(t, f) for t in ("ishikawa", "impulse") for f in ("ishikawa", "impulse")]
    for est, (base, step) in {"box_complex": (0.5, 0.1), "nlopt.ln_bobyqa": (0.01, 0.001)}.items():
        for i, (t, f) in enumerate(pairs):
            row = {"case": "front-to-rear", "truth_tire_model": "gim", "tire_model": "gim", "estimator": est,
                   "objective": "paper", "max_evals": 60, "seed": 0, "success": True, "impact_physical": True,
                   "truth_impact_model": t, "impact_model": f, "rest_distance_error_m": base + step * i}
            for v in "AB":
                row.update({f"delta_v_kmh.{v}": 10.0, f"true_delta_v_kmh.{v}": 10.0 + i,
                            f"speed_kmh.{v}": 50.0, f"true_speed_kmh.{v}": 50.0})
            rows.append(row)
    fig = cross_impact_figure(pd.DataFrame(rows), "test")
    rest_panels = [ax for ax in fig.axes if "median rest error" in ax.get_title()]
    assert len(rest_panels) == 2
    for est, (base, step) in {"box_complex": (0.5, 0.1), "nlopt.ln_bobyqa": (0.01, 0.001)}.items():
        ax = next(a for a in rest_panels if est in a.get_title())
        assert sorted(float(t.get_text()) for t in ax.texts) == pytest.approx(
            sorted(float(f"{base + step * i:.2g}") for i in range(4)))
