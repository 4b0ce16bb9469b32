"""Cost of each impact model per two-car impact, and per two-car simulation, at batch 1024 (one core).

    python benchmarks/bench_impact.py [--batch 1024] [--repeat 5]

Case: experiments/cases/front-to-rear.toml with a crush table added to each
vehicle (crash3 needs them). Candidates: the case's [parameters] uniform in
their bounds (seeded), the impact model's own declared parameters in place of
e_n, e_t (impact_models.use: uniform in their declared bounds).
Three figures per model, wall-clock seconds (time.perf_counter; run it pinned, `taskset -c 0`, on a
quiet machine), compilation excluded (warm-up call): the impact best of --repeat, the simulation and
the residuals best of --repeat // 2 (at least 1), the costlier calls:

- ``impact``: CaseModel.impact alone (value matrix -> post-impact states), per candidate;
- ``simulation``: CaseModel.simulate (impact + both vehicles' post-impact runs to rest), per candidate;
- ``residuals``: CaseProblem.residuals, the compiled evaluation the estimators call (impact, runs,
  rest residuals in one numba call), per candidate.

For smac the impact figure is its cost per contact (one time-stepped contact per candidate).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

import impact_models
from workbench import registry
from workbench.cases.case import load_case
from workbench.fit.objective import CaseProblem
from workbench.physics.model import CaseModel

ROOT = Path(__file__).resolve().parents[1]
CRUSH = ("[vehicles.crush]\nwidth = 1.5\ndepths = [0.20, 0.25, 0.25, 0.20]\nstiffness_a = 50000.0\n"
         "stiffness_b = 500000.0\n\n")


def best(fn, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    text = (ROOT / "experiments/cases/front-to-rear.toml").read_text()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "front-to-rear-crush.toml"
        path.write_text(text.replace("[vehicles.post_impact]", CRUSH + "[vehicles.post_impact]"))
        case = load_case(path)
    rng = np.random.default_rng(0)
    rows = {}
    for name in registry.names("impact_models"):
        variant = impact_models.use(case, name)
        model = CaseModel(variant, "gim")
        problem = CaseProblem(variant, "gim", "paper")
        lo, hi = model.bounds().T
        X = lo + (hi - lo) * rng.random((args.batch, len(lo)))
        v = model.value_matrix(X)
        t_imp = best(lambda: model.impact(v), args.repeat) / args.batch
        t_sim = best(lambda: model.simulate(X), max(1, args.repeat // 2)) / args.batch
        t_res = best(lambda: problem.residuals(X), max(1, args.repeat // 2)) / args.batch
        rows[name] = (t_imp, t_sim, t_res)
    ref = rows["ishikawa"]
    print(f"batch {args.batch}, one core, wall clock; impact best of {args.repeat}, simulation and residuals "
          f"best of {max(1, args.repeat // 2)}")
    print(f"{'model':<10} {'impact us':>10} {'x ishikawa':>10} {'simulation us':>14} {'x ishikawa':>10} "
          f"{'residuals us':>13} {'x ishikawa':>10}")
    for name, (ti, ts, tr) in rows.items():
        print(f"{name:<10} {ti * 1e6:10.2f} {ti / ref[0]:10.2f} {ts * 1e6:14.1f} {ts / ref[1]:10.2f} "
              f"{tr * 1e6:13.1f} {tr / ref[2]:10.2f}")


if __name__ == "__main__":
    main()
