"""`workbench diagnose`: finding an undeclared effect in the residual (docs/diagnosis.md).

Data are made with `workbench synth` (in memory: make_synthetic) from the scenario cases
in experiments/cases/diagnosis/: tracked CG positions and yaw at 10 Hz, drone-level
noise (3 cm, 0.5 deg), rest positions. What is checked:

- every registered effect (parametrised over the registry; an effect without a scenario
  here FAILS, so a new effect must get one): in a scenario where it is identifiable, at a
  size that moves rest positions by well over the noise, the diagnosis selects it and
  only it, recovers its parameters within the tolerances stated per parameter, and
  brings the RMS position error to the noise level (<= 1.5 x the noise RMS: a fit of
  the right model leaves about 1.0 x, since the residual IS the noise). To keep CI
  short each of these diagnoses tries the true effect against two rivals, the ones
  that came closest in the full study (docs/diagnosis.md); the study tries them all. The
  friction zone's scenario is issue 11's: a line that car A drives into (B's path beside
  it enters it too), against the curb strike, found from the default starts (the global
  scan and refit run);
- effects that are not identifiable: a grade along a straight path (a friction change
  mimics it) and rest positions only (6 numbers for 10 unknowns): the verdict is not
  "explained", nothing is selected, and the report says why;
- clean data (no effect), several seeds and scenarios, every registered effect tried:
  verdict "none", nothing selected (the threshold was calibrated for < 5 % false
  positives, so one seed in 20 could fail by chance: the seeds here are fixed and were
  not chosen by looking at their result);
- the building blocks: uncertainties (sd from (J^T J)^-1, against a linear problem whose
  covariance is known exactly), trajectory rows in vehicle order (the objective needs
  time order), delta-BIC as defined;
- the command: diagnose writes diagnosis.json (the contract's keys), report.md and the
  two figures; bad input exits 2 and writes nothing.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from workbench import registry
from workbench.cases.case import load_case
from workbench.cli import main
from workbench.fit.objective import CaseProblem
from workbench.loop.diagnosis import diagnose_case
from workbench.loop.refit import parameter_sd, time_ordered
from workbench.loop.synth import EffectSpec, make_synthetic, zone_across_a

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "experiments" / "cases" / "diagnosis"
SPIN = CASES / "intersection-spin.toml"
ROLLAWAY = CASES / "intersection-rollaway.toml"
STRAIGHT = CASES / "rear-end-straight.toml"
NOISE = (0.03, 0.5)


def angle_error(a, b):
    return (a - b + 180.0) % 360.0 - 180.0


# effect -> (scenario, parameters in the data, rivals tried beside it, tolerances)
# Tolerances: about 3 x the sd the diagnosis reports for the parameter at this size and
# noise (docs/diagnosis.md, "Study"), rounded up; "angle" compares wrapped degrees.
SCENARIOS = {
    "road_grade": (SPIN, {"grade_percent": 6.0, "direction_deg": 30.0}, ["curb_strike", "steering_change"],
                   {"grade_percent": ("rel", 0.2), "direction_deg": ("angle", 20.0)}),
    "rolling_resistance": (ROLLAWAY, {"coefficient": 0.015}, ["locked_wheel", "road_grade"],
                           {"coefficient": ("rel", 0.2)}),
    "aero_drag": (ROLLAWAY, {"cd_area": 1.5}, ["road_grade", "rolling_resistance"],
                  {"cd_area": ("rel", 0.25)}),
    "load_transfer": (SPIN, {"height_factor": 2.0}, ["road_grade", "friction_zone"],
                      {"height_factor": ("rel", 0.15)}),
    # the zone's line is where car A drives furthest into it (zone_across_a, computed in jobs()), against
    # the curb strike alone (issue 11's spurious first choice on such data)
    "friction_zone": (SPIN, None, ["curb_strike"],
                      {"friction": ("abs", 0.05), "normal_deg": ("angle", 10.0), "line": ("abs", 0.3)}),
    "locked_wheel": (SPIN, {"wheel": 2.0, "friction_ratio": 1.0}, ["friction_zone", "curb_strike"],
                     {"wheel": ("abs", 0.0), "friction_ratio": ("abs", 0.15)}),
    "steering_change": (SPIN, {"time_s": 1.0, "steer_deg": 15.0}, ["road_grade", "curb_strike"],
                        {"time_s": ("abs", 0.1), "steer_deg": ("abs", 2.0)}),
    "curb_strike": (SPIN, {"time_s": 1.0, "delta_v_kmh": 6.0, "direction_deg": 200.0},
                    ["road_grade", "steering_change"],
                    {"time_s": ("abs", 0.05), "delta_v_kmh": ("rel", 0.15), "direction_deg": ("angle", 10.0)}),
}


def loadable(name):
    try:
        registry.load("effects", name)
        return True
    except ImportError:
        return False


def run_diagnosis(job: dict) -> dict:
    """One scenario: synthetic data, the diagnosis, its JSON and report (in a worker process)."""
    from workbench.loop.diagnosis_report import report_markdown

    case = load_case(job["scenario"])
    effects = [EffectSpec(job["effect"], job["params"])] if job.get("effect") else []
    syn = make_synthetic(case, effects, *NOISE, 10.0, seed=job["seed"])
    obs = syn.case.observations
    if job.get("rest_only"):
        obs = dataclasses.replace(obs, trajectory=None)
    d = diagnose_case(dataclasses.replace(syn.case, observations=obs), candidates=job.get("candidates"))
    data = d.to_json()
    clean = make_synthetic(case, [], *NOISE, 10.0, seed=job["seed"]).truth["rest"]
    moved = max(math.hypot(syn.truth["rest"][v]["x"] - clean[v]["x"], syn.truth["rest"][v]["y"] - clean[v]["y"])
                for v in case.vehicle_ids)
    return {"data": data, "report": report_markdown(d, data), "moved": moved, "params": job.get("params"),
            "a_reach": job.get("a_reach")}


def jobs() -> dict:
    out = {}
    for name in registry.names("effects"):
        if name in SCENARIOS and loadable(name):
            scenario, params, rivals, _ = SCENARIOS[name]
            out[name] = {"scenario": str(scenario), "effect": name, "params": params, "seed": 1,
                         "candidates": [name] + rivals}
    if "friction_zone" in out:   # the line across car A's clean path (seed fixed beforehand)
        zone, a_reach = zone_across_a(load_case(SPIN))
        out["friction_zone"].update(params=zone, seed=31, a_reach=a_reach)
    out["straight-grade"] = {"scenario": str(STRAIGHT), "effect": "road_grade", "seed": 1,
                             "params": {"grade_percent": 4.0, "direction_deg": 0.0},
                             "candidates": ["road_grade", "rolling_resistance"]}
    out["rest-only"] = {"scenario": str(SPIN), "effect": "road_grade", "seed": 1, "rest_only": True,
                        "params": {"grade_percent": 6.0, "direction_deg": 30.0}}
    for key, scenario, seed in CLEAN:
        out[key] = {"scenario": str(scenario), "seed": seed}
    return out


CLEAN = [("clean-spin", SPIN, 11), ("clean-rollaway", ROLLAWAY, 12), ("clean-straight", STRAIGHT, 13)]


@pytest.fixture(scope="module")
def diagnoses():
    """Every diagnosis these tests look at, run two at a time (CI has two cores)."""
    from concurrent.futures import ProcessPoolExecutor

    todo = jobs()
    slow_first = ["friction_zone", "clean-straight", "steering_change", "clean-rollaway", "locked_wheel"]
    todo = dict(sorted(todo.items(), key=lambda kv: slow_first.index(kv[0]) if kv[0] in slow_first else 99))
    with ProcessPoolExecutor(max_workers=2) as pool:
        futures = {k: pool.submit(run_diagnosis, j) for k, j in todo.items()}
        return {k: f.result() for k, f in futures.items()}


@pytest.mark.parametrize("name", registry.names("effects"))
def test_identifiable_effect_is_found_and_recovered(name, diagnoses):
    if not loadable(name):
        pytest.fail(f"effect {name!r} is registered but its module does not load")
    assert name in SCENARIOS, f"registered effect {name!r} has no diagnosis scenario here: add one"
    scenario, _, rivals, tol = SCENARIOS[name]
    params = diagnoses[name]["params"]
    data = diagnoses[name]["data"]
    assert [s["effect"] for s in data["selected"]] == [name], data["rounds"]
    assert data["residual_verdict"] == "explained"
    est = data["selected"][0]["params"]
    for p, (kind, t) in tol.items():
        if p == "line":  # a zone's boundary: distance of the true line's point from the fitted line
            n = math.radians(est["normal_deg"])
            off = (params["x"] - est["x"]) * math.cos(n) + (params["y"] - est["y"]) * math.sin(n)
            assert abs(off) <= t, (p, est)
        elif kind == "rel":
            assert est[p] == pytest.approx(params[p], rel=t), (p, est)
        elif kind == "angle":
            assert abs(angle_error(est[p], params[p])) <= t, (p, est)
        else:
            assert est[p] == pytest.approx(params[p], abs=t), (p, est)
    # the effect moved a rest position by well over the noise (noise-free, against the same
    # case without it) ...
    assert diagnoses[name]["moved"] > 5 * NOISE[0]
    # ... and after the diagnosis the error is at the noise level
    before, after = data["before"], data["after"]
    assert before["rms_position_m"] > after["rms_position_m"]
    assert after["rms_position_m"] <= 1.5 * after["noise_rms_position_m"]
    assert data["selected"][0]["delta_bic"] == pytest.approx(before["bic"] - after["bic"], rel=1e-9)
    # after.x gives the kept effect's parameters as `selected` does (session 40's probe: a grade was -5.6 %
    # towards -42 deg in after.x and the report's table, 5.6 % towards 138 in `selected`)
    sel = data["selected"][0]
    for p, v in sel["params"].items():
        if (key := f"{sel['id']}.{p}") in after["x"]:
            assert after["x"][key] == pytest.approx(v, rel=1e-12), (key, after["x"][key], v)


def test_friction_zone_crossed_by_one_car_is_found_from_default_starts(diagnoses):
    """The friction zone's scenario (issue 11): the line car A drives furthest into (:func:`zone_across_a`,
    from the model's clean simulation, A >= 1.5 m beyond it), found from the default starts (no start at
    the true line) beside the curb strike; its recovery is checked by
    test_identifiable_effect_is_found_and_recovered. Here: the data are what the test says (A goes well
    beyond the line) and the global scan ran: more than 100 grid points (10 points along each path x 12
    normals x 3 frictions, thinned to at most 600)."""
    run = diagnoses["friction_zone"]
    assert run["a_reach"] >= 1.5
    zone = next(c for c in run["data"]["rounds"][0] if c["effect"] == "friction_zone")
    assert zone["scanned"] > 100


def test_grade_along_a_straight_path_is_not_claimed(diagnoses):
    """Rear-end collision, both cars braking straight east, a 4 % grade rising east: friction and
    slips absorb it (docs/physics.md). The verdict must not be 'explained', and the report says
    that the grade's signature is what the base parameters mimic."""
    data = diagnoses["straight-grade"]["data"]
    assert data["residual_verdict"] != "explained"
    assert data["selected"] == []
    grade = next(c for c in data["candidates"] if c["effect"] == "road_grade")
    along = [a for a in grade["absorbed"] if a["start"]["direction_deg"] in (0.0, 180.0)]
    assert along and min(a["absorbed_fraction"] for a in along) > 0.99   # friction mimics it
    text = diagnoses["straight-grade"]["report"]
    assert "What these data could hide" in text and "`road_grade`" in text


