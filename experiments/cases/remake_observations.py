"""Remake the stored observations of the artificial cases from their [truth] after a change of the physics.

The artificial cases' rest positions and tracked points are not measurements: their headers say they
were simulated from [truth] with the Gim tyre model at the case's dt, rounded to the millimetre and
0.01 deg. tests/test_model.py checks that simulating the truth gives them back within that rounding,
so a change that moves results (session 38: the slip angle's regularisation) fails there until they
are remade with this script:

    python experiments/cases/remake_observations.py [--check]

Rest positions are rewritten in place (the numbers only: comments and layout stay); a trajectory
file's x, y, yaw_deg at its own times and vehicles (other columns as they are). `--check` writes
nothing and lists what would change. The cases `workbench synth` made (their headers give the
command) are remade with that command instead.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import re
from pathlib import Path

import numpy as np

from workbench.cases.case import load_case
from workbench.physics.model import CaseModel

HERE = Path(__file__).resolve().parent
#: the cases whose rest positions (and trajectory file) were simulated from [truth] with Gim
CASES = ["front-to-rear.toml", "front-to-rear-rest.toml", "front-to-rear-dv-prior.toml", "front-to-rear-tracked.toml",
         "front-to-rear-tracked-nuisance.toml", "impact-study/front-to-rear.toml"]
#: (coverage-front-to-rear.toml shares the tracked case's trajectory file for its times; the coverage study
#: replaces its observations)
REST_BLOCK = re.compile(r"(\[\[observations\.rest\]\]\s*\nvehicle = \"(?P<v>[^\"]+)\"[^\n]*\n)"
                        r"x = (?P<x>\S+)\ny = (?P<y>\S+)\nyaw_deg = (?P<yaw>\S+)")


def truth_run(case, sample_times=None):
    """The case simulated at its [truth] (a parameter without a truth value at its written value)."""
    model = CaseModel(case, "gim", [n for n in case.parameters if n in case.truth])
    x = np.array([[case.truth[n] for n in model.param_names]])
    return model.simulate(x, sample_times=sample_times) if sample_times is not None else model.simulate(x)


def remake_rest(path: Path, check: bool) -> list[str]:
    case = load_case(path)
    out = truth_run(case)
    text = path.read_text()
    said = []

    def new(m):
        i = case.vehicle_ids.index(m["v"])
        x, y, yaw = out.rest[0, i]
        vals = (f"{x:.3f}", f"{y:.3f}", f"{math.degrees(yaw):.2f}")
        old = (m["x"], m["y"], m["yaw"])
        if tuple(float(a) for a in old) != tuple(float(b) for b in vals):
            said.append(f"{path.relative_to(HERE)} {m['v']}: rest {', '.join(old)} -> {', '.join(vals)}")
        return f"{m.group(1)}x = {vals[0]}\ny = {vals[1]}\nyaw_deg = {vals[2]}"

    text2, n = REST_BLOCK.subn(new, text)
    if n != len(case.observations.rest):
        raise SystemExit(f"{path}: {n} rest blocks matched, the case has {len(case.observations.rest)}")
    if not check and text2 != text:
        path.write_text(text2)
    return said


def remake_trajectory(path: Path, check: bool) -> list[str]:
    case = load_case(path)
    file = Path(case.observations.trajectory.file)
    file = file if file.is_absolute() else path.parent / file
    rows = list(csv.DictReader(io.StringIO(file.read_text())))
    times = np.array(sorted({float(r["t"]) for r in rows}))
    out = truth_run(case, times)
    said, changed = [], 0
    for r in rows:
        i, k = case.vehicle_ids.index(r["vehicle"]), int(np.searchsorted(times, float(r["t"])))
        x, y, yaw = out.samples[0, i, k, :3]
        vals = {"x": f"{x:.3f}", "y": f"{y:.3f}", "yaw_deg": f"{math.degrees(yaw):.2f}"}
        if any(float(r[c]) != float(v) for c, v in vals.items()):
            changed += 1
        r.update(vals)
    t_rest = out.t_rest[0]
    late = [f"{v} at {t:g} s" for v, t in ((r["vehicle"], float(r["t"])) for r in rows)
            if np.isfinite(t_rest[case.vehicle_ids.index(v)]) and t > t_rest[case.vehicle_ids.index(v)] + 0.1]
    if late:
        said.append(f"{file.name}: rows after the car's rest (+0.1 s): {', '.join(late[:4])}")
    if changed:
        said.append(f"{file.name}: {changed} of {len(rows)} rows change")
        if not check:
            buf = io.StringIO()
            w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
            w.writeheader()
            w.writerows(rows)
            file.write_text(buf.getvalue())
    return said


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="write nothing; list what would change")
    args = ap.parse_args()
    done_files = set()
    for name in CASES:
        path = HERE / name
        for line in remake_rest(path, args.check):
            print(line)
        tr = load_case(path).observations.trajectory
        if tr is not None and Path(tr.file).resolve() not in done_files:   # (a file several cases read: once)
            done_files.add(Path(tr.file).resolve())
            for line in remake_trajectory(path, args.check):
                print(line)


if __name__ == "__main__":
    main()
