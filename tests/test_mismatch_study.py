"""`workbench mismatch-study` (issue 11, point 6): its task list and its run folder.

No diagnosis runs here (each takes about a minute; the study itself is the measurement,
docs/diagnosis.md): the task list is read from the shipped study file, and the run-folder
tests replace the one-task function ``run_one`` by a function that returns the task's row
at once, so what is checked is the machinery around it: the subset, the refusals, the
one-row-per-task file, ``--resume`` after an interrupted run and the summary from every row.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from workbench import cli
from workbench.loop import mismatch_study as ms

ROOT = Path(__file__).resolve().parents[1]
CONFIG = str(ROOT / "experiments" / "undeclared-effects-mismatch.toml")


def test_mismatch_study_smoke_subset_covers_every_effect_once_on_mismatched_data():
    """`--smoke` of the mismatch study: clean data at SMOKE_CLEAN mismatches and each library and
    foreign effect of the study file exactly once, every task with a mismatch (a setting the fit
    does not share), the first seed, the smoke budget, an effect with a `scenario` only there.
    Reference: the effect names and mismatches read from the study file itself, not written here."""
    full_cfg, smoke_cfg = ms.load_config(CONFIG), ms.load_config(CONFIG, smoke=True)
    full, smoke = ms.tasks(full_cfg), ms.tasks(smoke_cfg)
    names = [e["name"] for e in full_cfg["effects"] + full_cfg["foreign"]]
    assert sorted(t["job"]["name"] for t in smoke if t["job"]["kind"] != "clean") == sorted(names)
    clean = [t["mismatch"]["label"] for t in smoke if t["job"]["kind"] == "clean"]
    assert len(set(clean)) == len(clean) == ms.SMOKE_CLEAN
    assert all(t["mismatch"] for t in smoke) and {t["seed"] for t in smoke} == {full_cfg["seeds"]["first"]}
    assert all(t["max_evals"] == smoke_cfg["max_evals"] < full_cfg["max_evals"] for t in smoke)
    assert len(smoke) == ms.SMOKE_CLEAN + len(names) < len(full) / 10
    for e in full_cfg["effects"] + full_cfg["foreign"]:     # an effect tied to a scenario runs only there
        if "scenario" in e:
            assert {t["scenario"] for t in full if t["job"].get("name") == e["name"]} == \
                {str(full_cfg["_root"] / e["scenario"])}
    # every task has its own identity (what --resume compares), and a smoke task is not a full one
    keys = [ms.task_row_key(t) for t in full]
    assert len(set(keys)) == len(keys)
    assert not {ms.task_row_key(t) for t in smoke} & set(keys)


def fake_row(task: dict) -> dict:
    """The row run_one would return, with an outcome chosen from the task alone (no diagnosis)."""
    j = task["job"]
    return {"scenario": Path(task["scenario"]).stem, "mismatch": task["mismatch"]["label"], "kind": j["kind"],
            "effect": j.get("name", ""), "seed": task["seed"], "max_evals": task["max_evals"], "verdict": "none",
            "kept": "", "base_model_change": "", "rms_before_m": 0.05, "rms_after_m": 0.05, "noise_rms_m": 0.042,
            "outcome": {"clean": "right", "library": "missed", "foreign": "not kept"}[j["kind"]],
            "wall_time_s": 0.0}


def test_mismatch_study_resumes_an_interrupted_run_and_summarises_every_row(tmp_path, monkeypatch, capsys):
    """A run killed after 4 of the 15 smoke tasks leaves 4 whole rows and a torn fifth line; the same
    command again is exit 2 naming --out (the rows are kept, not replaced); with --resume it cuts the
    torn line, runs only the 11 missing tasks, and summary.json counts all 15 (3 clean, 8 library, 4
    foreign: the study file's own numbers). Reference: the task list of the shipped study file."""
    calls: list[tuple] = []

    def interrupted(task):
        if len(calls) == 4:
            with open(tmp_path / "runs.csv", "a", encoding="utf-8") as fh:
                fh.write("intersection-spin,sakai ty")        # the line a kill would tear
            raise KeyboardInterrupt
        calls.append(ms.task_row_key(task))
        return fake_row(task)

    monkeypatch.setattr(ms, "run_one", interrupted)
    with pytest.raises(KeyboardInterrupt):
        ms.run_study(CONFIG, str(tmp_path), smoke=True, progress=False)
    first = (tmp_path / "runs.csv").read_text()
    assert first.count("\n") == 5 and not (tmp_path / "summary.json").exists()

    assert cli.main(["mismatch-study", CONFIG, "--smoke", "--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "--resume" in err and "Traceback" not in err
    assert (tmp_path / "runs.csv").read_text() == first

    again: list[tuple] = []
    monkeypatch.setattr(ms, "run_one", lambda t: again.append(ms.task_row_key(t)) or fake_row(t))
    assert cli.main(["mismatch-study", CONFIG, "--smoke", "--out", str(tmp_path), "--resume", "--quiet"]) == 0
    smoke = [ms.task_row_key(t) for t in ms.tasks(ms.load_config(CONFIG, smoke=True))]
    assert len(again) == len(smoke) - 4 and not set(again) & set(calls)
    rows = pd.read_csv(tmp_path / "runs.csv", keep_default_na=False)
    assert list(rows.columns) == ms.COLUMNS and len(rows) == len(smoke)
    assert sorted(ms.task_key(r) for r in rows.to_dict("records")) == sorted(smoke)
    import json

    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["clean_false_claims"]["of"], summary["library_found_first_alone"]["of"],
            summary["foreign_wrong"]["of"]) == (3, 8, 4)
    assert summary["clean_false_claims"]["count"] == 0 and summary["library_found_first_alone"]["count"] == 0
    assert set(summary["provenance"]) >= {"workbench_version", "git_commit", "created"}   # as every JSON output


def test_mismatch_study_refuses_a_foreign_runs_csv_and_bad_workers(tmp_path, capsys):
    """An --out holding a runs.csv the study did not write is exit 2 naming --out (and, with
    --resume, naming --resume: its columns differ), the file left as it was; --workers 0 is exit 2
    and creates nothing. Nothing is run (the checks come before any task)."""
    (tmp_path / "runs.csv").write_text("earlier rows\n")
    assert cli.main(["mismatch-study", CONFIG, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    # not this study's file: no --force offered (it would replace the user's file; session 29)
    assert "--out" in err and "is not a mismatch study's" in err and "--force" not in err and "Traceback" not in err
    assert cli.main(["mismatch-study", CONFIG, "--out", str(tmp_path), "--resume"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert (tmp_path / "runs.csv").read_text() == "earlier rows\n"
    assert cli.main(["mismatch-study", CONFIG, "--out", str(tmp_path / "new"), "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err and not (tmp_path / "new").exists()
    for bad in ("0", "4"):      # the study file has three seeds
        assert cli.main(["mismatch-study", CONFIG, "--out", str(tmp_path / "new"), "--seeds", bad]) == 2
        err = capsys.readouterr().err
        assert "--seeds" in err and "3" in err and "Traceback" not in err and not (tmp_path / "new").exists()


def test_mismatch_study_seeds_option_keeps_the_first_seeds():
    """--seeds N: the tasks of the study's first N seeds, nothing else (the same tasks the full
    study has for those seeds; reference: the full task list filtered by seed)."""
    full_cfg = ms.load_config(CONFIG)
    first = full_cfg["seeds"]["first"]
    full = [ms.task_row_key(t) for t in ms.tasks(full_cfg)]
    one = [ms.task_row_key(t) for t in ms.tasks(ms.load_config(CONFIG, seeds=1))]
    assert one == [k for k in full if k[4] == first] and 0 < len(one) < len(full)


def test_the_three_part_studies_make_up_the_whole_study():
    """The clean, one-car and both-cars configs are run on their own (README, issue 11) and quoted as
    parts of the whole study: together they hold exactly its tasks, each once, with its settings
    (reference: the whole study's task list; a part that drifted from it, a mismatch relabelled or an
    effect's parameters changed, fails here)."""
    def keys(cfg):
        return [json.dumps([ms.task_row_key(t), {k: v for k, v in t.items() if k != "scenario"}], sort_keys=True,
                           default=str) for t in ms.tasks(cfg)]

    whole = sorted(keys(ms.load_config(CONFIG)))
    parts = []
    for name in ("clean", "one-car", "both-cars"):
        parts += keys(ms.load_config(str(ROOT / "experiments" / f"undeclared-effects-mismatch-{name}.toml")))
    assert sorted(parts) == whole and len(set(parts)) == len(parts)


def test_mass_nuisances_at_their_prior_means_leave_the_residual_unchanged():
    """The base-model step frees each vehicle's mass and yaw inertia with a prior of
    MASS_PRIOR_REL_SD around the written value; delta_bic compares the model without them as the
    one with them at their prior means, their residuals 0 appended (evidence.delta_bic). Checked
    here: at those means the freed model's residual vector IS the base residual followed by one
    zero per freed parameter (same simulation: the written masses), and moving A's mass by one
    prior sd changes the prior residual by exactly 1 and the tracked residuals. Reference: the
    definition of a Gaussian prior residual, (value - mean) / sd, and the base model's own run;
    tolerance 1e-9: the same arithmetic."""
    import numpy as np

    from workbench.cases.case import load_case
    from workbench.fit.objective import CaseProblem
    from workbench.loop.base_model import MASS_PRIOR_REL_SD, with_mass_nuisances
    from workbench.loop.synth import make_synthetic

    case = load_case(ROOT / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml")
    case = make_synthetic(case, [], 0.03, 0.5, 10.0, seed=3).case
    freed, start = with_mass_nuisances(case)
    names = list(freed.parameters)[len(case.parameters):]
    assert names == ["A.mass", "A.yaw_inertia", "B.mass", "B.yaw_inertia"]
    assert start == [v for veh in case.vehicles for v in (veh.mass, veh.yaw_inertia)]
    assert all(freed.priors[n][1] == MASS_PRIOR_REL_SD * freed.priors[n][0] for n in names)
    base, nuis = CaseProblem(case, "gim", "wls"), CaseProblem(freed, "gim", "wls")
    x = base.model.x0
    r0 = base.residuals(x[None, :])[0]
    x1 = np.concatenate([x, start])
    r1 = nuis.residuals(x1[None, :])[0]
    assert r1.size == r0.size + 4
    np.testing.assert_allclose(r1[:r0.size], r0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r1[r0.size:], 0.0, atol=1e-12)
    x1[len(x)] *= 1 + MASS_PRIOR_REL_SD
    r2 = nuis.residuals(x1[None, :])[0]
    assert abs(r2[r0.size] - 1.0) < 1e-9 and np.abs(r2[:r0.size] - r0).max() > 0.1
    assert with_mass_nuisances(freed) == (None, [])       # nothing left to free


def test_threshold_table_reads_the_outcomes_again_from_the_recorded_delta_bic():
    """summary.json's threshold_table: the outcome at a higher selection threshold, read off the
    recorded delta-BICs (mismatch_study.at_threshold). Constructed rows, the expected counts worked
    out by hand: a kept effect whose delta-BIC is not above the threshold is dropped with everything
    kept beside it (clean: right; library: missed; foreign: not kept); at the run's own threshold
    (2) the table is the study's own rates."""
    def row(kind, outcome, kept):
        return {"kind": kind, "outcome": outcome, "delta_bic_kept": kept, "mismatch": "m"}

    rows = [row("clean", "false claim", "4.0"), row("clean", "right", ""),
            row("library", "found", "15.0"), row("library", "found", "8.0;40.0"), row("library", "missed", ""),
            row("foreign", "wrong", "30.0"), row("foreign", "stand-in", "12.0")]
    summary = ms.summarise(rows)
    table = {t["threshold"]: t for t in summary["threshold_table"]}
    assert table[2.0]["clean_false_claims"] == summary["clean_false_claims"] == {"count": 1, "of": 2, "rate": 0.5}
    assert table[2.0]["library_found_first_alone"]["count"] == summary["library_found_first_alone"]["count"] == 2
    assert table[6.0]["clean_false_claims"]["count"] == 0 and table[6.0]["library_found_first_alone"]["count"] == 2
    assert table[10.0]["library_found_first_alone"]["count"] == 1          # 8;40 dropped whole
    assert table[20.0]["library_found_first_alone"]["count"] == 0 and table[20.0]["foreign_wrong"]["count"] == 1
    assert table[50.0]["foreign_wrong"] == {"count": 0, "of": 2, "rate": 0.0}
    assert ms.at_threshold(rows[6], 20.0) == "not kept" and ms.at_threshold(rows[6], 10.0) == "stand-in"
    # session 40's probe: a kept effect of delta-BIC 2.04 was written "2.0" and dropped at the 2.0 row, beside a
    # headline counting it kept; at the diagnosis' own threshold the row's outcome stands, and the value is
    # written in full (6 significant digits)
    near = [row("library", "found", "2.0")]
    assert {t["threshold"]: t for t in ms.summarise(near)["threshold_table"]}[2.0]["library_found_first_alone"][
        "count"] == ms.summarise(near)["library_found_first_alone"]["count"] == 1


def test_run_one_turns_a_diagnosis_into_the_studys_row(monkeypatch):
    """mismatch_study.run_one with the data making and the diagnosis stubbed (the real diagnosis is
    the study itself; the other tests here stub run_one whole): the row has every column, and its
    outcome follows the rules of docs/diagnosis.md: a library effect kept alone with the error at
    most 1.5x the noise is `found`, the same kept with the error above that is `wrong` (a kept
    effect that does not explain the data is not the effect found); a foreign effect's declared
    stand-in kept is `stand-in`; anything kept in clean data is a false claim. (Session 20's
    refactor left a name undefined here, and every task of the study failed: this is the test that
    was missing.)"""
    from types import SimpleNamespace

    from workbench.loop import diagnosis

    cfg = ms.load_config(str(ROOT / "experiments" / "undeclared-effects-mismatch.toml"), False, 1)
    todo = ms.tasks(cfg)
    pick = {k: next(t for t in todo if t["job"]["kind"] == k and (k != "foreign" or t["job"].get("stand_ins")))
            for k in ("clean", "library", "foreign")}
    answer = {}

    def fake_diagnosis(case, *args, **kw):
        kept, after = answer["kept"], answer["after"]
        return SimpleNamespace(to_json=lambda: {
            "selected": [{"effect": e, "delta_bic": 500.0, "vehicle": answer.get("vehicle")} for e in kept],
            "residual_verdict": "explained",
            "before": {"rms_position_m": 0.30}, "after": {"rms_position_m": after, "noise_rms_position_m": 0.042},
            "base_model": {"chosen": None},
            "rounds": [[{"effect": kept[0] if kept else "curb_strike", "delta_bic": 500.0, "flags": [],
                         "consistent_with_noise": True}]]})

    ids = [("A", "B")]
    monkeypatch.setattr(ms, "study_data", lambda task: SimpleNamespace(vehicle_ids=ids[0]))
    monkeypatch.setattr(ms, "effect_is_inert", lambda task: False)
    monkeypatch.setattr(diagnosis, "diagnose_case", fake_diagnosis)
    lib, foreign = pick["library"]["job"]["name"], pick["foreign"]["job"]
    for task, kept, after, outcome in [(pick["library"], [lib], 0.05, "found"),
                                       (pick["library"], [lib], 0.07, "wrong"),
                                       (pick["library"], [], 0.30, "missed"),
                                       (pick["foreign"], [foreign["stand_ins"][0]], 0.05, "stand-in"),
                                       (pick["foreign"], ["aero_drag"] if "aero_drag" not in foreign["stand_ins"]
                                        else ["load_transfer"], 0.05, "wrong"),
                                       (pick["clean"], ["road_grade"], 0.04, "false claim"),
                                       (pick["clean"], [], 0.04, "right")]:
        answer.update(kept=kept, after=after, vehicle=task["job"].get("vehicle"))
        row = ms.run_one(task)
        assert list(row) == ms.COLUMNS
        assert row["outcome"] == outcome, (task["job"], kept, after)
        on = f" on {task['job']['vehicle']}" if task["job"].get("vehicle") else ""
        assert row["mismatch"] == task["mismatch"]["label"] and row["kept"] == ";".join(k + on for k in kept)
    # probe (session 29): an effect of one car kept on the other, or on both, was scored `found` (and
    # a stand-in on the wrong car `stand-in`): the vehicle the kept effect acts on must be the data's
    one_car = next(t for t in todo if t["job"]["kind"] == "library" and t["job"].get("vehicle"))
    one_foreign = next(t for t in todo if t["job"]["kind"] == "foreign" and t["job"].get("vehicle")
                       and t["job"].get("stand_ins"))
    for task, name in ((one_car, one_car["job"]["name"]), (one_foreign, one_foreign["job"]["stand_ins"][0])):
        other = "B" if task["job"]["vehicle"] == "A" else "A"
        for vehicle, outcome in ((task["job"]["vehicle"], {"library": "found", "foreign": "stand-in"}),
                                 (other, {"library": "wrong", "foreign": "wrong"}),
                                 (None, {"library": "wrong", "foreign": "wrong"})):
            answer.update(kept=[name], after=0.05, vehicle=vehicle)
            row = ms.run_one(task)
            assert row["outcome"] == outcome[task["job"]["kind"]], (task["job"], vehicle)
    # session 30's probe: in a one-car scenario the diagnosis names no vehicle (its effect acts on the
    # only car), and the study's `vehicle = "A"` scored the right find `wrong`
    ids[0] = ("A",)
    answer.update(kept=[one_car["job"]["name"]], after=0.05, vehicle=None)
    assert ms.run_one(dict(one_car, job=dict(one_car["job"], vehicle="A")))["outcome"] == "found"


def _started(task):
    """A task of the test below: marks that it started; the first one fails."""
    Path(task["dir"], f"started-{task['i']}").touch()
    if task["i"] == 0:
        raise RuntimeError("task 0 failed")
    import time
    time.sleep(0.3)
    return task["i"]


def test_a_failed_task_ends_a_run_on_workers_without_running_the_rest(tmp_path):
    """studies.execution.execute on two worker processes: the first of 24 tasks raises; the error
    reaches the caller, and the tasks not yet started are cancelled rather than run (before, the
    pool's `with` waited for all of them before the error was seen). Counted, not timed: the tasks
    that started, at most the two running and the few the pool had already queued."""
    from workbench.studies.execution import execute

    todo = [{"i": i, "dir": str(tmp_path)} for i in range(24)]
    with pytest.raises(RuntimeError, match="task 0 failed"):
        execute(todo, _started, lambda row: None, workers=2)
    started = len(list(tmp_path.glob("started-*")))
    assert 1 <= started <= 8, started


def test_the_shared_kernel_never_holds_a_foreign_effect():
    """A foreign effect is loadable while the study makes its data, and the diagnosis after it runs
    on the shared kernel of the installed effects alone (`simulation.kernel_plan`). Before, a process
    whose first kernel was the data generator's cached the foreign hook into the shared list (it
    is read once per process), so every later diagnosis in that process compiled a kernel family
    of its own (the same numbers, the hook switched off, but 210 of a 333 s diagnosis on a fresh
    cache). Reference: the installed effects, read from the registry outside the block."""
    from workbench import registry
    from workbench.loop.foreign_effects import available
    from workbench.physics import simulation

    installed = registry.names("effects")
    simulation._registered_effects.cache_clear()   # as in a fresh worker process
    try:
        with available(["deflated_side"]):
            foreign = registry.load("effects", "deflated_side")
            own, positions = simulation.kernel_plan([foreign])   # the data generator's kernel
            assert positions is None and [e.name for e in own] == ["deflated_side"]
        assert "deflated_side" not in registry.names("effects")
        assert [e.name for e in simulation._registered_effects()] == installed
        shared, _ = simulation.kernel_plan([registry.load("effects", "road_grade")])
        assert [e.name for e in shared] == installed
    finally:
        simulation._registered_effects.cache_clear()


def test_mismatch_study_resume_with_another_noise_or_mismatch_value_is_refused(tmp_path, monkeypatch, capsys):
    """Probe (session 26): changing the noise, or a mismatch's value under the same label, and
    resuming kept the old rows as the new study's (summary.json built from rows of the old noise),
    exit 0. Now exit 2 naming what differs (studies/settings.py), runs.csv untouched; the same file
    resumes as before. run_one is replaced by fake_row (no diagnosis)."""
    monkeypatch.setattr(ms, "run_one", fake_row)
    text = Path(CONFIG).read_text(encoding="utf-8")
    cfg = tmp_path / "study.toml"
    cfg.write_text(text.replace('"cases/', f'"{ROOT / "experiments"}/cases/'), encoding="utf-8")
    out = tmp_path / "o"
    assert cli.main(["mismatch-study", str(cfg), "--smoke", "--out", str(out), "--quiet"]) == 0
    rows = (out / "runs.csv").read_bytes()
    assert "noise = [0.03, 0.5]" in cfg.read_text() and "stiffness_scale = 0.7" in cfg.read_text()
    for old, new, named in (("noise = [0.03, 0.5]", "noise = [0.05, 0.5]", "fit.noise"),
                            ("stiffness_scale = 0.7", "stiffness_scale = 0.6", "mismatch.stiffness x0.7"),
                            # probe (session 29): a key added to a labelled mismatch counted as growth
                            ('tire_model = "sakai"\n', 'tire_model = "sakai"\nstiffness_scale = 1.3\n',
                             "mismatch.sakai tyres.stiffness_scale")):
        (tmp_path / "changed.toml").write_text(cfg.read_text().replace(old, new, 1), encoding="utf-8")
        assert cli.main(["mismatch-study", str(tmp_path / "changed.toml"), "--smoke", "--out", str(out), "--resume",
                         "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "holds rows made with other settings" in err and named in err, err
        assert (out / "runs.csv").read_bytes() == rows
    assert cli.main(["mismatch-study", str(cfg), "--smoke", "--out", str(out), "--resume", "--quiet"]) == 0


def test_two_scenarios_with_one_file_name_are_refused(tmp_path, capsys):
    """Session 28's determinism probe: runs.csv knows a scenario by its file's stem, so two scenario
    files of one name in different folders shared their rows, and after a kill `--resume` took the
    second's tasks as done (1 of 1 effects found instead of 1 of 2). Refused on loading, naming the
    key and the file, exit 2, as effects-study does."""
    import re
    import shutil

    text = Path(CONFIG).read_text()
    scen = ms.load_config(CONFIG)["scenarios"][0]
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        shutil.copy(Path(CONFIG).parent / scen, tmp_path / d / Path(scen).name)
        for extra in (Path(CONFIG).parent / scen).parent.glob(Path(scen).stem + ".*"):
            shutil.copy(extra, tmp_path / d / extra.name)
    body = re.sub(r"(?m)^scenarios\s*=.*$", f'scenarios = ["a/{Path(scen).name}", "b/{Path(scen).name}"]', text, 1)
    cfg = tmp_path / "dup.toml"
    cfg.write_text(body)
    assert cli.main(["mismatch-study", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "scenarios[1]" in err and f"also named {Path(scen).name}" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_a_runs_csv_of_the_users_is_not_called_an_earlier_run(tmp_path, capsys):
    """Probe (session 29): a folder holding someone else's runs.csv was refused as holding "runs.csv
    of an earlier run", with --force offered, which would replace the user's file. Now the message
    says it is not a mismatch study's and offers no --force; the file is left as it was."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "runs.csv").write_text("a,b\n1,2\n")
    assert cli.main(["mismatch-study", CONFIG, "--smoke", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "is not a mismatch study's (its header differs)" in err and "--force" not in err, err
    assert (out / "runs.csv").read_text() == "a,b\n1,2\n"
    # session 33's probe: --force deleted such a file (a `workbench run`'s) and started over in its folder
    assert cli.main(["mismatch-study", CONFIG, "--smoke", "--out", str(out), "--quiet", "--force"]) == 2
    assert "is not a mismatch study's" in capsys.readouterr().err
    assert (out / "runs.csv").read_text() == "a,b\n1,2\n"
    # ... but one whose folder's settings.json says a mismatch study made it (an older version's columns)
    # is the study's own: offered --resume or --force, not called someone else's
    (out / "settings.json").write_text('{"command": "mismatch-study", "settings": {}, "files": {}}')
    assert cli.main(["mismatch-study", CONFIG, "--smoke", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "already holds runs.csv of an earlier run" in err and "--force" in err, err


def test_an_effect_its_tasks_could_not_declare_is_refused_on_loading(tmp_path, capsys):
    """Session 35's probe: `road_grade` with `vehicle = "A"` passed the file's checks, and every task of
    it then failed where synth declares the effect ("a property of the road: ... no 'vehicle'"). The
    file's check now declares each effect on each scenario it runs in, as its tasks will: exit 2 naming
    the entry's key and the scenario, nothing written. The file as shipped still loads (the control)."""
    text = Path(CONFIG).read_text()
    assert ms.load_config(CONFIG)["effects"]   # (the control: it raises on a problem)
    graded = text.replace('name = "road_grade"\n', 'name = "road_grade"\nvehicle = "A"\n', 1)
    assert graded != text
    cfg = tmp_path / "grade.toml"
    cfg.write_text(graded.replace('"cases/', f'"{(Path(CONFIG).parent / "cases").as_posix()}/'))
    assert cli.main(["mismatch-study", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    k = next(i for i, e in enumerate(tomllib.loads(graded)["effects"]) if e["name"] == "road_grade")
    assert f"effects[{k}].vehicle" in err and "property of the road" in err and "intersection-spin.toml)" in err, err
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_an_entry_that_changes_nothing_in_every_scenario_is_refused_on_loading(tmp_path, capsys, monkeypatch):
    """Session 40's probe: `[[effects]] name = "road_grade"` with no params (a grade of 0) ran the whole study,
    its every task 'no effect in the data' and the effect untested, where effects-study refuses such an entry.
    Reference: synth.changes_nothing, the rule effects-study uses (every rest position and time as without
    it): the shipped file's road_grade with its params emptied is exit 2 naming the entry, nothing written."""
    text = Path(CONFIG).read_text()
    data = tomllib.loads(text)
    k = next(i for i, e in enumerate(data["effects"]) if e["name"] == "road_grade")
    start = text.index('name = "road_grade"')
    params = text.index("params", start)
    end = text.index("\n", text.index("}", params)) if "{" in text[params:text.index("\n", params)] else None
    assert end is not None, "the shipped road_grade entry's params are an inline table"
    flat = text[:params] + "params = {}" + text[end:]
    cfg = tmp_path / "flat.toml"
    cfg.write_text(flat.replace('"cases/', f'"{(Path(CONFIG).parent / "cases").as_posix()}/'))

    def no_run(task):   # (were the entry not refused, the whole study would run: hours, not a failure)
        raise AssertionError("a task ran: the inert entry was not refused on loading")

    monkeypatch.setattr(ms, "run_one", no_run)
    assert cli.main(["mismatch-study", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"effects[{k}].params: road_grade with its defaults changes nothing" in err, err
    assert not (tmp_path / "o").exists()


def test_an_effect_that_changes_nothing_in_the_data_is_not_scored(monkeypatch):
    """Session 35's probe: a curb strike at 15 s, after both cars stopped, made data equal to clean
    data, and the study scored the diagnosis's (right) silence as `missed`. Reference: the scenario's
    cars are at rest by t_max (the same test's control strike at 1 s moves them), so a strike at
    t_max changes no rest position or time (synth.changes_nothing); such a task is not diagnosed, its
    outcome says so, and the rates leave it out (constructed rows, counts by hand)."""
    from workbench.loop import diagnosis

    cfg = ms.load_config(CONFIG, False, 1)
    task = next(t for t in ms.tasks(cfg) if t["job"]["kind"] == "library" and t["job"]["name"] == "curb_strike")
    case = ms.load_case(task["scenario"])
    assert ms.effect_is_inert(task) is False     # the file's strike acts
    late = dict(task, job=dict(task["job"], params=dict(task["job"]["params"], time_s=case.t_max)))
    monkeypatch.setattr(diagnosis, "diagnose_case", lambda *a, **k: pytest.fail("an inert task was diagnosed"))
    row = ms.run_one(late)
    assert list(row) == ms.COLUMNS and row["outcome"] == ms.INERT and row["kind"] == "library"
    rows = [{"kind": "library", "outcome": "found", "delta_bic_kept": "50.0", "mismatch": "m"},
            {"kind": "library", "outcome": "missed", "delta_bic_kept": "", "mismatch": "m"},
            {**row, "mismatch": "m"}]
    s = ms.summarise(rows)
    assert s["library_found_first_alone"] == {"count": 1, "of": 2, "rate": 0.5} and s["no_effect_in_the_data"] == 1
    assert all(t["library_found_first_alone"]["of"] == 2 for t in s["threshold_table"])
