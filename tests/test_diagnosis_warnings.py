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

import numpy as np
import pytest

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
    assert "the final fit's parameters at a bound" in (out / "report.md").read_text()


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


@pytest.fixture(scope="module")
def clean_spin(tmp_path_factory):
    """A diagnosis of clean spin data (synth, 3 cm / 0.5 deg at 10 Hz, seed 2; own simulator, the fit's
    settings): its Diagnosis and diagnosis.json's data."""
    from workbench.cases.case import load_case
    from workbench.loop.diagnosis import diagnose_case

    spin = ROOT / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml"
    case = tmp_path_factory.mktemp("spin") / "clean.toml"
    assert main(["synth", str(spin), "--noise", "0.03,0.5", "--rate", "10", "--seed", "2", "--out", str(case)]) == 0
    diag = diagnose_case(load_case(case))
    return diag, diag.to_json()


def test_the_diagnosis_says_what_simulate_says_of_the_case_and_names_its_alternatives(clean_spin):
    """Session 40's probe: with sigmas of 5 m `diagnose` said `none` ("fits the observations to their stated
    noise") where `estimate` warned "centimetres typed as metres?", and a case's [[alternatives]] were fitted
    as its own configuration alone without a word. The diagnosis's warnings now hold the case's plausibility
    warnings at the final fit's values and name the alternatives. What this checks is the wiring: the reference
    is `estimate`'s own rule (plausibility.warnings on the same values), and that it holds a sigma warning comes
    from docs/case-format.md's 2 m plausible limit on a position sigma. The clean fixture has neither; the same
    diagnosis with its tracked sigmas x100 (3 m) and one alternative has both."""
    import dataclasses

    from workbench.cases import addressing, plausibility
    from workbench.cases.case import Alternative

    diag, d = clean_spin
    assert not any("alternatives" in w or "sigma" in w for w in d["warnings"]), d["warnings"]
    tr = diag.case.observations.trajectory
    loud = dataclasses.replace(diag.case, observations=dataclasses.replace(
        diag.case.observations, trajectory=dataclasses.replace(tr, sigma_xy=tr.sigma_xy * 100.0)),
        alternatives=(Alternative("other", diag.case.path, 0.5),))
    said = dataclasses.replace(diag, case=loud)._case_warnings()
    values = dict(zip(diag.final.problem.names, map(float, diag.final.x)))
    expected = plausibility.warnings(loud, addressing.values_used(loud, values))
    assert any("sigma" in w for w in expected) and all(w in said for w in expected), (expected, said)
    assert any(w.startswith("the case lists 1 discrete alternative ([[alternatives]])") for w in said), said


def test_what_the_data_could_hide_leaves_out_effects_that_would_show(clean_spin):
    """Session 32's probe: on clean spin data "what these data could hide" named the friction zone,
    grade, curb strike and locked wheel for an absorbed share above 95 %, although what the base
    parameters cannot mimic of them was chi2 384-25,914 against a noise limit 44 above the degrees of
    freedom. An effect is now listed only where that part is below the room the plain test leaves (its
    limit minus the dof); and (session 35's probe: that room was quoted beside a base chi2 of 395 for a
    limit of 201) only on a fit at the noise: the same report, its base fit marked as beyond the noise,
    lists nothing."""
    import re

    from workbench.loop.diagnosis_report import report_markdown

    diag, d = clean_spin
    room = d["before"]["chi2_critical"] - d["before"]["dof"]
    text = report_markdown(diag, d)
    line = next((l for l in text.splitlines() if l.startswith("What these data could hide")), "")
    listed = re.findall(r"`(\w+)` \([\d.]+ %, leaving chi2 ([-\d.e+]+)\)", line)
    assert listed, line   # (the case has such effects: a steering change, drag, rolling resistance)
    for name, left in listed:
        assert float(left) < room, (name, left, room)
    assert "friction_zone" not in line and "road_grade" not in line, line
    beyond = {**d, "before": {**d["before"], "consistent_with_noise": False}}
    assert "What these data could hide" not in report_markdown(diag, beyond)


