"""Probes of issue 10 (no partial outputs, runner integrity, paths, a safe cluster) and issue 8 point 4.

Each test reproduces a probe that once went wrong and checks the contract now holds:
bad input exits 2 with a message naming the file or option and leaves earlier
outputs byte for byte as they were; a failure after the work moves nothing into
place. References are the command contract (exit 0 / 1 / 2, nothing written on an
error), not numbers, so there are no tolerances here.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from workbench import io
from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "experiments" / "cases"
CASE = CASES / "front-to-rear.toml"
TRACKED = CASES / "front-to-rear-tracked.toml"


def cli(capsys, *args) -> tuple[int, str]:
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def tracked_copy(tmp_path: Path, csv_text: str | None = None, file: str | None = None) -> Path:
    """The tracked front-to-rear case in tmp_path, its trajectory file beside it (or ``file``)."""
    text = TRACKED.read_text()
    src = (CASES / "front-to-rear-tracked.trajectory.csv").read_text()
    (tmp_path / "front-to-rear-tracked.trajectory.csv").write_text(csv_text if csv_text is not None else src)
    if file is not None:
        text = text.replace('file = "front-to-rear-tracked.trajectory.csv"', f'file = "{file}"')
    case = tmp_path / "case.toml"
    case.write_text(text)
    return case


# --------------------------------------------------------------------------- 1. no partial outputs

def test_a_failure_after_the_work_keeps_the_earlier_outputs(tmp_path, capsys, monkeypatch):
    """Probe: a figure that failed to draw left a new trajectory.csv beside an old trajectory.png.
    Now a failure while writing moves nothing: every earlier file is byte-identical, no staging
    folder is left behind, and the exit is 1 with one line."""
    out = tmp_path / "out"
    assert cli(capsys, "simulate", CASE, "--out", out)[0] == 0
    before = snapshot(out)

    def broken(*a, **k):
        raise RuntimeError("the renderer broke")
    monkeypatch.setattr(io, "_draw", broken)
    code, err = cli(capsys, "simulate", CASE, "--set", "A.friction=0.3", "--out", out)
    assert code == 1 and len(err.strip().splitlines()) == 1 and "the renderer broke" in err
    assert snapshot(out) == before
    assert not [p for p in tmp_path.rglob("*staging*")]


def test_a_new_folder_appears_whole_or_not_at_all(tmp_path, capsys, monkeypatch):
    """The same failure into a folder that did not exist: the folder is not made at all."""
    monkeypatch.setattr(io, "_draw", lambda *a, **k: (_ for _ in ()).throw(RuntimeError("no")))
    assert cli(capsys, "simulate", CASE, "--out", tmp_path / "new")[0] == 1
    assert list(tmp_path.iterdir()) == []


def test_staging_left_by_a_killed_process_is_cleared(tmp_path):
    """A kill -9 while writing leaves a staging folder (named with its pid); the next output set
    in that folder removes it if that pid is dead, and leaves a live process's alone."""
    out = tmp_path / "o"
    out.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    (out / f".workbench-staging-{dead}-x").mkdir()
    (out / f".workbench-staging-{os.getppid()}-y").mkdir()
    with io.output_set(out, ["a.txt"]) as outs:
        outs.write_text("a.txt", "a")
    assert sorted(p.name for p in out.iterdir()) == [io.MANIFEST, f".workbench-staging-{os.getppid()}-y", "a.txt"]


KILLED_COMMIT = """
import os, sys
from pathlib import Path
from workbench import io
out, n, tag = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
moves, real = [0], io._move
def move(src, dst):
    moves[0] += 1
    if moves[0] == n:
        os._exit(9)            # a hard kill between two steps of the commit: nothing runs after it
    real(src, dst)
io._move = move
with io.output_set(out, ["a.txt", "b.txt", "sub/c.txt"]) as outs:
    for name in ("a.txt", "b.txt", "sub/c.txt"):
        outs.write_text(name, tag + name)
"""


def test_a_hard_kill_while_outputs_are_moved_in_loses_no_file(tmp_path):
    """Session 33's probe: each old output was renamed away before the new one was moved in, so a
    SIGKILL between the two lost the file (its old content left in the staging folder, which the
    next run deleted), and the manifest, moved last, made the next run refuse the half-new set
    ("has been changed since workbench wrote it"). The reference is the contract (docs/interface.md):
    at a kill before each move of the commit in turn, every output is still there, whole, old or
    new, and the next run into the folder, without --force, replaces the set."""
    script = tmp_path / "killed.py"
    script.write_text(KILLED_COMMIT)
    for n in range(1, 7):           # the moves: the interim manifest, three files, the final manifest
        out = tmp_path / f"o{n}"
        assert subprocess.run([sys.executable, str(script), str(out), "0", "old "], cwd=ROOT).returncode == 0
        r = subprocess.run([sys.executable, str(script), str(out), str(n), "new "], cwd=ROOT)
        assert r.returncode == (9 if n <= 5 else 0), n
        for name in ("a.txt", "b.txt", "sub/c.txt"):
            assert (out / name).read_text() in ("old " + name, "new " + name), (n, name)
        r = subprocess.run([sys.executable, str(script), str(out), "0", "again "], cwd=ROOT, capture_output=True,
                           text=True)
        assert r.returncode == 0, (n, r.stderr)
        assert [(out / name).read_text() for name in ("a.txt", "b.txt", "sub/c.txt")] == \
            ["again a.txt", "again b.txt", "again sub/c.txt"]


KILLED_SET = """
import os, sys
from pathlib import Path
from workbench import io
out, n, tag, names = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4].split(",")
moves, real = [0], io._move
def move(src, dst):
    moves[0] += 1
    if moves[0] == n:
        os._exit(9)
    real(src, dst)
io._move = move
with io.output_set(out, ["t/*.csv", "sub/*.txt"], whole_set=True, command="run") as outs:
    for name in names:
        outs.write_text(name, tag + name)
"""


def test_a_hard_kill_in_a_whole_set_or_across_file_systems_loses_nothing(tmp_path):
    """Session 33's review of the fix above: (1) a report's set (whole_set: an earlier run's file it
    does not write again is removed) dropped that file from the manifest moved in first, so after a kill
    the file was "not written by workbench here" and the folder refused; (2) where a subfolder is linked
    to another file system the old file could not be hard-linked and was moved away, lost at a kill.
    Reference: the contract again, at a kill before each move in turn: every file that was there is
    there (old or new), and the next run, without --force, replaces the set."""
    import shutil as sh

    script = tmp_path / "killed_set.py"
    script.write_text(KILLED_SET)
    other = Path("/dev/shm")   # another file system than tmp_path's, where the machine has one
    for n in range(1, 6):
        out = tmp_path / f"o{n}"
        out.mkdir()
        elsewhere = None
        if other.is_dir() and os.stat(other).st_dev != os.stat(tmp_path).st_dev:
            elsewhere = Path(tempfile.mkdtemp(dir=other))
            (out / "sub").symlink_to(elsewhere)
        first = "t/a.csv,t/b.csv,sub/c.txt"
        assert subprocess.run([sys.executable, str(script), str(out), "0", "old ", first], cwd=ROOT).returncode == 0
        r = subprocess.run([sys.executable, str(script), str(out), str(n), "new ", "t/a.csv,sub/c.txt"], cwd=ROOT)
        assert r.returncode in (0, 9), n
        for name in ("t/a.csv", "sub/c.txt"):
            assert (out / name).read_text() in ("old " + name, "new " + name), (n, name)
        r = subprocess.run([sys.executable, str(script), str(out), "0", "again ", first], cwd=ROOT,
                           capture_output=True, text=True)
        assert r.returncode == 0, (n, r.stderr)
        if elsewhere is not None:
            sh.rmtree(elsewhere, ignore_errors=True)