def test_rest_positions_only_cannot_detect_anything(diagnoses):
    """6 rest numbers (+ 2 priors) for 10 unknowns: no missing effect can be detected, even where the
    data hold a 6 % grade; the verdict claims nothing and says so."""
    data = diagnoses["rest-only"]["data"]
    assert data["residual_verdict"] == "unexplained"
    assert data["detectable"] is False and data["selected"] == []
    assert any("no missing effect can be detected" in n for n in data["notes"])
    # what the case has is named (session 40's probe: "rest positions only" of a case with delta-v too)
    assert any("(rest positions only: tracked positions over time, delta-v or measured friction" in n
               for n in data["notes"]), data["notes"]
    assert "Nothing can be detected here" in diagnoses["rest-only"]["report"]


def test_an_exact_fit_of_too_few_data_locates_no_residual(diagnoses, tmp_path):
    """With no degrees of freedom the fit is exact (chi2 near 0): the shares of that nothing by
    vehicle and channel mean nothing, so neither report.md nor the terminal names a place."""
    from workbench.summary import diagnose_lines

    data = diagnoses["rest-only"]["data"]
    assert data["residual_location"]["after"]["text"]   # computed (in diagnosis.json) ...
    assert "Where the base fit's residual is" not in diagnoses["rest-only"]["report"]   # ... not shown
    assert "Residual left after the diagnosis" not in diagnoses["rest-only"]["report"]   # (session 31's probe)
    # nothing was refitted, so the report says nothing of refits (it said "whatever the refits say" and
    # "Every registered effect ... was tried ... then each was refitted" with no round at all)
    assert "refit" not in diagnoses["rest-only"]["report"].split("## Effects tried")[1].split("##")[0]
    (tmp_path / "diagnosis.json").write_text(json.dumps(data), encoding="utf-8")
    lines, _ = diagnose_lines(tmp_path)
    assert not any("residual left" in line or "residual of the base fit" in line for line in lines), lines
    assert any("not detectable" in line for line in lines), lines


