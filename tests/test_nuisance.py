"""Assumptions as nuisance parameters (docs/case-format.md, "Parameter names"): masses and yaw
inertias addressed like any parameter, and the coverage study (workbench/studies/coverage.py)
that draws them from their priors. A few seconds, but the coverage study: about 15 s.
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workbench.cases.addressing import addressable, unit_of
from workbench.cases.case import load_case
from workbench.cli import main
from workbench.fit.objective import CaseProblem
from workbench.physics.model import CaseModel

ROOT = Path(__file__).resolve().parents[1]
TRACKED = ROOT / "experiments" / "cases" / "front-to-rear-tracked.toml"


def _with_mass_parameters(case):
    params = dict(case.parameters)
    params.update({"A.mass": (1000.0, 1500.0), "A.yaw_inertia": (1500.0, 2300.0), "B.mass": (900.0, 1500.0)})
    return dataclasses.replace(case, parameters=params)


def test_mass_names_are_addressed_in_their_units():
    """`<id>.mass` (kg) and `<id>.yaw_inertia` (kg m^2) are parameter names with the vehicle's
    written values (the case file's numbers)."""
    case = load_case(TRACKED)
    names = addressable(case)
    assert names["A.mass"] == 1250.0 and names["B.yaw_inertia"] == 1750.0
    assert unit_of("A.mass") == "kg" and unit_of("B.yaw_inertia") == "kg m^2"


def test_a_mass_parameter_gives_the_case_with_that_mass_written():
    """Residuals of candidates that vary A's mass and yaw inertia and B's mass equal, to round-off,
    those of the cases with those values written in the vehicle tables (an independent path: the
    axle loads and the tyre parameters resolved from scratch for the written mass, where the
    parameter path scales them, CaseModel.vehicle_constants), through both the compiled kernel
    and the numpy reference; a candidate at the written masses gives bit for bit the residuals of
    the problem without mass parameters. Tolerance 1e-9 relative: the two paths differ only in
    the order of a few floating-point operations per step."""
    case = load_case(TRACKED)
    varied = _with_mass_parameters(case)
    problem = CaseProblem(varied, "gim", "wls")
    plain = CaseProblem(case, "gim", "wls")
    x0 = problem.model.x0
    assert np.array_equal(problem.residuals(x0[None, :]), plain.residuals(plain.model.x0[None, :]))
    cols = [problem.names.index(n) for n in ("A.mass", "A.yaw_inertia", "B.mass")]
    for values in ((1400.0, 2100.0, 1200.0), (1100.0, 1900.0, 1000.0)):
        x = x0.copy()
        x[cols] = values
        written = dataclasses.replace(case, vehicles=(
            dataclasses.replace(case.vehicles[0], mass=values[0], yaw_inertia=values[1]),
            dataclasses.replace(case.vehicles[1], mass=values[2])))
        ref = CaseProblem(written, "gim", "wls").residuals(plain.model.x0[None, :])[0]
        got = problem.residuals(x[None, :])[0]
        assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref)), values
        assert np.max(np.abs(problem.residuals_reference(x[None, :])[0] - ref)) <= 1e-9 * np.max(np.abs(ref))
        veh, fz, tire_p = problem.model.vehicle_constants(problem.model.value_matrix(x[None, :]))
        m = CaseModel(written, "gim")
        assert np.allclose(veh, m.veh) and np.allclose(fz, m.fz) and np.allclose(tire_p, m.tire_p, rtol=1e-12)


def test_impact_with_mass_parameters_conserves_momentum():
    """The impact with candidate masses conserves the linear momentum of the two cars (the impulse
    is internal): sum m_i v_i after = before, within 1e-9 of the momentum (round-off)."""
    case = _with_mass_parameters(load_case(TRACKED))
    model = CaseModel(case, "gim")
    X = np.repeat(model.x0[None, :], 3, axis=0)
    X[1, model.param_names.index("A.mass")] = 1450.0
    X[2, model.param_names.index("B.mass")] = 950.0
    v = model.value_matrix(X)
    _, post = model.impact(v)
    c = model._cols
    for k in range(3):
        mass = v[k, c["mass"]]
        speed, course = v[k, c["speed"]], v[k, c["course"]]
        before = (mass[:, None] * np.stack([speed * np.cos(course), speed * np.sin(course)], -1)).sum(0)
        after = (mass[:, None] * post[k, :, 3:5]).sum(0)
        assert np.allclose(after, before, atol=1e-9 * np.abs(before).max()), k


