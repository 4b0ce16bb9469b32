"""The lanes of workbench.physics.lanes (runs advancing side by side) against the scalar run.

Reference: the scalar kernel of workbench.physics.simulation (``_run``, taken by a batch of
fewer than ``lanes.MIN_RUNS`` runs), itself tested against the plain reference path in
tests/test_simulation.py. The lanes make the same IEEE operations in the same order for each
run, without fast-math, so the tolerance is 1e-12 (in practice the numbers are equal bit for
bit; the margin allows a libm that vectorises differently). The batch mixes stop times on
purpose: runs that rest at once, after a short slide, after a long one, and runs still moving at
t_max, so that lanes finish at different steps and take new runs while the others go on.
"""

import numpy as np
import pytest

from workbench import registry
from workbench.physics import lanes
from workbench.physics.simulation import run_batch

G = 9.81
VEH = np.array([[1300.0, 1900.0, 1.1, 1.5], [1600.0, 2600.0, 1.2, 1.6]])
FZ = np.array([[1300 * G * 1.5 / 2.6, 1300 * G * 1.1 / 2.6], [1600 * G * 1.6 / 2.8, 1600 * G * 1.2 / 2.8]])


def mixed_batch(n: int, rng):
    """n runs: random slides, every fifth free rolling (moving at t_max), one at rest from the start."""
    state0 = np.zeros((n, 6))
    state0[:, :2] = rng.uniform(-5, 5, (n, 2))
    state0[:, 2] = rng.uniform(-np.pi, np.pi, n)
    state0[:, 3:5] = rng.uniform(-15, 15, (n, 2))
    state0[:, 5] = rng.uniform(-3, 3, n)
    inp = np.column_stack([rng.uniform(0.2, 1.0, n), rng.uniform(-0.3, 0.3, n), rng.uniform(0, 1, n),
                           rng.uniform(0, 1, n)])
    inp[::5, 2:] = 0.0  # free rolling: slides on to t_max
    state0[1, 3:] = 0.0  # at rest at t = 0
    return state0, inp


@pytest.mark.parametrize("tire", registry.names("tire_models"))
@pytest.mark.parametrize("n", [lanes.MIN_RUNS, lanes.LANES + 3, 3 * lanes.LANES + 1])
def test_lanes_equal_scalar_runs_with_mixed_stop_times(tire, n):
    """Final states, rest times (NaN where moving at t_max) and samples of every run equal the
    scalar kernel's run by run; the two vehicles alternate (row i % 2)."""
    model = registry.load("tire_models", tire)
    rng = np.random.default_rng(n)
    state0, inp = mixed_batch(n, rng)
    tire_p = np.stack([np.stack([model.defaults(f[0]), model.defaults(f[1])]) for f in FZ])
    times = np.array([0.0, 0.005, 0.3, 1.0, 2.5, 4.0])
    final, t_rest, samples = run_batch(model, state0, VEH, inp, FZ, tire_p, 0.01, 4.0, times)
    assert np.isnan(t_rest).any() and (t_rest == 0.0).any() and np.nanmax(t_rest) > 0.5  # the mix is there
    for i in range(n):
        j = i % 2
        f1, t1, s1 = run_batch(model, state0[i:i + 1], VEH[j:j + 1], inp[i:i + 1], FZ[j:j + 1], tire_p[j:j + 1],
                               0.01, 4.0, times)
        np.testing.assert_allclose(final[i], f1[0], rtol=0, atol=1e-12, err_msg=f"run {i}")
        np.testing.assert_allclose(samples[i], s1[0], rtol=0, atol=1e-12, err_msg=f"run {i}")
        assert (np.isnan(t_rest[i]) and np.isnan(t1[0])) or t_rest[i] == t1[0], f"run {i}"


def test_runs_no_hook_acts_on_take_the_lanes_and_keep_every_runs_numbers():
    """With effects, the runs no hook acts on (an effect declared for the other vehicle) are the
    base model's and go through the lanes (simulation._simulate_runs); the others stay scalar.
    A batch of 3 LANES + 1 runs with a friction zone and a steering change in the shared kernel,
    switched per run: on the first run of every three the zone, on the second the steering
    change, on the third neither. Reference, run by run: the hook-free runs against the same run
    without effects, the others against the same run alone (one run: the scalar path); tolerance
    as above. And the hooks acted: their runs differ from the base model's."""
    model = registry.load("tire_models", "gim")
    effects = [registry.load("effects", "friction_zone"), registry.load("effects", "steering_change")]
    n = 3 * lanes.LANES + 1
    rng = np.random.default_rng(7)
    state0, inp = mixed_batch(n, rng)
    tire_p = np.stack([np.stack([model.defaults(f[0]), model.defaults(f[1])]) for f in FZ])
    times = np.array([0.0, 0.3, 1.0, 2.5])
    # the zone beyond x = 0 with friction 0.3 (SI values as packed: point, unit normal, friction); the
    # steering change at 0.2 s to 0.2 rad (time, angle)
    ep = np.array([[0.0, 0.0, 1.0, 0.0, 0.3] + [0.2, 0.2]])
    if [e.n_packed for e in effects] != [5, 2]:
        pytest.fail("the packed layout of friction_zone / steering_change changed: update this test")
    on = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])[np.arange(n) % 3]
    final, t_rest, samples = run_batch(model, state0, VEH, inp, FZ, tire_p, 0.01, 4.0, times, G, effects, ep, on)
    changed = 0
    for i in range(n):
        j = i % 2
        alone = (state0[i:i + 1], VEH[j:j + 1], inp[i:i + 1], FZ[j:j + 1], tire_p[j:j + 1], 0.01, 4.0, times, G)
        f0, t0, s0 = run_batch(model, *alone)
        if on[i].any():
            f1, t1, s1 = run_batch(model, *alone, effects, ep, on[i:i + 1])
            changed += not np.array_equal(f1, f0)
        else:
            f1, t1, s1 = f0, t0, s0
        np.testing.assert_allclose(final[i], f1[0], rtol=0, atol=1e-12, err_msg=f"run {i}")
        np.testing.assert_allclose(samples[i], s1[0], rtol=0, atol=1e-12, err_msg=f"run {i}")
        assert (np.isnan(t_rest[i]) and np.isnan(t1[0])) or t_rest[i] == t1[0], f"run {i}"
    assert changed >= n // 3  # most runs with a hook on were changed by it
