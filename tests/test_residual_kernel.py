"""The compiled evaluation (workbench.fit.residual_kernel) equals the readable numpy path.

Reference: ``CaseProblem.residuals_reference``, i.e. ``CaseModel.simulate``
(value matrix, impact kernel, batched runs, samples (N, 2, K, 6)) followed by
``CaseProblem.residuals_from`` (numpy residuals, penalty rule). The two share
only the per-run integrator (itself tested against the plain-Python reference
in tests/test_simulation.py and tests/test_effects.py); the value row, the
impact call, the sampling and interpolation at tracked times, every residual
and the penalty rule are written twice. Tolerance 1e-9 absolute on residuals
of order 1-1000: both do the same floating-point operations in the same
order except the angle wrapping (numpy's ``mod`` against numba's ``%``) and
degree conversion, which differ at most by rounding (1e-13 here).
"""

import dataclasses

import numpy as np
import pytest

from workbench import registry
from workbench.cases import addressing
from workbench.cases.case import EffectDecl, load_case
from workbench.fit.objective import PENALTY_RESIDUAL, CaseProblem
from workbench.loop.refit import with_effect

CASES = "experiments/cases/"
TOL = 1e-9


def candidates(problem, n=24, seed=0):
    """The case's written values and ``n`` uniform candidates within its bounds (seeded)."""
    b = problem.model.bounds()
    rng = np.random.default_rng(seed)
    return np.vstack([problem.model.x0, b[:, 0] + (b[:, 1] - b[:, 0]) * rng.random((n, len(b)))])


def assert_same(problem, X):
    compiled = problem.residuals(X)
    reference = problem.residuals_reference(X)
    assert compiled.shape == reference.shape == (len(X), problem.n_residuals)
    np.testing.assert_allclose(compiled, reference, rtol=0, atol=TOL)
    # one candidate per call (as Box's complex calls it) gives the same rows as the batch
    np.testing.assert_allclose(np.vstack([problem.residuals(x) for x in X[:3]]), compiled[:3], rtol=0, atol=0)
    return reference


@pytest.mark.parametrize("tire", registry.names("tire_models"))
def test_tracked_case_equals_numpy_path(tire):
    """wls on the tracked case: rest positions and 28 tracked points (x, y, yaw) per candidate."""
    problem = CaseProblem(load_case(CASES + "front-to-rear-tracked.toml"), tire, "wls")
    assert problem.traj is not None
    assert_same(problem, candidates(problem))


def test_time_offset_interpolation_equals_numpy_path():
    """With trajectory.time_offset estimated the samples are every step and interpolated per candidate."""
    case = load_case(CASES + "front-to-rear-tracked.toml")
    case = dataclasses.replace(case, parameters=dict(case.parameters) | {addressing.TIME_OFFSET: (-0.25, 0.4)})
    problem = CaseProblem(case, "gim", "wls")
    assert problem.time_offset_col is not None
    assert_same(problem, candidates(problem))


@pytest.mark.parametrize("physical_only", [False, True])
def test_delta_v_priors_and_penalties_equal_numpy_path(physical_only):
    """Delta-v and prior residuals, and the penalty rows: candidates not approaching at the
    impact centre (both speeds varied over one range, so the rear car is often the slower)
    and, with physical_only, unphysical impacts. The test asserts that such rows occur and
    that not all rows are penalised, so the rule is exercised both ways."""
    case = load_case(CASES + "front-to-rear-dv-prior.toml")
    ids = case.vehicle_ids
    case = dataclasses.replace(case, parameters=dict(case.parameters) | {f"{ids[0]}.speed_kmh": (10.0, 80.0),
                                                                         f"{ids[1]}.speed_kmh": (10.0, 80.0)})
    problem = CaseProblem(case, "gim", "wls", physical_only=physical_only)
    assert problem.dv and len(problem.prior_index)
    reference = assert_same(problem, candidates(problem, 40))
    assert (reference == PENALTY_RESIDUAL).all(axis=1).any()
    assert not (reference == PENALTY_RESIDUAL).all(axis=1).all()