def test_non_finite_json_is_written_as_null(tmp_path):
    """Probe: `Out of range float values` when a NaN reached a JSON output. JSON has no NaN:
    it is written as null (and numpy values as plain numbers)."""
    import numpy as np

    with io.output_set(tmp_path / "o", ["a.json"]) as outs:
        outs.write_json("a.json", {"x": float("nan"), "y": [np.float64(np.inf), 1.5], "z": np.int64(3)})
    assert json.loads((tmp_path / "o" / "a.json").read_text()) == {"x": None, "y": [None, 1.5], "z": 3}


def test_mathtext_and_huge_titles_are_drawn_as_plain_text(tmp_path, capsys):
    """Probe: a case title '$\\frac{a}{$' crashed the mathtext parser and a 1 MB title the renderer.
    Figure texts are now drawn as written, cut at io.MAX_FIGURE_TEXT characters: exit 0."""
    text = CASE.read_text()
    for k, title in enumerate(["$\\\\frac{a}{$ unbalanced $", "x" * 1_000_000]):
        case = tmp_path / f"t{k}.toml"
        case.write_text(text.replace('title = "Front-to-rear', f'title = "{title}', 1))
        code, err = cli(capsys, "simulate", case, "--out", tmp_path / f"o{k}")
        assert code == 0, err
        assert (tmp_path / f"o{k}" / "trajectory.png").stat().st_size > 1000


def test_figure_texts_are_cut_per_line_so_a_figures_own_long_title_survives():
    """Session 34's probe: the parameter-error figure's own title, three lines of 348 characters in all,
    was cut at 300 as one text, mid-sentence. plain_text now cuts each line at MAX_FIGURE_TEXT and keeps
    at most MAX_FIGURE_LINES lines: that title is drawn whole, a million-character line is cut to 300,
    twenty lines to twelve (the last an ellipsis)."""
    from matplotlib.figure import Figure

    own = "x" * 120 + "\n" + "y" * 150 + "\n" + "z" * 76
    fig = Figure()
    texts = [fig.suptitle(own), fig.text(0, 0, "w" * 1_000_000), fig.text(0, 0.5, "\n".join(["v"] * 20))]
    io.plain_text(fig)
    assert texts[0].get_text() == own
    assert len(texts[1].get_text()) == io.MAX_FIGURE_TEXT and texts[1].get_text().endswith("\u2026")
    lines = texts[2].get_text().split("\n")
    assert len(lines) == io.MAX_FIGURE_LINES and lines[-1] == "\u2026"


def test_tick_labels_keep_matplotlibs_mathtext_while_input_texts_are_plain(tmp_path):
    """A log axis's tick labels are mathtext written by matplotlib's formatter ('10^-3' is
    '$\\mathdefault{10^{-3}}$'); drawn as plain text they were unreadable in every study's
    convergence figure. After drawing, every tick label that holds mathtext is parsed as math,
    while a title holding '$' (input) is still drawn as written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([1, 10, 1000], [1e-8, 1e-4, 1e-1])
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_title("$\\frac{a}{$ from a case file")
    top = ax.secondary_xaxis("top", functions=(lambda x: x / 7.0, lambda x: 7.0 * x))   # as the ECDF's
    with io.output_set(tmp_path / "o", ["fig.png"]) as outs:
        outs.save_figure("fig.png", fig)
    labels = [t for axis in (ax.xaxis, ax.yaxis) for t in axis.get_ticklabels() if "$" in t.get_text()]
    assert labels and all(t.get_parse_math() for t in labels)
    # a secondary axis (in ax.child_axes, not fig.axes) too: session 28, the ECDF's top axis read
    # "$\\mathdefault{10^{-1}}$"
    top_labels = [t for t in top.xaxis.get_ticklabels() if "$" in t.get_text()]
    assert top_labels and all(t.get_parse_math() for t in top_labels)
    assert not ax.title.get_parse_math()


def test_figures_that_cannot_be_drawn_exit_2_and_write_nothing(tmp_path):
    """A figure whose data overflow the drawing (here a size of infinity) is bad input (exit 2
    via InputError) naming the file; nothing is moved into place."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench.errors import InputError

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    fig.set_size_inches(4, 3)
    fig.dpi = float("inf")
    with pytest.raises(InputError, match="fig.png"):
        with io.output_set(tmp_path / "o", ["fig.png"]) as outs:
            outs.save_figure("fig.png", fig, dpi=float("inf"))
    assert not (tmp_path / "o").exists()


def test_a_non_finite_best_objective_still_writes_the_estimate(tmp_path, capsys, monkeypatch):
    """Probe: a non-finite best objective crashed the figure title (`NoneType.__format__`) and the
    estimate was lost. Now the outputs are written, with "fun": null in result.json."""
    import dataclasses

    from workbench.fit import estimate as est

    real = est.fit_case

    def nan_fit(*a, **k):
        fit = real(*a, **k)
        fit.result = dataclasses.replace(fit.result, fun=float("nan"))
        return fit
    monkeypatch.setattr(est, "fit_case", nan_fit)
    out = tmp_path / "o"
    code, err = cli(capsys, "estimate", CASE, "--max-evals", "30", "--out", out)
    assert code == 0, err
    assert json.loads((out / "result.json").read_text())["fun"] is None and (out / "fit.png").exists()


def test_deeply_nested_toml_exits_2(tmp_path, capsys):
    """Probe: a deeply nested TOML array raised RecursionError (a traceback). Now exit 2."""
    case = tmp_path / "deep.toml"
    case.write_text(CASE.read_text().replace("gravity = 9.81", "gravity = " + "[" * 5000 + "]" * 5000))
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 2 and "nested too deeply" in err and not (tmp_path / "o").exists()


@pytest.mark.parametrize("change,key,why", [
    ("\nt_max = 20.0|\nt_max = 1e9", "simulation.t_max", "physical limit"),
    ("\ndt = 0.01|\ndt = 1e-6", "simulation.t_max", "work budget"),
    ("\nx = -30.0|\nx = -1e308", "vehicles[0].pre_impact.x", "physical limit"),
    ("\nx = -30.0|\nx = -9e4", "vehicles[0].pre_impact", "work budget")])
def test_unbounded_work_exits_2_before_allocating(change, key, why, tmp_path, capsys):
    """Probes: t_max 1e9 asked for 745 GiB, dt 1e-6 and an approach 1e308 m long ran for ever or
    overflowed. Now the limits of workbench/cases/plausibility.py refuse them first: a value past
    its physical limit, or a step count (t_max/dt, the approach's duration/dt; a 90 km approach at
    dt 0.01 s is about 10^6 steps) over plausibility.MAX_STEPS: exit 2 naming the key before any
    work (no timing is asserted: a run that allocated GiBs or never ended would not return here)."""
    a, b = change.split("|")
    case = tmp_path / "big.toml"
    case.write_text(CASE.read_text().replace(a, b, 1))
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 2 and f"{key}:" in err and why in err, err
    assert not (tmp_path / "o").exists()
    code, err = cli(capsys, "simulate", CASE, "--dt", "1e-7", "--out", tmp_path / "o")
    assert code == 2 and "--dt" in err


def test_t_max_shorter_than_one_step_exits_2(tmp_path, capsys):
    """Probe (session 26): t_max = 0.05 s at dt = 0.1 s was a warning and exit 0, with a summary
    holding the state after one 0.1 s step and a trajectory holding only t = 0. A run cannot make
    a single step inside such a t_max: exit 2 naming simulation.t_max."""
    case = tmp_path / "short.toml"
    case.write_text(CASE.read_text().replace("\nt_max = 20.0", "\nt_max = 0.005", 1))
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 2 and "simulation.t_max: t_max = 0.005 s is shorter than one step, dt = 0.01 s" in err, err
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- --out and overwriting

def test_out_that_is_a_file_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    """Probe (issue 8): `--out` naming a file failed with FileExistsError after the whole
    estimation. Now exit 2 before the estimator is even called (it would raise here)."""
    from workbench.physics import model

    monkeypatch.setattr(model.CaseModel, "simulate", lambda *a, **k: pytest.fail("computed before checking --out"))
    f = tmp_path / "a-file"
    f.write_text("mine")
    for cmd in (["simulate", CASE], ["estimate", CASE, "--max-evals", "10"]):
        code, err = cli(capsys, *cmd, "--out", f)
        assert code == 2 and "is a file, not a folder" in err
    assert f.read_text() == "mine"