def _study(tmp_path, **over):
    text = (ROOT / "experiments" / "coverage.toml").read_text()
    text = text.replace('case = "cases/coverage-front-to-rear.toml"',
                        f'case = "{ROOT / "experiments" / "cases" / "coverage-front-to-rear.toml"}"')
    for k, v in over.items():
        if not any(line.split("=")[0].strip() == k for line in text.splitlines()):
            text += f"\n{k} = {v}\n"
        text = "\n".join(f"{k} = {v}" if line.split("=")[0].strip() == k else line for line in text.splitlines())
    p = tmp_path / "coverage.toml"
    p.write_text(text)
    return p


def test_small_coverage_study(tmp_path, capsys):
    """A small fixed study (3 synthetic cases, 6 speed intervals; 18 walkers x 400 steps): the
    truths are drawn from the priors (nuisances differ from the assumed values), the data are made
    at a quarter of the fit's step, the rates in coverage.json are the counts of coverage.csv
    (recounted here from the intervals and the truths), and at least 5 of the 6 95 % intervals
    cover the truth: a calibrated interval misses twice or more in 6 with probability 3 %, so a
    failure says the intervals are too narrow (e.g. nuisances held at their assumed values)."""
    out = tmp_path / "cov"
    study = _study(tmp_path, cases=3, walkers=18, steps=400, burn=150, starts=2)
    assert main(["coverage", str(study), "--out", str(out), "--quiet"]) == 0
    rows = pd.read_csv(out / "coverage.csv")
    record = json.loads((out / "coverage.json").read_text())
    assert len(rows) == 6 and record["data_dt"] == 0.0025 and record["fit_dt"] == 0.01
    assert record["speed_is"] == "impact speed, just before the impulse"
    for level in ("68", "95"):
        inside = (rows[f"low_{level}"] <= rows["truth_kmh"]) & (rows["truth_kmh"] <= rows[f"high_{level}"])
        assert (inside == rows[f"in_{level}"]).all()
        assert record["coverage"][level]["covered"] == int(inside.sum())
    assert (rows["truth.impact.x"] != 2.0).all() and rows["truth.A.mass"].std() > 0
    assert record["coverage"]["95"]["covered"] >= 5
    assert (out / "coverage.png").stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "95 % intervals" in printed
    # session 38's probe: the verdicts read as the method's with every chain unconverged; the summary now
    # says what they rest on whenever a chain is not converged (400 steps here: some are, some are not)
    n = record["chains_not_converged"]
    assert (f"these rates rest on {n} of 3 chains not converged" in printed) == (n > 0), printed


