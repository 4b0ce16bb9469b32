"""Cost and result of the best-fit search on the measured cases, with and without the speed scan.

    python benchmarks/bench_best_fit.py [--cases ricsac-3,ricsac-7] [--tire gim] [--scan 0,8]

For each case and scan size (0: no scan; workbench/fit/search.py), `best_fit` as the validation
runs it (box_complex 3000 evaluations, 8 Latin-hypercube starts, seed 0): wall time, CPU time,
evaluations, chi-square and the speeds found. Pinned to one core where the OS allows. The first
simulation (compilation or the numba cache) is not timed.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from workbench.cases.case import load_case
from workbench.fit.objective import CaseProblem
from workbench.fit.search import best_fit, speed_names

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", default="ricsac-3,ricsac-7")
    ap.add_argument("--tire", default="gim")
    ap.add_argument("--scan", default="0,8", help="scan sizes to compare, comma-separated")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print("case,scan,wall_s,cpu_s,nfev,chi2," + "speeds")
    for name in args.cases.split(","):
        case = load_case(ROOT / "experiments" / "cases" / "measured" / f"{name}.toml")
        problem = CaseProblem(case, args.tire, "wls")
        problem.objective(problem.model.x0[None, :])      # compile / load the kernel: not timed
        for scan in (int(s) for s in args.scan.split(",")):
            t0, c0 = time.perf_counter(), time.process_time()
            # staged as reconstruct_speeds (validate) runs it: the same for a case without nuisances, and for
            # one with them (ricsac-7-nuisance) the search validate makes (session 33's probe: it was not)
            fit = best_fit(problem, "box_complex", 0, 3000, n_starts=8, scan_values=scan, staged=True)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            x = dict(zip(problem.names, fit.x))
            speeds = " ".join(f"{n}={x[n]:.1f}" for n in speed_names(case))
            print(f"{name},{scan},{wall:.1f},{cpu:.1f},{fit.nfev},{fit.chi2:.2f},{speeds}", flush=True)


if __name__ == "__main__":
    main()