def test_unwritable_out_is_refused(tmp_path, capsys):
    """An --out below a file, or in a folder without write permission: exit 2."""
    f = tmp_path / "a-file"
    f.write_text("")
    code, err = cli(capsys, "simulate", CASE, "--out", f / "sub")
    assert code == 2 and "is a file" in err
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o555)
        code, err = cli(capsys, "simulate", CASE, "--out", ro / "o")
        assert code == 2 and "permission denied" in err


def test_a_file_that_may_not_be_written_mid_command_is_exit_2_naming_it(tmp_path, capsys, monkeypatch):
    """Session 29's probe: an immutable runs.csv (chattr +i, which stops root too) gave exit 1,
    "failed: PermissionError", as if the workbench were at fault. A permission refused (EACCES,
    EPERM) or a read-only file system (EROFS) while a command runs is now exit 2 naming the file;
    any other OSError (a full disk) stays exit 1. Raised here by the command itself (chattr needs
    privileges CI may not have); the errno values are the ones the OS gives for those cases."""
    import errno

    from workbench import cli as cli_module

    target = str(tmp_path / "o" / "runs.csv")

    def on_file(code_no):   # a rename refused: the error names the target
        return OSError(code_no, os.strerror(code_no), target + ".staged", None, target)

    for error, exit_code, said in ((on_file(errno.EPERM), 2, f"error: {target}: operation not permitted: this command must"),
                                   (on_file(errno.EACCES), 2, f"error: {target}: permission denied"),
                                   (on_file(errno.EROFS), 2, "read-only file system"),
                                   (on_file(errno.ENOSPC), 1, "failed: OSError"),
                                   (PermissionError(errno.EPERM, os.strerror(errno.EPERM)), 1,   # no file: not the user's
                                    "failed: PermissionError")):
        def boom(args, error=error):
            raise error

        monkeypatch.setattr(cli_module, "_cmd_simulate", boom)   # build_parser takes it when main runs
        assert cli_module.main(["simulate", str(CASE), "--out", str(tmp_path / "o")]) == exit_code
        assert said in capsys.readouterr().err


@pytest.mark.parametrize("folder", ["/", "/etc", "/usr/lib/x", "/proc/self", "/sys", "~"])
def test_system_folders_are_refused(folder, capsys):
    """Probe: `--out /` wrote into /. System folders and $HOME itself are refused (exit 2)."""
    code, err = cli(capsys, "simulate", CASE, "--out", os.path.expanduser(folder))
    assert code == 2 and "system folder" in err


