"""Observations no car can make, and observations to look at twice (workbench/cases/observation_checks.py).

Each probe below came from session 27's probe round and passed with exit 0 and a confident fit
before: the case is the example's tracked variant (experiments/cases/front-to-rear-tracked.toml,
its CSV copied beside it and edited), or its delta-V variant. The references are the checks' own
closed forms: distances in the plane, the momentum balance m_A dv_A = m_B dv_B of an impact.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from workbench.cli import main

CASES = Path(__file__).resolve().parents[1] / "experiments" / "cases"
TRACKED = CASES / "front-to-rear-tracked.toml"
CSV = CASES / "front-to-rear-tracked.trajectory.csv"


def _tracked(tmp_path, edit_row=None) -> Path:
    """The tracked example in tmp_path with its CSV's rows edited by ``edit_row(row) -> row``."""
    rows = list(csv.DictReader(CSV.open()))
    if edit_row:
        rows = [edit_row(dict(r)) for r in rows]
    fields = list(rows[0].keys())
    with (tmp_path / CSV.name).open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    case = tmp_path / TRACKED.name
    case.write_text(TRACKED.read_text())
    return case


def _simulated_warnings(tmp_path, source: Path, *replacements, name="case.toml") -> list[str]:
    """`workbench simulate` on ``source`` with each (old, new) text replaced (exit 0): its warnings."""
    text = source.read_text()
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new, 1)
    case = tmp_path / name
    case.write_text(text)
    out = tmp_path / f"out-{name}"
    assert main(["simulate", str(case), "--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())["warnings"]


def _exit_2(tmp_path, capsys, case, *needles):
    out = tmp_path / "out"
    assert main(["simulate", str(case), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and not out.exists()
    for n in needles:
        assert n in err, err
    return err


def test_a_first_sample_no_car_can_reach_exits_2(tmp_path, capsys):
    """Every row of A shifted 300 m along x: its first sample, at 0.1 s, is 300 m from A's impact
    position (0, 0), where 500 km/h (the physical limit of a speed) covers 13.9 m, plus 6 sqrt(2)
    sigma = 0.25 m. Between rows the jump test saw nothing (all rows moved together)."""
    def shift(r):
        if r["vehicle"] == "A":
            r["x"] = f"{float(r['x']) + 300.0:.3f}"
        return r
    _exit_2(tmp_path, capsys, _tracked(tmp_path, shift), "observations.trajectory.file: "
            "front-to-rear-tracked.trajectory.csv: vehicle A's first sample, at 0.1 s, lies 300.9 m from where it "
            "starts (0, 0)")


def test_a_tracked_point_off_the_car_exits_2(tmp_path, capsys):
    """point_x = 100 m on every row: the point lies 100 - 2.00 = 98 m ahead of A's front bumper
    (front = l_f 1.10 + overhang 0.90) and 100 - 1.85 = 98.15 m ahead of B's: no part of the car is there."""
    def point(r):
        r["point_x"] = "100.0"
        r["point_y"] = "0.0"
        return r
    _exit_2(tmp_path, capsys, _tracked(tmp_path, point),
            "a tracked point of vehicle A (point_x, point_y) lies 98 m outside its body")


def test_a_tracked_yaw_of_eight_turns_exits_2(tmp_path, capsys):
    """Every yaw + 2880 deg (8 turns): the fit wrapped it and fitted perfectly; a rest yaw beyond
    +-720 deg is exit 2 as a typo, and a tracked one beyond five turns (an unwrapped spin counts on)
    is now too."""
    def turn(r):
        r["yaw_deg"] = f"{float(r['yaw_deg']) + 2880.0:.2f}"
        return r
    _exit_2(tmp_path, capsys, _tracked(tmp_path, turn), "yaw 2881.92 deg of vehicle A at 0.1 s is beyond +-1800 deg")


def test_both_cars_tracked_at_one_place_warns(tmp_path):
    """B's rows replaced by a copy of A's: at every common time the two CGs coincide (distance 0 <
    0.5 m): exit 0 (the fit runs) with a warning naming both cars."""
    rows = list(csv.DictReader(CSV.open()))
    a_rows = [r for r in rows if r["vehicle"] == "A"]
    copy = [dict(r, vehicle="B") for r in a_rows]
    with (tmp_path / CSV.name).open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(a_rows + copy)
    warns = _simulated_warnings(tmp_path, TRACKED, name=TRACKED.name)   # beside the CSV just written
    assert any(f"vehicles A and B are tracked within 0.5 m of each other at {len(a_rows)} of their "
               f"{len(a_rows)} common times" in m for m in warns), warns


def test_two_cars_resting_on_top_of_each_other_warn(tmp_path):
    """B's rest position written as A's (5.938, 0.338, 7.50 deg): the outlines overlap by A's and B's
    widths' worth (the smaller projection, 1.70 m across for identical headings): a warning; the
    example's own rest positions, 6.5 m apart, none."""
    warns = _simulated_warnings(tmp_path, CASES / "front-to-rear.toml",
                                ("x = 12.409\ny = 0.486\nyaw_deg = -2.75", "x = 5.938\ny = 0.338\nyaw_deg = 7.50"))
    assert any("the two cars' outlines at rest overlap by 1.70 m" in m for m in warns), warns
    own = _simulated_warnings(tmp_path, CASES / "front-to-rear.toml", name="own.toml")
    assert not any("observations" in m for m in own), own


def test_delta_vs_that_break_the_momentum_balance_warn(tmp_path):
    """A's delta-V typed 100 instead of 17.54 km/h: m dv of A is 1250 x 100 / (1200 x 18.27) = 5.70 x
    B's, where an impact's equal and opposite impulses make them equal (the example: 1.00)."""
    warns = _simulated_warnings(tmp_path, CASES / "front-to-rear-dv-prior.toml", ("kmh = 17.54", "kmh = 100.0"))
    assert any("m dv of A (1250 kg x 100 km/h) is 5.70 x that of B" in m for m in warns), warns


def test_a_delta_v_of_0_against_the_other_car_s_warns(tmp_path):
    """Session 33's probe: A's delta-V 0 against B's 18.27 km/h gave no word (the ratio check needs both
    above 0). Equal and opposite impulses give A 1200 / 1250 x 18.27 = 17.5 km/h (the case's own
    17.54), far beyond 3 sigma (1 km/h) of the 0; a 0 within 3 sigma of what B implies does not warn."""
    warns = _simulated_warnings(tmp_path, CASES / "front-to-rear-dv-prior.toml", ("kmh = 17.54", "kmh = 0.0"))
    assert any("A's delta-V is 0 while B's is 18.3 km/h" in m and "17.5 km/h" in m for m in warns), warns
    small = _simulated_warnings(tmp_path, CASES / "front-to-rear-dv-prior.toml", ("kmh = 17.54", "kmh = 0.0"),
                                ("kmh = 18.27", "kmh = 2.5"), name="small.toml")
    assert not any("delta-V is 0" in m for m in small), small


@pytest.mark.parametrize("mass, inertia", [("1.0", "1.0"), ("100000.0", "1900.0")])
def test_an_implausible_mass_is_warned_of_once(mass, inertia, tmp_path):
    """A mass of 1 kg (its yaw inertia 1 kg m^2, under the body's limit m (l^2 + w^2)) or 100 t: one
    mass warning (it came twice, once as a parameter's value, once as vehicle data, and the count
    said 2)."""
    warns = _simulated_warnings(tmp_path, CASES / "front-to-rear.toml", ("mass = 1250.0", f"mass = {mass}"),
                                ("yaw_inertia = 1900.0", f"yaw_inertia = {inertia}"))
    assert sum("A.mass" in m for m in warns) == 1, warns
