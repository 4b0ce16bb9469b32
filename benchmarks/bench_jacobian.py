"""CPU time of a forward-difference Jacobian's batch through the compiled residuals, per row.

The batch least squares asks for (the point and one step of each parameter, estimators/_common.py
`Evaluator.jacobian`) on a two-car tracked case, without an effect and with a curb strike on car A
(the diagnosis's refits: its hooked runs take the scalar path), against the same rows one call each.
Since the kernel copies a run whose inputs an earlier run of the chunk has (residual_kernel._same_run),
a step of one car's parameter costs one slide, not two; the rows are bit for bit those of the
single calls (tests/test_residual_kernel.py). Best of --repeat, CPU time, one core:

    taskset -c 0 python benchmarks/bench_jacobian.py [--case CASE] [--repeat 7]

Run it against an older checkout with PYTHONPATH=OLD (its own numba cache compiles there once).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from workbench import registry
from workbench.cases.case import load_case
from workbench.fit.objective import CaseProblem
from workbench.loop.refit import with_effect

ROOT = Path(__file__).resolve().parents[1]


def best_cpu(f, repeat: int) -> float:
    f()   # compiled or loaded from the cache outside the timing
    best = math.inf
    for _ in range(repeat):
        t = time.process_time()
        f()
        best = min(best, time.process_time() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(ROOT / "experiments" / "cases" / "front-to-rear-tracked.toml"))
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    base = load_case(args.case)
    for label, effect in (("no effect", None), ("curb strike on A", "curb_strike")):
        case = base if effect is None else with_effect(base, registry.load("effects", effect),
                                                       vehicle=base.vehicle_ids[0])[0]
        problem = CaseProblem(case, "gim", "wls")
        b = problem.model.bounds()
        x0 = np.clip(problem.model.x0, b[:, 0], b[:, 1])
        h = 1e-3 * (b[:, 1] - b[:, 0])
        X = np.vstack([x0, x0 + np.diag(np.where(x0 + h <= b[:, 1], h, -h))])
        batch = best_cpu(lambda: problem.residuals(X), args.repeat)
        single = best_cpu(lambda: [problem.residuals(x) for x in X], args.repeat)
        print(f"{label}: {len(X)} rows ({len(problem.names)} parameters, {problem.n_residuals} residuals): "
              f"batch {1e6 * batch / len(X):.1f} us per row, one call each {1e6 * single / len(X):.1f} us per row "
              f"({single / batch:.2f}x)")


if __name__ == "__main__":
    main()
