"""CPU time of the first residual evaluation of a diagnosis's case with a road grade selected and another effect added.

    python benchmarks/bench_added_effect_kernel.py curb_strike friction_zone steering_change

Run in a fresh process on a cache `workbench precompile` has filled (NUMBA_CACHE_DIR a new folder, then
precompile, then this): the time is compiling where the effect list needs a kernel of its own, about
nothing where it runs in the shared kernel of the registered effects (simulation.kernel_plan; the
diagnosis adds an effect at its registry place, refit.in_registry_order). Prints each list and the
CPU seconds. A timing, not a test.
"""
import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from workbench import registry
from workbench.cases.case import EffectDecl, load_case
from workbench.fit.objective import CaseProblem
from workbench.loop.refit import with_effect


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("effects", nargs="+", metavar="EFFECT", help="effects to add beside the road grade, one at a time")
    args = ap.parse_args()
    unknown = [n for n in args.effects if n not in registry.names("effects")]
    if unknown:   # (an unknown name was an InputError traceback; --help one too)
        ap.error(f"unknown effect(s) {', '.join(unknown)}; registered: {', '.join(registry.names('effects'))}")
    spin = load_case(Path(__file__).resolve().parents[1] / "experiments/cases/diagnosis/intersection-spin.toml")
    grade = registry.load("effects", "road_grade")
    case = dataclasses.replace(spin, effects=(EffectDecl(name="road_grade", id="road_grade",
                                                         params={p.name: float(p.default) for p in grade.params}),))
    for name in args.effects:
        case_e, _ = with_effect(case, registry.load("effects", name))
        c0 = time.process_time()
        p = CaseProblem(case_e, "gim")
        p.residuals(np.vstack([p.model.x0] * 3))
        print(name, [e.name for e in case_e.effects], f"{time.process_time() - c0:.1f} s CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