def test_effects_fixed_varied_and_per_vehicle_equal_numpy_path():
    """Effects: a road grade whose parameters are estimated (packed per call), rolling
    resistance at fixed values (packed once) and a locked wheel on one vehicle only.

    In registry order, so the evaluation is that of the kernel shared by every registered
    effect (what a diagnosis uses, and compiled by ``workbench precompile``); the same list
    in another order compiled a kernel of its own here (33 s of CPU in every CI run).
    test_effects.py checks that a kernel of its own gives the shared kernel's numbers, in the
    simulation and in this residual evaluation."""
    from workbench.physics.simulation import kernel_plan

    case = load_case(CASES + "front-to-rear.toml")
    case = dataclasses.replace(case, effects=tuple(case.effects) + (
        EffectDecl("locked_wheel", "lw", {"wheel": 3.0, "friction_ratio": 0.9}, vehicle=case.vehicle_ids[1]),))
    case, _ = with_effect(case, registry.load("effects", "road_grade"))
    case = dataclasses.replace(case, effects=tuple(case.effects) + (
        EffectDecl("rolling_resistance", "rr", {p.name: p.default for p in
                                                registry.load("effects", "rolling_resistance").params}),))
    problem = CaseProblem(case, "gim", "paper")
    effects = [e for e, _ in problem.model.effects]
    assert [e.name for e in effects] == ["locked_wheel", "road_grade", "rolling_resistance"]
    assert kernel_plan(effects)[1] is not None   # the shared kernel serves it
    assert_same(problem, candidates(problem))


def test_an_effect_on_one_vehicle_equals_numpy_path_and_one_candidate_calls():
    """A steering change estimated on one vehicle: the other vehicle's runs have no hook on and go
    through the lanes (when a chunk has enough of them), the first vehicle's stay scalar.
    Reference: the numpy path, and (tolerance 0, assert_same) the same candidates one per call,
    whose two runs are too few for the lanes."""
    case = load_case(CASES + "front-to-rear-tracked.toml")
    case, _ = with_effect(case, registry.load("effects", "steering_change"), vehicle=case.vehicle_ids[1])
    problem = CaseProblem(case, "gim", "wls")
    assert_same(problem, candidates(problem, n=12, seed=5))


def test_several_chunks_with_penalised_candidates_equal_numpy_path():
    """More candidates than one chunk of the compiled evaluation (residual_kernel.CHUNK), some
    penalised (not approaching) so that chunks hold fewer runs than candidates: every row equals
    the numpy path's, and a row does not depend on the chunk it fell in (the last rows, alone in
    their chunk, equal the same candidates evaluated one by one)."""
    from workbench.fit.residual_kernel import CHUNK

    case = load_case(CASES + "front-to-rear-dv-prior.toml")
    ids = case.vehicle_ids
    case = dataclasses.replace(case, parameters=dict(case.parameters) | {f"{ids[0]}.speed_kmh": (10.0, 80.0),
                                                                         f"{ids[1]}.speed_kmh": (10.0, 80.0)})
    problem = CaseProblem(case, "gim", "wls")
    X = candidates(problem, 2 * CHUNK + 4, seed=3)
    reference = assert_same(problem, X)
    assert (reference == PENALTY_RESIDUAL).all(axis=1).any()
    np.testing.assert_allclose(problem.residuals(X)[-5:], np.vstack([problem.residuals(x) for x in X[-5:]]),
                               rtol=0, atol=0)


@pytest.mark.parametrize("effect", [None, "curb_strike"])
def test_a_jacobians_batch_reuses_the_runs_it_repeats_and_gives_the_rows_of_single_calls(effect):
    """A forward-difference Jacobian's batch (the point and one step of each parameter, as least
    squares asks): a step of one vehicle's parameter leaves the other vehicle's slide as it was, so
    the kernel copies that run from the first candidate of the chunk that has its inputs instead
    of making it again (_same_run). What this checks is that every copy is right: each candidate
    alone in its own call, where no run can be copied (one run per vehicle), gives the batch's rows,
    tolerance 0 (a copy of a run is that run), and the numpy path agrees within TOL; a copy from the
    wrong run, or of too little, fails here. That copies are made at all is what the saving measured
    by benchmarks/bench_jacobian.py shows (a kernel's run count is not observable from Python). With
    a curb strike on one car its runs carry a hook (the scalar path), the other car's go through
    the lanes."""
    case = load_case(CASES + "front-to-rear-tracked.toml")
    if effect:
        case, _ = with_effect(case, registry.load("effects", effect), vehicle=case.vehicle_ids[0])
    problem = CaseProblem(case, "gim", "wls")
    b = problem.model.bounds()
    x0 = np.clip(problem.model.x0, b[:, 0], b[:, 1])
    h = 1e-3 * (b[:, 1] - b[:, 0])
    X = np.vstack([x0, x0 + np.diag(np.where(x0 + h <= b[:, 1], h, -h))])
    batch = problem.residuals(X)
    np.testing.assert_array_equal(batch, np.vstack([problem.residuals(x) for x in X]))
    np.testing.assert_allclose(batch, problem.residuals_reference(X), rtol=0, atol=TOL)
    # the same candidate twice in one batch: the second's runs are copies, its row the first's
    twice = problem.residuals(np.vstack([X[3], X[1], X[3]]))
    np.testing.assert_array_equal(twice[0], twice[2])
