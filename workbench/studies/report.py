"""Writing an experiment's report: ``tables/*.csv`` and ``plots/*.png`` from ``runs.csv`` alone.

Owns reading runs.csv (a torn last line dropped) and writing each table
(:mod:`workbench.studies.tables`) and figure (:mod:`workbench.studies.figures`)
atomically (docs/interface.md, "workbench run").
"""

from __future__ import annotations

import io as _stdio
from pathlib import Path

import pandas as pd

from workbench import io
from workbench.errors import warn
from workbench.studies.figures import PLOT_NAMES, make_plot, make_plots
from workbench.studies.tables import STRING_KEYS, TABLE_NAMES, make_tables


def read_keyed_csv(text: str, names, **kwargs) -> pd.DataFrame:
    """A CSV's text as a DataFrame whose columns ``names`` (those present) hold exactly the text written:
    a case called "007" stays "007" (pandas reads the integer 7, pooled with a case "7"), one called "NA",
    "null" or "nan" stays so (pandas reads NaN: an empty name in every table); session 41's probe. An
    empty cell stays "". The other columns as pandas reads them (``kwargs`` to read_csv)."""
    df = pd.read_csv(_stdio.StringIO(text), **kwargs)
    keep = [c for c in names if c in df.columns]
    if keep and len(df):
        raw = pd.read_csv(_stdio.StringIO(text), usecols=keep, dtype=str, keep_default_na=False)
        for c in keep:
            df[c] = raw[c].to_numpy(dtype=object)
    return df


def read_runs(runs_csv: Path) -> pd.DataFrame:
    """runs.csv as a DataFrame, in the order of the runs' keys; a torn last line (no final newline: a
    run killed mid-write) is dropped. Why the order: rows arrive as runs finish (other orders with
    --workers 2 or after --resume), and a table's mean summed in arrival order differed in its last
    digit between two runs of one experiment."""
    from workbench.studies.runs_file import IMPACT_KEYS, KEY_COLUMNS

    text = Path(runs_csv).read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    if not text.strip():
        return pd.DataFrame()
    runs = read_keyed_csv(text, STRING_KEYS, dtype={"history": str, "message": str})
    keys = [k for k in KEY_COLUMNS + IMPACT_KEYS if k in runs.columns]
    return runs.sort_values(keys, kind="mergesort", na_position="first").reset_index(drop=True) if keys else runs


#: the files write_report makes (patterns of an io.output_set)
REPORT_FILES = ["tables/*.csv", "plots/*.png"]
TABLE_FILES = REPORT_FILES[:1]   # with --no-plots


def possible_files(plots: bool = True) -> list[str]:
    """Every file name a report can write (the sets' globs hold a user's own files too, which it leaves):
    what `run` checks before its first run, so that a user's tables/estimates.csv is refused then, not
    after the runs (the review of session 39's change to the sets)."""
    return [f"tables/{n}.csv" for n in TABLE_NAMES] + ([f"plots/{n}.png" for n in PLOT_NAMES] if plots else [])


def write_report(runs_csv: Path, out_dir: Path, title: str, force: bool = False, pool=None,
                 plots: bool = True) -> list[Path]:
    """Write out_dir/tables/<name>.csv and out_dir/plots/<name>.png from runs.csv alone, all together (io.output_set).

    ``plots`` False writes the tables only (``workbench run --no-plots``): drawing is most of the
    time of a small study, and a later ``--resume`` of the finished run draws the figures. Figures
    an earlier report left in plots/ are named on stderr then, since they no longer show every row.

    With ``pool`` (a process pool, the one that ran the experiment's runs) the figures
    are drawn side by side in its workers, straight into the staging folder: drawing is
    most of the serial end of a study (benchmarks/bench_figures.py).
    """
    runs = read_runs(runs_csv)
    if runs.empty:
        return []
    # one set: a table or figure this report does not make (another experiment's cross_tire.csv) goes
    outs = io.output_set(out_dir, REPORT_FILES if plots else TABLE_FILES, force=force, command="run",
                         whole_set=True)
    tables = make_tables(runs)
    with outs:
        paths = [outs.write_csv(f"tables/{name}.csv", frame) for name, frame in tables.items()]
        if not plots:
            _warn_stale_plots(out_dir, runs_csv)
        elif pool is None:
            paths += [outs.save_figure(f"plots/{name}.png", fig) for name, fig in make_plots(runs, title).items()]
        else:
            jobs = [(name, pool.submit(draw_figure, str(runs_csv), title, name, str(outs.path(f"plots/{name}.png"))))
                    for name in PLOT_NAMES]
            for name, job in jobs:
                made, error = job.result()
                if error is not None:
                    raise error
                if made:
                    paths.append(out_dir / "plots" / f"{name}.png")
                else:
                    outs.forget(f"plots/{name}.png")
    if outs.left:
        warn(f"{out_dir} holds {', '.join(outs.left)}, which this report did not make and this workbench did not "
             "write (or they were changed since): left as they are; they are not part of this report")
    return paths


def _warn_stale_plots(out_dir: Path, runs_csv: Path) -> None:
    """Figures drawn before runs.csv last changed no longer show every row (a --resume that added
    none changes nothing: it was warned of every time, session 32's probe)."""
    changed = Path(runs_csv).stat().st_mtime_ns
    old = sorted(p.name for p in (Path(out_dir) / "plots").glob("*.png") if p.stat().st_mtime_ns < changed)
    if old:
        warn(f"--no-plots: {Path(out_dir) / 'plots'} holds figures of an earlier report "
             f"({', '.join(old)}); they do not show the rows written since. Draw them again with "
             "`workbench run EXPERIMENT --out DIR --resume`.")


def draw_figure(runs_csv: str, title: str, name: str, dest: str) -> tuple[bool, Exception | None]:
    """In a worker: draw figure ``name`` of runs.csv to ``dest``; (drawn?, the error to raise in the parent).

    The error travels as a value, rebuilt from its parts, so that an InputError keeps
    its problems (file, key) across the process boundary.
    """
    from workbench.errors import InputError

    try:
        fig = make_plot(name, read_runs(Path(runs_csv)), title)
        if fig is None:
            return False, None
        io._draw(fig, Path(dest), 130, f"plots/{name}.png")
        return True, None
    except InputError as e:
        return False, InputError(e.problems)
    except io.FigureError as e:
        return False, io.FigureError(str(e))
