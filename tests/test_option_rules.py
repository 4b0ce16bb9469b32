"""Option values each inside its declared range that SciPy refuses together, and the seed's one limit
(session 41's estimate probe).

Reference: SciPy's own rules (least_squares: "At least one of the tolerances must be higher than machine
epsilon"; COBYQA: the initial trust-region radius at least the final one; dual annealing's visiting
distribution divides by zero at q_v = 3), which raised once a run had begun and were recorded as an
"estimator fault" of the plugin; docs/estimators.md states them as exit 2 before any run.
"""

from __future__ import annotations

import numpy as np
import pytest

from estimators import BoundedProblem
from workbench import registry
from workbench.errors import InputError


@pytest.mark.parametrize("name, options, key", [
    ("scipy.least_squares", {"ftol": 0.0, "xtol": 0.0, "gtol": 0.0}, "scipy.least_squares.ftol"),
    ("scipy.cobyqa", {"initial_tr_radius": 1e-6, "final_tr_radius": 0.1}, "scipy.cobyqa.final_tr_radius"),
])
def test_option_pairs_scipy_refuses_are_refused_before_the_run(name, options, key):
    est = registry.load("estimators", name)
    with pytest.raises(InputError) as exc:
        est.check_options(options, 3)
    assert exc.value.problems[0].key == key, exc.value.problems
    # one tolerance above epsilon, or radii in order, pass (the rule is not a refusal of the options alone)
    ok = {"ftol": 1e-12, "xtol": 0.0, "gtol": 0.0} if name == "scipy.least_squares" else \
        {"initial_tr_radius": 0.1, "final_tr_radius": 0.1}
    assert est.check_options(ok, 3)


def test_dual_annealing_visit_ends_below_the_value_scipy_divides_by_zero_at():
    """visit = 3 spent 1232 of 2000 evaluations on NaN candidates in the probe; the declared range now
    ends at 2.99, where a run gives no non-finite candidate (counted by the objective itself)."""
    est = registry.load("estimators", "scipy.dual_annealing")
    with pytest.raises(InputError):
        est.check_options({"visit": 3.0}, 3)
    nan = [0]

    def f(X):
        X = np.atleast_2d(X)
        nan[0] += int((~np.isfinite(X)).any(axis=1).sum())
        return ((X - 0.3) ** 2).sum(axis=1)

    p = BoundedProblem(["a", "b", "c"], np.zeros(3), np.ones(3), f, np.full(3, 0.5))
    with np.errstate(all="ignore"):
        est.minimize(p, max_evals=600, seed=0, visit=2.99, no_local_search=True)
    assert nan[0] == 0


def test_estimate_takes_the_seeds_run_takes():
    """`estimate --seed 10**30` ran (exit 0) where `run` refuses seeds from 2**63: one limit now."""
    from workbench.fit.estimate import check_estimate_options

    check_estimate_options(2 ** 63 - 1, 100)
    with pytest.raises(InputError, match="from 0 to 2\\*\\*63 - 1"):
        check_estimate_options(2 ** 63, 100)


def test_a_range_is_printed_with_the_digits_that_tell_its_ends_apart():
    from workbench.params import span

    assert span(0.5, 0.5000000001) == "[0.5, 0.5000000001]"
    assert span(0.0, 1.0) == "[0, 1]" and span(2.0, 2.0) == "[2, 2]"