def test_files_workbench_did_not_write_are_not_replaced(tmp_path, capsys):
    """Probe: same-named files in --out (even read-only ones) were replaced without a word.
    A file not in the folder's manifest, a read-only one, or one changed since workbench wrote
    it: exit 2 naming it, untouched. A second run over its own outputs is fine; --force replaces."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "trajectory.png").write_text("my drawing")
    code, err = cli(capsys, "simulate", CASE, "--out", out)
    assert code == 2 and "trajectory.png exists and was not written by workbench" in err
    assert snapshot(out) == {"trajectory.png": b"my drawing"}
    (out / "trajectory.png").unlink()
    assert cli(capsys, "simulate", CASE, "--out", out)[0] == 0
    assert cli(capsys, "simulate", CASE, "--out", out)[0] == 0  # its own outputs: replaced
    (out / "summary.json").chmod(0o444)
    code, err = cli(capsys, "simulate", CASE, "--out", out)
    assert code == 2 and "summary.json exists and is read-only" in err
    (out / "summary.json").chmod(0o644)
    (out / "summary.json").write_text("edited")
    code, err = cli(capsys, "simulate", CASE, "--out", out)
    assert code == 2 and "changed since" in err and (out / "summary.json").read_text() == "edited"
    assert cli(capsys, "simulate", CASE, "--out", out, "--force")[0] == 0
    assert json.loads((out / "summary.json").read_text())["case"] == "front-to-rear"


def test_import_table_and_synth_never_overwrite_a_case_silently(tmp_path, capsys):
    """Probe (issue 8): `import-table` and `synth` replaced an existing case file. Now exit 2 and
    the file untouched; with --force it is replaced."""
    measured = CASES / "measured"
    out = tmp_path / "case.toml"
    out.write_text("keep me")
    args = ["import-table", measured / "ricsac-subset.csv", "--test", "RICSAC-3", "--vehicles",
            measured / "vehicles.toml", "--out", out]
    code, err = cli(capsys, *args)
    assert code == 2 and "case.toml exists" in err and out.read_text() == "keep me"
    assert cli(capsys, *args, "--force")[0] == 0 and out.read_text().startswith("#")
    spin = CASES / "diagnosis" / "intersection-spin.toml"
    new = tmp_path / "new.toml"
    (tmp_path / "new.truth.json").write_text("mine")
    synth = ["synth", spin, "--noise", "0.03,0.5", "--rate", "5", "--seed", "1", "--out", new]
    code, err = cli(capsys, *synth)
    assert code == 2 and "new.truth.json exists" in err and not new.exists()
    assert (tmp_path / "new.truth.json").read_text() == "mine"
    assert cli(capsys, *synth, "--force")[0] == 0 and new.exists()


def test_force_never_replaces_a_folder_or_an_input(tmp_path, capsys):
    """Probe (session 26): `simulate --force` with a folder named summary.json in --out moved it
    into the staging folder and deleted it with its files; `import-table --vehicles S --out S
    --force` replaced the specification it read, and `import-trajectory` the CSV it read when
    the new case's trajectory name was that CSV's. Now exit 2 naming the path, --force or not,
    and everything byte for byte as it was."""
    out = tmp_path / "o"
    (out / "summary.json" / "sub").mkdir(parents=True)
    (out / "summary.json" / "notes.txt").write_text("mine")
    code, err = cli(capsys, "simulate", CASE, "--out", out, "--force")
    assert code == 2 and "summary.json is a folder where an output file goes" in err, err
    assert snapshot(out) == {"summary.json/notes.txt": b"mine"} and (out / "summary.json" / "sub").is_dir()
    measured = CASES / "measured"
    spec = tmp_path / "spec.toml"
    spec.write_bytes((measured / "vehicles.toml").read_bytes())
    code, err = cli(capsys, "import-table", measured / "ricsac-subset.csv", "--test", "RICSAC-3", "--vehicles", spec,
                    "--out", spec, "--force")
    assert code == 2 and "spec.toml is an input of this command" in err, err
    assert spec.read_bytes() == (measured / "vehicles.toml").read_bytes()
    data = tmp_path / "new.trajectory.csv"
    data.write_bytes((CASES / "front-to-rear-tracked.trajectory.csv").read_bytes())
    code, err = cli(capsys, "import-trajectory", data, "--case", CASE, "--out", tmp_path / "new.toml",
                    "--columns", "yaw=yaw_deg", "--force")
    assert code == 2 and "new.trajectory.csv is an input of this command" in err, err
    assert data.read_bytes() == (CASES / "front-to-rear-tracked.trajectory.csv").read_bytes()
    assert not (tmp_path / "new.toml").exists()


def test_force_never_replaces_a_file_the_command_read(tmp_path, capsys):
    """Probe (session 27): a case whose trajectory file is named like an output (trajectory.csv,
    --out its own folder): `simulate --force` replaced the tracked observations by the simulated
    trajectory, and `run --force` a case's trajectory named tables/estimates.csv by a results
    table, exit 0 both. Every file a command reads (schema.INPUTS_READ) is now an input: exit 2,
    --force or not, the bytes as they were."""
    folder = tmp_path / "clash"
    folder.mkdir()
    tracked = CASES / "front-to-rear-tracked.toml"
    text = tracked.read_text().replace('file = "front-to-rear-tracked.trajectory.csv"', 'file = "trajectory.csv"')
    (folder / "case.toml").write_text(text)
    data = (CASES / "front-to-rear-tracked.trajectory.csv").read_bytes()
    (folder / "trajectory.csv").write_bytes(data)
    for extra in ([], ["--force"]):
        code, err = cli(capsys, "simulate", folder / "case.toml", "--out", folder, *extra)
        assert code == 2 and "trajectory.csv is an input of this command" in err, err
        assert (folder / "trajectory.csv").read_bytes() == data
    (folder / "tables").mkdir()
    (folder / "tables" / "estimates.csv").write_bytes(data)
    (folder / "case.toml").write_text(text.replace('file = "trajectory.csv"', 'file = "tables/estimates.csv"'))
    (folder / "exp.toml").write_text('format = 1\nname = "clash"\ncases = ["case.toml"]\ntire_models = ["gim"]\n'
                                     'estimators = ["scipy.least_squares"]\nseeds = [0]\nbudgets = [20]\n')
    code, err = cli(capsys, "run", folder / "exp.toml", "--out", folder, "--force", "--no-plots", "--no-progress")
    assert code == 2 and "estimates.csv is an input of this command" in err, err
    assert (folder / "tables" / "estimates.csv").read_bytes() == data


def test_tire_curves_keeps_a_file_it_did_not_draw(tmp_path, capsys):
    """Probe (session 26): `tire-curves --out foreign.png` replaced any file of that name without a
    word. Now its figure goes through the same output set as every command's files: a file it
    did not draw is refused (exit 2, untouched), its own figure is redrawn, --force replaces."""
    theirs = tmp_path / "theirs.png"
    theirs.write_text("precious")
    code, err = cli(capsys, "tire-curves", "--tire", "gim", "--out", theirs)
    assert code == 2 and "theirs.png exists and was not written by workbench" in err and theirs.read_text() == "precious"
    mine = tmp_path / "mine.png"
    assert cli(capsys, "tire-curves", "--tire", "gim", "--out", mine)[0] == 0
    assert cli(capsys, "tire-curves", "--tire", "gim", "--out", mine)[0] == 0   # its own figure: redrawn
    assert cli(capsys, "tire-curves", "--tire", "gim", "--out", theirs, "--force")[0] == 0
    assert theirs.read_bytes().startswith(b"\x89PNG")


@pytest.mark.parametrize("command", [["simulate", CASE], ["tire-curves", "--tire", "gim"]])
def test_a_name_too_long_for_the_file_system_exits_2_before_any_work(command, tmp_path, capsys):
    """Probe (session 26): an --out whose name is over the file system's 255 bytes ended, after the
    work, in "OSError: File name too long" (exit 1). Now exit 2 naming --out and the limit (the
    folder's last name less the 40 bytes of the staging prefix workbench writes under first), and
    nothing is made."""
    name = "x" * 300 + (".png" if command[0] == "tire-curves" else "")
    code, err = cli(capsys, *command, "--out", tmp_path / name)
    assert code == 2 and "--out:" in err and "bytes long; at most" in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("file,why", [("a\\u0000b.csv", "contains a NUL character"),
                                      ("q" * 300 + ".csv", "cannot be looked up: File name too long")])
def test_trajectory_file_names_no_file_system_can_hold_exit_2(file, why, tmp_path, capsys):
    """Probe (session 26): a trajectory file name with a NUL byte ("embedded null byte") or over
    255 bytes raised an exception in the loader (exit 1). Now exit 2 naming the key."""
    case = tracked_copy(tmp_path, file=file)
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 2 and "observations.trajectory.file: " in err and why in err, err


def test_a_case_file_with_a_bom_loads_and_an_empty_out_is_refused(tmp_path, capsys):
    """Probes (session 26): a case saved with a UTF-8 byte-order mark (as Windows editors do) failed
    with "TOML syntax error: Invalid statement (line 1, col 1)" while CSVs with one were read; now it
    loads as without. `--out ""` (an unset shell variable) wrote to the default folder without a
    word; now exit 2 naming --out."""
    case = tmp_path / "bom.toml"
    case.write_bytes(b"\xef\xbb\xbf" + CASE.read_bytes())
    assert cli(capsys, "simulate", case, "--out", tmp_path / "o")[0] == 0
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["case"] == "front-to-rear"
    code, err = cli(capsys, "simulate", CASE, "--out", "")
    assert code == 2 and "--out: is empty" in err, err


@pytest.mark.parametrize("bounds", ["[5.0, 1.0]", "[1.0]", '["a", 1.0]'])
def test_a_bad_bound_is_one_problem(bounds, tmp_path, capsys):
    """Probe (session 26): every malformed [parameters] entry was reported twice, the second time
    as "the lower bound must be a finite number, not nan" (the loader's placeholder). One problem."""
    case = tmp_path / "b.toml"
    case.write_text(CASE.read_text().replace('"A.friction" = [0.0, 1.0]', f'"A.friction" = {bounds}', 1))
    code, err = cli(capsys, "estimate", case, "--max-evals", "5", "--out", tmp_path / "o")
    assert code == 2 and err.count("error:") == 1 and 'parameters."A.friction"' in err and "nan" not in err, err


# --------------------------------------------------------------------------- paths

def test_trajectory_file_outside_the_case_folder_is_refused_and_not_echoed(tmp_path, capsys):
    """Probe: `file = "../../../../etc/passwd"` was read and its first line echoed. A trajectory
    file must lie inside the case's folder (or --data-root): exit 2 without reading it."""
    secret = tmp_path / "elsewhere"
    secret.mkdir()
    (secret / "t.csv").write_text("root:x:0:0:secret-line\n")
    sub = tmp_path / "cases"
    sub.mkdir()
    for file in ["../elsewhere/t.csv", str(secret / "t.csv"), "/etc/passwd", "/proc/self/environ"]:
        case = tracked_copy(sub, file=file)
        code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
        assert code == 2 and "outside the case's folder" in err and "secret-line" not in err and "root:x" not in err
    case = tracked_copy(sub, file="../elsewhere/t.csv")
    code, err = cli(capsys, "simulate", case, "--data-root", secret, "--out", tmp_path / "o")
    assert code == 2 and "outside the case's folder" not in err and "unknown column 1" in err
    assert "secret-line" not in err  # read now (its header is bad), still not echoed


def test_a_symlink_out_of_the_case_folder_is_refused(tmp_path, capsys):
    """A link inside the folder pointing outside it counts as outside (the real path is checked)."""
    case = tracked_copy(tmp_path)
    link = tmp_path / "link.csv"
    link.symlink_to("/etc/passwd")
    case.write_text(case.read_text().replace("front-to-rear-tracked.trajectory.csv", "link.csv"))
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 2 and "outside the case's folder" in err


def test_file_contents_are_never_echoed(tmp_path, capsys):
    """Probe: an unknown column was quoted whole. Only a short printable token is quoted;
    anything else is reported by its position and length."""
    case = tracked_copy(tmp_path, "vehicle,t,x,y,yaw_deg,PASSWORD=hunter2 with spaces\nA,0.1,1,0,0,1\n")
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 2 and "unknown column 6 (28 characters, not shown)" in err and "hunter2" not in err
    case = tracked_copy(tmp_path, "vehicle,t,x,y,yaw_deg\nA,0.1,secret value!,0,0\n")
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 2 and "is not a number" in err and "secret" not in err


def test_large_files_are_refused_without_reading_them_whole(tmp_path, capsys):
    """Probe: a 2 GiB trajectory file was read whole (4.4 GB resident). Files are read in chunks
    and refused past schema.MAX_FILE_BYTES (a sparse file: nothing is really on disk)."""
    from workbench.cases.schema import MAX_FILE_BYTES

    case = tracked_copy(tmp_path)
    with open(tmp_path / "front-to-rear-tracked.trajectory.csv", "r+b") as fh:
        fh.truncate(MAX_FILE_BYTES + 10)
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 2 and "larger than the limit" in err
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 10)
    code, err = cli(capsys, "simulate", big, "--out", tmp_path / "o")
    assert code == 2 and "larger than the limit" in err


@pytest.mark.parametrize("rows,where", [
    ("A,0.5,1,0,0\nA,0.2,2,0,0\n", "line 3: column 't': time 0.2 s of vehicle A goes back"),
    ("A,-0.1,1,0,0\n", "line 2: column 't': time -0.1 s is outside"),
    ("A,25,1,0,0\n", "line 2: column 't': time 25 s is outside the simulated span, 0 to simulation.t_max = 20 s"),
    ("A,0.1,1,0,0\nA,0.2,40,0,0\n", "line 3: the car moves 39 m in 0.1 s since its previous sample (390 m/s"),
    ("A,0.1,1,0,0\nA,0.1,3,0,0\n", "line 3: the car moves 2 m in 0 s since its previous sample (at one time"),
    ("A,0.1,1,0,0\nA,0.2,1.5,0,0\nA,0.1,1,0,0\n", "line 4: column 't': time 0.1 s of vehicle A goes back"),
    ("A,0.1,1,0,0\nA,0.1,1,0,0\n", "line 3: repeats the vehicle, time and tracked point of line 2 (A at 0.1 s)"),
    ("A,0.1,1,0,0\nA,0.1,1.01,0,0\n", "line 3: repeats the vehicle, time and tracked point of line 2"),
])
def test_tracked_times_are_checked(rows, where, tmp_path, capsys):
    """Probe (issue 8): tracked times going backwards, negative or past t_max gave exit 0. Now
    exit 2 naming the file, the line and the column. So does a car that would move 39 m in 0.1 s
    (over the 500 km/h limit plus 6 sigma of noise, 1.4 m at the default 0.10 m) or be 2 m apart
    from itself at one instant (one tracked point, the CG). (Equal times stay allowed: several
    points of one car are tracked at one instant; see the next test.) A row given twice, the same
    vehicle, time and tracked point (a copy-paste, a merged export), would count at double
    weight: exit 2 naming both lines, whether or not the position differs by a little."""
    case = tracked_copy(tmp_path, "vehicle,t,x,y,yaw_deg\n" + rows)
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 2 and "front-to-rear-tracked.trajectory.csv " + where in err, err


def test_two_points_of_one_car_at_one_instant_may_lie_apart(tmp_path, capsys):
    """Two tracked points of car A at one instant, its front corner (2.0, 0.8) and its CG, 2.15 m
    apart: accepted (their body-frame distance bounds it, trajectory_file.jump_problem); the same
    rows with both points at the CG are one point 2.15 m from itself: exit 2."""
    rows = "vehicle,t,x,y,yaw_deg,point_x,point_y\nA,0.1,2.0,0.8,0,2.0,0.8\nA,0.1,0.0,0.0,0,0,0\n"
    case = tracked_copy(tmp_path, rows)
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 0, err
    case = tracked_copy(tmp_path, rows.replace(",2.0,0.8\n", ",0,0\n", 1))
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o2")
    assert code == 2 and "the car moves 2.154 m in 0 s" in err, err


@pytest.mark.parametrize("name", ["../escape", "a/b", "/abs", ".hidden", "x" * 101])
def test_experiment_names_must_be_slugs(name, tmp_path, capsys):
    """Probe: an experiment `name` with '/' or '..' sent the default output anywhere."""
    exp = tmp_path / "exp.toml"
    exp.write_text(f'format = 1\nname = "{name}"\ncases = ["{CASE}"]\n')
    code, err = cli(capsys, "run", exp, "--no-progress")
    assert code == 2 and "name: must be a slug" in err


# --------------------------------------------------------------------------- 2. runner integrity

def _experiment(tmp_path, seeds="[0]", budgets="[200]") -> Path:
    exp = tmp_path / "exp.toml"
    exp.write_text(f'format = 1\nname = "tiny"\ncases = ["{CASE}"]\ntruth_tire_models = ["gim"]\n'
                   f'tire_models = ["gim"]\nseeds = {seeds}\nbudgets = {budgets}\nobjective = "paper"\n'
                   "identifiability = false\n")
    return exp


def _holder(folder: Path) -> subprocess.Popen:
    """Another process holding the folder's lock until killed."""
    code = (f"import sys, time; from workbench import io\nwith io.folder_lock({str(folder)!r}):\n"
            "    print('locked', flush=True); time.sleep(600)")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "locked"
    return p


def test_a_second_runner_on_one_folder_is_refused_naming_the_first(tmp_path, capsys):
    """Probe: two `run --resume` on one folder did every run twice. A lock file: the second
    refuses (exit 2) naming the first's pid; runs.csv is untouched."""
    exp, out = _experiment(tmp_path), tmp_path / "o"
    out.mkdir()
    holder = _holder(out)
    try:
        code, err = cli(capsys, "run", exp, "--out", out, "--resume", "--no-progress")
        assert code == 2 and f"in use by another workbench process (pid {holder.pid}" in err
        assert not (out / "runs.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    # the holder died (as a kill -9 would leave it): its lock is taken over
    assert cli(capsys, "run", exp, "--out", out, "--resume", "--no-progress")[0] == 0
    assert (out / io.LOCK_NAME).read_text().strip() == str(os.getpid())


def test_a_refused_run_leaves_a_lock_file_it_found_as_it_was(tmp_path, capsys):
    """A lock file left by an earlier (finished) run holds that run's pid; a run refused for bad
    input (here a foreign runs.csv, exit 2) took the lock and rewrote the file with its own pid.
    The folder is now left byte for byte as it was: the lock file is restored, not only the rest."""
    exp, out = _experiment(tmp_path), tmp_path / "o"
    out.mkdir()
    (out / io.LOCK_NAME).write_bytes(b"12345\n")
    (out / "runs.csv").write_bytes(b"when,what\n2024-01-01,something\n")
    assert cli(capsys, "run", exp, "--out", out, "--resume", "--no-progress")[0] == 2
    assert (out / io.LOCK_NAME).read_bytes() == b"12345\n"


def test_resume_refuses_a_foreign_runs_csv_without_touching_it(tmp_path, capsys):
    """Probe: `--resume` into a folder whose runs.csv belonged to something else cut its last
    line before refusing. Now it is checked first (header, and every row a run of this
    experiment) and left byte for byte as it was, torn last line included."""
    exp, out = _experiment(tmp_path), tmp_path / "o"
    out.mkdir()
    foreign = b"when,what\n2024-01-01,something\n2024-01-02,half a li"
    (out / "runs.csv").write_bytes(foreign)
    code, err = cli(capsys, "run", exp, "--out", out, "--resume", "--no-progress")
    assert code == 2 and "was not written by this experiment" in err
    assert (out / "runs.csv").read_bytes() == foreign
    # our header but a row of another experiment (another case): also foreign
    from workbench.studies.experiment import load_experiment

    cols = load_experiment(exp).columns()
    row = ["other-case", "gim", "gim", "box_complex", "0", "200"] + [""] * (len(cols) - 6)
    text = (",".join(cols) + "\n" + ",".join(row) + "\n").encode()
    (out / "runs.csv").write_bytes(text + b"torn")
    code, err = cli(capsys, "run", exp, "--out", out, "--resume", "--no-progress")
    assert code == 2 and "line 2 is not a run of this experiment" in err
    assert (out / "runs.csv").read_bytes() == text + b"torn"


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        kids += [int(c) for c in (task / "children").read_text().split()]
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")  # a zombie has finished; only its parent's reaping is left


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_die_with_a_killed_runner(tmp_path):
    """Probe: kill -9 of `run --workers N` left N orphan workers computing for 90 s. The pool's
    initializer arms PR_SET_PDEATHSIG: within a few seconds of the kill no worker is left.
    Needs two CPUs: on one, `--workers 2` runs one worker (local_workers) and the run may end first."""
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one CPU available: --workers 2 starts one worker")
    exp = _experiment(tmp_path, seeds="[0, 1, 2, 3, 4, 5]", budgets="[3000]")
    p = subprocess.Popen([sys.executable, "-m", "workbench.cli", "run", str(exp), "--out", str(tmp_path / "o"),
                          "--workers", "2", "--no-progress"], stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while len(_children(p.pid)) < 2 and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.2)
        workers = _children(p.pid)
        assert len(workers) >= 2, "the pool's workers never started"
        time.sleep(1.0)  # let the initializers run
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [w for w in workers if _alive(w)]


# --------------------------------------------------------------------------- 4. a safe cluster

def test_local_dask_cluster_refuses_a_client_without_its_credentials(tmp_path):
    """Probe: a local `--executor dask` run opened an unauthenticated scheduler and an HTTP
    dashboard on 127.0.0.1; a foreign client ran code in its workers. Now the cluster speaks
    TLS with a certificate made for the run (Security.temporary()), on loopback, with no
    dashboard: a client without the credentials cannot connect (bounded by a 5 s timeout),
    neither over tls:// nor over tcp://. While the run is going, from inside it."""
    pytest.importorskip("distributed")
    import gc
    import urllib.error
    import urllib.request

    from distributed import Client, default_client

    from workbench.studies.execution import execute

    seen = {}

    def finished(row):
        if seen:
            return
        client = default_client()
        address = client.scheduler.address
        seen["address"] = address
        seen["services"] = client.scheduler_info().get("services", {})
        for attempt in (address, address.replace("tls://", "tcp://")):
            try:
                with Client(attempt, timeout="5s"):
                    seen[attempt] = "connected"
            except Exception as e:  # noqa: BLE001 - any refusal will do; a connection is the failure
                seen[attempt] = type(e).__name__
            # the refused client was never closed: collected now, not during the next client's start,
            # where its __del__ waits for the lock that start holds (a CI run hung here; execution._run_dask)
            gc.collect()
        # distributed always opens an HTTP server: it must be off 8787 and answer nothing
        port = seen["services"].get("dashboard")
        seen["http"] = {}
        for route in ("/health", "/info/main/workers.html", "/json/identity.json", "/status", "/metrics"):
            try:
                seen["http"][route] = urllib.request.urlopen(f"http://127.0.0.1:{port or 8787}{route}", timeout=5).status
            except urllib.error.HTTPError as e:
                seen["http"][route] = e.code
            except OSError as e:
                seen["http"][route] = type(e).__name__

    execute([-1, -2], abs, finished, workers=1, executor="dask")
    address = seen["address"]
    assert address.startswith("tls://127.0.0.1:")
    assert seen["http"] and all(v != 200 for v in seen["http"].values()), seen["http"]
    assert seen[address] != "connected" and seen[address.replace("tls://", "tcp://")] != "connected", seen


@pytest.mark.parametrize("extra,message", [
    (["--scheduler", "tcp://127.0.0.1:8786"], "only tls:// scheduler addresses"),
    (["--scheduler", "tls://127.0.0.1:8786"], "needs --security FILE"),
    (["--security", "x.toml"], "--security goes with --scheduler"),
])
def test_scheduler_addresses_need_tls_and_credentials(extra, message, tmp_path, capsys):
    """Probe: `--scheduler` took any address. Only tls:// with a --security file: exit 2 otherwise,
    before anything connects."""
    pytest.importorskip("distributed")
    code, err = cli(capsys, "run", _experiment(tmp_path), "--executor", "dask", "--out", tmp_path / "o",
                    "--no-progress", *extra)
    assert code == 2 and message in err


@pytest.mark.parametrize("extra", [["--scheduler", "tls://127.0.0.1:8786"], ["--security", "x.toml"]])
def test_scheduler_options_without_the_dask_executor_exit_2(extra, tmp_path, capsys):
    """Session 31's probe: without --executor dask, --scheduler and --security were ignored and every
    run made locally (exit 0), the user believing they went to the cluster. Exit 2 naming the option,
    no folder made."""
    code, err = cli(capsys, "run", _experiment(tmp_path), "--out", tmp_path / "o", "--no-progress", *extra)
    assert code == 2 and f"{extra[0]}: goes with --executor dask" in err, err
    assert not (tmp_path / "o").exists()


def test_effects_study_checks_its_output_folder_before_any_run(tmp_path, capsys):
    """Probe (issue 10, "Paths"): `--out /` or a file was taken by effects-study, which then ran for
    minutes before failing. The folder is now checked when the study starts, like every command's
    (io.check_out_dir): exit 2 naming --out, and no run is made (no runs.csv anywhere)."""
    study = ROOT / "experiments" / "undeclared-effects.toml"
    a_file = tmp_path / "a-file"
    a_file.write_text("mine")
    for out in ("/", str(a_file)):
        code, err = cli(capsys, "effects-study", study, "--smoke", "--out", out, "--no-progress")
        assert code == 2 and "--out" in err, (out, err)
    assert a_file.read_text() == "mine" and not Path("/runs.csv").exists()


def test_a_tracking_rate_past_the_work_budget_exits_2_before_allocating(tmp_path, capsys):
    """Probe: `workbench synth --rate 1e9` asked numpy for 127 GiB and ended in a MemoryError (exit 1).
    The tracked samples per vehicle are now held to the steps' work budget (plausibility.MAX_STEPS):
    exit 2 naming --rate, nothing written (before, 1 MHz wrote 250 MB for 20 s and failed as a bug,
    exit 1: the case it made was over the loader's file limit). 10 kHz over the case's 2.65 s of
    motion (26,500 samples) is still allowed; 1 MHz (2.65 million) is not."""
    out = tmp_path / "s.toml"
    code, err = cli(capsys, "synth", CASE, "--effect", "road_grade:grade_percent=5", "--noise", "0.03,0.5",
                    "--rate", "1e6", "--seed", "1", "--out", out)
    assert code == 2 and "--rate:" in err and "work budget" in err, err
    assert not list(tmp_path.iterdir())


def test_local_workers_are_held_to_the_cpus_this_process_may_use(monkeypatch, capsys):
    """Probe: `workbench run ... --workers 400` on the 2-core machine started 401 processes holding
    7 GB within 15 s (and 100000 would have exhausted the machine) with no error. Now local
    workers beyond the CPUs this process may use (os.sched_getaffinity, here made {0, 1}) are
    cut to that many with a warning on stderr; a remote Dask scheduler's are not cut; what is
    not a positive integer is refused (InputError: exit 2 naming --workers)."""
    from workbench.errors import InputError
    from workbench.studies.execution import local_workers

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert local_workers(2) == 2 and capsys.readouterr().err == ""
    assert local_workers(400) == 2
    assert "--workers 400" in capsys.readouterr().err
    from workbench import errors    # inside a command the warning carries its name, as errors do (session 26)

    monkeypatch.setattr(errors, "COMMAND", "run")
    assert local_workers(400) == 2
    assert capsys.readouterr().err.startswith("workbench run: warning: --workers 400: this process may use 2 CPU(s)")
    assert local_workers(400, local=False) == 400
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(InputError, match="--workers"):
            local_workers(bad)
    # through a command: refused before any work (nothing written)
    out = ROOT / "results" / "never-written-by-this-test"
    code = main(["run", str(ROOT / "experiments" / "paper-artificial.toml"), "--workers", "0", "--out", str(out)])
    assert code == 2 and "--workers" in capsys.readouterr().err and not out.exists()


def test_a_librarys_warning_is_one_line_in_the_commands_format(monkeypatch, capsys):
    """Probe (session 26): warnings of numpy, matplotlib and corner reached stderr raw (a file path, a
    line number and the source line, outside the `workbench CMD: warning:` format). Inside a command
    they are one line in that format, named by their source; after it Python's own display is back."""
    import logging
    import warnings

    import workbench.cli as cli_module

    plain = cli_module._cmd_plugins

    def noisy(args):
        warnings.warn("a library says something", UserWarning)
        logging.warning("Too few points to create valid contours")   # as corner logs it
        logging.getLogger("numba.core").warning("a named logger's warning")
        return plain(args)

    monkeypatch.setattr(cli_module, "_cmd_plugins", noisy)
    before = warnings.showwarning
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert main(["plugins"]) == 0
    err = capsys.readouterr().err
    assert "workbench plugins: warning: UserWarning from tests/test_safety.py: a library says something" in err, err
    # the root logger (corner's) named by the file that logged, as a warning's (session 39: it read "root")
    assert "workbench plugins: warning: tests/test_safety.py: Too few points to create valid contours" in err, err
    assert "workbench plugins: warning: numba.core: a named logger's warning" in err, err
    assert "root" not in err and err.count("\n") == 3 and warnings.showwarning is before


def test_a_wheel_between_wheels_exits_2(tmp_path, capsys):
    """Probe (session 26): a locked wheel `wheel = 2.5` was rounded to wheel 3 without a word (the
    wheel is a category written as a number; ParamSpec.whole). Exit 2 naming the key."""
    case = tmp_path / "lw.toml"
    case.write_text(CASE.read_text() + '\n[[effects]]\nname = "locked_wheel"\nvehicle = "A"\nwheel = 2.5\n'
                    'friction_ratio = 1.0\n')
    code, err = cli(capsys, "simulate", case, "--out", tmp_path / "o")
    assert code == 2 and "effects[0].wheel: must be a whole number from 1 to 4" in err, err
    case.write_text(case.read_text().replace("wheel = 2.5", "wheel = 3.0"))
    assert cli(capsys, "simulate", case, "--out", tmp_path / "o")[0] == 0


def test_links_to_nothing_and_loops_exit_2_before_any_work(tmp_path, capsys):
    """Probe (session 27): --out a symbolic link to a folder that does not exist ran the whole
    command, then failed making the folder (FileExistsError, exit 1, the work lost); a link that
    leads back to itself failed in pathlib's resolve() (RuntimeError "Symlink loop", exit 1). Both
    exit 2 now, naming the link, and nothing is written."""
    (tmp_path / "gone").symlink_to(tmp_path / "nothere")
    for out in (tmp_path / "gone", tmp_path / "gone" / "sub"):
        code, err = cli(capsys, "simulate", CASE, "--out", out)
        assert code == 2 and f"{tmp_path / 'gone'} is a symbolic link to {tmp_path / 'nothere'}, which does not exist" \
            in err, err
    (tmp_path / "la").symlink_to(tmp_path / "lb")
    (tmp_path / "lb").symlink_to(tmp_path / "la")
    code, err = cli(capsys, "simulate", CASE, "--out", tmp_path / "la")
    assert code == 2 and "a loop of symbolic links at" in err and "Traceback" not in err, err
    assert not (tmp_path / "nothere").exists()


def test_a_pipe_as_a_case_file_exits_2_instead_of_waiting(tmp_path, capsys):
    """Probe: a FIFO named as a case (in an experiment's list, or on the command line) blocked the
    command for ever in open(). A file that is not a regular file (a pipe, a device) is exit 2."""
    fifo = tmp_path / "case.toml"
    os.mkfifo(fifo)
    code, err = cli(capsys, "simulate", fifo, "--out", tmp_path / "o")
    assert code == 2 and "case file is not a regular file (a pipe, a device or a socket)" in err, err


def test_an_interrupted_study_says_resume_goes_on(tmp_path, monkeypatch, capsys):
    """Ctrl-C in a command that keeps its finished tasks (here mismatch-study, its task stubbed to be
    interrupted at once): exit 130 and the message names --resume (it said "interrupted" alone), after
    the command's prefix like every stderr line (docs/interface.md; session 31's probe: without it)."""
    from workbench.loop import mismatch_study as ms

    def stop(task):
        raise KeyboardInterrupt

    monkeypatch.setattr(ms, "run_one", stop)
    config = ROOT / "experiments" / "undeclared-effects-mismatch.toml"
    assert main(["mismatch-study", str(config), "--smoke", "--out", str(tmp_path / "o"), "--quiet"]) == 130
    assert "workbench mismatch-study: interrupted; run the same command with --resume" in capsys.readouterr().err
    # probe (session 29): SIGTERM (a batch system's kill) ended the command with exit 143 and nothing
    # said; now as Ctrl-C is, with its own word. The task sends this process SIGTERM.
    import signal

    monkeypatch.setattr(ms, "run_one", lambda task: os.kill(os.getpid(), signal.SIGTERM))
    before = signal.getsignal(signal.SIGTERM)
    assert main(["mismatch-study", str(config), "--smoke", "--out", str(tmp_path / "o2"), "--quiet"]) == 143
    assert "workbench mismatch-study: terminated (SIGTERM); run the same command with --resume" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is before        # the caller's handler is back
    # effects-study has no --resume: running it again goes on from its runs.csv
    from workbench.loop import effects_study as es

    monkeypatch.setattr(es, "run_one", stop)
    study = ROOT / "experiments" / "undeclared-effects.toml"
    assert main(["effects-study", str(study), "--smoke", "--only", "clean", "--no-progress", "--out",
                 str(tmp_path / "o3")]) == 130
    assert "workbench effects-study: interrupted; run the same command again to go on from any finished runs" in capsys.readouterr().err


def test_an_interrupt_while_the_parser_is_built_is_one_line_too(monkeypatch, capsys):
    """Session 33's probe: Ctrl-C or SIGTERM in a command's first second, while the parser was built
    (it imports numba and the kernels' modules, 1-5 s), printed a traceback, and SIGTERM exited 1.
    Now 130 and 143 with one line, as later in the command (the contract, docs/interface.md)."""
    import signal

    from workbench import cli as cli_module

    def stop():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_module, "build_parser", stop)
    assert main(["simulate", "x.toml"]) == 130
    assert capsys.readouterr().err == "workbench: interrupted\n"
    monkeypatch.setattr(cli_module, "build_parser", lambda: os.kill(os.getpid(), signal.SIGTERM))
    assert main(["simulate", "x.toml"]) == 143
    assert capsys.readouterr().err == "workbench: terminated (SIGTERM)\n"


def test_a_non_ascii_name_on_an_ascii_terminal_is_printed_escaped(tmp_path):
    """Probe: without UTF-8 mode on a C locale, printing a non-ASCII case file name failed with
    UnicodeEncodeError (exit 1). The streams escape what they cannot encode: exit 2 with the message."""
    env = dict(os.environ, LC_ALL="C", PYTHONUTF8="0", PYTHONIOENCODING="ascii")
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "simulate", str(tmp_path / "Straße.toml"),
                           "--out", str(tmp_path / "o")], env=env, capture_output=True, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert b"case file not found" in proc.stderr and b"Stra\\udcc3\\udc9fe.toml" in proc.stderr
    assert b"Traceback" not in proc.stderr


