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
    assert "Warnings (the final fit's parameters at a bound" in (out / "report.md").read_text()


def test_the_report_says_which_noise_test_passes_and_what_a_far_fit_or_a_perfect_one_means(tmp_path, capsys):
    """Session 32's probe, four ways the report said more than its numbers.
    (1) A 0.3 % grade in 1 cm data (own simulator, the fit's settings): chi2 381.4 for 316 dof above
    the plain test's limit 377.4, while the correlation-corrected test passes; the verdict is `none`
    (the diagnosis decides by the corrected test, docs/diagnosis.md) but the report set the plain
    numbers beside "consistent with the noise". Each test is now said as what it is, and their
    disagreement is named, in the report and on the terminal.
    (2) No degrees of freedom and a fit 5-6 m from its rest positions (chi2 7e4): "every parameter
    vector that fits them fits exactly". Now: the fit does not reach them.
    (3) Noise-free data (chi2/dof 6.5e-5): a warning that the data scatter far less than their sigmas.
    (4) The before/after fits name their own tyre model (`tire_model`)."""
    spin = ROOT / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml"
    case = tmp_path / "g03.toml"
    assert main(["synth", str(spin), "--effect", "road_grade:grade_percent=0.3,direction_deg=120", "--noise",
                 "0.01,0.2", "--rate", "20", "--seed", "11", "--out", str(case)]) == 0
    out = tmp_path / "d1"
    assert main(["diagnose", str(case), "--out", str(out)]) == 0
    d = json.loads((out / "diagnosis.json").read_text())
    b = d["before"]
    if d["residual_verdict"] == "none" and b["chi2"] > b["chi2_critical"]:   # the disagreement (seed 11: it is)
        text = (out / "report.md").read_text()
        assert "by this plain test (every residual independent) the residual is above the noise" in text
        assert "The two tests disagree" in text and "(the test the diagnosis decides by)" in text
        assert "correlation-corrected test; the plain chi2 test fails" in capsys.readouterr().out
    else:
        raise AssertionError(f"the case no longer shows the disagreement: {d['residual_verdict']}, chi2 "
                             f"{b['chi2']:.1f}, plain limit {b['chi2_critical']:.1f}")
    assert b["tire_model"] == d["after"]["tire_model"] == "gim"
    out = tmp_path / "d2"
    assert main(["diagnose", str(SCENARIO), "--quiet", "--out", str(out)]) == 0   # placeholder rests, no dof
    text = (out / "report.md").read_text()
    assert "yet the fit does not reach them" in text and "fits exactly" not in text, text
    out = tmp_path / "d3"
    assert main(["diagnose", str(ROOT / "experiments" / "cases" / "front-to-rear-tracked.toml"), "--quiet",
                 "--out", str(out)]) == 0
    d = json.loads((out / "diagnosis.json").read_text())
    assert any("the data scatter far less than their stated sigmas" in w for w in d["warnings"]), d["warnings"]


def test_what_the_data_could_hide_leaves_out_effects_that_would_show(tmp_path):
    """Session 32's probe: on clean spin data (own simulator, the fit's settings) "what these data could
    hide" named the friction zone, grade, curb strike and locked wheel for an absorbed share above
    95 %, although what the base parameters cannot mimic of them was chi2 384-25,914 against a noise
    limit 44 above the degrees of freedom. An effect is now listed only where that part is below the
    room the plain test leaves (its limit minus the dof)."""
    import re

    spin = ROOT / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml"
    case = tmp_path / "clean.toml"
    assert main(["synth", str(spin), "--noise", "0.03,0.5", "--rate", "10", "--seed", "2", "--out", str(case)]) == 0
    out = tmp_path / "d"
    assert main(["diagnose", str(case), "--quiet", "--out", str(out)]) == 0
    d = json.loads((out / "diagnosis.json").read_text())
    room = d["before"]["chi2_critical"] - d["before"]["dof"]
    line = next((l for l in (out / "report.md").read_text().splitlines() if l.startswith("What these data could hide")), "")
    listed = re.findall(r"`(\w+)` \([\d.]+ %, leaving chi2 ([-\d.e+]+)\)", line)
    assert listed, line   # (the case has such effects: a steering change, drag, rolling resistance)
    for name, left in listed:
        assert float(left) < room, (name, left, room)
    assert "friction_zone" not in line and "road_grade" not in line, line
    # session 35's probe: the same room was quoted beside a base chi2 of 395 for a limit of 201, where the
    # noise test leaves none; the same diagnosis's report, its base fit marked as beyond the noise, lists nothing
    from workbench.cases.case import load_case
    from workbench.loop.diagnosis import diagnose_case
    from workbench.loop.diagnosis_report import report_markdown

    diag = diagnose_case(load_case(case))
    data = diag.to_json()
    assert "What these data could hide" in report_markdown(diag, data)
    data["before"] = {**data["before"], "consistent_with_noise": False}
    assert "What these data could hide" not in report_markdown(diag, data)
