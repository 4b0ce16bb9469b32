"""`workbench synth`: synthetic observations with an undeclared effect (docs/diagnosis.md).

What is checked, and against what:
- the files: a new case that loads, does NOT declare the effect, keeps the original's
  [parameters], [priors] and [truth], has sigmas equal to the noise; a trajectory CSV
  sampled at 1/rate, 2/rate, ... up to each vehicle's rest; a truth side file;
- the data: with zero effect size the noise-free samples are the simulation of the
  case's [truth] (reference: CaseModel.simulate, to 1e-9 m); the noise has the stated
  size (sample sd of ~150 normal draws within 25 %: the sd of a sample sd of n
  normal draws is sigma / sqrt(2n), about 6 % here, so 25 % is four of those);
- the effect is in the data: a 5 % grade moves the rest positions by far more than
  the noise (compared with clean data of the same seed);
- determinism: the same seed gives the same files byte for byte (creation time aside);
- bad input: exit 2, a message naming the option, nothing written.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from workbench.cases.case import load_case
from workbench.cli import main
from workbench.physics.model import CaseModel
from workbench.loop.synth import EffectSpec, make_synthetic, parse_effect_option, parse_noise_option

ROOT = Path(__file__).resolve().parents[1]
SPIN = ROOT / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml"


def synth_cli(tmp_path, *extra, name="new.toml"):
    out = tmp_path / name
    code = main(["synth", str(SPIN), "--noise", "0.03,0.5", "--rate", "10", "--seed", "3", "--out", str(out),
                 *extra])
    return code, out


def test_synth_writes_a_new_case_without_the_effect(tmp_path):
    """The three files; the effect only in the truth file; sigmas = noise; times k / rate up to rest."""
    code, out = synth_cli(tmp_path, "--effect", "road_grade:grade_percent=5,direction_deg=90")
    assert code == 0
    new = load_case(out)
    orig = load_case(SPIN)
    assert new.effects == ()                              # not declared: the diagnosis must find it
    assert new.parameters == orig.parameters and new.priors == orig.priors and new.truth == orig.truth
    truth = json.loads((tmp_path / "new.truth.json").read_text())
    assert truth["effects"] == [{"name": "road_grade", "id": "road_grade",
                                 "params": {"grade_percent": 5.0, "direction_deg": 90.0}}]
    assert truth["base_truth"] == {n: orig.truth[n] for n in orig.parameters}
    assert set(truth["provenance"]) >= {"workbench_version", "git_commit", "case_sha256", "created"}
    tr = new.observations.trajectory
    assert tr.file.name == "new.trajectory.csv"
    assert np.allclose(tr.sigma_xy, 0.03) and np.allclose(np.degrees(tr.sigma_yaw), 0.5)
    for r in new.observations.rest:
        assert r.sigma_xy == pytest.approx(0.03) and math.degrees(r.sigma_yaw) == pytest.approx(0.5)
    for vid in new.vehicle_ids:
        t = np.sort(tr.t[tr.vehicle == vid])
        t_rest = truth["rest"][vid]["t_rest"]
        k = np.arange(1, len(t) + 1)
        assert np.allclose(t, k / 10.0, atol=1e-9)
        assert t[-1] <= t_rest + 1e-9 < t[-1] + 0.1       # from 1/rate until it rests
        # the rest heading as the new case writes it, in (-180, 180] (204.96 beside the case's -155.13: session 41)
        rest = next(r for r in new.observations.rest if r.vehicle == vid)
        assert -180.0 < truth["rest"][vid]["yaw_deg"] <= 180.0
        assert truth["rest"][vid]["yaw_deg"] == pytest.approx(math.degrees(rest.yaw), abs=5 * 0.5)
    text = out.read_text()
    assert "road_grade" not in text and "[[effects]]" not in text   # not even in a comment: blind tests


def test_clean_samples_are_the_simulation_and_the_noise_has_its_size():
    """Noise-free samples (sigma 1e-9) equal CaseModel.simulate of [truth]; noise sd = sigma within 25 %."""
    case = load_case(SPIN)
    exact = make_synthetic(case, [], 1e-9, 1e-9, 10.0, seed=0)
    names = list(case.parameters)
    tr = exact.case.observations.trajectory
    sim = CaseModel(case, "gim", names).simulate(np.array([[case.truth[n] for n in names]]), tr.t)
    ids = case.vehicle_ids
    vi = np.array([ids.index(v) for v in tr.vehicle])
    assert np.allclose(tr.x, sim.samples[0, vi, np.arange(len(tr.t)), 0], atol=1e-6)
    assert np.allclose(tr.y, sim.samples[0, vi, np.arange(len(tr.t)), 1], atol=1e-6)
    noisy = make_synthetic(case, [], 0.03, 0.5, 10.0, seed=0).case.observations.trajectory
    dx = np.concatenate([noisy.x - tr.x, noisy.y - tr.y])
    assert np.std(dx) == pytest.approx(0.03, rel=0.25)
    assert np.degrees(np.std(noisy.yaw - tr.yaw)) == pytest.approx(0.5, rel=0.25)


def test_the_effect_moves_the_rest_positions_well_over_the_noise():
    """A 5 % grade against clean data of the same seed: rest positions move by > 10 sigma."""
    case = load_case(SPIN)
    clean = make_synthetic(case, [], 0.03, 0.5, 10.0, seed=1)
    grade = make_synthetic(case, [EffectSpec("road_grade", {"grade_percent": 5.0, "direction_deg": 90.0})],
                           0.03, 0.5, 10.0, seed=1)
    for vid in case.vehicle_ids:
        a, b = clean.truth["rest"][vid], grade.truth["rest"][vid]
        assert math.hypot(a["x"] - b["x"], a["y"] - b["y"]) > 10 * 0.03


def test_same_seed_same_files(tmp_path):
    """Seeded: two runs with one seed give identical case and trajectory files."""
    a = tmp_path / "a"
    b = tmp_path / "b"
    a.mkdir()
    b.mkdir()
    assert synth_cli(a, "--effect", "rolling_resistance:coefficient=0.02")[0] == 0
    assert synth_cli(b, "--effect", "rolling_resistance:coefficient=0.02")[0] == 0
    assert (a / "new.trajectory.csv").read_text() == (b / "new.trajectory.csv").read_text()
    assert (a / "new.toml").read_text() == (b / "new.toml").read_text()


def test_an_effect_outside_its_plausible_range_or_at_its_bound_is_warned_of(capsys):
    """Session 38's probe: `synth --effect road_grade:grade_percent=25` (plausible +-15 %) and 30 (its bound)
    said nothing, where the same grade in a case file warns; the diagnosis then flags such a fit and keeps
    nothing, which looked like its failure. Now a warning at the option; a plausible value none (a curb
    strike of 0 km/h, at its bound but plausible, none either: the review's false alarm)."""
    from workbench.loop.synth import check_effect_params

    check_effect_params("road_grade", {"grade_percent": 25.0})
    assert "road_grade.grade_percent = 25 % is outside the plausible range [-15, 15]" in capsys.readouterr().err
    check_effect_params("road_grade", {"grade_percent": 30.0})      # (its bound, outside the plausible range too)
    assert "road_grade.grade_percent = 30 % is outside the plausible range [-15, 15]" in capsys.readouterr().err
    check_effect_params("road_grade", {"grade_percent": 5.0})
    check_effect_params("curb_strike", {"delta_v_kmh": 0.0})         # at its bound, the documented "off": no alarm
    assert capsys.readouterr().err == ""


def test_parse_effect_option():
    assert parse_effect_option("road_grade:grade_percent=5,direction_deg=90") == EffectSpec(
        "road_grade", {"grade_percent": 5.0, "direction_deg": 90.0})
    assert parse_effect_option("road_grade") == EffectSpec("road_grade", {})
    assert parse_noise_option("0.05") == (0.05, 1.0)
    assert parse_noise_option("0.05,2") == (0.05, 2.0)


@pytest.mark.parametrize("args, words", [
    (["--effect", "road_grad:grade_percent=5"], ["unknown effect 'road_grad'", "road_grade"]),
    (["--effect", "road_grade:grade=5"], ["unknown parameter 'grade'", "grade_percent"]),
    (["--effect", "road_grade:grade_percent=abc"], ["not a number"]),
    (["--effect", "road_grade:grade_percent=80"], ["outside the valid range"]),
    (["--effect", "road_grade:grade_percent"], ["not PARAM=VALUE"]),
    (["--effect", ":x=1"], ["expected NAME:PARAM=VALUE"]),
    (["--noise", "0"], ["--noise", "positive"]),
    (["--noise", "a,b"], ["--noise"]),
    # session 26: the new case's sigmas below the loader's limits, then exit 1 ("does not load")
    (["--noise", "0.00001,0.0001"], ["--noise", "1e-05 m is finer than any measurement"]),
    (["--rate", "0"], ["--rate"]),
    (["--rate", "0.01"], ["--rate", "make no sample in the"]),   # session 26: exit 1, a case with no rows
    # session 26: clean data listed as holding the effect (a steering change long after both cars stop)
    (["--effect", "steering_change:time_s=19.9,steer_deg=30"], ["--effect", "changes nothing in these data"]),
    # session 32's probe: the same beside an effect that does change the data was listed as in them
    (["--effect", "road_grade:grade_percent=4", "--effect", "steering_change:time_s=19.9,steer_deg=30"],
     ["--effect", "steering_change: the effect changes nothing in these data"]),
    (["--effect", "locked_wheel:wheel=2.5"], ["--effect", "must be a whole number from 1 to 4"]),
    # session 30's probe: a grade on car A alone, B level beside it, exit 0 (the loader refuses it)
    (["--effect", "road_grade:grade_percent=4,vehicle=A"], ["--effect", "'road_grade' is a property of the road"]),
    # session 41's probe: an empty vehicle= put the effect on every car (exit 0), a seed of 10**23 was taken
    (["--effect", "curb_strike:vehicle=,time_s=0.8,delta_v_kmh=6"], ["--effect", "vehicle= names no vehicle"]),
    (["--seed", str(2 ** 63)], ["--seed", "from 0 to 2**63 - 1"]),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, args, words):
    """Bad --effect / --noise / --rate: exit 2, the option and the fault named, no file written."""
    base = ["synth", str(SPIN), "--noise", "0.03", "--rate", "10", "--seed", "0", "--out", str(tmp_path / "x.toml")]
    # a later option overrides an earlier one of the same name (argparse), except repeatable --effect
    code = main(base + args)
    err = capsys.readouterr().err
    assert code == 2, err
    for w in words:
        assert w in err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_the_summary_names_the_effects_the_case_declares(tmp_path, capsys):
    """Probe (session 26): synth from a case that declares a road grade said "effects in the data:
    none (clean data)", though the grade made the data. The summary names it as declared."""
    case = tmp_path / "graded.toml"
    case.write_text(SPIN.read_text() + '\n[[effects]]\nname = "road_grade"\ngrade_percent = 4.0\ndirection_deg = 0.0\n')
    assert main(["synth", str(case), "--noise", "0.03,0.5", "--rate", "10", "--seed", "3",
                 "--out", str(tmp_path / "new.toml")]) == 0
    assert "effects in the data: road_grade (declared in the case)" in capsys.readouterr().out


def test_an_effect_on_one_vehicle(tmp_path, capsys):
    """Probe (session 26): `--effect locked_wheel:vehicle=B` was refused ("not a number"), so a
    synthetic locked wheel always acted on both cars. `vehicle=ID` puts it on one, as an [[effects]]
    entry's `vehicle`. Reference: after the impact the two cars move independently (no contact), so
    A's rest position is the clean one (to 1e-9 m: the run with an effect takes the scalar path,
    the clean one the lanes, 1e-12 apart) while B's moves by centimetres or more; truth.json
    records the vehicle. An unknown id and `road_grade:` (nothing after the colon, once taken at
    the defaults) are exit 2."""
    from workbench.loop.synth import base_values, declare_effects, parse_effect_option
    from workbench.physics.model import CaseModel

    case = load_case(SPIN)
    with_effect, decls = declare_effects(case, [parse_effect_option("locked_wheel:vehicle=B,wheel=3")])
    assert decls[0].vehicle == "B"
    values = base_values(case)
    names = list(values)
    x = np.array([[values[n] for n in names]])
    locked, clean = (CaseModel(c, "gim", names).simulate(x).rest[0] for c in (with_effect, case))
    assert np.allclose(locked[0], clean[0], rtol=0, atol=1e-9)
    assert np.hypot(*(locked[1, :2] - clean[1, :2])) > 0.01
    code, out = synth_cli(tmp_path, "--effect", "locked_wheel:vehicle=B,wheel=3")
    assert code == 0
    assert json.loads((tmp_path / "new.truth.json").read_text())["effects"][0]["vehicle"] == "B"
    capsys.readouterr()
    for bad, needle in (("locked_wheel:vehicle=C", "no vehicle has id 'C'"), ("road_grade:", "nothing after ':'")):
        assert synth_cli(tmp_path, "--effect", bad, name="x.toml")[0] == 2
        assert needle in capsys.readouterr().err


def test_a_rate_above_the_integration_steps_warns(tmp_path, capsys):
    """--rate 200 Hz on the spin case's dt = 0.01 s (100 Hz): every other sample is an interpolation
    between two steps, with noise of its own: a warning naming --rate and dt (exit 0); 100 Hz none."""
    dt = load_case(SPIN).dt
    assert dt == pytest.approx(0.01)
    code = main(["synth", str(SPIN), "--noise", "0.03,0.5", "--rate", "200", "--seed", "3", "--out",
                 str(tmp_path / "fast.toml")])
    assert code == 0
    assert "warning: --rate 200 Hz samples more often than the integration step (dt = 0.01 s, 100 Hz)" in \
        capsys.readouterr().err
    code = main(["synth", str(SPIN), "--noise", "0.03,0.5", "--rate", "100", "--seed", "3", "--out",
                 str(tmp_path / "step.toml")])
    assert code == 0 and "--rate" not in capsys.readouterr().err


def test_a_case_naming_other_files_by_relative_paths(tmp_path, capsys):
    """Session 30's probe: synth loaded the case it made from its staging folder, so a relative
    `vehicle_table` resolved there (exit 1, "does not load"), and a case with [[alternatives]] kept
    their measured observations beside the synthetic ones. Now the table is named absolutely (the
    new case loads from any folder, its vehicles those of the source) and alternatives are exit 2."""
    import shutil

    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(ROOT / "experiments" / "vehicles.toml", src / "mytable.toml")
    text = SPIN.read_text()
    assert "vehicle_table" not in text
    (src / "case.toml").write_text('vehicle_table = "mytable.toml"\n' + text)
    out = tmp_path / "elsewhere" / "new.toml"
    out.parent.mkdir()
    assert main(["synth", str(src / "case.toml"), "--noise", "0.03", "--rate", "10", "--seed", "0",
                 "--out", str(out)]) == 0, capsys.readouterr().err
    new, orig = load_case(out), load_case(src / "case.toml")
    assert [v.mass for v in new.vehicles] == [v.mass for v in orig.vehicles]
    alt = ROOT / "experiments" / "cases" / "measured" / "ricsac-3-alternatives.toml"
    capsys.readouterr()
    assert main(["synth", str(alt), "--noise", "0.03", "--rate", "10", "--seed", "0",
                 "--out", str(tmp_path / "alt.toml")]) == 2
    err = capsys.readouterr().err
    assert "alternatives" in err and "[[alternatives]]" in err and not (tmp_path / "alt.toml").exists()


def test_a_positive_clock_offset_drops_the_samples_before_the_cameras_zero(tmp_path):
    """Session 30's probe: with `trajectory.time_offset` estimated and its truth 0.3 s, synth wrote
    video times t_sim - 0.3 < 0, which the loader refuses (exit 1). The samples before the video
    clock's zero are not taken; every written time is >= 0 and its simulated time t + offset is a
    sample time k / rate (the reference: t_video = t_sim - offset, docs/case-format.md)."""
    case = load_case(ROOT / "experiments" / "cases" / "front-to-rear-tracked.toml")
    import dataclasses

    case = dataclasses.replace(case, parameters={**case.parameters, "trajectory.time_offset": (-0.5, 0.5)},
                               truth={**case.truth, "trajectory.time_offset": 0.3})
    syn = make_synthetic(case, [], 0.03, 0.5, 10.0, seed=0)
    t = np.array([r["t"] for r in syn.rows])
    assert t.min() >= 0.0 and len(t) > 10
    k = (t + 0.3) * 10.0
    assert np.allclose(k, np.round(k), atol=1e-6) and np.round(k).min() >= 3   # t_sim from 0.3 s on


def test_an_existing_trajectory_file_is_named_as_a_data_file(tmp_path, capsys):
    """Session 32's probe: synth refused to replace a user's u.trajectory.csv (right) but called it "a
    case file". It is named as the data file it is; the file is left as it was."""
    (tmp_path / "u.trajectory.csv").write_text("mine\n")
    assert main(["synth", str(SPIN), "--noise", "0.03", "--rate", "10", "--seed", "1",
                 "--out", str(tmp_path / "u.toml")]) == 2
    assert "u.trajectory.csv exists and is a data file beside the case" in capsys.readouterr().err
    assert (tmp_path / "u.trajectory.csv").read_text() == "mine\n" and not (tmp_path / "u.toml").exists()


def test_sigmas_the_loader_would_warn_of_are_said_when_synth_writes_them(tmp_path, capsys):
    """Session 35's probe: `synth --noise 50,90` wrote sigmas of 50 m and 90 deg without a word (within
    SIGMA_LIMITS, so not refused); the loader warns above schema.SIGMA_PLAUSIBLE (2 m, 20 deg) only when
    the new case is used. Now synth says the same warnings as it writes; 3 cm / 0.5 deg says nothing."""
    out = tmp_path / "noisy.toml"
    assert main(["synth", str(SPIN), "--noise", "50,90", "--rate", "10", "--seed", "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "sigma_xy 50 m is above 2 m" in err and "sigma_yaw_deg 90 is above 20 deg" in err, err
    assert main(["synth", str(SPIN), "--noise", "0.03,0.5", "--rate", "10", "--seed", "1",
                 "--out", str(tmp_path / "fine.toml")]) == 0
    assert "--noise:" not in capsys.readouterr().err


def test_a_required_effect_parameter_left_out_and_a_run_that_diverges_exit_2(tmp_path, capsys, monkeypatch):
    """Session 39's plugin probe: `synth --effect NAME` with a required parameter (a ParamSpec default of
    None) left out was exit 1, a TypeError, where a case file's [[effects]] give exit 2 naming it; and an
    effect whose run went NaN had its samples written, then refused on reading them back (exit 1, naming a
    staging file). Checked with road_grade's declaration made required, and a run made non-finite (the
    model's result with NaN put in, as a diverging plugin leaves it): exit 2 naming the option or the
    divergence, nothing written."""
    import dataclasses

    from workbench import registry
    from workbench.errors import InputError
    from workbench.loop import synth

    grade = registry.load("effects", "road_grade")
    required = dataclasses.replace(grade, params=tuple(dataclasses.replace(p, default=None) if p.name == "grade_percent"
                                                       else p for p in grade.params))
    monkeypatch.setattr(synth, "load_effect", lambda name, key="--effect": required)
    with pytest.raises(InputError, match="missing required parameter 'grade_percent' of effect 'road_grade'"):
        synth.check_effect_params("road_grade", {"direction_deg": 90.0})
    synth.check_effect_params("road_grade", {"grade_percent": 4.0})   # given: accepted
    monkeypatch.undo()

    class Diverging(CaseModel):
        def simulate(self, *args, **kwargs):
            r = super().simulate(*args, **kwargs)
            r.rest[0, 1, 0] = np.nan
            return r

    monkeypatch.setattr(synth, "CaseModel", Diverging)
    code = main(["synth", str(SPIN), "--noise", "0.03", "--rate", "10", "--seed", "0", "--out", str(tmp_path / "x.toml"),
                 "--effect", "road_grade:grade_percent=4"])
    err = capsys.readouterr().err
    assert code == 2 and "the simulation of vehicle(s) B diverged" in err and "effects 'road_grade'" in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_negative_noise_is_named_and_a_synth_of_a_synth_marks_its_title_once(tmp_path, capsys):
    """Session 40's probe: (1) `--noise -1,0.5` was "argument --noise: expected one argument" (argparse takes
    a value starting with '-' for an option unless it is one plain negative number); joined to its option,
    the option's own check names the value, exit 2, nothing written. (2) A synth made from a synth-made case
    ended its title "(synthetic observations, workbench synth)" twice."""
    out = tmp_path / "neg.toml"
    assert main(["synth", str(SPIN), "--noise", "-1,0.5", "--rate", "10", "--seed", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--noise: '-1,0.5'" in err and "must be positive" in err and "expected one argument" not in err, err
    assert not out.exists()
    first, second = tmp_path / "one.toml", tmp_path / "two.toml"
    assert main(["synth", str(SPIN), "--noise", "0.03,0.5", "--rate", "10", "--seed", "1", "--out", str(first)]) == 0
    assert main(["synth", str(first), "--noise", "0.03,0.5", "--rate", "10", "--seed", "2", "--out", str(second)]) == 0
    title = load_case(second).title
    assert title.count("(synthetic observations, workbench synth)") == 1, title