def test_an_isolated_bad_sample_is_named_and_a_persistent_residual_is_not(clean_spin):
    """Session 35's probe: one 40 cm glitch in a clean track held 60 % of chi2, the verdict was
    `unexplained` with a curb strike at that sample as the best suggestion, and nothing said one
    observation carried it. evidence.isolated_spikes names a tracked sample beyond the two-sided 1 %
    limit Bonferroni-corrected for the residual count (scipy's normal quantile, about 4 sd here) whose
    neighbours are within it. Reference: the clean fit (3 cm noise, none beyond by construction of the
    draw: checked) with one residual set to -12 sd is flagged at that sample's time and channel, with its
    share r^2 / chi2; the same -12 sd on three neighbouring samples (a residual that persists, as a
    missing effect's does) is not."""
    import dataclasses

    from scipy import stats

    from workbench.loop.evidence import isolated_spikes, residual_blocks

    diag, _ = clean_spin
    fit = diag.case_fit
    assert isolated_spikes(fit) == []
    vid, ch, idx = next(b for b in residual_blocks(fit.problem) if b[:2] == ("A", "y"))
    k = idx[len(idx) // 2]
    r = fit.r.copy()
    r[k] = -12.0
    spikes = isolated_spikes(dataclasses.replace(fit, r=r))
    assert len(spikes) == 1 and spikes[0]["vehicle"] == "A" and spikes[0]["channel"] == "y", spikes
    assert spikes[0]["sd"] == -12.0 and spikes[0]["share"] == pytest.approx(144.0 / float(r @ r), rel=1e-12)
    assert spikes[0]["limit_sd"] == pytest.approx(stats.norm.isf(0.01 / (2 * r.size)), rel=1e-12)
    tr = fit.problem.traj   # A's samples in time order, as its block holds them
    assert spikes[0]["t_s"] == pytest.approx(np.sort(np.asarray(tr.t)[np.asarray(tr.vehicle) == "A"])[len(idx) // 2])
    r[idx[[len(idx) // 2 - 1, len(idx) // 2 + 1]]] = -12.0   # its neighbours in A's y, in time order
    assert isolated_spikes(dataclasses.replace(fit, r=r)) == []
    # session 40's probe: one sample of a smooth misfit near the limit is no glitch: -6.5 sd between -3.7
    # and -4.0 (the probe's missing grade) stands 2.7 sd out of its neighbours' level, under the limit;
    # the same sample at -12 does stand out (8 sd) and is named
    r = fit.r.copy()
    r[idx[len(idx) // 2 - 1: len(idx) // 2 + 2]] = (-3.7, -6.5, -3.96)
    assert isolated_spikes(dataclasses.replace(fit, r=r)) == []
    r[k] = -12.0
    assert [s["sd"] for s in isolated_spikes(dataclasses.replace(fit, r=r))] == [-12.0]


def test_a_none_with_a_correlated_channel_says_so(clean_spin):
    """Session 35's probe: a 6 cm offset on every tracked x of car A (2 sigma) passed as `none`, the
    corrected noise test discounting exactly that channel (rho 0.47 above its white-noise limit 0.42),
    and the report said only "nothing to explain". A `none` now names each channel whose lag-1 rho is
    above what white noise gives (evidence.ess_weights: 3 / sqrt(m)). Reference: the clean fit's
    residuals (white: no such channel, no warning) with 2 sd added to A's x residuals, whose lag-1
    autocorrelation is then near 4 / (4 + 1) of the position's 2-vector products, far above 3 / sqrt(m)."""
    import dataclasses

    from workbench.loop.evidence import residual_blocks

    diag, _ = clean_spin
    assert diag.verdict == "none"
    assert not any("correlated beyond what white noise gives" in w for w in diag._data_warnings())
    r = diag.final.r.copy()
    idx = next(b[2] for b in residual_blocks(diag.final.problem) if b[:2] == ("A", "x"))
    r[idx] += 2.0
    shifted = dataclasses.replace(diag, final=dataclasses.replace(diag.final, r=r))
    said = [w for w in shifted._data_warnings() if "correlated beyond what white noise gives" in w]
    assert len(said) == 1 and said[0].startswith("the residual of A.position (lag-1 rho"), said


def test_a_kept_grade_is_reported_rising_in_after_x_and_the_undetectable_note_names_the_cases_data():
    """Session 40's probe and its review. (1) after.x gave a kept grade as fitted (-5.605 % towards -42.05 deg)
    where `selected` gave it rising (5.605 % towards 137.95): refit.reported_values gives an added effect's free
    parameters as canonical_params does (the same plane: a grade falling towards d rises towards d + 180),
    the base parameters untouched. (2) The note on a case without tracked positions said "rest positions only"
    of a case with delta-v too: it names what the case has."""
    import types

    from workbench.cases.case import EffectDecl
    from workbench.effects import road_grade
    from workbench.loop.diagnosis import _observed_kinds
    from workbench.loop.refit import AddedEffect, reported_values

    added = AddedEffect(effect=road_grade.EFFECT,
                        decl=EffectDecl("road_grade", "grade", {"grade_percent": 0.0, "direction_deg": 0.0}),
                        free=["grade.grade_percent", "grade.direction_deg"])
    values = {"e_n": 0.3, "grade.grade_percent": -5.605, "grade.direction_deg": -42.05}
    fit = types.SimpleNamespace(values=lambda: dict(values), added=[added])
    x = reported_values(fit)
    assert x["grade.grade_percent"] == pytest.approx(5.605) and x["grade.direction_deg"] == pytest.approx(137.95)
    assert x["e_n"] == 0.3
    obs = types.SimpleNamespace(rest=(1,), delta_v=(1,))
    assert _observed_kinds(obs) == "rest positions and delta-v values"
    assert _observed_kinds(types.SimpleNamespace(rest=(1,), delta_v=())) == "rest positions"
