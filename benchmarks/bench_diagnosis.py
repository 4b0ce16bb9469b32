"""CPU time of whole diagnoses (`diagnose_case`), and the result they reach, one process, one core.

Scenarios from tests/test_diagnosis.py and tests/test_diagnosis_mismatch.py, on the spinning-cars
case experiments/cases/diagnosis/intersection-spin.toml (tracked at 10 Hz, 3 cm and 0.5 deg of
noise): a friction zone that car A drives into, tried against the curb strike (the costliest
diagnosis of the tests: no candidate reaches the noise in the first round, so the global refits
run); a steering change on car B in data whose masses and yaw inertias are 5 % off; a curb
strike on car A alone. Data from our own simulator (the second at masses the fit does not
share). Prints, per scenario, the CPU seconds, the effects kept and the final chi2, so that a
speed change can be checked to leave the result alone:

    taskset -c 0 python benchmarks/bench_diagnosis.py [--only NAME ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from workbench.cases.case import load_case
from workbench.loop.diagnosis import diagnose_case
from workbench.loop.mismatch_study import data_case
from workbench.loop.synth import EffectSpec, make_synthetic, zone_across_a

ROOT = Path(__file__).resolve().parents[1]
SPIN = ROOT / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml"
NOISE = (0.03, 0.5)

# name -> (effects in the data (None: synth.zone_across_a), candidates tried, seed, data mass scales or None)
SCENARIOS = {
    # tests/test_diagnosis.py's friction_zone scenario: its line from synth.zone_across_a (None here)
    "zone_across_a": (None, ["friction_zone", "curb_strike"], 31, None),
    "steer_b_masses_off": ([EffectSpec("steering_change", {"time_s": 1.0, "steer_deg": 15.0}, vehicle="B")],
                           ["steering_change", "road_grade", "curb_strike"], 7000, {"A": 1.05, "B": 0.95}),
    "curb_on_a": ([EffectSpec("curb_strike", {"time_s": 1.0, "delta_v_kmh": 6.0, "direction_deg": 200.0},
                              vehicle="A")], ["curb_strike"], 32, None),
}


def run(name: str) -> tuple[float, dict]:
    effects, candidates, seed, scale = SCENARIOS[name]
    case = load_case(SPIN)
    if effects is None:
        effects = [EffectSpec("friction_zone", zone_across_a(case)[0])]
    world = data_case(case, {"mass_scale": scale})[0] if scale else case
    syn = make_synthetic(world, effects, *NOISE, 10.0, seed=seed)
    data = dataclasses.replace(case, observations=syn.case.observations)  # the fit has the written masses
    t = time.process_time()
    d = diagnose_case(data, candidates=candidates).to_json()
    return time.process_time() - t, d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", choices=sorted(SCENARIOS), help="scenarios to run (default: all)")
    args = ap.parse_args()
    run("curb_on_a")  # kernels loaded or compiled outside the timing
    print(f"{'scenario':<22}{'CPU s':>8}  {'verdict':<12}{'kept':<34}{'chi2 after':>12}")
    for name in args.only or SCENARIOS:
        cpu, d = run(name)
        kept = ", ".join(f"{s['effect']} ({s.get('vehicle') or 'both'})" for s in d["selected"]) or "-"
        print(f"{name:<22}{cpu:>8.1f}  {d['residual_verdict']:<12}{kept:<34}{d['after']['chi2']:>12.3f}", flush=True)


if __name__ == "__main__":
    main()