def test_outputs_reach_a_folder_on_another_file_system(tmp_path, capsys, monkeypatch):
    """Probe: plots/ linked to another file system: moving a figure from the staging folder failed
    with EXDEV (exit 1, every table rolled back). Here os.replace refuses every move between two
    folders as a cross-device one (errno EXDEV), as the kernel would across file systems; a second
    simulate into the same folder then copies beside each destination and replaces there: exit 0,
    the new outputs in place, no temporary file left."""
    import errno

    out = tmp_path / "o"
    assert cli(capsys, "simulate", CASE, "--out", out)[0] == 0
    before = snapshot(out)
    real = os.replace

    def across(src, dst):
        if Path(src).parent.resolve() != Path(dst).parent.resolve():
            raise OSError(errno.EXDEV, "Invalid cross-device link")
        real(src, dst)

    monkeypatch.setattr(io.os, "replace", across)
    assert cli(capsys, "simulate", CASE, "--out", out, "--set", "A.friction=0.7")[0] == 0
    after = snapshot(out)
    assert set(after) == set(before) and after["summary.json"] != before["summary.json"]
    assert json.loads(after["summary.json"])["overrides"] == {"A.friction": 0.7}
    assert not [p for p in out.rglob("*") if "staging" in p.name]


def test_provenance_says_when_the_source_tree_is_edited(monkeypatch):
    """Session 28's determinism probe: outputs made with an edited source tree (a modified verdict.py)
    recorded the commit alone, as if they were that commit's. git_commit() appends "+dirty" where
    `git status --porcelain --untracked-files=no` lists a changed tracked file, and gives the commit
    alone where it lists none (git's own answers stood in for by a stub: the test's checkout may be
    either)."""
    import subprocess
    import types

    from workbench import io as wio

    root = str(Path(wio.__file__).resolve().parents[1])   # the repository's top level: the package's parent

    def fake(status):
        def run(cmd, **kw):
            out = (root + "\n" if "--show-toplevel" in cmd else "abc123\n") if cmd[1] == "rev-parse" else status
            return types.SimpleNamespace(returncode=0, stdout=out)
        return run

    for status, expect in ((" M workbench/loop/verdict.py\n", "abc123+dirty"), ("", "abc123")):
        wio.git_commit.cache_clear()
        monkeypatch.setattr(subprocess, "run", fake(status))
        assert wio.git_commit() == expect
    wio.git_commit.cache_clear()