def test_the_terminal_says_where_the_base_fits_residual_was(diagnoses, tmp_path):
    """Probe (session 29): docs/diagnosis.md says the terminal prints the residual's location before
    and after; it printed only the after. An explained grade: both lines, each the JSON's text."""
    from workbench.summary import diagnose_lines

    data = diagnoses["road_grade"]["data"]
    (tmp_path / "diagnosis.json").write_text(json.dumps(data), encoding="utf-8")
    lines, _ = diagnose_lines(tmp_path)
    loc = data["residual_location"]
    assert f"  residual of the base fit: {loc['before']['text']}" in lines, lines
    assert f"  residual left: {loc['after']['text']}" in lines, lines


@pytest.mark.parametrize("key", [k for k, _, _ in CLEAN])
def test_clean_data_gives_none(key, diagnoses):
    """No effect in the data, every registered effect tried: verdict 'none', nothing selected."""
    data = diagnoses[key]["data"]
    assert data["selected"] == [], data["candidates"]
    assert data["residual_verdict"] == "none"
    assert data["before"]["chi2"] == data["after"]["chi2"]
    assert all(c["delta_bic"] is None or c["delta_bic"] <= data["delta_bic_threshold"] for c in data["candidates"])


def test_parameter_sd_is_the_least_squares_covariance():
    """For residuals r = A x - b the covariance of the least-squares estimate is (A^T A)^-1 exactly
    (unit sigmas); a column of zeros (a parameter the data do not see) gets an infinite sd."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=(50, 3)) * [1.0, 10.0, 0.1]
    ref = np.sqrt(np.diag(np.linalg.inv(a.T @ a)))
    assert np.allclose(parameter_sd(a), ref, rtol=1e-10)
    sd = parameter_sd(np.column_stack([a, np.zeros(50)]))
    assert np.allclose(sd[:3], ref, rtol=1e-8) and math.isinf(sd[3])


def test_trajectory_rows_in_vehicle_order_give_the_same_residuals():
    """A trajectory file listed vehicle by vehicle (all of A, then B) is put in time order first: the
    objective samples the simulation at the rows' times in row order and needs them non-decreasing.
    Reference: the chi2 of the same rows in time order (equal to rounding)."""
    syn = make_synthetic(load_case(SPIN), [], *NOISE, 10.0, seed=2)
    tr = syn.case.observations.trajectory
    by_vehicle = np.argsort(tr.vehicle, kind="stable")
    fields = {f: getattr(tr, f)[by_vehicle] for f in ("vehicle", "t", "x", "y", "yaw", "sigma_xy", "sigma_yaw",
                                                     "point_x", "point_y")}
    shuffled = dataclasses.replace(syn.case, observations=dataclasses.replace(
        syn.case.observations, trajectory=dataclasses.replace(tr, **fields)))
    x = np.array([[syn.case.truth[n] for n in syn.case.parameters]])
    problem = CaseProblem(syn.case, "gim", "wls")
    good = problem.objective(x)[0]
    fixed = CaseProblem(time_ordered(shuffled), "gim", "wls").objective(x)[0]
    assert fixed == pytest.approx(good, rel=1e-12)
    assert good < 1.5 * problem.n_residuals    # pure noise at the truth: chi2 about n (sd sqrt(2n))
    # B listed before A (session 31's probe: at each time B's row stayed first, and the diagnosis's
    # numbers moved in their sixth digit): the same rows in the same order as the file in time order
    b_first = np.lexsort((tr.vehicle != "B", tr.t))
    flipped = dataclasses.replace(syn.case, observations=dataclasses.replace(syn.case.observations, trajectory=
                                  dataclasses.replace(tr, **{f: getattr(tr, f)[b_first] for f in fields})))
    canon = time_ordered(syn.case).observations.trajectory
    for one in (flipped, shuffled):
        got = time_ordered(one).observations.trajectory
        assert all(np.array_equal(getattr(got, f), getattr(canon, f)) for f in fields)


def test_cli_diagnose_writes_the_contract_files(tmp_path, monkeypatch, capsys):
    """diagnose on a synth-made case (rest positions and a trajectory; one candidate to keep it
    short): diagnosis.json with docs/interface.md's keys, report.md linking both figures, the PNGs.
    With ``--evidence nested`` (its budget cut to 30 live points and 3000 calls per model, so the
    test is short: the figures are then not converged, which the record must say): the base model
    first, then the candidate, its ln B = ln Z - ln Z(base), in diagnosis.json, report.md and on
    the terminal. The ln Z themselves are checked against closed forms in test_nested_evidence.py."""
    from workbench.loop import nested_evidence

    monkeypatch.setattr(nested_evidence, "NLIVE", 30)
    monkeypatch.setattr(nested_evidence, "MAX_CALLS", 3000)
    case = tmp_path / "grade.toml"
    assert main(["synth", str(SPIN), "--effect", "road_grade:grade_percent=6,direction_deg=30", "--noise",
                 "0.03,0.5", "--rate", "10", "--seed", "1", "--out", str(case)]) == 0
    out = tmp_path / "diag"
    capsys.readouterr()
    assert main(["diagnose", str(case), "--out", str(out), "--candidates", "road_grade", "--quiet",
                 "--evidence", "nested"]) == 0
    terminal, err = capsys.readouterr()
    # the figures' layout makes no warning of its own (matplotlib's tight_layout one came on every
    # diagnosis, beside the user's warnings: session 33's probes)
    assert "tight_layout" not in err and "UserWarning" not in err, err
    data = json.loads((out / "diagnosis.json").read_text())
    ne = data["nested_evidence"]
    assert [m["model"] for m in ne["models"]] == ["base model", "road_grade"]
    base_z, grade = ne["models"]
    assert grade["ln_bayes_factor"] == pytest.approx(grade["ln_z"] - base_z["ln_z"])
    assert grade["delta_bic"] == pytest.approx(data["candidates"][0]["delta_bic"]) and "delta_bic" not in base_z
    assert all(m["calls"] >= 3000 and m["converged"] is False for m in ne["models"])
    assert "ln B against the base model" in terminal and "NOT converged" in terminal
    assert "## Nested-sampling evidence" in (out / "report.md").read_text()
    assert {"case", "tire_model", "estimator", "provenance", "before", "candidates", "selected", "after",
            "residual_verdict"} <= set(data)
    assert set(data["provenance"]) >= {"workbench_version", "git_commit", "case_sha256", "created"}
    for key in ("before", "after"):
        assert {"fun", "rms_position_m", "rest_distance_m", "chi2_per_dof"} <= set(data[key])
        assert set(data[key]["rest_distance_m"]) == {"A", "B"}
    assert all({"effect", "score", "params", "delta_bic"} <= set(c) for c in data["candidates"])
    assert data["residual_verdict"] == "explained"
    sel = data["selected"][0]
    assert sel["effect"] == "road_grade" and set(sel["uncertainty"]) == {"grade_percent", "direction_deg"}
    assert data["estimator"] == "box_complex" and data["tire_model"] == "gim"
    report = (out / "report.md").read_text()
    assert "(residual_before.png)" in report and "(residual_after.png)" in report
    for png in ("residual_before.png", "residual_after.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, words", [
    (["--estimator", "no_such"], ["unknown estimator 'no_such'"]),
    (["--tire", "no_such"], ["unknown tire model 'no_such'"]),
    (["--candidates", "road_grad"], ["--candidates", "unknown effect 'road_grad'"]),
    # an empty list tried nothing and still gave a verdict; a repeat tried one effect twice
    (["--candidates", ","], ["--candidates", "an empty effect name"]),
    (["--candidates", "road_grade,"], ["--candidates", "an empty effect name"]),
    (["--candidates", "road_grade,road_grade"], ["--candidates", "'road_grade' listed twice"]),
    (["--max-evals", "0"], ["--max-evals"]),
    (["--evidence", "laplace"], ["--evidence", "laplace"]),
])
def test_cli_diagnose_bad_input_exits_2(tmp_path, capsys, args, words):
    out = tmp_path / "diag"
    out.mkdir()
    (out / "keep.txt").write_text("untouched")
    code = main(["diagnose", str(SPIN), "--out", str(out), "--quiet", *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert all(w in err for w in words) and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_candidates_the_case_declares_already_exit_2(tmp_path, capsys):
    """Probe (session 26): `--candidates road_grade` on a case that declares a road grade tried
    nothing ("candidates": []) and still gave a verdict, exit 0. Now exit 2 before the base fit."""
    case = tmp_path / "declared.toml"
    case.write_text(SPIN.read_text() + '\n[[effects]]\nname = "road_grade"\ngrade_percent = 0.0\ndirection_deg = 0.0\n')
    assert main(["diagnose", str(case), "--out", str(tmp_path / "d"), "--quiet", "--candidates", "road_grade"]) == 2
    err = capsys.readouterr().err
    assert "--candidates: road_grade: the case declares it already" in err, err
    assert not (tmp_path / "d").exists()


def test_cli_diagnose_bad_case_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(SPIN.read_text().replace("mass = 1350.0", "mass = -1.0"))
    assert main(["diagnose", str(bad), "--out", str(tmp_path / "d"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "mass" in err
    assert not (tmp_path / "d").exists()


def test_effects_study_file_is_checked(tmp_path):
    """A study file with an unknown key and a bad effect size: InputError naming the file and keys."""
    from workbench.loop.effects_study import load_study
    from workbench.errors import InputError

    p = tmp_path / "study.toml"
    p.write_text(f'name = "s"\nwokers = 2\n[[effects]]\nname = "road_grade"\nscenario = "{SPIN}"\n'
                 'sizes = [{ grade = 3.0 }]\n')
    with pytest.raises(InputError) as err:
        load_study(p)
    text = str(err.value)
    assert "study.toml: wokers: unknown key" in text and "unknown parameter 'grade'" in text


@pytest.mark.parametrize("drop", ["name", "scenario", "seeds", "sizes"])
def test_an_effects_study_entry_without_a_required_key_is_refused(drop, tmp_path):
    """Session 31's probe: an [[effects]] entry without scenario or sizes was skipped (the effect never
    studied, exit 0), one without seeds ran at seed 0, documented nowhere. Each is now 'missing',
    named by its key; a name the registry lacks is said once, at the name."""
    from workbench.errors import InputError
    from workbench.loop.effects_study import load_study

    keys = {"name": '"curb_strike"', "scenario": f'"{SPIN}"', "seeds": "[1]", "sizes": "[{ delta_v_kmh = 5.0 }]"}
    p = tmp_path / "study.toml"
    p.write_text('format = 1\nname = "s"\n[[effects]]\n' + "".join(f"{k} = {v}\n" for k, v in keys.items()
                                                                    if k != drop))
    with pytest.raises(InputError) as err:
        load_study(p)
    assert [str(q) for q in err.value.problems] == [f"{p}: effects[0].{drop}: missing"]
    p.write_text(p.read_text().replace("curb_strike", "curbstrike") if drop != "name" else p.read_text())
    if drop != "name":
        with pytest.raises(InputError) as err:
            load_study(p)
        assert any("effects[0].name: unknown effect 'curbstrike'" in str(q) for q in err.value.problems)


def test_an_effects_study_noise_level_or_title_of_the_wrong_type_is_refused(tmp_path):
    """Session 31's probe: noise_levels = [[true, 0.5]] ran at sigma_xy 1.0 m (a bool is an int to
    Python), and title = 5 was taken. Each is exit 2 naming its key."""
    from workbench.errors import InputError
    from workbench.loop.effects_study import load_study

    for body, key in (("noise_levels = [[true, 0.5]]\n", "noise_levels"), ("title = 5\n", "title")):
        p = tmp_path / "study.toml"
        p.write_text(f'format = 1\nname = "s"\n{body}[clean]\nscenarios = ["{SPIN}"]\nfirst_seed = 1\ncount = 1\n')
        with pytest.raises(InputError) as err:
            load_study(p)
        assert [q.key for q in err.value.problems] == [key], err.value.problems


def test_the_default_threshold_written_out_is_the_same_setting_as_left_out():
    """Session 31's probe: `threshold = 2.0` (the default) was refused as other settings than no
    threshold (settings.json held null). Both are recorded as null; another value is itself."""
    from workbench.loop.verdict import DELTA_BIC_THRESHOLD
    from workbench.studies.settings import effects_study_settings

    def fit(t):
        return effects_study_settings({"threshold": t, "effects": []})["fit"]["threshold"]

    assert fit(None) is None and fit(DELTA_BIC_THRESHOLD) is None and fit(5.0) == 5.0


def test_effects_study_smoke_subset_covers_every_kind_and_is_small():
    """`effects-study --smoke` on the shipped study: at least one run of every role and of every effect
    the study names, one run each and no more, at the study's first noise level, with the base budget
    cut to SMOKE_MAX_EVALS (so it runs in minutes). Reference: the kinds are read from the study
    file's own task list (`tasks`), not written here, so a new effect in the file must appear."""
    from workbench.loop.effects_study import ROLES, SMOKE_MAX_EVALS, load_study, smoke_tasks, task_key, tasks

    study = load_study(ROOT / "experiments" / "undeclared-effects.toml")
    full = tasks(study)
    smoke = smoke_tasks(study)
    kinds = {(t["role"], t["effect"]) for t in full}
    assert {(t["role"], t["effect"]) for t in smoke} == kinds          # every kind ...
    assert len(smoke) == len(kinds) < len(full) / 10                   # ... once, a small subset
    assert {t["role"] for t in smoke} == set(ROLES)
    assert all(t["max_evals"] <= SMOKE_MAX_EVALS for t in smoke)
    assert {(t["noise_xy"], t["noise_yaw_deg"]) for t in smoke} == {study["noise_levels"][0]}
    assert len({task_key(t) for t in smoke}) == len(smoke)             # distinct rows in runs.csv
    only = smoke_tasks(study, ["clean"])
    assert [t["role"] for t in only] == ["clean"]


