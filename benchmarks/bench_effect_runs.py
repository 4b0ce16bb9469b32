"""CPU time per run of the kernel shared by the registered effects, one effect on at a time.

Times the scalar run (`Kernels.run`, what a batch with effects goes through) of 128 sliding,
spinning runs of the front-to-rear case's car A (Gim tyres), each effect at its declared defaults,
against the plain kernel's scalar run without effects, best of --repeat, in CPU time; and with every
hook switched off. Used for the inlining of the hooks (README "Hooks inlined"). One core:

    taskset -c 0 python benchmarks/bench_effect_runs.py [EFFECT ...]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from workbench import registry
from workbench.cases.addressing import si_factor
from workbench.cases.case import load_case
from workbench.physics.model import CaseModel
from workbench.physics.simulation import N_STATE, kernel_plan, kernels

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("effects", nargs="*", help="effects to time (default: every registered one)")
    ap.add_argument("--runs", type=int, default=128)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    unknown = [n for n in args.effects if n not in registry.names("effects")]
    if unknown:   # (an InputError traceback before)
        ap.error(f"unknown effect(s) {', '.join(unknown)}; registered: {', '.join(registry.names('effects'))}")
    case = load_case(ROOT / "experiments" / "cases" / "front-to-rear.toml")
    model = CaseModel(case, "gim")
    tire, car = model.tire, case.vehicles[0]
    veh, fz, tp = model.veh[0], model.fz[0], model.tire_p[0]
    pf, pr = tp[0].copy(), tp[1].copy()
    rng = np.random.default_rng(0)
    n = args.runs
    speed, heading = rng.uniform(8.0, 16.0, n), rng.uniform(0.3, 0.7, n)
    state0 = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, 0.3), speed * np.cos(heading),
                              speed * np.sin(heading), rng.uniform(-1.5, 1.5, n)])
    inp = np.array([0.7, math.radians(5.0), 0.3, 0.2])
    times = np.linspace(0.0, 4.0, 41)
    samples, final = np.empty((len(times), N_STATE)), np.empty(N_STATE)
    n_steps = int(round(case.t_max / case.dt))

    def per_run(run, ep, eon, eoff) -> float:
        def batch():
            for i in range(n):
                run(state0[i], veh, inp, fz, pf, pr, ep, eon, eoff, case.dt, n_steps, case.gravity, times,
                    samples, final)
        batch()  # compiled or loaded outside the timing
        best = math.inf
        for _ in range(args.repeat):
            t = time.process_time()
            batch()
            best = min(best, time.process_time() - t)
        return best / n * 1e6

    no_offsets = np.zeros(0, dtype=np.int64)
    print(f"{'run':<20} {'us/run':>8}")
    print(f"{'no effects':<20} {per_run(kernels(tire, ()).run, np.zeros(0), np.zeros(0), no_offsets):>8.1f}")
    shared, _ = kernel_plan([registry.load("effects", m) for m in registry.names("effects")])
    run = kernels(tire, shared).run
    offsets = np.zeros(len(shared), dtype=np.int64)
    for name in args.effects or registry.names("effects"):
        e = registry.load("effects", name)
        values = {p.name: np.full(1, float(p.default) * si_factor(f"{name}.{p.name}")) for p in e.params}
        ep = np.ascontiguousarray(np.atleast_2d(e.pack(values, car, case.gravity))[0])
        eon = np.array([1.0 if s.name == name else 0.0 for s in shared])
        print(f"{name:<20} {per_run(run, ep, eon, offsets):>8.1f}")
    print(f"{'every hook off':<20} {per_run(run, np.zeros(8), np.zeros(len(shared)), offsets):>8.1f}")


if __name__ == "__main__":
    main()
