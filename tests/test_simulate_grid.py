"""A run takes whole steps and ends at the first step at or past t_max (simulation.n_steps_for):
session 41's case-format probe found simulate's trajectory.csv stopping a step earlier than the run
where dt does not divide t_max, and the step-size check comparing a dt run ending at 1.008 s with a
dt/2 run ending at 1.002 s (a car rolling freely at 20 m/s "moved 0.12 m": NOT converged).

Reference: a car with free-rolling wheels (slip 0, no steering) on a level road keeps its speed
exactly (no force acts on it), so its position at the run's end is v * t_end, t_end = ceil(t_max / dt) dt.
"""

import json
from pathlib import Path

import pandas as pd
import pytest

from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]

def _roll(tmp_path) -> Path:
    """The shipped one-vehicle source case with its wheels rolling free (slips 0, no steering), 72 km/h,
    t_max 1 s and no observations: a car no force acts on."""
    text = (ROOT / "experiments" / "cases" / "one-vehicle" / "single-car-slide-source.toml").read_text()
    text = text[:text.index("[parameters]")]
    for old, new in (("t_max = 10.0", "t_max = 1.0"), ("speed_kmh = 70.0", "speed_kmh = 72.0"),
                     ("slip_front = 0.5", "slip_front = 0.0"), ("slip_rear = 0.5", "slip_rear = 0.0")):
        assert old in text, old
        text = text.replace(old, new)
    case = tmp_path / "roll.toml"
    case.write_text(text)
    return case


def test_a_car_rolling_past_t_max_is_reported_at_the_runs_last_step(tmp_path):
    case = _roll(tmp_path)
    assert main(["simulate", str(case), "--dt", "0.012", "--out", str(tmp_path / "o")]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    last = pd.read_csv(tmp_path / "o" / "trajectory.csv").iloc[-1]
    t_end = 84 * 0.012                      # ceil(1 / 0.012) = 84 steps
    assert last["t"] == pytest.approx(t_end, abs=1e-9)
    assert last["x"] == pytest.approx(20.0 * t_end, abs=1e-9) and summary["rest"]["A"]["x"] == pytest.approx(
        20.0 * t_end, abs=1e-9)
    assert summary["rest"]["A"]["at_rest"] is False
    assert summary["step_size_check"]["converged"] and summary["step_size_check"]["vehicles"]["A"]["rest_shift_m"] < 1e-9