def test_effects_study_tables_come_from_runs_csv_alone(tmp_path):
    """Tables and figures are made from runs.csv alone: two hand-written rows (one clean, one with an
    effect found) give the false-positive, detection and confusion tables with their rates."""
    import pandas as pd

    from workbench.loop.effects_study import write_tables

    base = {"scenario": "s", "size": "", "params": "{}", "noise_xy": 0.03, "noise_yaw_deg": 0.5, "seed": 1,
            "ambiguous": "", "threshold": 2.0, "chi2_before": 150.0, "dof_before": 150, "chi2dof_before": 1.0,
            "chi2_after": 150.0, "dof_after": 150, "chi2dof_after": 1.0, "rms_before_m": 0.04,
            "rms_after_m": 0.04, "noise_rms_m": 0.042, "rest_truth_error_before_m": 0.01,
            "rest_truth_error_after_m": 0.01, "chi2_true_model": 155.0, "wall_time_s": 1.0,
            "delta_bic.road_grade": -5.0}
    rows = [dict(base, role="clean", effect="", verdict="none", selected="", n_selected=0, detected="",
                 correct=True, wrong_effect=False, max_delta_bic=-5.0),
            dict(base, role="effect", effect="road_grade", size="5%", verdict="explained", selected="road_grade",
                 n_selected=1, detected=True, correct=True, wrong_effect=False, max_delta_bic=900.0,
                 **{"delta_bic.road_grade": 900.0, "err.grade_percent": 0.1, "rms_before_m": 0.3})]
    runs = tmp_path / "runs.csv"
    pd.DataFrame(rows).to_csv(runs, index=False)
    write_tables(runs, tmp_path)
    fp = pd.read_csv(tmp_path / "tables" / "false_positives.csv")
    assert fp.false_positive_rate.tolist() == [0.0]
    det = pd.read_csv(tmp_path / "tables" / "detection.csv")
    assert det.detection_rate.tolist() == [1.0] and det.correct_only_rate.tolist() == [1.0]
    conf = pd.read_csv(tmp_path / "tables" / "confusion.csv")
    assert set(conf["true"]) == {"(clean)", "road_grade"}
    for png in ("detection_rate.png", "clean_max_delta_bic.png", "confusion.png", "rms_before_after.png"):
        assert (tmp_path / "plots" / png).exists()
    # session 32's probe: one size label at two scenarios, or at two yaw noises, pooled into one row (an
    # oblique grade found, an along-street one not identifiable, read as a rate of 0.5). Each is its own row
    missed = dict(rows[1], scenario="t", verdict="none", selected="", n_selected=0, detected=False, correct=False)
    yaw = dict(rows[0], noise_yaw_deg=2.0)
    pd.DataFrame(rows + [missed, yaw]).to_csv(runs, index=False)
    (tmp_path / "tables" / "mine.csv").write_text("notes\n")   # a user's file the study never writes: left
    write_tables(runs, tmp_path, force=True)                    # alone (a glob had refused it, "not replacing")
    write_tables(runs, tmp_path)
    assert (tmp_path / "tables" / "mine.csv").read_text() == "notes\n"
    det = pd.read_csv(tmp_path / "tables" / "detection.csv")
    assert sorted(zip(det.scenario, det.detection_rate)) == [("s", 1.0), ("t", 0.0)]
    fp = pd.read_csv(tmp_path / "tables" / "false_positives.csv")
    assert sorted(fp.noise_yaw_deg) == [0.5, 2.0] and (fp.runs == 1).all()


