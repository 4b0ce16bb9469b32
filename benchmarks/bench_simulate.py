"""Simulations per second of the post-impact kernel, per tyre model and batch size.

    python benchmarks/bench_simulate.py [--case experiments/cases/front-to-rear.toml] [--repeat 5]

One "simulation" is one candidate parameter vector: the impact model and both
vehicles' post-impact runs to rest. Two workloads (seeded):

- ``bounds``: candidates uniform inside the case's [parameters] bounds, as a
  global estimator's first generations propose them (this includes friction
  near 0 and free-rolling wheels: long slides, some still moving at t_max);
- ``near``: candidates within +-5 % of each range around the case's [truth]
  (or its written values), as an estimator proposes them once it converges. The
process is pinned to one core where the OS allows, so the figures are per core;
times are the process's CPU time (equal to wall time on an idle core, and not
counting the time other programs hold the core on a shared machine).
Compilation happens in a warm-up call and is not timed.

``--tracked 5000``: the cost per candidate of the wls residuals of the tracked
case with its trajectory replaced by that many tracked points (half per
vehicle, evenly over the first 4 s; observations from the [truth] run), at
batch 1 and 256, through the compiled evaluation (``CaseProblem.residuals``)
and the numpy reference path (``CaseProblem.residuals_reference``).
"""

from __future__ import annotations

import argparse
import zlib
import os
import time
from pathlib import Path

import dataclasses

import numpy as np

from workbench import registry
from workbench.fit.objective import CaseProblem
from workbench.cases.case import load_case
from workbench.physics.model import CaseModel

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", default=str(ROOT / "experiments/cases/front-to-rear.toml"))
    ap.add_argument("--repeat", type=int, default=5, help="timed repetitions; the best is reported")
    ap.add_argument("--batches", default="1,64,1024")
    ap.add_argument("--tires", default=None, help="comma-separated tyre models (default: all registered)")
    ap.add_argument("--workloads", default="bounds,near")
    ap.add_argument("--tracked", type=int, default=0, help="also time a tracked case with this many points")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    if args.tracked:   # its own case and settings: the others would be ignored without a word
        given = [o for o in ("case", "batches", "tires", "workloads") if getattr(args, o) != ap.get_default(o)]
        if given:
            ap.error(f"--tracked times front-to-rear-tracked with gim at batches 1 and 256; it takes no "
                     f"{', '.join('--' + o for o in given)}")
        bench_tracked(args.tracked, args.repeat)
        return
    case = load_case(args.case)
    print(f"case {case.name}, {len(case.parameters)} parameters, dt {case.dt} s, one core")
    print(f"{'tyre model':<16}{'workload':>9}{'batch':>7}{'sims/s':>12}{'us/sim':>10}{'mean t_rest s':>15}"
          f"{'moving at t_max':>17}   (mean t_rest over the runs that rest)")
    for tire in args.tires.split(",") if args.tires else registry.names("tire_models"):
        model = CaseModel(case, tire)
        b_lo, b_hi = model.bounds().T
        centre = np.array([case.truth.get(n, x) for n, x in zip(model.param_names, model.x0)])
        workloads = {"bounds": (b_lo, b_hi),
                     "near": (np.maximum(b_lo, centre - 0.05 * (b_hi - b_lo)),
                              np.minimum(b_hi, centre + 0.05 * (b_hi - b_lo)))}
        for workload in args.workloads.split(","):
            lo, hi = workloads[workload]
            for batch in (int(b) for b in args.batches.split(",")):
                # candidates of their own per row (tyre model, workload, batch): one generator shared by
                # the rows gave a row other candidates as --batches changed (session 33's probe)
                rng = np.random.default_rng(zlib.crc32(f"{tire} {workload} {batch}".encode()))
                per_sim, out = time_batch(model, lo, hi, batch, args.repeat, rng)
                print(f"{tire:<16}{workload:>9}{batch:>7}{1 / per_sim:>12.0f}{per_sim * 1e6:>10.1f}"
                      f"{np.nanmean(out.t_rest):>15.2f}{np.mean(~out.at_rest):>16.1%}")


def time_batch(model, lo, hi, batch, repeat, rng):
    """Best time per simulation over ``repeat`` timings; and the outcomes of the candidates timed."""
    model.simulate(lo[None, :])  # compile / warm up
    # Box's complex evaluates one point at a time: batch 1 times 200 single calls
    n = 200 if batch == 1 else batch
    X = lo + (hi - lo) * rng.random((n, len(lo)))
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        if batch == 1:
            for row in X:
                model.simulate(row[None, :])
        else:
            model.simulate(X)
        best = min(best, (time.process_time() - t0) / n)
    return best, model.simulate(X)


def tracked_case(n_points: int):
    """front-to-rear-tracked with ``n_points`` tracked points (observed = the [truth] run's positions)."""
    case = load_case(ROOT / "experiments/cases/front-to-rear-tracked.toml")
    tr = case.observations.trajectory
    ids = case.vehicle_ids
    half = n_points // 2
    t = np.tile(np.linspace(0.0, 4.0, half), 2)
    vehicle = np.repeat(np.array(ids[:2], dtype=object), half)
    ones = np.ones(2 * half)
    model = CaseModel(case, "gim", list(case.truth))
    out = model.simulate(np.array([list(case.truth.values())]), np.unique(t))
    k = np.searchsorted(np.unique(t), t)
    st = out.samples[0, np.repeat([0, 1], half), k]
    traj = dataclasses.replace(tr, vehicle=vehicle, t=t, x=st[:, 0], y=st[:, 1], yaw=st[:, 2],
                               sigma_xy=0.03 * ones, sigma_yaw=np.radians(1.0) * ones, point_x=0 * ones,
                               point_y=0 * ones)
    return dataclasses.replace(case, observations=dataclasses.replace(case.observations, trajectory=traj))


def bench_tracked(n_points: int, repeat: int) -> None:
    problem = CaseProblem(tracked_case(n_points), "gim", "wls")
    b = problem.model.bounds()
    rng = np.random.default_rng(1)
    X = b[:, 0] + (b[:, 1] - b[:, 0]) * rng.random((256, len(b)))
    print(f"tracked case, {2 * (n_points // 2)} tracked points, {problem.n_residuals} residuals, gim, one core")
    print(f"{'path':<12}{'batch':>7}{'us/candidate':>14}")
    for name, f in (("compiled", problem.residuals), ("numpy", problem.residuals_reference)):
        f(X[:2])  # compile / warm up
        for batch in (1, 256):
            best = np.inf
            for _ in range(repeat):
                t0 = time.process_time()
                if batch == 1:
                    for row in X[:64]:
                        f(row[None, :])
                    n = 64
                else:
                    f(X)
                    n = len(X)
                best = min(best, (time.process_time() - t0) / n)
            print(f"{name:<12}{batch:>7}{best * 1e6:>14.1f}")


if __name__ == "__main__":
    main()
