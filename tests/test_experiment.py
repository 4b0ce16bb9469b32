"""Experiments from config files: runs.csv rows, --resume after a kill, executors, bad files."""

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workbench.studies.experiment import load_experiment, read_done, run_experiment, task_key

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "experiments" / "cases" / "front-to-rear.toml"


def write_experiment(tmp_path, body="", **over):
    keys = {"name": '"tiny"', "cases": f'["{CASE}"]', "truth_tire_models": '["gim"]', "tire_models": '["gim"]',
            "estimators": '["box_complex"]', "seeds": "[0, 1, 2]", "budgets": "[300]", "objective": '"paper"',
            "identifiability": "false"}
    keys.update(over)
    text = "format = 1\n" + "".join(f"{k} = {v}\n" for k, v in keys.items() if v is not None) + body
    p = tmp_path / "exp.toml"
    p.write_text(text)
    return p


def test_rows_and_determinism(tmp_path):
    """One row per run with the contract's columns; the same file run twice gives the same
    results (wall time aside): every run is seeded."""
    exp = write_experiment(tmp_path, identifiability="true")
    a = pd.read_csv(run_experiment(exp, tmp_path / "a", progress=False, plots=False) / "runs.csv")
    b = pd.read_csv(run_experiment(exp, tmp_path / "b", progress=False, plots=False) / "runs.csv")
    assert len(a) == 3
    for col in ["case", "truth_tire_model", "tire_model", "estimator", "seed", "fun", "nfev", "wall_time_s",
                "rest_distance_error_m", "rest_yaw_error_deg", "rest_distance_error_m.A", "error.e_n",
                "error.B.slip_rear", "jac_sv.1", "jac_rank"]:
        assert col in a.columns, col
    assert (a.nfev <= 300).all()
    cols = [c for c in a.columns if c != "wall_time_s"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    # rest positions only: at most 6 independent observation directions for 10 parameters
    assert (a.jac_rank <= 6).all()


def test_resume_after_kill_loses_and_repeats_nothing(tmp_path):
    """Kill `workbench run` mid-way (SIGKILL), tear its last line, then --resume.

    Every row finished before the kill is kept as it was, the torn line is dropped,
    and the final file has each run exactly once."""
    exp = write_experiment(tmp_path, seeds="[0, 1, 2, 3, 4, 5, 6, 7]", budgets="[2500]")
    out = tmp_path / "out"
    runs = out / "runs.csv"
    proc = subprocess.Popen([sys.executable, "-m", "workbench.cli", "run", str(exp), "--out", str(out),
                             "--no-progress", "--no-plots"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        if runs.exists() and runs.read_text().count("\n") >= 3:  # header + 2 rows
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = runs.read_text()
    whole = before[: before.rfind("\n") + 1]
    n_before = whole.count("\n") - 1
    assert 2 <= n_before < 8, "the kill should land mid-experiment"
    with open(runs, "a") as fh:
        fh.write("front-to-rear,gim,gim,box_complex,7,25")  # a torn line, as a kill mid-write leaves
    r = subprocess.run([sys.executable, "-m", "workbench.cli", "run", str(exp), "--out", str(out), "--resume",
                        "--no-progress", "--no-plots"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    after = runs.read_text()
    assert after.startswith(whole)
    rows = list(csv.DictReader(after.splitlines()))
    keys = [task_key(row) for row in rows]
    assert len(keys) == 8 and len(set(keys)) == 8


def test_resume_cuts_torn_line(tmp_path):
    """read_done keeps whole rows and truncates a torn last line off the file."""
    exp = load_experiment(write_experiment(tmp_path))
    cols = exp.columns()
    p = tmp_path / "runs.csv"
    row = dict.fromkeys(cols, "")
    row.update(case="front-to-rear", truth_tire_model="gim", tire_model="gim", estimator="box_complex", seed="0",
               max_evals="300")
    p.write_text(",".join(cols) + "\n" + ",".join(row[c] for c in cols) + "\n" + "front-to-rear,gim,g")
    done = read_done(p, cols)
    assert done == {("front-to-rear", "gim", "gim", "box_complex", 0, 300)}
    assert p.read_text().endswith("\n") and p.read_text().count("\n") == 2


def test_worker_processes_give_the_serial_rows(tmp_path):
    """--workers 2 runs the same runs with the same results, in whatever order they finish."""
    exp = write_experiment(tmp_path)
    a = pd.read_csv(run_experiment(exp, tmp_path / "a", progress=False, plots=False) / "runs.csv")
    b = pd.read_csv(run_experiment(exp, tmp_path / "b", workers=2, progress=False, plots=False) / "runs.csv")
    cols = [c for c in a.columns if c != "wall_time_s"]
    key = ["seed"]
    pd.testing.assert_frame_equal(a[cols].sort_values(key).reset_index(drop=True),
                                  b[cols].sort_values(key).reset_index(drop=True))


def test_dask_local_cluster_gives_the_serial_rows(tmp_path):
    """The Dask executor (distributed.LocalCluster, 2 worker processes) gives the same rows."""
    pytest.importorskip("distributed")
    exp = write_experiment(tmp_path, seeds="[0, 1]")
    a = pd.read_csv(run_experiment(exp, tmp_path / "a", progress=False, plots=False) / "runs.csv")
    # in a process of its own with a deadline: in 2 of about 14 CI runs the run waited without end
    # here. A cause found in session 25 (py-spy on a hung CI worker, in test_safety's Dask probe): a
    # client never closed, collected during another client's start, waits for the lock that start
    # holds (workbench.studies.execution._run_dask). Kept apart anyway: a fresh process has no such
    # garbage, and a start that still hangs is a skip naming it, not a hung suite.
    proc = subprocess.Popen([sys.executable, "-m", "workbench.cli", "run", str(exp), "--out", str(tmp_path / "b"),
                             "--workers", "2", "--executor", "dask", "--no-progress", "--no-plots"],
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=240)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.skip("the local Dask cluster did not finish two short runs within 240 s (a start-up hang of "
                    "distributed's worker processes seen in this sandbox)")
    assert proc.returncode == 0, err
    b = pd.read_csv(tmp_path / "b" / "runs.csv")
    cols = [c for c in a.columns if c != "wall_time_s"]
    pd.testing.assert_frame_equal(a[cols].sort_values("seed").reset_index(drop=True),
                                  b[cols].sort_values("seed").reset_index(drop=True))


BAD = {
    "unknown key": ({"seedz": "[1]"}, "seedz: unknown key 'seedz'; did you mean 'seeds'"),
    "unknown estimator": ({"estimators": '["box_compelx"]'}, "unknown estimator 'box_compelx'"),
    "unknown tyre": ({"tire_models": '["gimm"]'}, "unknown tire model 'gimm'"),
    "negative seed": ({"seeds": "[-1]"}, "seeds: seeds must be non-negative"),
    # session 26: every run was made, then the tables failed (exit 1; every --resume likewise)
    "seed of 2**63": ({"seeds": "[9223372036854775808]"}, "seeds: seeds must be non-negative and below 2**63"),
    "zero budget": ({"budgets": "[0]"}, "budgets must be positive"),
    "missing case": ({"cases": '["nope.toml"]'}, "nope.toml"),
    "no name": ({"name": None}, "missing required key 'name'"),
    "bad option": ({}, "estimator_options.box_complex.alfa: unknown option"),
    # session 31's probe: a string passed the load and failed at its estimator's first run, after the
    # earlier estimators' rows were written (settings.json holding the string)
    "string option": ({}, "estimator_options.box_complex.f_tol: must be a number, not 'x'"),
    "fraction for a count": ({"estimators": '["scipy.differential_evolution"]'},
                             "estimator_options.scipy.differential_evolution.popsize: must be a whole number"),
    # session 33's probe: values the estimator itself refuses only when its run starts (Box's checks
    # differed from the experiment's; NLopt's population rule needs the case's number of unknowns),
    # each after an earlier estimator's rows and settings.json were written
    "true for a number": ({"estimators": '["scipy.nelder_mead", "box_complex"]'},
                          "estimator_options.box_complex.reflection: must be a number, not True"),
    "fraction for Box's count": ({"estimators": '["scipy.nelder_mead", "box_complex"]'},
                                 "estimator_options.box_complex.max_moves: must be a whole number from 1 to 1000"),
    "CRS2 population below n + 1": ({"estimators": '["scipy.nelder_mead", "nlopt.gn_crs2_lm"]'},
                                    "estimator_options.nlopt.gn_crs2_lm.population: 3 is below n + 1 = 11"),
    "mutation range reversed": ({"estimators": '["scipy.differential_evolution"]'},
                                "estimator_options.scipy.differential_evolution.mutation_min: 1.5 is above "
                                "mutation_max = 0.5"),
    # session 31's probe: cross = "same" paired truth gim with nothing (estimated with sakai): 0 runs, exit 0
    "cross same, no pair": ({"tire_models": '["sakai"]'}, "truth_tire_models: 'gim' not in tire_models"),
    "cross same, an estimating model unpaired": ({"tire_models": '["gim", "sakai"]'},
                                                 "tire_models: 'sakai' not in truth_tire_models"),
    "cross same, impact models unpaired": ({"truth_impact_models": '["ishikawa"]', "impact_models": '["impulse"]'},
                                           "truth_impact_models: 'ishikawa' not in impact_models"),
}
BODIES = {"bad option": "[estimator_options.box_complex]\nalfa = 1.3\n",
          "string option": '[estimator_options.box_complex]\nf_tol = "x"\n',
          "fraction for a count": '[estimator_options."scipy.differential_evolution"]\npopsize = 2.5\n',
          "true for a number": "[estimator_options.box_complex]\nreflection = true\n",
          "fraction for Box's count": "[estimator_options.box_complex]\nmax_moves = 2.5\n",
          "CRS2 population below n + 1": "[estimator_options.nlopt.gn_crs2_lm]\npopulation = 3\n",
          "mutation range reversed": "[estimator_options.scipy.differential_evolution]\nmutation_min = 1.5\n"
                                     "mutation_max = 0.5\n"}


@pytest.mark.parametrize("kind", list(BAD))
def test_bad_experiment_files_exit_2(kind, tmp_path):
    """Bad experiment files: exit 2, the file and key named, nothing written, no traceback."""
    over, message = BAD[kind]
    body = BODIES.get(kind, "")
    exp = write_experiment(tmp_path, body, **over)
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs.csv").write_text("previous\n")
    r = subprocess.run([sys.executable, "-m", "workbench.cli", "run", str(exp), "--out", str(out), "--resume"],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "exp.toml" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert (out / "runs.csv").read_text() == "previous\n"
    assert [p.name for p in out.iterdir()] == ["runs.csv"]


def test_a_case_a_run_refuses_leaves_the_folder_resumable(tmp_path, monkeypatch):
    """Session 38's probe: a case with no [parameters] passed the experiment's checks and failed in
    its first run (exit 2), after settings.json had merged its hash; then neither the mended case nor
    the old experiment file could --resume the folder's rows. (1) Such a case is now refused with the
    others' problems, naming the experiment file and cases[i], nothing written. (2) Any other input a
    run refuses before a row is written puts settings.json back as it was (here a stand-in run that
    refuses the second case), so the earlier experiment resumes the folder."""
    import workbench.studies.experiment as experiment

    text = CASE.read_text()
    bare = tmp_path / "bare.toml"
    bare.write_text(text.split("[parameters]", 1)[0])   # (its [truth], last, goes with it)
    assert "[parameters]" not in bare.read_text()
    exp = write_experiment(tmp_path, cases=f'["{CASE}", "{bare}"]')
    r = subprocess.run([sys.executable, "-m", "workbench.cli", "run", str(exp), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "exp.toml: cases[1]: bare.toml has no [parameters] to estimate" in r.stderr, r.stderr
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
    one = write_experiment(tmp_path, seeds="[0]")
    out = run_experiment(one, tmp_path / "a", progress=False, plots=False)
    settings, rows = (out / "settings.json").read_bytes(), (out / "runs.csv").read_bytes()
    other = tmp_path / "other.toml"
    other.write_text(text.replace('name = "', 'name = "other-', 1))
    grown = write_experiment(tmp_path, seeds="[0]", cases=f'["{CASE}", "{other}"]')   # (exp.toml again)
    real = experiment.run_one

    def refusing(task):
        if Path(task["case_path"]).name == "other.toml":
            raise experiment.InputError("refused by the stand-in", file=task["case_path"], key="parameters")
        return real(task)

    monkeypatch.setattr(experiment, "run_one", refusing)
    with pytest.raises(experiment.InputError, match="refused by the stand-in"):
        run_experiment(grown, out, resume=True, progress=False, plots=False)
    assert (out / "settings.json").read_bytes() == settings and (out / "runs.csv").read_bytes() == rows
    monkeypatch.setattr(experiment, "run_one", real)
    one = write_experiment(tmp_path, seeds="[0]")
    run_experiment(one, out, resume=True, progress=False, plots=False)   # the folder resumes
    assert (out / "runs.csv").read_bytes() == rows


def test_run_warns_of_implausible_values_and_starts_outside_the_bounds(tmp_path, capsys):
    """Session 38's probe: `run` said nothing of a written friction of 1.25 (above the plausible 1.2),
    nor that every estimator then started from 1, the nearest bound of [0, 1], where `simulate` and
    `estimate` warn of both. Now once per case file, before the runs (and a case without such values
    gets none: the shipped example)."""
    from workbench.cli import main

    case = tmp_path / "slippery.toml"
    case.write_text(CASE.read_text().replace("friction = 0.6", "friction = 1.25", 1))
    assert "friction = 1.25" in case.read_text()
    exp = write_experiment(tmp_path, seeds="[0]", budgets="[20]", cases=f'["{case}"]')
    assert main(["run", str(exp), "--out", str(tmp_path / "o"), "--no-plots", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "warning: slippery.toml: A.friction: 1.25 is outside the plausible range [0.05, 1.2]" in err, err
    assert "slippery.toml: A.friction: the case's value 1.25, the estimators' start, is outside its range" in err, err
    exp = write_experiment(tmp_path, seeds="[0]", budgets="[20]")
    assert main(["run", str(exp), "--out", str(tmp_path / "p"), "--no-plots", "--no-progress"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_estimators_written_as_a_table_point_to_estimator_options(tmp_path, capsys):
    """Session 38's probe: [estimators.box_complex] (a natural guess for options) gave a bare TOML error
    beside `estimators = [...]`, or "must be a list of strings, not a table" alone; both now name
    [estimator_options.NAME]."""
    from workbench.cli import main

    for extra, over in (("[estimators.box_complex]\nreflection = 1.2\n", {}),
                        ("[estimators.box_complex]\nreflection = 1.2\n", {"estimators": None})):
        exp = write_experiment(tmp_path, extra, **over)
        assert main(["run", str(exp), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert "an estimator's options go under [estimator_options.NAME]" in err and "Traceback" not in err, err


def test_existing_runs_csv_is_not_overwritten_without_resume(tmp_path):
    """A second run into the same folder without --resume refuses (exit 2) instead of losing rows."""
    exp = write_experiment(tmp_path, seeds="[0]")
    out = run_experiment(exp, tmp_path / "o", progress=False, plots=False)
    text = (out / "runs.csv").read_text()
    r = subprocess.run([sys.executable, "-m", "workbench.cli", "run", str(exp), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--resume" in r.stderr
    assert (out / "runs.csv").read_text() == text


def test_no_plots_names_the_figures_an_earlier_report_left(tmp_path):
    """`run --no-plots` writes runs.csv and the tables only; figures already in plots/ (an earlier
    report's, here a stand-in written by the test) are not touched, and the warning names them,
    since they no longer show every row. (That a --resume then draws the figures is checked in
    tests/test_impact_cross.py.)"""
    exp = write_experiment(tmp_path, seeds="[0]", budgets="[60]")
    out = tmp_path / "o"
    (out / "plots").mkdir(parents=True)
    (out / "plots" / "convergence.png").write_bytes(b"earlier")
    r = subprocess.run([sys.executable, "-m", "workbench.cli", "run", str(exp), "--out", str(out), "--no-progress",
                        "--no-plots"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (out / "tables" / "rest_error.csv").exists()
    assert [p.name for p in (out / "plots").iterdir()] == ["convergence.png"]
    assert (out / "plots" / "convergence.png").read_bytes() == b"earlier"
    assert "--no-plots" in r.stderr and "convergence.png" in r.stderr and "--resume" in r.stderr, r.stderr


def test_box_complex_twin_experiment_rest_error_under_5_cm(tmp_path):
    """Issue 3's bar: data made with a tyre model and estimated back with it, Box's complex
    at 3000 evaluations brings the median rest-position error under 5 cm. Three seeds, Gim."""
    exp = write_experiment(tmp_path, budgets="[3000]")
    runs = pd.read_csv(run_experiment(exp, tmp_path / "o", progress=False, plots=False) / "runs.csv")
    assert np.median(runs.rest_distance_error_m) < 0.05, runs.rest_distance_error_m.tolist()


def test_a_bad_experiment_file_is_reported_in_one_round(tmp_path):
    """Probe (issue 8): a bad experiment file reported its problems in two rounds (types first,
    plugin names and cases only after a fix) and called an array of mixed types "not an array".
    Reference: the file's own mistakes, one per key: every one is named in a single exit-2 message,
    the mixed array by the entry that is wrong, and nothing is written."""
    text = (ROOT / "experiments" / "paper-artificial.toml").read_text()
    text = (text.replace('\ntire_models = ["gim", "modified_sakai", "sakai"]', '\ntire_models = ["gim", "nosuch"]')
                .replace('estimators = ["box_complex"]', 'estimators = ["nope"]')
                .replace("seeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]", "seeds = [0, true]"))
    exp = tmp_path / "bad.toml"
    exp.write_text(text.replace("cases/front-to-rear.toml", str(ROOT / "experiments" / "cases" / "missing.toml")))
    r = subprocess.run([sys.executable, "-m", "workbench.cli", "run", str(exp), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    for key, what in (("seeds", "entry 1 is the boolean true"), ("tire_models", "'nosuch'"),
                      ("estimators", "'nope'"), ("cases[0]", "case file not found")):
        assert any(f": {key}: " in line and what in line for line in r.stderr.splitlines()), (key, r.stderr)
    assert "not an array" not in r.stderr and not (tmp_path / "out").exists()


def test_a_dask_cluster_without_workers_is_a_clear_error_not_a_hang():
    """A local cluster whose worker processes never register ends with exit-2 wording, not a wait without end.

    The cluster here is asked for no worker at all (what a CI run looked like when one of its two worker
    processes never started and the constructor waited for it); the 2-s deadline must end the wait.
    """
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    from workbench.errors import InputError
    from workbench.studies.execution import _first_worker

    cluster = LocalCluster(n_workers=0, processes=False, dashboard_address=None)
    client = Client(cluster)
    try:
        with pytest.raises(InputError, match="started none of its 2 worker process"):
            _first_worker(client, 2, timeout=2.0)
    finally:
        client.close()
        cluster.close()


def test_a_remote_scheduler_without_workers_is_reported_while_the_run_waits():
    """With --scheduler the run cannot set a deadline (an adaptive cluster starts its workers only once
    tasks arrive), and a scheduler whose workers were gone held the tasks in silence. The watcher
    (execution.warn_while_no_workers) says so at every check while there is no worker, and says
    nothing where there is one. Checked on in-process clusters with 0.2-s checks, counted (the
    client's scheduler_info calls), not timed: three checks without a worker give three warnings
    naming the address, three with a worker give none."""
    pytest.importorskip("distributed")
    import threading
    import time

    from distributed import Client, LocalCluster

    from workbench.studies.execution import warn_while_no_workers

    class Counted:
        """The client, counting the watcher's checks."""

        def __init__(self, client):
            self.client, self.checks = client, 0

        def scheduler_info(self):
            info = self.client.scheduler_info()
            self.checks += 1
            return info

    for n_workers in (0, 1):
        cluster = LocalCluster(n_workers=n_workers, processes=False, threads_per_worker=1, dashboard_address=None)
        client = Client(cluster)
        if n_workers:
            client.wait_for_workers(1, timeout=30)
        counted, said, stop = Counted(client), [], threading.Event()
        watch = threading.Thread(target=warn_while_no_workers, args=(counted, stop, "tls://example:8786"),
                                 kwargs={"every": 0.2, "say": said.append})
        try:
            watch.start()
            deadline = time.monotonic() + 30.0     # a bound on a loaded machine, not a measured time
            while counted.checks < 3 and time.monotonic() < deadline:
                time.sleep(0.05)
            stop.set()
            watch.join(5.0)
        finally:
            stop.set()
            client.close()
            cluster.close()
        assert not watch.is_alive() and counted.checks >= 3
        if n_workers == 0:
            assert len(said) == counted.checks and all("tls://example:8786 has no worker" in m for m in said), said
        else:
            assert said == []


def test_resume_with_other_settings_is_refused_and_growth_is_not(tmp_path):
    """Probe (session 26): `run --resume` after changing [noise], the objective or physical_only kept
    the old rows and pooled them with the new in one table (exit 0, nothing telling them apart). The
    first run records its settings and the case file's sha256 in settings.json (studies/settings.py);
    a resume under another objective or with the case edited is exit 2 naming what differs, nothing
    run, runs.csv untouched; a resume that only adds seeds (new rows) runs them."""
    from workbench.errors import InputError

    out = tmp_path / "o"
    run_experiment(write_experiment(tmp_path, seeds="[0]"), out, progress=False, plots=False)
    before = (out / "runs.csv").read_bytes()
    with pytest.raises(InputError, match=r"holds rows made with other settings \(objective differ"):
        run_experiment(write_experiment(tmp_path, seeds="[0]", objective='"wls"'), out, resume=True, progress=False,
                       plots=False)
    case = tmp_path / "case.toml"
    case.write_text(CASE.read_text())
    moved = tmp_path / "m"
    run_experiment(write_experiment(tmp_path, seeds="[0]", cases=f'["{case}"]'), moved, progress=False, plots=False)
    case.write_text(CASE.read_text().replace("friction = 0.6", "friction = 0.7", 1))
    with pytest.raises(InputError, match=r"files\..*case\.toml differ"):
        run_experiment(write_experiment(tmp_path, seeds="[0]", cases=f'["{case}"]'), moved, resume=True,
                       progress=False, plots=False)
    assert (out / "runs.csv").read_bytes() == before
    # probe (session 29): an option left at its default, then set, counted as growth (exit 0, the old
    # rows pooled with rows of the new option, settings.json rewritten to claim it for all)
    with pytest.raises(InputError, match=r"other settings \(estimator_options\.box_complex\.reflection differ"):
        run_experiment(write_experiment(tmp_path, "[estimator_options.box_complex]\nreflection = 1.2\n", seeds="[0, 1]"),
                       out, resume=True, progress=False, plots=False)
    assert (out / "runs.csv").read_bytes() == before
    # session 41's probe: a refusal for another budget or seed list said only "line 2 is not a run of this
    # experiment"; identifiability switched on read as a foreign file with its cases listed in another order
    for over, said in ((dict(budgets="[200]"), r"its max_evals 300 is none of this experiment's: 200"),
                       (dict(seeds="[1]"), r"its seed 0 is none of this experiment's: 1"),
                       (dict(seeds="[0]", identifiability="true"), r"identifiability = true: it is off for the rows")):
        with pytest.raises(InputError, match=said):
            run_experiment(write_experiment(tmp_path, **over), out, resume=True, progress=False, plots=False)
    assert (out / "runs.csv").read_bytes() == before
    run_experiment(write_experiment(tmp_path, seeds="[0, 1]"), out, resume=True, progress=False, plots=False)
    assert len(pd.read_csv(out / "runs.csv")) == 2
    # growth stays growth: another estimator (a new key of estimator_options) runs as new rows
    run_experiment(write_experiment(tmp_path, seeds="[0, 1]", estimators='["box_complex", "scipy.nelder_mead"]'),
                   out, resume=True, progress=False, plots=False)
    assert len(pd.read_csv(out / "runs.csv")) == 4
    # session 38's probe: one setting spelt another way (MLSL's local solver 1, "sbplx", "LN_SBPLX": the
    # same rows) was refused as other settings; settings.json records the value the estimator resolves
    mlsl = tmp_path / "mlsl"
    for k, spelling in enumerate(("1", '"sbplx"', '"LN_SBPLX"')):
        exp = write_experiment(tmp_path, f'[estimator_options."nlopt.g_mlsl_lds"]\nlocal_solver = {spelling}\n',
                               seeds=str(list(range(k + 1))), estimators='["nlopt.g_mlsl_lds"]', budgets="[60]")
        run_experiment(exp, mlsl, resume=k > 0, progress=False, plots=False)
    assert len(pd.read_csv(mlsl / "runs.csv")) == 3
    with pytest.raises(InputError, match=r"local_solver differ"):   # another solver is another setting
        run_experiment(write_experiment(tmp_path, '[estimator_options."nlopt.g_mlsl_lds"]\nlocal_solver = "cobyla"\n',
                                        seeds="[0, 1, 2, 3]", estimators='["nlopt.g_mlsl_lds"]', budgets="[60]"),
                       mlsl, resume=True, progress=False, plots=False)


def test_a_runs_csv_with_its_header_alone_is_no_earlier_run(tmp_path):
    """Probe (session 26): a run that failed before its first row left runs.csv with the header
    alone, and the next run into that folder was refused without --resume ("exists"). A header
    with no row holds nothing to keep: the run goes ahead; a file with a row still needs --resume."""
    from workbench.errors import InputError

    exp = write_experiment(tmp_path, seeds="[0]")
    out = tmp_path / "o"
    out.mkdir()
    (out / "runs.csv").write_text(",".join(load_experiment(exp).columns()) + "\n")
    run_experiment(exp, out, progress=False, plots=False)
    assert len(pd.read_csv(out / "runs.csv")) == 1
    with pytest.raises(InputError, match="add --resume"):
        run_experiment(exp, out, progress=False, plots=False)


def test_a_short_row_inside_runs_csv_is_refused(tmp_path):
    """Probe (session 26): a row cut short in the middle of runs.csv (an edit, a bad copy) was
    skipped on --resume, its run made again and appended, and the tables counted 21 rows for 20
    runs. Only a torn last line is a kill's (cut off); a short row inside is exit 2 naming the
    line, the file left as it was; so is a whole row repeated."""
    from workbench.errors import InputError

    exp = write_experiment(tmp_path, seeds="[0, 1]")
    out = run_experiment(exp, tmp_path / "o", progress=False, plots=False)
    lines = (out / "runs.csv").read_text().splitlines(keepends=True)
    lines[1] = ",".join(lines[1].split(",")[:5]) + "\n"
    (out / "runs.csv").write_text("".join(lines))
    before = (out / "runs.csv").read_bytes()
    with pytest.raises(InputError, match="line 2 has 5 values"):
        run_experiment(exp, out, resume=True, progress=False, plots=False)
    assert (out / "runs.csv").read_bytes() == before
    # session 38's probe: a whole row repeated (two files joined) was resumed and counted twice
    whole = (tmp_path / "o2")
    out = run_experiment(exp, whole, progress=False, plots=False)
    lines = (out / "runs.csv").read_text().splitlines(keepends=True)
    (out / "runs.csv").write_text("".join(lines + [lines[1]]))
    before = (out / "runs.csv").read_bytes()
    with pytest.raises(InputError, match=f"line {len(lines) + 1} is the run of line 2 again"):
        run_experiment(exp, out, resume=True, progress=False, plots=False)
    assert (out / "runs.csv").read_bytes() == before


def test_a_large_run_is_announced_before_it_starts(tmp_path, monkeypatch, capsys):
    """Probe (session 27): 120,000 runs started at once, and with --no-progress nothing said how many.
    Above experiment.LARGE_RUN_COUNT (here lowered to 1, so the two runs of a two-seed file count as
    large) a warning gives the number and how to stop and go on."""
    from workbench.cli import main
    from workbench.studies import experiment

    monkeypatch.setattr(experiment, "LARGE_RUN_COUNT", 1)
    exp = write_experiment(tmp_path, seeds="[0, 1]")
    assert main(["run", str(exp), "--out", str(tmp_path / "o"), "--no-plots", "--no-progress"]) == 0
    assert "warning: 2 runs to do (cases x tyre models x estimators x seeds x budgets); Ctrl-C stops it" in \
        capsys.readouterr().err


def test_yaw_and_delta_v_noise_reach_the_data(tmp_path):
    """Session 28's determinism probe: `[noise] yaw_deg` and `delta_v_kmh` were converted to SI and
    renamed on loading (yaw, delta_v), and the data generator, which reads the file's names, added no
    yaw or delta-v noise: seeds 0, 1, 2 gave identical rows. Reference: the clean data made without
    noise; with yaw noise alone the rest yaws move and the rest positions do not (x, y noise 0), and
    two seeds move them differently."""
    from workbench.studies.experiment import synthesize

    exp = load_experiment(write_experiment(tmp_path, "[noise]\nyaw_deg = 2.0\ndelta_v_kmh = 1.0\n"))
    assert exp.noise == {"xy": 0.0, "yaw_deg": 2.0, "delta_v_kmh": 1.0}
    case = exp.loaded[next(iter(exp.loaded))]
    clean = synthesize(case, "gim", {}, 0).observations.rest
    made = [synthesize(case, "gim", exp.noise, s).observations.rest for s in (0, 1)]
    for rest in made:
        assert [(r.x, r.y) for r in rest] == [(r.x, r.y) for r in clean]
        assert all(abs(r.yaw - c.yaw) > 0 for r, c in zip(rest, clean))
    assert [r.yaw for r in made[0]] != [r.yaw for r in made[1]]


@pytest.mark.parametrize("noise, words", [
    ("xy = 1e300", "noise.xy: 1e+300 m is over 1000 m"),
    ("yaw_deg = 1e6", "noise.yaw_deg: 1e+06 deg is over 180 deg"),
    ("xy = 1e-9", "noise.xy: 1e-09 m is finer than any measurement"),
    ("xy = -0.1", "noise.xy: must not be negative"),
])
def test_noise_beyond_what_a_measurement_can_be_is_exit_2(tmp_path, capsys, noise, words):
    """Session 39's probe: `run` took [noise] xy = 1e300 (rest errors of 1e300 m in the tables, exit 0) where
    coverage, effects-study and mismatch-study refuse it: the same limits (schema.SIGMA_LIMITS, a case's
    sigmas' too), 0 meaning no noise. And noise on delta-v where no case observes one is said."""
    from workbench.cli import main

    assert main(["run", str(write_experiment(tmp_path, f"[noise]\n{noise}\n")), "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    load_experiment(write_experiment(tmp_path, "[noise]\nxy = 0.0\ndelta_v_kmh = 1.0\n"))
    assert "noise.delta_v_kmh: no case of this experiment observes a delta-v" in capsys.readouterr().err


def test_a_resume_by_another_experiment_or_into_a_folder_without_rows_is_said(tmp_path, capsys):
    """Session 39's probe: settings.json recorded neither the experiment's name nor its file, so an
    experiment of another name (and one seed more) resumed into the folder, its rows pooled and every
    figure retitled, without a word; a --resume into a folder with no runs.csv (a mistyped --out) started
    a whole new run silently; a torn last line was cut silently. Each is now a warning (not a refusal:
    growing a study by another file is allowed)."""
    from workbench.cli import main

    out = tmp_path / "o"
    first = write_experiment(tmp_path, seeds="[0]", budgets="[40]")
    # a folder made now: a first run, as `make study`'s --resume on a fresh clone, says nothing (CI's study did)
    assert main(["run", str(first), "--out", str(out), "--no-progress", "--no-plots", "--resume"]) == 0
    assert "nothing to resume" not in capsys.readouterr().err
    other_folder = tmp_path / "elsewhere"
    other_folder.mkdir()
    (other_folder / "notes.txt").write_text("not a study\n")
    assert main(["run", str(first), "--out", str(other_folder), "--no-progress", "--no-plots", "--resume"]) == 0
    assert "holds no runs.csv, so there is nothing to resume" in capsys.readouterr().err
    with open(out / "runs.csv", "ab") as fh:
        fh.write(b"front-to-rear,gim,gi")   # a row cut off by a kill
    other = write_experiment(tmp_path, seeds="[0, 1]", budgets="[40]", name='"other"')
    assert main(["run", str(other), "--out", str(out), "--no-progress", "--no-plots", "--resume"]) == 0
    err = capsys.readouterr().err
    assert "its last line was torn" in err and "1 whole rows kept" in err
    assert "holds rows of 'tiny'" in err and "these are of 'other'" in err


def test_the_vehicle_table_a_case_reads_is_part_of_its_settings(tmp_path):
    """Session 28's determinism probe: a mass changed in the vehicle table a case's `spec = "NAME"`
    reads was not in settings.json's file hashes, so `--resume` pooled rows of the old and the new
    vehicle in one table, exit 0. The table (the case's `vehicle_table`, else the shipped one) is now
    hashed with the case: changing it changes the record, which --resume compares."""
    from workbench.cases.vehicle_table import DEFAULT_TABLE
    from workbench.studies.settings import file_hashes

    table = tmp_path / "cars.toml"
    table.write_text('[vehicles."small car"]\nmass_kg = 1200.0\n')
    case = tmp_path / "case.toml"
    case.write_text('vehicle_table = "cars.toml"\n[[vehicles]]\nid = "A"\nspec = "small car"\n')
    before = file_hashes([case], tmp_path)
    assert set(before) == {"case.toml", "cars.toml"}
    table.write_text('[vehicles."small car"]\nmass_kg = 1500.0\n')
    after = file_hashes([case], tmp_path)
    assert after["cars.toml"] != before["cars.toml"] and after["case.toml"] == before["case.toml"]
    shipped = tmp_path / "shipped.toml"      # no vehicle_table: the shipped table is the one read
    shipped.write_text('[[vehicles]]\nid = "A"\nspec = "small car"\n')
    import os
    assert os.path.relpath(DEFAULT_TABLE, tmp_path) in file_hashes([shipped], tmp_path)
    plain = tmp_path / "plain.toml"          # no spec: no table is read, none hashed
    plain.write_text('[[vehicles]]\nid = "A"\nmass_kg = 1200.0\n')
    assert set(file_hashes([plain], tmp_path)) == {"plain.toml"}


def test_a_resume_refused_for_its_columns_says_where_they_differ(tmp_path):
    """Session 28's determinism probe: the impact models listed in another order give the same values
    in another column order, and `--resume` said only "its columns differ". The refusal now names the
    first column that differs (reference: the header as written, two columns swapped by hand)."""
    from workbench.errors import InputError

    path = write_experiment(tmp_path, seeds="[0]")
    cols = load_experiment(path).columns()
    swapped = [cols[1], cols[0]] + cols[2:]
    out = tmp_path / "o"
    out.mkdir()
    (out / "runs.csv").write_text(",".join(swapped) + "\n")
    with pytest.raises(InputError, match=f"column 1 is '{cols[1]}' there, '{cols[0]}' here"):
        run_experiment(path, out, resume=True, progress=False, plots=False)


def test_a_resume_by_other_code_is_said(tmp_path, capsys, monkeypatch):
    """Session 28's determinism probe: an effects study resumed across a commit that changed a
    delta-BIC from 570 to 225 pooled old and new rows without a word; nothing recorded which code
    made the rows. settings.json now records the version and git commit; a resume by other code is a
    warning naming both (not a refusal: a fix elsewhere is a common reason to resume), and one by
    the same code says nothing."""
    import json

    import workbench
    from workbench import io
    from workbench.studies import settings

    out = tmp_path / "o"
    run_experiment(write_experiment(tmp_path, seeds="[0]"), out, progress=False, plots=False)
    record = json.loads((out / "settings.json").read_text())
    assert {k: v for k, v in record["code"].items() if k != "study"} == {"workbench_version": workbench.__version__,
                                                                        "git_commit": io.git_commit()}
    assert record["code"]["study"]["name"] == "tiny"   # (run's study record, under code: never compared)
    capsys.readouterr()
    run_experiment(write_experiment(tmp_path, seeds="[0, 1]"), out, resume=True, progress=False, plots=False)
    assert "made by workbench" not in capsys.readouterr().err
    monkeypatch.setattr(settings.io, "git_commit", lambda: "0123456789ab")
    run_experiment(write_experiment(tmp_path, seeds="[0, 1, 2]"), out, resume=True, progress=False, plots=False)
    err = capsys.readouterr().err
    assert "warning:" in err and "at commit" in err and "0123456789ab" in err and "pool the two" in err


def test_a_refused_run_leaves_the_users_folder_as_it_was(tmp_path, capsys):
    """Probe (session 29): `run` (and effects-study) into a folder holding a runs.csv of the user's
    was refused, exit 2, but left a .workbench.lock there (the lock is taken before the check). A
    refusal now removes a lock file it created; the folder holds exactly what it held."""
    from workbench.cli import main

    exp = write_experiment(tmp_path, seeds="[0]")
    out = tmp_path / "mine"
    out.mkdir()
    (out / "runs.csv").write_text("a,b\n1,2\n")
    assert main(["run", str(exp), "--out", str(out), "--no-progress"]) == 2
    assert "add --resume" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["runs.csv"] and (out / "runs.csv").read_text() == "a,b\n1,2\n"


def test_keys_that_would_change_nothing_are_refused(tmp_path):
    """Session 30's probe: settings an experiment cannot apply ran with exit 0. [noise] and cross
    without truth_tire_models (the cases' own observations are fitted as they are; settings.json
    recorded the noise, and a --resume was refused over it); impact models crossed on a one-vehicle
    case (an AttributeError, exit 1, and a lock file left behind); physical_only where no case has an
    impact. Each is now a problem naming the file and key (load_experiment: what `run` exits 2 on)."""
    from workbench.errors import InputError
    from workbench.studies.experiment import load_experiment

    one = ROOT / "experiments" / "cases" / "one-vehicle" / "single-car-slide.toml"
    observed = {"truth_tire_models": None}
    for over, body, key, said in (
            (observed, "[noise]\nxy = 0.05\n", "noise", "noise is added to synthetic observations only"),
            ({**observed, "cross": '"full"'}, "", "cross", "it needs truth_tire_models"),
            ({"cases": f'["{one}"]', "impact_models": '["impulse"]'}, "", "impact_models",
             "cases[0] (single-car-slide) is a one-vehicle case and has no impact"),
            ({"cases": f'["{one}"]', "truth_impact_models": '["impulse"]'}, "", "truth_impact_models",
             "is a one-vehicle case and has no impact"),
            ({"cases": f'["{one}"]', "physical_only": "true"}, "", "physical_only", "every case here is a one-vehicle")):
        with pytest.raises(InputError) as exc:
            load_experiment(write_experiment(tmp_path, body, **over))
        assert any(p.key == key and said in p.message and p.file.endswith("exp.toml") for p in exc.value.problems), \
            exc.value.problems
    # a noise the walker refused is said once, not again as "noise is added to synthetic observations"
    with pytest.raises(InputError) as exc:
        load_experiment(write_experiment(tmp_path, "[noise]\nxy = -1.0\n", **observed))
    assert not any("synthetic observations only" in p.message for p in exc.value.problems), exc.value.problems
    # the same keys where they apply load (their own rules aside)
    load_experiment(write_experiment(tmp_path, "[noise]\nxy = 0.05\n", cross='"full"'))
    load_experiment(write_experiment(tmp_path, "", **observed))


def test_figures_of_a_one_vehicle_case_beside_a_two_car_case_show_each_its_own(tmp_path):
    """Session 30's probe: in an experiment of a one-vehicle and a two-car case, the one-car panels of
    parameter_error.png held empty slots e_n, e_t, B.* and the rest-error panels an empty vehicle B
    (an empty bar reads as error 0); the two-car panel an empty A.speed_kmh panel. Each panel now
    lists its own case's parameters and vehicles (from runs.csv; 2 runs of 100 evaluations)."""
    import matplotlib

    matplotlib.use("Agg")
    from workbench.studies.figures import _rest_figure, parameter_error_figure

    one = ROOT / "experiments" / "cases" / "one-vehicle" / "single-car-slide.toml"
    exp = write_experiment(tmp_path, cases=f'["{one}", "{CASE}"]', truth_tire_models=None,
                           estimators='["nlopt.ln_bobyqa"]', seeds="[0]", budgets="[100]")
    runs = pd.read_csv(run_experiment(exp, tmp_path / "o", progress=False, plots=False) / "runs.csv")
    fig = parameter_error_figure(runs, "mixed")
    shown = {}
    for ax in fig.axes:
        if ax.axison and ax.get_title():
            shown.setdefault(ax.get_title(), []).extend(t.get_text() for t in ax.get_xticklabels())
    lone = next(k for k in shown if "single-car" in k)
    pair = next(k for k in shown if "front-to-rear" in k)
    assert not any(p.startswith(("B.", "e_")) for p in shown[lone]), shown[lone]
    assert any(p.startswith("B.") for p in shown[pair]) and "A.speed_kmh" not in shown[pair], shown[pair]
    rest = _rest_figure(runs, "mixed", "distance")
    vehicles = {ax.get_title(): [t.get_text() for t in ax.get_xticklabels()] for ax in rest.axes if ax.get_title()}
    assert next(v for k, v in vehicles.items() if "single-car" in k) == ["A"]
    assert next(v for k, v in vehicles.items() if "front-to-rear" in k) == ["A", "B"]


def test_a_report_removes_the_tables_an_earlier_experiment_left(tmp_path, capsys):
    """Session 32's probe: after runs.csv was moved away (as the refusal to resume says), a smaller
    experiment's report left the earlier one's cross_tire table (two truth tyre models; this one has
    one) in tables/ and listed it as this run's. The report is one set: a table this workbench wrote
    there earlier and nobody changed since, which this report does not make, is removed; a file
    of the user's under that name is left, with a warning that names it (with --force or without). A --resume --no-plots that
    adds no row no longer says the figures are out of date."""
    from workbench.cli import main

    big = write_experiment(tmp_path, seeds="[0]", budgets="[60]", truth_tire_models='["gim", "sakai"]',
                           tire_models='["gim", "sakai"]')
    out = tmp_path / "o"
    assert main(["run", str(big), "--out", str(out), "--no-progress", "--no-plots"]) == 0
    assert (out / "tables" / "cross_tire.csv").exists()
    capsys.readouterr()
    (out / "runs.csv").rename(tmp_path / "moved.csv")
    (out / "tables" / "mine.csv").write_text("my own table\n")
    # another command's output in the folder (a validate's table, in the manifest as validate's) is not
    # this report's to remove (the session's diff review: whole_set removed any command's files)
    import hashlib
    import json

    from workbench import io
    (out / "tables" / "validation.csv").write_text("validate's\n")
    man = json.loads((out / io.MANIFEST).read_text())
    man["files"]["tables/validation.csv"] = {"sha256": hashlib.sha256(b"validate's\n").hexdigest(),
                                             "command": "validate"}
    (out / io.MANIFEST).write_text(json.dumps(man))
    small = write_experiment(tmp_path, seeds="[0]", budgets="[60]")
    code = main(["run", str(small), "--out", str(out), "--no-progress", "--no-plots", "--force"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert not (out / "tables" / "cross_tire.csv").exists()
    assert "cross_tire" not in captured.out and (out / "tables" / "rest_error.csv").exists()
    assert "mine.csv" not in captured.out   # listed as this run's table neither
    assert (out / "tables" / "mine.csv").read_text() == "my own table\n"
    assert (out / "tables" / "validation.csv").read_text() == "validate's\n" and "validation.csv" not in captured.out
    assert "tables/mine.csv, which this report did not make" in captured.err, captured.err
    (out / "tables" / "validation.csv").unlink()
    # session 39's probe: without --force a file of the user's in tables/ refused the whole report ("not
    # replacing it"), though the report never writes it; it is left and named, as with --force
    assert main(["run", str(small), "--out", str(out), "--no-progress", "--resume"]) == 0   # draws the figures
    assert "tables/mine.csv, which this report did not make" in capsys.readouterr().err
    assert (out / "tables" / "mine.csv").read_text() == "my own table\n"
    (out / "tables" / "mine.csv").unlink()
    # ... while a file of the user's under a name the report writes is refused before the first run, as before
    (out / "tables" / "estimates.csv").write_text("my own estimates\n")
    man = json.loads((out / io.MANIFEST).read_text())
    del man["files"]["tables/estimates.csv"]   # (the user's own: workbench never wrote it here)
    (out / io.MANIFEST).write_text(json.dumps(man))
    (out / "runs.csv").unlink()
    assert main(["run", str(small), "--out", str(out), "--no-progress", "--resume"]) == 2
    assert "tables/estimates.csv exists and was not written by workbench here" in capsys.readouterr().err
    assert not (out / "runs.csv").exists() and (out / "tables" / "estimates.csv").read_text() == "my own estimates\n"
    (out / "tables" / "estimates.csv").unlink()
    assert main(["run", str(small), "--out", str(out), "--no-progress", "--resume"]) == 0
    capsys.readouterr()
    assert main(["run", str(small), "--out", str(out), "--no-progress", "--resume", "--no-plots"]) == 0
    assert "do not show the rows written since" not in capsys.readouterr().err


def test_a_seed_beyond_a_floats_precision_is_kept_exactly_in_the_tables(tmp_path):
    """Session 32's probe: seeds are valid below 2**63, but the tables read them through floats:
    seed 2**53 + 1 was given as 2**53 in estimates.csv (a seed never run) and 2**63 - 1 failed after the
    runs (exit 1, a cast error). The best run's seed is now the integer of runs.csv, exactly."""
    from workbench.studies.report import read_runs
    from workbench.studies.tables import estimates_table

    for seed in (2 ** 53 + 1, 2 ** 63 - 1):
        exp = write_experiment(tmp_path, seeds=f"[{seed}]", budgets="[20]")
        out = run_experiment(exp, tmp_path / f"o{seed}", progress=False, plots=False)
        table = pd.read_csv(out / "tables" / "estimates.csv", dtype={"seed": str})   # (read as written)
        assert [int(s) for s in table.loc[table.statistic == "best", "seed"]] == [seed]
        assert estimates_table(read_runs(out / "runs.csv")).seed.tolist()[0] == seed


def test_options_of_a_dotted_estimator_name_in_plain_toml(tmp_path, capsys):
    """Session 32's probe: `[estimator_options.scipy.nelder_mead]` (TOML's nested tables: a table
    `scipy` holding `nelder_mead`) was refused as "options for an estimator the experiment does not
    run", though it runs it; only the quoted form worked. Both forms now give the same options: a
    bad value is refused naming the estimator's option either way, and a good one is recorded in
    settings.json under the estimator's full name."""
    import json

    from workbench.cli import main

    for header in ('[estimator_options.scipy.nelder_mead]', '[estimator_options."scipy.nelder_mead"]'):
        exp = write_experiment(tmp_path, f"{header}\nxatol = \"tight\"\n", estimators='["scipy.nelder_mead"]',
                               seeds="[0]", budgets="[30]")
        assert main(["run", str(exp), "--out", str(tmp_path / "bad"), "--no-progress", "--no-plots"]) == 2
        err = capsys.readouterr().err
        assert "estimator_options.scipy.nelder_mead" in err and "xatol" in err and "does not run" not in err, err
    exp = write_experiment(tmp_path, "[estimator_options.scipy.nelder_mead]\nxatol = 0.001\n",
                           estimators='["scipy.nelder_mead"]', seeds="[0]", budgets="[30]")
    out = tmp_path / "ok"
    assert main(["run", str(exp), "--out", str(out), "--no-progress", "--no-plots"]) == 0
    recorded = json.loads((out / "settings.json").read_text())
    assert json.dumps(recorded).count('"scipy.nelder_mead": {"xatol": 0.001}') == 1, recorded


def test_an_option_given_by_name_or_as_true_where_the_estimator_takes_it(tmp_path):
    """Session 33's probe: docs/estimators.md lets `local_solver` of nlopt.g_mlsl_lds be given by
    name, but the experiment's check refused the string ("must be a number"), so no file could use
    it. Now the check is the estimator's own: "sbplx" runs, and gives the same runs as its number
    (1, LOCAL_SOLVERS' order), the reference; `true` stays valid for a flag (DE's polish)."""
    from workbench.studies.experiment import load_experiment

    rows = {}
    for tag, value in (("name", '"sbplx"'), ("number", "1")):
        exp = write_experiment(tmp_path, f"[estimator_options.nlopt.g_mlsl_lds]\nlocal_solver = {value}\n",
                               estimators='["nlopt.g_mlsl_lds"]', seeds="[0]", budgets="[60]")
        rows[tag] = pd.read_csv(run_experiment(exp, tmp_path / tag, progress=False, plots=False) / "runs.csv")
    cols = [c for c in rows["name"].columns if c != "wall_time_s"]
    assert len(rows["name"]) == 1
    pd.testing.assert_frame_equal(rows["name"][cols], rows["number"][cols])
    flag = write_experiment(tmp_path, "[estimator_options.scipy.differential_evolution]\npolish = true\n",
                            estimators='["scipy.differential_evolution"]', seeds="[0]")
    assert load_experiment(flag).estimator_options["scipy.differential_evolution"] == {"polish": True}


def test_a_summary_warning_is_exit_0_and_a_fault_exit_1(tmp_path, monkeypatch, capsys):
    """Session 39's impact-model probe: the summary's new warning (runs that never improved on their first
    point) made a clean `workbench run` exit 1, which docs/interface.md keeps for estimator faults. A
    warning line is printed and the exit stays 0; an error line (a fault) is exit 1."""
    from workbench import summary
    from workbench.cli import main

    exp = write_experiment(tmp_path, seeds="[0]", budgets="[40]")
    for said, code in ((["workbench run: warning: 1 run(s) of estimator 'box_complex' never improved"], 0),
                       (["workbench run: error: 1 run(s) of estimator 'x' ended in a fault of the plugin"], 1)):
        monkeypatch.setattr(summary, "run_lines", lambda out, plots=True, said=said: (["run: 1 rows"], said))
        assert main(["run", str(exp), "--out", str(tmp_path / "o"), "--no-progress", "--no-plots", "--resume"]) == code
        assert said[0] in capsys.readouterr().err
