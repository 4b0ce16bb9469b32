"""The command line: the simulate contract (files and keys), plugins, and bad input.

Bad input must give exit status 2, a message naming the file/key and the problem,
no traceback, and leave an existing output folder exactly as it was.
"""

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "experiments" / "cases"
EXAMPLES = sorted(CASES.glob("*.toml"))


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "workbench.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT)


def test_plugins_lists_kind_name_description():
    """docs/interface.md: one line per plugin, `KIND NAME  description`; --json has the four lists."""
    r = run_cli("plugins")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    for name in ("sakai", "modified_sakai", "gim"):
        assert any(line.startswith(f"tire_model {name}  ") for line in lines), r.stdout
    for name in ("ishikawa", "impulse", "crash3", "smac"):
        assert any(line.startswith(f"impact_model {name}  ") for line in lines), r.stdout
    r = run_cli("plugins", "--json")
    data = json.loads(r.stdout)
    assert set(data) == {"tire_models", "estimators", "effects", "impact_models"}
    assert {"sakai", "modified_sakai", "gim"} <= {d["name"] for d in data["tire_models"]}
    assert all(d["description"] for d in data["tire_models"])
    # each with its declared parameters, as the registry has them (session 40's probe: names, units, bounds and
    # defaults were only in the docs' tables); the reference is the plugin's own declaration
    from workbench import registry

    for kind, attr in (("tire_models", "params"), ("effects", "params"), ("impact_models", "params"),
                       ("estimators", "options")):
        for d in data[kind]:
            declared = getattr(registry.load(kind, d["name"]), attr)
            assert [(p["name"], p["unit"], p["default"], tuple(p["bounds"])) for p in d["params"]] == \
                [(p.name, p.unit, p.default, tuple(p.bounds)) for p in declared], (kind, d["name"])
    gim = next(d for d in data["tire_models"] if d["name"] == "gim")
    assert next(p for p in gim["params"] if p["name"] == "cornering_stiffness")["per_load"] is True


