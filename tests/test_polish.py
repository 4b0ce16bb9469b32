"""The local least-squares polish that ends `workbench estimate` (workbench/fit/estimate.py).

Data the fitted model did not make: the front-to-rear case's observations are simulated from its
[truth] with the Sakai tyre model and fitted with Gim, so no parameter set reproduces them exactly
and the minimum is not the truth. About 15 s.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from workbench.cases.case import load_case
from workbench.cli import main
from workbench.fit.estimate import POLISHER, fit_case, polish_fit
from workbench.studies.experiment import synthesize

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "experiments" / "cases" / "front-to-rear-dv-prior.toml"


@pytest.fixture(scope="module")
def other_tyre_case():
    return synthesize(load_case(CASE), "sakai")


@pytest.mark.parametrize("estimator,seed", [("box_complex", 0), ("box_complex", 1), ("nlopt.gn_crs2_lm", 0)])
def test_polish_never_makes_a_result_worse(other_tyre_case, estimator, seed):
    """From a global estimator stopped by a small budget (300 evaluations, well short of
    convergence), the polished objective is not above the estimator's own (the claim: the polish
    never makes the answer worse; exact comparison, both are the same function's values), the
    pre-polish result is kept as it was, and the polish does find a lower point here (a stopped
    global search is not at a minimum: at least 1 % lower, a margin far above round-off)."""
    fit = fit_case(other_tyre_case, "gim", estimator, "wls", seed, 300)
    before = float(fit.result.fun)
    polished = polish_fit(fit)
    assert polished.pre_polish is fit.result and float(fit.result.fun) == before
    assert polished.result.fun <= before
    assert polished.result.fun < 0.99 * before
    assert polished.result.nfev > fit.result.nfev
    # the reported objective is the objective at the reported point (no stale value)
    assert polished.problem.objective(polished.result.x[None, :])[0] == pytest.approx(polished.result.fun, rel=1e-9)


def test_polish_keeps_a_point_it_cannot_improve(other_tyre_case):
    """Polishing a least-squares minimum again finds nothing lower: the point and objective are
    kept exactly (never replaced by a worse or equal point found on the way)."""
    fit = fit_case(other_tyre_case, "gim", POLISHER, "wls", 0, 1500)
    once = polish_fit(fit)
    twice = polish_fit(once)
    assert twice.result.fun <= once.result.fun
    if twice.result.fun == once.result.fun:
        assert np.array_equal(twice.result.x, once.result.x)


def test_estimate_records_the_objective_before_and_after_the_polish(tmp_path):
    """`workbench estimate` polishes by default and result.json records the objective before and
    after (after <= before, and `fun` is the polished one); `--no-polish` reports the estimator's
    own answer, which is the recorded pre-polish point (same seed, same run)."""
    out, raw = tmp_path / "polished", tmp_path / "raw"
    args = [str(CASE), "--estimator", "box_complex", "--max-evals", "300", "--seed", "3"]
    assert main(["estimate", *args, "--out", str(out)]) == 0
    assert main(["estimate", *args, "--no-polish", "--out", str(raw)]) == 0
    p = json.loads((out / "result.json").read_text())
    r = json.loads((raw / "result.json").read_text())
    assert "polish" not in r
    assert p["polish"]["fun_after"] == p["fun"] <= p["polish"]["fun_before"]
    assert p["polish"]["fun_before"] == r["fun"]
    assert p["polish"]["x_before"] == pytest.approx(r["x"], rel=1e-12)
    assert p["nfev"] == r["nfev"] + p["polish"]["nfev_polish"]


def test_the_terminal_says_when_the_polish_made_most_of_the_answer(tmp_path, capsys):
    """Session 30's probe: `--max-evals 1` with box_complex reported a near-perfect fit on the
    terminal with nothing but the evaluation split to say the polish found it. Where the polish
    made more evaluations than the estimator and changed the objective, a line says so and points
    at --no-polish (the estimators' comparison); a run whose estimator did most of the work has none."""
    for evals, said in (("10", True), ("1500", False)):
        assert main(["estimate", str(CASE), "--max-evals", evals, "--seed", "1", "--out", str(tmp_path / evals)]) == 0
        out = capsys.readouterr().out
        p = json.loads((tmp_path / evals / "result.json").read_text())["polish"]
        assert ("the polish made most of this answer" in out) == said, (out, p)
    # the rule on stated inputs (not a copy of it): more polish evaluations AND a drop over 1 % AND over
    # 1e-6; an estimator already at 9.3e-13 (session 31's README probe) polished below it is no answer
    from workbench.summary import estimate_lines, polish_made_most

    def pol(before, after, n_est, n_pol):
        return {"fun_before": before, "fun_after": after, "nfev_before": n_est, "nfev_polish": n_pol}

    assert polish_made_most(pol(10.0, 5.0, 10, 400))
    assert not polish_made_most(pol(10.0, 5.0, 400, 10))          # the estimator made more evaluations
    assert not polish_made_most(pol(10.0, 9.95, 10, 400))         # 0.5 %
    assert not polish_made_most(pol(9.3e-13, 1e-14, 10, 400))     # 99 %, but below a rounding's worth
    r = json.loads((tmp_path / "10" / "result.json").read_text())
    r["polish"].update(pol(9.3e-13, 1e-14, 10, 400))
    (tmp_path / "10" / "result.json").write_text(json.dumps(r))
    assert not any("made most of this answer" in line for line in estimate_lines(tmp_path / "10")[0])


@pytest.mark.parametrize("objective,needle", [("wls", "10 observed numbers (priors counted) for 10 unknowns"),
                                              ("paper", "6 observed numbers for 10 unknowns")])
def test_the_too_few_observations_warning_counts_what_the_objective_reads(objective, needle, tmp_path):
    """front-to-rear-dv-prior: 6 rest numbers, 2 delta-Vs and 2 friction priors. The wls objective reads
    all 10; the paper objective the 6 rest numbers alone (the seed's eq. 12), and the warning said
    "(priors counted)" for it too (session 33's probe). Reference: the case file's own counts."""
    import json

    from workbench.cli import main

    case = Path(__file__).resolve().parents[1] / "experiments" / "cases" / "front-to-rear-dv-prior.toml"
    out = tmp_path / objective
    assert main(["estimate", str(case), "--objective", objective, "--max-evals", "40", "--no-polish",
                 "--out", str(out)]) == 0
    warnings = json.loads((out / "result.json").read_text())["warnings"]
    assert any(needle in w for w in warnings), warnings