def _effects_study_row(task):
    """A stand-in for effects_study.run_one: the task's key columns, no diagnosis (tests of the run
    folder's bookkeeping, not of the rows' content)."""
    return {"role": task["role"], "scenario": Path(task["scenario"]).stem, "effect": task["effect"],
            "size": task["size"], "params": "{}", "noise_xy": task["noise_xy"],
            "noise_yaw_deg": task["noise_yaw_deg"], "seed": task["seed"], "wall_time_s": 1.0}


def test_a_refused_effects_study_leaves_runs_csv_byte_for_byte(tmp_path, monkeypatch, capsys):
    """Session 31's probe: effects-study cut a last line without a newline off runs.csv (and turned its
    CRLF into LF) BEFORE checking that the file was its own and its settings the same, so a refused
    command (exit 2, "left as it is") had dropped a finished row. Now: a foreign file and a refused
    resume keep every byte; an accepted run cuts only the torn line and makes that run again. The
    diagnosis is stubbed (the rows' content is not what this checks), and so are the tables."""
    from workbench.loop import effects_study as es

    monkeypatch.setattr(es, "run_one", _effects_study_row)
    monkeypatch.setattr(es, "write_tables", lambda *a, **k: None)
    spin = ROOT / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml"

    def study(max_evals):
        p = tmp_path / f"study{max_evals}.toml"
        p.write_text(f'format = 1\nname = "s"\nmax_evals = {max_evals}\nnoise_levels = [[0.03, 0.5]]\n'
                     f'[clean]\nscenarios = ["{spin}"]\nfirst_seed = 1\ncount = 2\n')
        return str(p)

    out = tmp_path / "o"
    assert main(["effects-study", study(300), "--out", str(out), "--no-progress"]) == 0
    runs = out / "runs.csv"
    whole = runs.read_bytes()
    assert whole.count(b"\r\n") == 3                      # the header and two rows, csv's line ends
    runs.write_bytes(whole[:-2])                          # the last row without its line end
    torn = runs.read_bytes()
    assert main(["effects-study", study(400), "--out", str(out), "--no-progress"]) == 2
    assert "other settings" in capsys.readouterr().err and runs.read_bytes() == torn
    foreign = tmp_path / "f"
    foreign.mkdir()
    (foreign / "runs.csv").write_bytes(b"case,speed\nA,50\nB,60")
    assert main(["effects-study", study(300), "--out", str(foreign), "--no-progress"]) == 2
    assert "not written by effects-study" in capsys.readouterr().err
    assert (foreign / "runs.csv").read_bytes() == b"case,speed\nA,50\nB,60"
    assert main(["effects-study", study(300), "--out", str(out), "--no-progress"]) == 0
    assert runs.read_bytes() == whole                     # the torn row cut and made again, CRLF kept


