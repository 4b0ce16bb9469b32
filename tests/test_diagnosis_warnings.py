"""The diagnosis says when its final fit is held by a bound (diagnosis.json "warnings", report.md,
the terminal), as `estimate` does of its answer.

Session 27's probe: data made by `synth` from rear-end-straight with a 6 % grade along the street
(a grade a friction change mimics on a straight path: docs/diagnosis.md) gave verdict `none`, its base
fit within the noise with B's friction at its bound 1.0 (truth 0.75), and diagnosis.json, report.md
and the terminal said nothing of it.
"""

from __future__ import annotations

import json
from pathlib import Path

from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "experiments" / "cases" / "diagnosis" / "rear-end-straight.toml"


def test_a_fit_held_by_a_bound_is_said(tmp_path, capsys):
    case = tmp_path / "grade.toml"
    assert main(["synth", str(SCENARIO), "--effect", "road_grade:grade_percent=6,direction_deg=0", "--noise",
                 "0.03,0.5", "--rate", "10", "--seed", "1", "--out", str(case)]) == 0
    out = tmp_path / "diag"
    assert main(["diagnose", str(case), "--quiet", "--out", str(out)]) == 0
    d = json.loads((out / "diagnosis.json").read_text())
    held = [w for w in d["warnings"] if "friction" in w and "end of its range" in w]
    assert held, (d["residual_verdict"], d["warnings"])
    err = capsys.readouterr().err
    assert any(f"workbench diagnose: warning: {w}" in err for w in held), err
    assert "Warnings (the final fit):" in (out / "report.md").read_text()