@pytest.mark.parametrize("case", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_simulate_writes_the_three_files(case, tmp_path):
    """simulate writes trajectory.csv, summary.json and trajectory.png with the contract's keys,
    and the files agree with each other (the summary's rest is the last trajectory row)."""
    out = tmp_path / "sim"
    assert main(["simulate", str(case), "--out", str(out)]) == 0
    traj = pd.read_csv(out / "trajectory.csv")
    assert list(traj.columns) == ["vehicle", "t", "x", "y", "yaw_deg", "vx", "vy", "yaw_rate_deg_s"]
    summary = json.loads((out / "summary.json").read_text())
    assert {"case", "tire_model", "provenance", "rest", "post_impact_velocity", "impact"} <= set(summary)
    assert set(summary["provenance"]) >= {"workbench_version", "git_commit", "case_sha256", "created"}
    assert set(summary["impact"]) >= {"e_n", "e_t", "impulse_n", "impulse_t", "energy_loss_J", "physical"}
    for vid, rest in summary["rest"].items():
        rows = traj[(traj.vehicle == vid) & (traj.t >= 0)]
        assert rows.t.iloc[0] == 0.0
        assert rest["x"] == pytest.approx(rows.x.iloc[-1], abs=1e-9)
        assert rest["yaw_deg"] == pytest.approx(rows.yaw_deg.iloc[-1], abs=1e-9)
        if rest["at_rest"]:
            assert rest["t_rest"] == pytest.approx(rows.t.iloc[-1], abs=1e-9)
        v0 = summary["post_impact_velocity"][vid]
        assert v0["vx"] == pytest.approx(rows.vx.iloc[0], abs=1e-9)
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_set_overrides_a_parameter(tmp_path):
    """--set A.friction=0.3 (less friction) makes A slide further than the case's 0.6."""
    case = CASES / "front-to-rear.toml"
    main(["simulate", str(case), "--out", str(tmp_path / "a")])
    main(["simulate", str(case), "--set", "A.friction=0.3", "--out", str(tmp_path / "b")])
    a = json.loads((tmp_path / "a" / "summary.json").read_text())["rest"]["A"]
    b = json.loads((tmp_path / "b" / "summary.json").read_text())["rest"]["A"]
    assert b["x"] > a["x"] + 1.0


def test_simulate_names_the_declared_effects(tmp_path, capsys):
    """Session 41's plugin probe: neither summary.json, the terminal line nor the figure's title named the
    effects a case declares. A copy of front-to-rear with a grade and a curb strike on A (id "kerb"): the
    summary lists both as declared (name, id, vehicle) and the terminal line names them."""
    text = (CASES / "front-to-rear.toml").read_text() + """
[[effects]]
name = "road_grade"
grade_percent = 2.0
direction_deg = 30.0

[[effects]]
name = "curb_strike"
id = "kerb"
vehicle = "A"
time_s = 0.5
delta_v_kmh = 3.0
direction_deg = 90.0
"""
    case = tmp_path / "case.toml"
    case.write_text(text)
    assert main(["simulate", str(case), "--out", str(tmp_path / "o")]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["effects"] == [{"name": "road_grade", "id": "road_grade", "vehicle": None},
                                  {"name": "curb_strike", "id": "kerb", "vehicle": "A"}]
    assert "effects: road_grade, curb_strike (kerb) on A" in capsys.readouterr().out


BAD_OPTIONS = [
    (["--tire", "gimm"], "--tire: unknown tire model 'gimm'; did you mean 'gim'"),
    # session 31's probe: the option was not named; a mistyped --data-root was taken without a word
    (["--impact-model", "nope"], "--impact-model: unknown impact model 'nope'"),
    (["--tire", "gim,sakai"], "--tire: unknown tire model 'gim,sakai'; this command takes one"),
    (["--data-root", "/no/such/folder"], "--data-root: /no/such/folder: no such folder"),
    (["--set", "A.frictoin=0.3"], "A.frictoin: unknown parameter"),
    (["--set", "A.friction=abc"], "not a number"),
    (["--dt", "-1"], "--dt"),
]


@pytest.mark.parametrize("extra,message", BAD_OPTIONS, ids=[b[1][:20] for b in BAD_OPTIONS])
def test_bad_options_exit_2_and_leave_output_untouched(extra, message, tmp_path):
    """Bad option values: exit 2, a message naming the problem, no traceback, no file touched."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("previous")
    r = run_cli("simulate", CASES / "front-to-rear.toml", "--out", out, *extra)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr
    assert "Traceback" not in r.stderr
    assert [p.name for p in out.iterdir()] == ["summary.json"]
    assert (out / "summary.json").read_text() == "previous"


def test_an_unknown_estimator_is_named_by_its_option_on_every_command(tmp_path):
    """Session 31's probe: `speed --estimator nosuch` said "unknown estimator" without naming the
    option. Each command that takes one names it (exit 2, nothing made)."""
    for command in ("estimate", "speed", "posterior", "diagnose"):
        r = run_cli(command, CASES / "front-to-rear.toml", "--estimator", "nosuch", "--out", tmp_path / command)
        assert r.returncode == 2 and "--estimator: unknown estimator 'nosuch'" in r.stderr, (command, r.stderr)
        assert not (tmp_path / command).exists()


def _broken(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def _example_text():
    return (CASES / "front-to-rear.toml").read_text()


MALFORMED = {
    "syntax error": lambda t: t.replace('name = "front-to-rear"', 'name = "front-to-rear'),
    "missing mass": lambda t: t.replace("mass = 1250.0\n", "", 1),
    "negative mass": lambda t: t.replace("mass = 1250.0", "mass = -1250.0", 1),
    "NaN": lambda t: t.replace("mass = 1250.0", "mass = nan", 1),
    "unknown key": lambda t: t.replace("yaw_inertia = 1900.0", "yaw_inertai = 1900.0", 1),
    "unknown parameter": lambda t: t.replace('"A.friction" = [0.0, 1.0]', '"A.frictoin" = [0.0, 1.0]', 1),
    "bad bounds": lambda t: t.replace('"A.friction" = [0.0, 1.0]', '"A.friction" = [1.0, 0.0]', 1),
    "one vehicle only": lambda t: t[: t.index('[[vehicles]]\nid = "B"')] + t[t.index("[impact]"):],
    "unknown tyre name": lambda t: t.replace("track_width = 1.50\n", "track_width = 1.50\n\n[vehicles.tires]\n"
                                             "gimm = { cornering_stiffness = 60000.0 }\n", 1),
    "not approaching": lambda t: t.replace("speed_kmh = 50.0", "speed_kmh = 10.0", 1),
    "missing trajectory file": lambda t: t.replace("[parameters]", '[observations.trajectory]\nfile = "nope.csv"\n\n'
                                                   "[parameters]", 1),
    "empty file": lambda t: "",
}


@pytest.mark.parametrize("kind", list(MALFORMED))
def test_malformed_case_exit_2_names_problem_and_leaves_output(kind, tmp_path):
    """Each malformed case of the issue's list: exit 2, file named, no traceback, output untouched."""
    case = _broken(tmp_path, "broken.toml", MALFORMED[kind](_example_text()))
    out = tmp_path / "out"
    out.mkdir()
    (out / "trajectory.csv").write_text("previous")
    r = run_cli("simulate", case, "--out", out)
    assert r.returncode == 2, (kind, r.stdout, r.stderr)
    assert "broken.toml" in r.stderr
    assert "Traceback" not in r.stderr
    assert [p.name for p in out.iterdir()] == ["trajectory.csv"]
    assert (out / "trajectory.csv").read_text() == "previous"


def test_bad_trajectory_row_and_missing_case_file(tmp_path):
    """A bad CSV row names the line; a case file that does not exist is named too."""
    csv = tmp_path / "track.csv"
    csv.write_text("vehicle,t,x,y,yaw_deg\nA,0.1,1.0,0.0,0.0\nA,0.2,oops,0.0,0.0\n")
    case = _broken(tmp_path, "broken.toml", _example_text().replace(
        "[parameters]", '[observations.trajectory]\nfile = "track.csv"\n\n[parameters]', 1))
    r = run_cli("simulate", case, "--out", tmp_path / "o")
    assert r.returncode == 2 and "track.csv" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()
    r = run_cli("simulate", tmp_path / "missing.toml", "--out", tmp_path / "o")
    assert r.returncode == 2 and "missing.toml" in r.stderr


def test_simulate_copes_with_a_case_outside_the_repo(tmp_path):
    """A case copied elsewhere (paths relative to the case file) still simulates."""
    case = tmp_path / "c.toml"
    shutil.copy(CASES / "sapporo-side-impact.toml", case)
    assert main(["simulate", str(case), "--out", str(tmp_path / "o")]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert all(math.isfinite(r["x"]) for r in s["rest"].values())
    assert np.isfinite(s["impact"]["energy_loss_J"])


def test_estimate_writes_result_history_and_fit(tmp_path):
    """estimate writes result.json with the contract's keys, history.csv (nfev,fun; each row an
    improvement, so fun strictly falls) and fit.png. The case has [truth], so parameter_error
    is there and equals estimate minus truth."""
    out = tmp_path / "est"
    r = run_cli("estimate", CASES / "front-to-rear.toml", "--estimator", "nlopt.ln_bobyqa", "--max-evals", "400",
                "--seed", "1", "--out", out)
    assert r.returncode == 0, r.stderr
    res = json.loads((out / "result.json").read_text())
    assert {"case", "tire_model", "estimator", "objective", "seed", "provenance", "x", "fun", "nfev", "wall_time_s",
            "success", "message", "rest_error", "parameter_error"} <= set(res)
    assert res["estimator"] == "nlopt.ln_bobyqa" and res["seed"] == 1 and res["objective"] == "paper"
    # the estimator keeps to its budget; the default least-squares polish after it is counted too
    assert res["polish"]["nfev_before"] <= 400
    assert res["nfev"] == res["polish"]["nfev_before"] + res["polish"]["nfev_polish"]
    truth = {"e_n": 0.2, "A.friction": 0.75}  # from the case's [truth]
    for name, value in truth.items():
        assert res["parameter_error"][name] == pytest.approx(res["x"][name] - value, abs=1e-12)
    assert set(res["rest_error"]) == {"A", "B"}
    hist = pd.read_csv(out / "history.csv")
    assert list(hist.columns) == ["nfev", "fun"]
    assert (np.diff(hist.fun) < 0).all() and hist.fun.iloc[-1] == pytest.approx(res["fun"])
    assert (out / "fit.png").read_bytes()[:4] == b"\x89PNG"


def test_estimate_bad_options_exit_2(tmp_path):
    """Unknown estimator, bad objective, negative budget: exit 2 with the problem named."""
    case = CASES / "front-to-rear.toml"
    for extra, message in ((["--estimator", "box"], "unknown estimator 'box'"),
                           (["--max-evals", "0"], "--max-evals"),
                           (["--objective", "l2"], "invalid choice")):
        r = run_cli("estimate", case, "--out", tmp_path / "o", *extra)
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv", [["tire-curves", "--tire", "gim", "--tire", "nosuch"], ["precompile", "--tire", "nosuch"]])
def test_a_repeatable_tire_option_names_itself(argv, tmp_path, capsys):
    """Session 32's probe: `tire-curves --tire nosuch` and `precompile --tire nosuch` said "unknown tire
    model 'nosuch'" without the option (synth named it): each value of a repeatable --tire is checked
    as the single one is."""
    assert main(argv + (["--out", str(tmp_path / "c.png")] if argv[0] == "tire-curves" else [])) == 2
    assert "--tire: unknown tire model 'nosuch'" in capsys.readouterr().err
    assert not (tmp_path / "c.png").exists()


def test_tire_curves_takes_a_comma_list_or_all_as_speed_does(tmp_path, capsys):
    """Session 34's probe: `tire-curves --tire gim,sakai` said "unknown tire model 'gim,sakai'; did you
    mean 'sakai'?" (speed takes such a list, and `all`). Now each --tire is a name, a comma list or
    `all`, checked by speed's tire_list (an empty name in a list is exit 2 naming --tire)."""
    from workbench import registry
    from workbench.fit.speed import tire_list

    assert tire_list("gim, sakai") == ["gim", "sakai"] and tire_list("all") == registry.names("tire_models")
    assert main(["tire-curves", "--tire", "gim,sakai", "--tire", "gim", "--out", str(tmp_path / "a.png")]) == 0
    assert main(["tire-curves", "--tire", "all", "--out", str(tmp_path / "b.png")]) == 0
    # session 40's probe: a name repeated inside a list ("gim,gim") and `all` inside one were refused, against the
    # docs ("a repeated name drawn once"); and a load where the stiffness defaults leave their bounds is warned of
    assert main(["tire-curves", "--tire", "gim,gim", "--out", str(tmp_path / "d.png")]) == 0
    assert main(["tire-curves", "--tire", "all,gim", "--out", str(tmp_path / "e.png")]) == 0
    capsys.readouterr()
    assert main(["tire-curves", "--tire", "gim", "--fz", "1", "--out", str(tmp_path / "f.png")]) == 0
    err = capsys.readouterr().err
    assert "gim: at --fz 1 N its default longitudinal_stiffness (20 x F_z = 20) lies outside its bounds" in err, err
    assert main(["tire-curves", "--tire", "gim", "--fz", "4000", "--out", str(tmp_path / "g.png")]) == 0
    assert "lies outside its bounds" not in capsys.readouterr().err
    assert main(["tire-curves", "--tire", "gim,,sakai", "--out", str(tmp_path / "c.png")]) == 2
    assert "--tire: 'gim,,sakai': an empty name in the list" in capsys.readouterr().err
    assert not (tmp_path / "c.png").exists()


def test_provenance_records_the_workbenchs_own_commit_not_that_of_a_repository_it_is_installed_in(tmp_path):
    """Session 40's installation probe: with the package installed in a venv inside a user's own git repository,
    every output's git_commit was the user's project's commit (and +dirty by the user's files). Reference: a
    copy of workbench/provenance.py in <repo>/venv/site-packages/workbench of a fresh git repository gives
    None; the same file where the repository's top level is the package's parent (a clone) gives that
    repository's HEAD."""
    import importlib.util
    import shutil
    import subprocess

    src = Path(__file__).resolve().parents[1] / "workbench" / "provenance.py"

    def commit_of(package_dir: Path):
        package_dir.mkdir(parents=True)
        shutil.copy(src, package_dir / "provenance.py")
        spec = importlib.util.spec_from_file_location(f"prov_{abs(hash(package_dir))}", package_dir / "provenance.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod.git_commit()

    def repo(root: Path) -> str:
        root.mkdir(parents=True, exist_ok=True)
        git = ["git", "-c", "user.email=t@t", "-c", "user.name=t"]
        subprocess.run(git + ["init", "-q", str(root)], check=True)
        subprocess.run(git + ["-C", str(root), "commit", "-q", "--allow-empty", "-m", "x"], check=True)
        return subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()

    repo(tmp_path / "project")
    assert commit_of(tmp_path / "project" / "venv" / "site-packages" / "workbench") is None
    head = repo(tmp_path / "clone")
    assert commit_of(tmp_path / "clone" / "workbench") in (head, head + "+dirty")


def test_a_negative_comma_list_is_joined_to_its_option_but_not_after_a_double_dash():
    """Session 40's probe: `--noise -1,0.5` was "expected one argument"; joined, the option's own check names
    the value. Its review: after `--` every word is a positional (a file named `-1,2.toml`), left alone."""
    from workbench.cli import _negative_lists_joined

    assert _negative_lists_joined(["synth", "c.toml", "--noise", "-1,0.5"]) == ["synth", "c.toml", "--noise=-1,0.5"]
    assert _negative_lists_joined(["simulate", "--", "-1,2.toml"]) == ["simulate", "--", "-1,2.toml"]
    assert _negative_lists_joined(["x", "--set", "A=-1"]) == ["x", "--set", "A=-1"]     # not a list: as it was
