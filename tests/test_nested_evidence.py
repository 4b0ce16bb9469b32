"""Nested-sampling evidence of the diagnosis (workbench/loop/nested_evidence.py, issue 11 point 2).

Reference: for residuals linear in the parameters, r = (theta - mu) / sigma, and a uniform prior
on a box wide enough to hold the likelihood (here every edge 10 sigma or more from mu), the
evidence is analytic: Z = prod_j sqrt(2 pi) sigma_j / width_j (the Gaussian integral over the
prior density 1 / width). With weights w, chi2 = sum w r^2, each sigma becomes sigma / sqrt(w).
"""

import math

import numpy as np
import pytest

from workbench.loop.nested_evidence import log_evidence

MU = np.array([0.3, -1.0, 2.0])
SIGMA = np.array([0.05, 0.2, 0.1])
BOX = np.array([[-2.0, 2.0], [-4.0, 4.0], [0.0, 5.0]])


def residuals(X):
    return (X - MU) / SIGMA


def analytic(sigma):
    return sum(math.log(math.sqrt(2.0 * math.pi) * s / (b[1] - b[0])) for s, b in zip(sigma, BOX))


@pytest.mark.parametrize("weights", [None, np.array([0.25, 1.0, 0.5])])
def test_log_evidence_matches_the_analytic_gaussian_evidence(weights):
    """ln Z within 3 of dynesty's own error estimates (plus 0.1 for the stopping rule, dlogz 0.5
    leaves at most that much out, most of it added back from the live points) of the closed form;
    the information H, ln(prior volume / posterior volume), near its closed form
    sum ln(width / (sqrt(2 pi e) sigma)) (the KL divergence of the Gaussian from the box)."""
    z = log_evidence(residuals, BOX, weights, seed=0, nlive=100)
    sigma = SIGMA if weights is None else SIGMA / np.sqrt(weights)
    ref = analytic(sigma)
    assert z["converged"]
    assert abs(z["ln_z"] - ref) <= 3.0 * z["ln_z_err"] + 0.1, (z, ref)
    h_ref = sum(math.log((b[1] - b[0]) / (math.sqrt(2 * math.pi * math.e) * s)) for s, b in zip(sigma, BOX))
    assert abs(z["information_nats"] - h_ref) < 1.0, (z["information_nats"], h_ref)
    # the maximum log-likelihood found is near 0 (the peak of -chi2/2)
    assert -0.5 < z["max_ln_l"] <= 0.0


def test_log_evidence_is_deterministic_and_charges_a_wider_prior():
    """The same seed gives the same ln Z; a prior range twice as wide on one axis costs ln 2
    (within the two runs' errors): what the evidence charges an effect for its range."""
    a = log_evidence(residuals, BOX, None, seed=3, nlive=80)
    b = log_evidence(residuals, BOX, None, seed=3, nlive=80)
    assert a == b
    wide = BOX.copy()
    wide[1] = [-8.0, 8.0]
    c = log_evidence(residuals, wide, None, seed=3, nlive=80)
    assert abs((a["ln_z"] - c["ln_z"]) - math.log(2.0)) <= 3.0 * math.hypot(a["ln_z_err"], c["ln_z_err"]) + 0.2


def test_log_evidence_refuses_an_empty_prior_range():
    with pytest.raises(ValueError):
        log_evidence(residuals, np.array([[0.0, 1.0], [1.0, 1.0], [0.0, 1.0]]), None, seed=0)


def test_nested_evidence_with_nothing_to_compare_says_so(tmp_path, capsys):
    """Session 31's probe: `--evidence nested` on a case whose base fit is at the noise wrote
    `nested_evidence: {}` and said nothing on the terminal. No candidate is refitted there, so no
    ln Z is computed (a Bayes factor needs a second model); diagnosis.json and the terminal say why."""
    import json
    from pathlib import Path

    from workbench.cli import main

    case = Path(__file__).resolve().parents[1] / "experiments" / "cases" / "one-vehicle" / "single-car-slide.toml"
    out = tmp_path / "d"
    assert main(["diagnose", str(case), "--max-evals", "600", "--quiet", "--evidence", "nested",
                 "--candidates", "road_grade", "--out", str(out)]) == 0
    d = json.loads((out / "diagnosis.json").read_text())
    assert d["residual_verdict"] == "none"
    assert d["nested_evidence"] == {"models": [], "skipped": "no refitted, unflagged candidate to compare with "
                                                             "the base model"}
    assert "nested evidence: not computed (no refitted, unflagged candidate" in capsys.readouterr().out
