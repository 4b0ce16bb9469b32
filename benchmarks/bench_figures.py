"""How long each figure of a study report takes to build and draw (the serial end of `workbench run`).

    python benchmarks/bench_figures.py [RUNS_CSV]

RUNS_CSV defaults to results/paper-artificial/runs.csv (made by `make study`). For every
figure of ``workbench.studies.figures.make_plots`` it prints the wall time to draw it to a
PNG the way the report does (``workbench.io`` drawing, 130 dpi, tight bounding box), with the
minor ticks of wide log axes thinned (as the report does) and, for comparison, kept.
Pinned to one core where the OS allows it. Figures in the README and in issue notes.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from workbench import io  # noqa: E402
from workbench.studies import figures, report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str]) -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs_csv", nargs="?", type=Path, default=ROOT / "results" / "paper-artificial" / "runs.csv",
                    help="a study's runs.csv (default: make study's)")
    runs_csv = ap.parse_args(argv).runs_csv
    if not runs_csv.is_file():   # (exit 2, a bad argument; --help was read as the file's name)
        ap.error(f"{runs_csv}: not found; run `make study` first or give a runs.csv")
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    runs = report.read_runs(runs_csv)
    thin = figures._thin_log_ticks
    with tempfile.TemporaryDirectory() as tmp:
        for label, thinning in (("thinned log ticks (the report)", thin), ("all minor ticks", lambda fig: None)):
            figures._thin_log_ticks = thinning
            t0 = time.perf_counter()
            plots = figures.make_plots(runs, "benchmark")
            built = time.perf_counter() - t0
            total = built
            print(f"{label}: built {len(plots)} figures in {built:.2f} s")
            for name, fig in plots.items():
                t = time.perf_counter()
                io._draw(fig, Path(tmp) / f"{name}.png", 130, f"{name}.png")
                dt = time.perf_counter() - t
                total += dt
                print(f"  {name:22s} {dt:6.2f} s")
            print(f"  {'total':22s} {total:6.2f} s")
    figures._thin_log_ticks = thin


if __name__ == "__main__":
    main(sys.argv[1:])