def test_the_clean_delta_bic_curve_counts_runs_with_nothing_refitted_as_the_table_does(tmp_path):
    """Session 30's probe: runs with nothing refitted (max_delta_bic empty) were drawn as the LARGEST
    delta-BIC in clean_max_delta_bic.png (np.sort puts NaN last) while threshold_calibration.csv
    counted them below every threshold, and false_positives.csv wrote its run count as 1.0. The
    curve's steps (effects_tables.exceedance) now equal the table's rate_above at each threshold."""
    import pandas as pd

    from workbench.loop.effects_tables import exceedance, write_tables

    values = [np.nan, np.nan, -3.0, 1.0]
    m, above = exceedance(values)
    assert m.tolist() == [-3.0, 1.0] and above.tolist() == [0.25, 0.0]
    base = {"scenario": "s", "size": "", "params": "{}", "noise_xy": 0.03, "noise_yaw_deg": 0.5, "ambiguous": "",
            "threshold": 2.0, "chi2_before": 150.0, "dof_before": 150, "chi2dof_before": 1.0, "chi2_after": 150.0,
            "dof_after": 150, "chi2dof_after": 1.0, "rms_before_m": 0.04, "rms_after_m": 0.04, "noise_rms_m": 0.042,
            "rest_truth_error_before_m": 0.01, "rest_truth_error_after_m": 0.01, "chi2_true_model": 155.0,
            "wall_time_s": 1.0, "role": "clean", "effect": "", "verdict": "none", "selected": "", "n_selected": 0,
            "detected": "", "correct": True, "wrong_effect": False}
    pd.DataFrame([dict(base, seed=i, max_delta_bic=v) for i, v in enumerate(values)]).to_csv(tmp_path / "runs.csv",
                                                                                         index=False)
    write_tables(tmp_path / "runs.csv", tmp_path)
    cal = pd.read_csv(tmp_path / "tables" / "threshold_calibration.csv").set_index("threshold")
    for t in (0.0, 1.0, 5.0):   # the step function's value at t: the fraction of all runs above t
        drawn = above[np.searchsorted(m, t, side="right") - 1] if t >= m[0] else 0.5
        assert drawn == cal.loc[t, "rate_above"], t
    fp = pd.read_csv(tmp_path / "tables" / "false_positives.csv", dtype=str)
    assert fp.runs.tolist() == ["4"] and fp.refitted_runs.tolist() == ["2"]
    from workbench.loop.effects_tables import summary_lines

    assert summary_lines(tmp_path / "runs.csv") == ["clean data: an effect claimed in 0 of 4 runs (0.0 %)"]