def test_bad_coverage_study_exits_2_naming_every_problem(tmp_path, capsys):
    """A study file with four faults (no cases, an unknown tyre model, an odd walker count, a speed
    among the held parameters) exits 2 with one line for each, naming the key, and writes nothing."""
    study = _study(tmp_path, cases=0, tire='"gimm"', walkers=17, held='["A.speed_kmh"]')
    out = tmp_path / "cov"
    assert main(["coverage", str(study), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all("error" in e for e in err)
    for key in ("cases", "tire", "walkers", "held"):
        assert any(f": {key}: " in e for e in err), (key, err)
    assert not out.exists()


def test_a_refused_data_dt_or_steps_is_said_once(tmp_path, capsys):
    """Session 30's probe: data_dt = -1 gave its own message and then "data_dt: must be a finite
    number, not nan" (the walker's placeholder checked again); steps = 0 a second line about burn."""
    for over, key in (({"data_dt": "-1"}, "data_dt"), ({"steps": "0"}, "steps")):
        study = _study(tmp_path, **over)
        assert main(["coverage", str(study), "--out", str(tmp_path / "cov")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f": {key}: " in err[0], err
    # session 41's probe: the fit's own step (0.01 s) was taken, though the data must come from a finer one
    assert main(["coverage", str(_study(tmp_path, data_dt="0.01")), "--out", str(tmp_path / "cov")]) == 2
    assert "0.01 s is the fit's own step" in capsys.readouterr().err


def test_the_figure_of_a_one_vehicle_study_speaks_of_initial_speeds():
    """Session 30's probe: a one-vehicle case's coverage figure said "impact speed", and its case
    axis had ticks at 0.25. The speed is named as `speed` and `posterior` name it; ticks are whole."""
    import types

    from workbench.studies.coverage import figure

    rows = [{"vehicle": "A", "truth_kmh": 50.0, "low_95": 45.0, "high_95": 55.0, "low_68": 48.0, "high_68": 52.0,
             "median_kmh": 50.5, "in_95": True, "in_68": True} for _ in range(3)]
    study = types.SimpleNamespace(title="t", data_dt=0.0025)
    fig = figure(study, rows, one_vehicle=True)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "A initial speed (t = 0) - truth, km/h" and "initial speed (t = 0)s" in fig._suptitle.get_text()
    fig.canvas.draw()
    assert all(float(t).is_integer() for t in ax.get_xticks())
    two = figure(study, rows)
    assert two.axes[0].get_ylabel() == "A impact speed - truth, km/h"


def test_an_interrupted_coverage_study_resumes_to_the_same_result(tmp_path, monkeypatch, capsys):
    """Ctrl-C during case 3 of 4 lost the two finished ones (the folder was never made). Each case
    is now kept in DIR/cases.jsonl as it ends (a line torn by a kill, written here by hand, is cut on
    resuming); the same command again is exit 2 naming --resume;
    with --resume cases 0 and 1 are not run again (their draws replayed, so case 2 gets the draws it
    would have had) and coverage.csv equals an uninterrupted run's, bit for bit apart from the
    wall times. The MCMC of each case is stubbed (rows made from the case's own draws, which is
    what resuming must keep in step); another --seed is refused as other settings."""
    from workbench.studies import coverage as cov

    ran = []

    def fake(study, case, k, rng):
        truth = cov.draw_truth(case, rng)
        noise_seed = int(rng.integers(2 ** 31))
        if k == 2 and not ran.count("resumed"):
            raise KeyboardInterrupt
        ran.append(k)
        rows = []
        for v in case.vehicles:
            t = truth[f"{v.id}.speed_kmh"]
            rows.append({"case": k, "vehicle": v.id, "truth_kmh": t, "median_kmh": t + 0.1 * noise_seed / 2 ** 31,
                         "low_68": t - 1, "high_68": t + 1, "low_95": t - 2, "high_95": t + 2, "in_68": True,
                         "in_95": True, "converged": True, "noise_seed": noise_seed, "wall_time_s": 0.0,
                         **{f"truth.{n}": x for n, x in truth.items()}})
        return rows, truth

    monkeypatch.setattr(cov, "one_case", fake)
    study = _study(tmp_path, cases=4)
    whole = tmp_path / "whole"
    ran.append("resumed")
    assert main(["coverage", str(study), "--out", str(whole), "--quiet"]) == 0
    ran.clear()
    out = tmp_path / "cov"
    assert main(["coverage", str(study), "--out", str(out), "--quiet"]) == 130
    assert ran == [0, 1] and "--resume" in capsys.readouterr().err
    assert len((out / "cases.jsonl").read_text().splitlines()) == 2
    with open(out / "cases.jsonl", "a", encoding="utf-8") as fh:
        fh.write('{"case": 2, "rows": [{"ca')        # the line a kill would tear
    assert main(["coverage", str(study), "--out", str(out), "--quiet"]) == 2
    assert "holds 2 finished case(s) of an earlier run: --resume goes on" in capsys.readouterr().err
    ran[:] = ["resumed"]
    assert main(["coverage", str(study), "--out", str(out), "--quiet", "--resume"]) == 0
    assert ran == ["resumed", 2, 3]
    pd.testing.assert_frame_equal(pd.read_csv(out / "coverage.csv"), pd.read_csv(whole / "coverage.csv"))
    # the cases' own sampling times, kept and new, summed (wall_time_s is the resumed run's alone)
    table = pd.read_csv(out / "coverage.csv").drop_duplicates("case")
    record = json.loads((out / "coverage.json").read_text())
    assert record["sampling_time_s"] == pytest.approx(float(table["wall_time_s"].sum()), rel=1e-9)
    assert main(["coverage", str(study), "--out", str(out), "--quiet", "--resume", "--seed", "7"]) == 2
    assert "other settings (seed differ" in capsys.readouterr().err
    # session 33's probe: --resume with fewer --cases than are finished left them out without a word
    capsys.readouterr()
    assert main(["coverage", str(study), "--out", str(out), "--quiet", "--resume", "--cases", "3"]) == 0
    record = json.loads((out / "coverage.json").read_text())
    assert record["cases"] == 3 and any("1 finished case(s) beyond --cases 3" in w for w in record["warnings"])


def test_coverage_says_whether_the_rate_is_consistent_with_the_nominal_level():
    """Session 28's posterior probe: `meets_target` asks whether the rate itself lies in the issue's
    band (93-97 % for 95 % intervals), which 12 intervals can never do and a calibrated interval does
    at 60 intervals only 63 % of the time (binomial, computed independently with scipy). Beside it,
    `consistent_with_nominal`: 95 % inside the rate's Clopper-Pearson interval. Reference values:
    12 of 12 covered, Clopper-Pearson lower bound 0.025^(1/12) = 0.735 < 0.95, consistent though not
    in the band; 50 of 60, upper bound below 0.95, not consistent; 57 of 60 both."""
    from scipy.stats import binom

    from workbench.studies.coverage import summarise

    assert binom.cdf(58, 60, 0.95) - binom.cdf(55, 60, 0.95) == pytest.approx(0.628, abs=1e-3)

    def rows(k, n):
        return [{"in_68": i < k, "in_95": i < k} for i in range(n)]
    s = summarise(rows(12, 12))["95"]
    assert s["rate_interval_95"][0] == pytest.approx(0.025 ** (1 / 12), rel=1e-9)
    assert (s["meets_target"], s["consistent_with_nominal"]) == (False, True)
    s = summarise(rows(50, 60))["95"]
    assert s["rate_interval_95"][1] < 0.95 and (s["meets_target"], s["consistent_with_nominal"]) == (False, False)
    s = summarise(rows(57, 60))["95"]
    assert (s["meets_target"], s["consistent_with_nominal"]) == (True, True)


def test_coverage_and_the_posterior_count_speeds_given_in_mph(tmp_path, capsys):
    """Session 32's probe: docs/case-format.md accepts speeds in mph wherever km/h are, but `coverage`
    counted only '<id>.speed_kmh' parameters: car A's speed in mph was left out of the rates without a
    word (with both in mph, exit 2 "estimates no impact speed"), and `posterior` showed no truth for a
    [truth] in mph. The case's A speed is written in mph here (bounds 25-37.5 mph, 40.2-60.4 km/h):
    both cars are counted, A's truth_kmh is the drawn mph value x 1.609344 (1 mph = 1.609344 km/h
    exactly, by definition), and the posterior gives A's truth in km/h."""
    src = (ROOT / "experiments" / "cases" / "coverage-front-to-rear.toml").read_text()
    assert src.count("speed_kmh = 50.0") == 1 and '"A.speed_kmh" = [40.0, 60.0]' in src
    import shutil

    shutil.copy(ROOT / "experiments" / "cases" / "front-to-rear-tracked.trajectory.csv", tmp_path)
    case = tmp_path / "mph.toml"
    case.write_text(src.replace("speed_kmh = 50.0", "speed_mph = 31.0").replace(
        '"A.speed_kmh" = [40.0, 60.0]', '"A.speed_mph" = [25.0, 37.5]'))
    study = _study(tmp_path, cases=1, walkers=18, steps=60, burn=20, starts=1)
    study.write_text(study.read_text().replace(str(ROOT / "experiments" / "cases" / "coverage-front-to-rear.toml"),
                                               str(case)))
    out = tmp_path / "cov"
    assert main(["coverage", str(study), "--out", str(out), "--quiet"]) == 0
    rows = pd.read_csv(out / "coverage.csv")
    assert sorted(rows.vehicle) == ["A", "B"]
    a = rows[rows.vehicle == "A"].iloc[0]
    assert a["truth_kmh"] == pytest.approx(a["truth.A.speed_mph"] * 1.609344, rel=1e-12)
    from workbench.cases.case import in_unit, load_case   # what coverage and the posterior's truth read

    # the posterior's truth of A (fit/posterior.py reads Case.truth_value of "A.speed_kmh"): a [truth]
    # in mph, in km/h (this case draws its truths, so one is given here)
    import dataclasses

    mph = dataclasses.replace(load_case(case), truth={"A.speed_mph": 31.0})
    assert mph.truth_value("A.speed_kmh") == pytest.approx(31.0 * 1.609344, rel=1e-12)

    assert in_unit({"A.speed_mph": 31.0}, "A.speed_kmh") == pytest.approx(31.0 * 1.609344, rel=1e-12)
    assert in_unit({"A.speed_kmh": 50.0}, "A.speed_mph") == pytest.approx(50.0 / 1.609344, rel=1e-12)
    assert in_unit({"A.speed_kmh": 50.0}, "B.speed_kmh") is None


def test_coverage_warns_of_noise_the_case_does_not_state_and_draws_any_accepted_prior(tmp_path, capsys):
    """Session 34's probe: (1) the shipped study put 1 deg of noise on rest headings whose stated sigma
    was 0.5 deg (the data then carry noise the likelihood does not state), without a word; the
    case now states 1 deg, and a study whose noise differs warns, naming the sigmas. (2) A prior the
    loader accepts (mean up to 3 sd outside a bound) stopped the study at the case that drew it
    (1000 redraws); it is drawn by the inverse distribution function there: 2000 draws of a prior
    N(1.115, 0.04) on [0.5, 1] all inside, their mean within 3 standard errors of the truncated
    normal's (scipy.stats.truncnorm, an independent computation). (3) `starts = -1` was exit 1."""
    import scipy.stats

    from workbench.studies.coverage import draw_truth, load_study, noise_warnings

    study, case = load_study(_study(tmp_path))
    assert noise_warnings(study, case) == []          # the shipped study: its noise is the case's sigmas
    off, case = load_study(_study(tmp_path, noise="{ xy = 0.03, yaw_deg = 2.0 }"))
    w = noise_warnings(off, case)
    assert len(w) == 1 and w[0].startswith("noise yaw_deg = 2 deg, but the case states rest sigma_yaw_deg of A 1, "
                                           "rest sigma_yaw_deg of B 1, tracked sigma_yaw_deg 1 deg"), w
    import dataclasses

    edge = dataclasses.replace(case, parameters={"A.friction": (0.5, 1.0)}, priors={"A.friction": (1.115, 0.04)})
    rng = np.random.default_rng(0)
    v = np.array([draw_truth(edge, rng)["A.friction"] for _ in range(2000)])
    ref = scipy.stats.truncnorm((0.5 - 1.115) / 0.04, (1.0 - 1.115) / 0.04, loc=1.115, scale=0.04)
    assert ((v >= 0.5) & (v <= 1.0)).all()
    assert abs(v.mean() - ref.mean()) < 3 * ref.std() / np.sqrt(len(v)), (v.mean(), ref.mean())
    assert main(["coverage", str(_study(tmp_path, starts=-1)), "--out", str(tmp_path / "c")]) == 2
    assert "starts: must not be negative" in capsys.readouterr().err