def test_an_effects_study_rerun_may_not_make_clean_runs_of_the_calibrations_data(tmp_path, monkeypatch, capsys):
    """Session 40's probe: the file's clean and calibration seeds are kept apart when it is read, but a rerun
    into the same folder with the two first_seed values swapped added clean runs on the calibration's seeds
    (the same data, chi2 equal to the digit), counted as independent clean data. Now exit 2 naming the key,
    runs.csv byte for byte as it was; a count of clean runs with scenarios but no `count` is refused too
    (none were made, exit 0). The diagnosis and the tables are stubbed (the rows' bookkeeping is checked)."""
    from workbench.loop import effects_study as es

    monkeypatch.setattr(es, "run_one", _effects_study_row)
    monkeypatch.setattr(es, "write_tables", lambda *a, **k: None)
    spin = ROOT / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml"

    def study(clean_seed, cal_seed, count="count = 1\n"):
        p = tmp_path / f"s{clean_seed}-{cal_seed}-{bool(count)}.toml"
        p.write_text(f'format = 1\nname = "s"\nmax_evals = 300\nnoise_levels = [[0.03, 0.5]]\n'
                     f'[clean]\nscenarios = ["{spin}"]\nfirst_seed = {clean_seed}\n{count}'
                     f'[calibration]\nscenarios = ["{spin}"]\nfirst_seed = {cal_seed}\ncount = 1\n')
        return str(p)

    out = tmp_path / "o"
    assert main(["effects-study", study(1000, 5000), "--out", str(out), "--no-progress"]) == 0
    with open(out / "runs.csv", "ab") as fh:   # a torn last line: a refused command leaves it too (the review)
        fh.write(b"clean,torn")
    before = (out / "runs.csv").read_bytes()
    assert main(["effects-study", study(5000, 1000), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert ".first_seed: a " in err and "would remake the data of a finished" in err, err
    assert (out / "runs.csv").read_bytes() == before
    assert main(["effects-study", study(1000, 5000, count=""), "--out", str(tmp_path / "n"), "--no-progress"]) == 2
    assert "clean.count: missing" in capsys.readouterr().err


def test_an_effects_study_folder_resumes_whether_the_default_threshold_is_written_or_not(tmp_path, monkeypatch,
                                                                                           capsys):
    """Session 31: `threshold = 2.0` (the default) was refused as other settings than no threshold; and a
    folder an earlier version made from a file that wrote it (settings.json: 2.0) must still resume.
    Both forms are one setting (settings.effects_study_canonical); another threshold is refused.
    The diagnosis and the tables are stubbed."""
    from workbench.loop import effects_study as es

    monkeypatch.setattr(es, "run_one", _effects_study_row)
    monkeypatch.setattr(es, "write_tables", lambda *a, **k: None)
    spin = ROOT / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml"

    def study(threshold, count):
        p = tmp_path / f"study-{threshold}-{count}.toml"
        p.write_text(f'format = 1\nname = "s"\n' + ("" if threshold is None else f"threshold = {threshold}\n")
                     + f'noise_levels = [[0.03, 0.5]]\n[clean]\nscenarios = ["{spin}"]\nfirst_seed = 1\n'
                       f'count = {count}\n')
        return str(p)

    out = tmp_path / "o"
    assert main(["effects-study", study(None, 1), "--out", str(out), "--no-progress"]) == 0
    record = out / "settings.json"
    data = json.loads(record.read_text())
    assert data["settings"]["fit"]["threshold"] is None
    data["settings"]["fit"]["threshold"] = 2.0          # as the earlier version recorded `threshold = 2.0`
    record.write_text(json.dumps(data))
    assert main(["effects-study", study(2.0, 2), "--out", str(out), "--no-progress"]) == 0
    assert main(["effects-study", study(None, 3), "--out", str(out), "--no-progress"]) == 0
    assert len((out / "runs.csv").read_text().splitlines()) == 1 + 3
    assert main(["effects-study", study(5.0, 4), "--out", str(out), "--no-progress"]) == 2
    assert "fit.threshold differs" in capsys.readouterr().err
