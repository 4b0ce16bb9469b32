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

from workbench.cases.case import load_case
from workbench.studies.experiment import synthesize

HERE = Path(__file__).resolve().parent
#: the cases whose rest positions (and trajectory file) were simulated from [truth] with Gim
CASES = ["front-to-rear.toml", "front-to-rear-rest.toml", "front-to-rear-dv-prior.toml", "front-to-rear-tracked.toml",
         "front-to-rear-tracked-nuisance.toml", "impact-study/front-to-rear.toml"]
#: (coverage-front-to-rear.toml shares the tracked case's trajectory file for its times; the coverage study
#: replaces its observations)
REST_BLOCK = re.compile(r"(\[\[observations\.rest\]\]\s*\nvehicle = \"(?P<v>[^\"]+)\"[^\n]*\n)"
                        r"x = (?P<x>\S+)\ny = (?P<y>\S+)\nyaw_deg = (?P<yaw>\S+)")


def remake_rest(path: Path, syn, check: bool) -> list[str]:
    """The rest positions written in ``path`` set to those of ``syn`` (the case synthesized from its truth)."""
    case = load_case(path)
    text = path.read_text()
    said = []
    rest = {r.vehicle: r for r in syn.observations.rest}

    def new(m):
        r = rest[m["v"]]
        vals = (f"{r.x:.3f}", f"{r.y:.3f}", f"{math.degrees(r.yaw):.2f}")
        old = (m["x"], m["y"], m["yaw"])
        if tuple(float(a) for a in old) != tuple(float(b) for b in vals):
            said.append(f"{path.relative_to(HERE)} {m['v']}: rest {', '.join(old)} -> {', '.join(vals)}")
        return f"{m.group(1)}x = {vals[0]}\ny = {vals[1]}\nyaw_deg = {vals[2]}"

    text2, n = REST_BLOCK.subn(new, text)
    if n != len(case.observations.rest):
        raise SystemExit(f"{path}: {n} rest blocks matched, the case has {len(case.observations.rest)}")
    for dv_old, dv_new in zip(case.observations.delta_v, syn.observations.delta_v):
        if abs(dv_old.delta_v - dv_new.delta_v) * 3.6 > 0.0051:   # (written to 0.01 km/h; the impact's: not remade here, said)
            said.append(f"{path.relative_to(HERE)} {dv_old.vehicle}: delta-V {dv_old.delta_v * 3.6:.3f} -> "
                        f"{dv_new.delta_v * 3.6:.3f} km/h: remake it by hand")
    if not check and text2 != text:
        path.write_text(text2)
    return said


def remake_trajectory(path: Path, syn, check: bool) -> list[str]:
    """The trajectory file's x, y, yaw_deg set to those of ``syn`` (its tracked points: each row's
    point_x, point_y applied by synthesize), rows matched by vehicle and time."""
    tr = syn.observations.trajectory
    file = Path(tr.file)
    file = file if file.is_absolute() else path.parent / file
    rows = list(csv.DictReader(io.StringIO(file.read_text())))
    made = {(v, round(float(t), 9)): (x, y, w) for v, t, x, y, w in zip(tr.vehicle, tr.t, tr.x, tr.y, tr.yaw)}
    changed = 0
    for r in rows:
        x, y, yaw = made[(r["vehicle"], round(float(r["t"]), 9))]
        vals = {"x": f"{x:.3f}", "y": f"{y:.3f}", "yaw_deg": f"{math.degrees(yaw):.2f}"}
        changed += any(float(r[c]) != float(v) for c, v in vals.items())
        r.update(vals)
    said = [f"{file.name}: {changed} of {len(rows)} rows change"] if changed else []
    if changed and not check:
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
        case = load_case(path)
        syn = synthesize(case, "gim")   # noise-free: the truth simulated at the case's dt, its tracked points
        for line in remake_rest(path, syn, args.check):
            print(line)
        tr = case.observations.trajectory
        if tr is not None and Path(tr.file).resolve() not in done_files:   # (a file several cases read: once)
            done_files.add(Path(tr.file).resolve())
            for line in remake_trajectory(path, syn, args.check):
                print(line)


if __name__ == "__main__":
    main()
