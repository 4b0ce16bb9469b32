"""CPU time of one mismatch-study diagnosis, where it goes, and what it finds (one process, one core).

The task is one row of the mismatch study (experiments/undeclared-effects-mismatch.toml, its
first seed): data made by the study's generator with the mismatch's settings (which the fit
does not share), diagnosed as the study does (`mismatch_study.run_one`'s diagnosis, every
registered effect a candidate). Prints the diagnosis log with elapsed seconds, then the CPU
seconds, the verdict and the effects kept, and with ``--profile`` the functions with the most
cumulative time (cProfile; the profiler adds about 10 %):

    taskset -c 0 python benchmarks/bench_mismatch_task.py intersection-spin \\
        "mass and yaw inertia A x1.05, B x0.95" steering_change [--profile 25]

EFFECT is a library or foreign effect's name, or ``clean``.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from pathlib import Path

from workbench.loop import mismatch_study as ms
from workbench.loop.diagnosis import diagnose_case

STUDY = Path(__file__).resolve().parents[1] / "experiments" / "undeclared-effects-mismatch.toml"


def the_task(scenario: str, mismatch: str, effect: str) -> dict:
    cfg = ms.load_config(str(STUDY), False, 1)
    found = [t for t in ms.tasks(cfg) if Path(t["scenario"]).stem == scenario and t["mismatch"]["label"] == mismatch
             and t["job"].get("name", "clean") == effect]
    if len(found) != 1:
        labels = sorted({t["mismatch"]["label"] for t in ms.tasks(cfg)})
        raise SystemExit(f"no such task: {scenario!r} / {mismatch!r} / {effect!r} (mismatches: {labels})")
    return found[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", help="the scenario's file stem, e.g. intersection-spin")
    ap.add_argument("mismatch", help="the [[mismatch]] label")
    ap.add_argument("effect", help="a library or foreign effect, or clean")
    ap.add_argument("--profile", type=int, default=0, metavar="N", help="print the N functions with the most cumulative time")
    args = ap.parse_args()
    task = the_task(args.scenario, args.mismatch, args.effect)
    case = ms.study_data(task)
    t0 = time.perf_counter()

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", flush=True)

    prof = cProfile.Profile() if args.profile else None
    cpu = time.process_time()
    if prof:
        prof.enable()
    d = diagnose_case(case, task["tire"], task["estimator"], task["seed"], task["max_evals"], log=log)
    if prof:
        prof.disable()
    cpu = time.process_time() - cpu
    data = d.to_json()
    kept = ", ".join(f"{s['effect']} ({s.get('vehicle') or 'both'})" for s in data["selected"]) or "-"
    print(f"CPU {cpu:.1f} s, verdict {data['residual_verdict']}, kept {kept}, chi2 after {data['after']['chi2']:.1f}")
    if prof:
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("cumulative").print_stats(args.profile)
        print(out.getvalue())


if __name__ == "__main__":
    main()
