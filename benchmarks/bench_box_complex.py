"""CPU time per evaluation inside Box's complex (its three variants), and its results for an identity check.

    taskset -c 0 python benchmarks/bench_box_complex.py [--seeds 6] [--out RESULTS.json] [--against OLD.json]

Box's complex evaluates one point per reflection, so the Python around each evaluation (the
method's bookkeeping, the Budget, the objective's wrapper) costs as much as the kernel on a
rest-position case. On the Sapporo side impact (rest positions) and the front-to-rear tracked
case, with their own observations and Gim tyres, each variant minimises with 3000 evaluations
from seeds 0 .. SEEDS-1 (after one unmeasured run that loads the compiled kernel); prints the
process's CPU time per evaluation. ``--out`` writes every run's x, fun, nfev, nit and message;
``--against`` compares them with such a file from other code (the change of 2026-12-24 was to
give every number unchanged) and says how many runs differ. A timing, not a test.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from workbench import registry
from workbench.cases.case import load_case
from workbench.fit.objective import CaseProblem

ROOT = Path(__file__).resolve().parents[1]
CASES = ("experiments/cases/sapporo-side-impact.toml", "experiments/cases/front-to-rear-tracked.toml")
VARIANTS = ("box_complex", "box_complex_guin", "complex_rf")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--out", help="write every run's result to this JSON file")
    ap.add_argument("--against", help="compare every run's result with this JSON file (from --out)")
    args = ap.parse_args()
    results = {}
    for path in CASES:
        problem = CaseProblem(load_case(ROOT / path), "gim").bounded_problem()
        for name in VARIANTS:
            est = registry.load("estimators", name)
            est.minimize(problem, max_evals=200, seed=99)   # loads the kernel; not measured
            cpu, nfev = time.process_time(), 0
            for seed in range(args.seeds):
                r = est.minimize(problem, max_evals=3000, seed=seed)
                nfev += r.nfev
                results[f"{path}|{name}|{seed}"] = [r.x.tolist(), r.fun, r.nfev, r.nit, r.message]
            print(f"{Path(path).stem:<24} {name:<18} {(time.process_time() - cpu) / nfev * 1e6:6.1f} CPU us per "
                  f"evaluation ({nfev} evaluations)", flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(results), encoding="utf-8")
    if args.against:
        old = json.loads(Path(args.against).read_text(encoding="utf-8"))
        common = sorted(set(old) & set(results))
        differ = [k for k in common if old[k] != results[k]]
        print(f"against {args.against}: {len(differ)} of {len(common)} runs differ" + "".join(f"\n  {k}" for k in differ))


if __name__ == "__main__":
    main()
