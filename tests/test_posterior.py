"""The posterior sampler (`workbench posterior`, workbench/fit/posterior.py).

The tiny well-posed case: the tracked front-to-rear collision (experiments/cases/
front-to-rear-tracked.toml) with four unknowns, both impact speeds and both frictions, the other
inputs held at their [truth]; its observations (28 tracked points, two rest positions) are
simulated from the truth with Gim tyres and Gaussian noise (3 cm, 1 deg, seed 0), so the data
have noise the fit does not know. Short chains (16 walkers, a few hundred steps): seconds.
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from workbench.cases.case import load_case
from workbench.cli import main
from workbench.fit.objective import CaseProblem
from workbench.fit.posterior import LogPosterior, check_options, sample, split_rhat
from workbench.fit.search import BestFit, local
from workbench.studies.experiment import synthesize

ROOT = Path(__file__).resolve().parents[1]
TRACKED = ROOT / "experiments" / "cases" / "front-to-rear-tracked.toml"
TRUTH_SPEEDS = {"A.speed_kmh": 50.0, "B.speed_kmh": 20.0}   # the case's impact_state speeds


@pytest.fixture(scope="module")
def tiny():
    """(problem, least-squares best fit) of the tiny case; the fit starts from the written values."""
    case = load_case(TRACKED)
    fixed = {n: v for n, v in case.truth.items() if not n.endswith(".friction")}
    vehicles = tuple(dataclasses.replace(v, post_impact=dataclasses.replace(
        v.post_impact, steer=np.radians(fixed[f"{v.id}.steer_deg"]), slip_front=fixed[f"{v.id}.slip_front"],
        slip_rear=fixed[f"{v.id}.slip_rear"])) for v in case.vehicles)
    impact = dataclasses.replace(case.impact, params={**case.impact.params, "e_n": fixed["e_n"], "e_t": fixed["e_t"]})
    params = {"A.speed_kmh": (30.0, 70.0), "B.speed_kmh": (5.0, 40.0), "A.friction": (0.3, 1.0),
              "B.friction": (0.3, 1.0)}
    truth = {**TRUTH_SPEEDS, "A.friction": case.truth["A.friction"], "B.friction": case.truth["B.friction"]}
    case = dataclasses.replace(case, vehicles=vehicles, impact=impact, parameters=params, truth=truth)
    case = synthesize(case, "gim", noise={"xy": 0.03, "yaw_deg": 1.0}, seed=0)
    problem = CaseProblem(case, "gim", "wls")
    r = local(problem.bounded_problem(), 1500)
    return problem, BestFit(x=np.asarray(r.x), chi2=float(r.fun), nfev=r.nfev, estimator=r.message, message="")


def test_posterior_recovers_the_truth_and_the_laplace_spread(tiny):
    """Each impact speed's 95 % credible interval contains the speed that made the data (the
    reference is the truth, not a fit; with the data's noise drawn once at a fixed seed the test
    is deterministic, and a 95 % interval misses with 5 % probability per speed at a random seed,
    which is why seed 0 is fixed rather than tuned). The posterior standard deviation of each
    speed agrees with the Laplace approximation, sqrt of the diagonal of (J^T J)^-1 from a central-
    difference Jacobian of the residuals at the best fit (an independent computation: a posterior
    of four well-determined parameters is close to Gaussian), within 25 %: the Monte Carlo error
    of a standard deviation from ~16 x 500 / tau ~ 300 independent samples is ~4 %, the rest is
    the posterior's departure from a Gaussian. A sampler with a wrong scale (chi2 for chi2/2) is
    off by sqrt(2), 41 %."""
    problem, fit = tiny
    res = sample(problem, walkers=16, steps=700, burn=200, seed=0, fit=fit)
    d = res.as_dict()
    p = len(problem.names)
    h = 1e-4 * np.diff(problem.model.bounds(), axis=1)[:, 0]
    X = np.repeat(fit.x[None, :], 2 * p, axis=0)
    X[np.arange(p), np.arange(p)] += h
    X[p + np.arange(p), np.arange(p)] -= h
    r = problem.residuals(X)
    J = ((r[:p] - r[p:]) / (2 * h[:, None])).T
    laplace_sd = np.sqrt(np.diag(np.linalg.inv(J.T @ J)))
    for name, truth in TRUTH_SPEEDS.items():
        vid = name.split(".")[0]
        lo, hi = d["speeds_kmh"][vid]["interval_95"]
        assert lo <= truth <= hi, (name, lo, hi)
        j = problem.names.index(name)
        sd = float(np.std(res.samples[:, j]))
        assert sd == pytest.approx(laplace_sd[j], rel=0.25), (name, sd, laplace_sd[j])
        a, b = d["speeds_kmh"][vid]["interval_68"]
        assert lo <= a <= d["speeds_kmh"][vid]["median"] <= b <= hi
    for vid in ("A", "B"):
        dv = d["delta_v_kmh"][vid]
        assert dv["interval_95"][0] < dv["median"] < dv["interval_95"][1] and not dv["fixed"]


def test_same_seed_same_chain_and_one_batch_per_half_step(tiny, monkeypatch):
    """Determinism: the same seed gives the identical chain (bit for bit), another seed another one.
    Batching: emcee's stretch move updates the walkers in two halves, so the log posterior is
    called once for the start (all 16 walkers) and twice per step with 8 walkers each, and each of
    those calls makes at most one call of the compiled kernel (both counted by wrapping them):
    never one simulation per call."""
    problem, fit = tiny
    kernel_rows = []
    compiled = problem._compiled
    per_call = []
    original = LogPosterior.__call__

    def counting(self, X):
        before = len(kernel_rows)
        out = original(self, X)
        per_call.append((len(X), len(kernel_rows) - before))
        return out

    monkeypatch.setattr(problem, "_compiled", lambda X: (kernel_rows.append(len(X)), compiled(X))[1])
    monkeypatch.setattr(LogPosterior, "__call__", counting)
    a = sample(problem, walkers=16, steps=30, burn=10, seed=3, fit=fit)
    monkeypatch.undo()
    b = sample(problem, walkers=16, steps=30, burn=10, seed=3, fit=fit)
    c = sample(problem, walkers=16, steps=30, burn=10, seed=4, fit=fit)
    assert np.array_equal(a.chain, b.chain) and np.array_equal(a.log_prob, b.log_prob)
    assert not np.array_equal(a.chain, c.chain)
    assert a.calls == 1 + 2 * 30 and a.rows == 16 + 30 * 16
    sampling = per_call[-a.calls:]                 # the start ball's calls come before
    assert sampling[0][0] == 16 and all(rows == 8 for rows, _ in sampling[1:])
    assert all(kernel <= 1 for _, kernel in sampling)


def test_a_chain_of_a_few_steps_is_never_converged(tiny):
    """Session 40's probe: on a 4-step chain emcee's integrated_time (tol=0) came out 0 or +-2e-16 steps,
    counted as finite and "long enough", so a 4-step chain was reported converged with intervals of the
    walkers' starting spread (10x too narrow against a 3000-step chain). Reference: an integrated
    autocorrelation time, 1 + 2 sum(rho), is at least 1 step for a Metropolis chain; below that it is no
    estimate (None in posterior.json, named in a warning). Seeds 0-5: at every one, not converged."""
    problem, fit = tiny
    for seed in range(6):
        res = sample(problem, walkers=8, steps=4, burn=0, seed=seed, fit=fit)
        d = res.as_dict()["convergence"]
        assert not res.converged and d["converged"] is False, (seed, res.tau)
        assert all(t is None or t >= 1.0 for t in d["tau_steps"].values()), d["tau_steps"]
        assert any("autocorrelation time" in w for w in res.warnings), res.warnings


def test_ctrl_c_inside_the_sampler_prints_no_traceback(tiny, monkeypatch, capfd):
    """Session 31's probe: a coverage run interrupted while the kernel ran printed emcee's traceback and
    the walkers' array (emcee reports any exception from inside its target before re-raising it). The
    interrupt now ends the step and is raised from our loop: KeyboardInterrupt, and nothing printed."""
    problem, fit = tiny
    calls = []
    original = LogPosterior.__call__

    def stopping(self, X):   # the third half-ensemble of 8 walkers: inside emcee's stretch move
        calls.append(len(X))
        if calls.count(8) == 3:
            raise KeyboardInterrupt
        return original(self, X)

    monkeypatch.setattr(LogPosterior, "__call__", stopping)
    capfd.readouterr()
    with pytest.raises(KeyboardInterrupt):
        sample(problem, walkers=16, steps=30, burn=10, seed=3, fit=fit)
    out, err = capfd.readouterr()
    assert "emcee" not in out + err and "Traceback" not in out + err, (out, err)
    assert calls.count(8) <= 4   # it stopped at the end of that step (two calls a step), not at the chain's end


def test_log_posterior_is_minus_half_chi2_inside_the_bounds(tiny):
    """The log posterior is -chi2/2 of the problem's objective inside the bounds (the same numbers,
    to round-off) and -inf outside them."""
    problem, fit = tiny
    lp = LogPosterior(problem)
    X = np.vstack([fit.x, fit.x + 0.01, fit.x])
    X[2, 0] = problem.model.bounds()[0, 1] + 1.0
    out = lp(X)
    assert out[:2] == pytest.approx(-0.5 * problem.objective(X[:2]), rel=1e-12)
    assert out[2] == -np.inf


def test_split_rhat_on_known_chains():
    """Split R-hat of independent Gaussian draws is 1 within 0.01 (4 groups of 4000 draws: its
    sampling error is ~1/n); with one walker half shifted by 1 sd it is far above 1.01 (about
    sqrt(1 + 0.25 x 4/3) = 1.15 for a between-group variance of 1/3)."""
    rng = np.random.default_rng(0)
    chain = rng.standard_normal((400, 40, 2))
    assert np.all(np.abs(split_rhat(chain) - 1) < 0.01)
    chain[:, :20, 1] += 1.0
    r = split_rhat(chain)
    assert abs(r[0] - 1) < 0.01 and r[1] > 1.1


@pytest.mark.parametrize("walkers,steps,burn,message", [
    (7, 100, 10, "--walkers: must be even"), (4, 100, 10, "at least 8 (twice the 4 parameters)"),
    (None, 1, 0, "--steps"), (None, 100, 99, "--burn"), (None, 100, -1, "--burn"),
    (None, 100, 10, "--moves: must be one of"), (None, 100, 10, "--coords: must be one of"),
    (None, 100, 10, "separation replaces e_n"),
    (None, 500, 1000, "(the default burn-in; with --steps 500 give a smaller --burn, or at least 1002 --steps)")])
def test_bad_options_are_named(walkers, steps, burn, message):
    """Bad sampler options raise InputError naming the option (exit 2 through the CLI); a
    separation coordinate on a case without e_n as a parameter is refused; too few --steps for the
    default burn-in (which the user did not give) says so and how to mend it."""
    from workbench.errors import InputError

    moves = "walk" if "--moves" in message else "stretch"
    coords = {"--coords: must be one of": "logs", "separation replaces e_n": "separation"}.get(message, "params")
    with pytest.raises(InputError) as e:
        check_options(4, walkers, steps, burn, moves, coords, ["A.speed_kmh", "B.speed_kmh", "A.friction", "e_t"])
    assert message in str(e.value)


def test_cli_bad_options_exit_2_and_write_nothing(tmp_path, capsys):
    """`workbench posterior` with an odd walker count, burn-in as long as the chain, or a chain too
    big to keep in memory (10^6 walkers x 100 steps asked for 9 GB before the limit
    posterior.MAX_CHAIN_NUMBERS): exit 2, one line naming the option, no traceback, no output folder."""
    out = tmp_path / "post"
    for extra, named in ((["--walkers", "21"], "--walkers"), (["--steps", "50", "--burn", "50"], "--burn"),
                         (["--seed", "-1"], "--seed"), (["--walkers", "1000000", "--steps", "100", "--burn", "10"], "--walkers")):
        assert main(["posterior", str(TRACKED), "--out", str(out), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "error" in err[0] and named in err[0], err
    assert not out.exists()


def test_cli_writes_the_four_files(tmp_path, capsys):
    """`workbench posterior` on the tracked case (ten parameters, data from its [truth]) with a tiny
    chain writes posterior.json (with every vehicle's speed and delta-V), chain.npz of the asked
    shape and both figures; a chain this short is reported as not converged, on stderr and in the
    JSON's warnings."""
    out = tmp_path / "post"
    rc = main(["posterior", str(TRACKED), "--out", str(out), "--walkers", "20", "--steps", "40", "--burn", "10",
               "--estimator", "scipy.least_squares", "--max-evals", "300"])
    assert rc == 0
    io = capsys.readouterr()
    d = json.loads((out / "posterior.json").read_text())
    assert set(d["speeds_kmh"]) == {"A", "B"} and d["speeds_kmh"]["A"]["fixed"]
    assert set(d["delta_v_kmh"]) == {"A", "B"}
    assert any("autocorrelation times" in w for w in d["warnings"]) and "autocorrelation times" in io.err
    npz = np.load(out / "chain.npz")
    assert npz["chain"].shape == (40, 20, 10) and list(npz["names"]) == list(d["parameters"])
    for f in ("convergence.png", "corner.png"):
        assert (out / f).stat().st_size > 10_000
    assert "delta-V" in io.out and "convergence" in io.out


def test_separation_coords_round_trip_and_jacobian():
    """`--coords separation` samples s = e_n |g_n| instead of e_n (workbench/fit/posterior.py,
    SeparationCoords). On the 15-parameter nuisance case at 20 random candidates inside the bounds:
    to_params(from_params(X)) is X to round-off, and the log Jacobian it adds to the density equals
    log |det dX/dY| from a central-difference Jacobian of the whole map (an independent computation;
    step 1e-6 of each coordinate's range: the map is smooth there, so the finite-difference error is
    ~1e-10 relative, far below the 1e-6 tolerance; a missing or inverted Jacobian, log g_n vs -log
    g_n with g_n ~ 2-15 m/s, is off by at least 1). The closing speed does not depend on e_n (so
    the map is a bijection for fixed other parameters): changing e_n leaves it unchanged, and it is
    the |g_n| the impact model itself reports (CaseModel.impact, an independent computation of the
    same closing velocity; 1e-9 m/s: the same arithmetic in another order)."""
    from workbench.fit.posterior import SeparationCoords

    problem = CaseProblem(load_case(ROOT / "experiments" / "cases" / "front-to-rear-tracked-nuisance.toml"), "gim",
                          "wls")
    t = SeparationCoords(problem)
    b = problem.model.bounds()
    rng = np.random.default_rng(1)
    X = b[:, 0] + (b[:, 1] - b[:, 0]) * rng.uniform(0.2, 0.8, (20, len(b)))
    Y = t.from_params(X)
    back, log_jac = t.to_params(Y)
    assert np.allclose(back, X, rtol=1e-12, atol=1e-12)
    X2 = X.copy()
    X2[:, t.j] *= -0.5
    assert np.array_equal(t.closing(X2), t.closing(X))
    impact, _ = problem.model.impact(problem.model.value_matrix(X))
    np.testing.assert_allclose(t.closing(X), np.maximum(np.abs(impact.g_n), 0.1), rtol=0, atol=1e-9)
    p = len(b)
    h = 1e-6 * (b[:, 1] - b[:, 0])
    for k in range(len(Y)):
        J = np.empty((p, p))
        for i in range(p):
            up, dn = Y[k].copy(), Y[k].copy()
            up[i] += h[i]
            dn[i] -= h[i]
            J[:, i] = (t.to_params(up[None])[0][0] - t.to_params(dn[None])[0][0]) / (2 * h[i])
        assert log_jac[k] == pytest.approx(np.log(abs(np.linalg.det(J))), abs=1e-6)


@pytest.mark.parametrize("moves", ["stretch", "de", "mix"])
def test_moves_recover_a_strongly_correlated_gaussian(moves):
    """Each `--moves` mixture (emcee_moves), vectorised as `sample` runs it, recovers a 4-D Gaussian
    with unit variances and correlation 0.99 between coordinates 0 and 1 (the kind of ridge the
    speeds make): the sample means within 0.15 of 0 and the variances and that correlation within
    the tolerances below. Reference values: the target's own mean and covariance (exact). 32
    walkers x 3000 steps, 1000 burn-in: ~64,000 draws with tau ~ 20-60 steps, so ~1,000+
    independent ones, and the Monte Carlo error of a mean is ~0.03, of a variance ~0.05; the
    tolerances are ~3-5 such errors. A move that samples the wrong target (e.g. a missing
    Metropolis factor of the snooker move) misses the variances by far more."""
    import emcee

    from workbench.fit.posterior import emcee_moves

    cov = np.eye(4)
    cov[0, 1] = cov[1, 0] = 0.99
    prec = np.linalg.inv(cov)

    def log_p(X):
        return -0.5 * np.einsum("ij,jk,ik->i", X, prec, X)

    rng = np.random.default_rng(0)
    sampler = emcee.EnsembleSampler(32, 4, log_p, vectorize=True, moves=emcee_moves(moves))
    sampler.random_state = np.random.RandomState(5).get_state()
    sampler.run_mcmc(0.1 * rng.standard_normal((32, 4)), 3000)
    s = sampler.get_chain(discard=1000, flat=True)
    assert np.all(np.abs(s.mean(axis=0)) < 0.15), s.mean(axis=0)
    assert np.allclose(s.var(axis=0), 1.0, atol=0.2), s.var(axis=0)
    assert np.corrcoef(s[:, 0], s[:, 1])[0, 1] == pytest.approx(0.99, abs=0.005)


def test_posterior_of_a_case_with_alternatives_says_it_samples_one(tiny, tmp_path):
    """A case with [[alternatives]]: the posterior samples the case's own configuration only and
    says so among its warnings (the profile over alternatives is `workbench speed`'s)."""
    from workbench.cases.case import Alternative

    problem, fit = tiny
    case = dataclasses.replace(problem.case, alternatives=(Alternative("other", tmp_path / "other.toml", 0.3),))
    res = sample(CaseProblem(case, "gim", "wls"), walkers=16, steps=30, burn=10, seed=0, fit=fit)
    assert any("1 discrete alternatives" in w and "own configuration only" in w for w in res.warnings)
    res = sample(problem, walkers=16, steps=30, burn=10, seed=0, fit=fit)
    assert not any("alternatives" in w for w in res.warnings)


def test_progress_by_default_and_quiet_silences_it(tmp_path, capsys):
    """A posterior runs for minutes (3000 steps by default) and said nothing unless `--progress` was
    given. Now the best fit's start and end lines and the steps' bar go to stderr by default;
    `--quiet` leaves stderr with the warnings alone (this chain is too short: its convergence
    warning stays, it is not progress)."""
    args = ["--walkers", "20", "--steps", "30", "--burn", "10", "--estimator", "scipy.least_squares",
            "--max-evals", "200"]
    assert main(["posterior", str(TRACKED), "--out", str(tmp_path / "a"), *args]) == 0
    err = capsys.readouterr().err
    assert "best fit (scipy.least_squares" in err and "best fit chi2" in err and "30/30" in err, err
    assert main(["posterior", str(TRACKED), "--out", str(tmp_path / "b"), "--quiet", *args]) == 0
    err = capsys.readouterr().err
    assert "best fit" not in err and "30/30" not in err and "autocorrelation times" in err, err


def test_a_parameter_the_walkers_never_move_is_named_not_a_nan_tau(monkeypatch):
    """A chain column that never changes has no autocorrelation time (emcee's estimator divides 0 by 0:
    NaN, with a numpy RuntimeWarning on the terminal, and the message said "tau up to nan steps").
    Built by hand: walker chains of white noise (tau about 1, an independent draw per step) beside
    one column held at a value: the held parameter is named, the convergence message quotes the
    largest finite tau, and no RuntimeWarning escapes."""
    import types
    import warnings

    import emcee

    from workbench.fit import adequacy
    from workbench.fit.posterior import posterior_warnings

    monkeypatch.setattr(adequacy, "answer_warnings", lambda problem, x: [])   # the stand-in has no simulation
    monkeypatch.setattr(adequacy, "bound_warnings", lambda names, x, bounds, case=None: [])   # nor bounds
    rng = np.random.default_rng(0)
    chain = rng.normal(size=(400, 16, 2))
    chain[:, :, 1] = 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(invalid="ignore", divide="ignore"):
            tau = emcee.autocorr.integrated_time(chain[100:], tol=0, quiet=True)
    assert np.isfinite(tau[0]) and tau[0] < 3 and np.isnan(tau[1])
    res = types.SimpleNamespace(problem=types.SimpleNamespace(case=types.SimpleNamespace(alternatives=[], priors={}),
                                                              n_residuals=20, names=["e_n", "A.friction"],
                                                              model=types.SimpleNamespace(bounds=lambda: None)),
                                chain=chain, burn=100, tau=tau, names=["e_n", "A.friction"], derived={},
                                rhat=np.array([1.0, 1.0]), acceptance=np.full(16, 0.3),
                                fit=types.SimpleNamespace(chi2=18.0, x=np.zeros(2)))
    w = posterior_warnings(res)
    assert any(m.startswith("the chain of A.friction has no autocorrelation time: no walker moved it") for m in w), w
    assert not any("nan" in m for m in w), w
    # probe (session 29): a column that walkers do move, but one walker never did in a short chain,
    # has no tau either (that walker's 0 / 0); it was reported as pinned, "no walker moved it"
    chain[:, :, 1] = rng.normal(size=(400, 16))
    chain[100:, 0, 1] = 0.5
    with np.errstate(invalid="ignore", divide="ignore"):
        res.tau = emcee.autocorr.integrated_time(chain[100:], tol=0, quiet=True)
    assert np.isnan(res.tau[1])
    w = posterior_warnings(res)
    assert not any("no walker moved it" in m for m in w), w
    assert any(m.startswith("the chain of A.friction has no autocorrelation time although walkers moved it") for m in w), w


def test_the_acceptance_fraction_is_of_the_chain_after_burn_in():
    """Session 28's posterior probe: the reported acceptance was emcee's, which counts the burn-in, so
    a chain that accepted less after it passed the 0.15-0.6 check (RICSAC-7: 0.159 reported, 0.142
    after the burn-in). Reference, by construction: walkers that move at every step of the burn-in and
    then at every k-th step only accept 1/k of the post-burn steps; and on a real emcee run without
    burn-in the fraction equals emcee's own to one step in the run (its first step, from the start
    positions, is not in the chain)."""
    import emcee

    from workbench.fit.posterior import post_burn_acceptance

    rng = np.random.default_rng(3)
    steps, burn, walkers = 200, 50, 6
    chain = np.cumsum(rng.standard_normal((steps, walkers, 2)), axis=0)
    for t in range(burn, steps):                      # after burn-in: a move only every 4th step
        if (t - burn) % 4:
            chain[t] = chain[t - 1]
    np.testing.assert_allclose(post_burn_acceptance(chain, burn), 0.25, atol=1.0 / (steps - burn))
    sampler = emcee.EnsembleSampler(8, 2, lambda x: -0.5 * float(x @ x))
    sampler.random_state = np.random.RandomState(5).get_state()
    sampler.run_mcmc(np.random.default_rng(5).standard_normal((8, 2)), 300)
    ours = post_burn_acceptance(sampler.get_chain(), 0)
    assert np.all(np.abs(ours * 299 - sampler.acceptance_fraction * 300) <= 1.0 + 1e-9)


def test_the_posterior_says_what_speed_says_of_the_fit_it_starts_from(monkeypatch):
    """Session 28's posterior probe: on RICSAC-7 (12 parameters, 12 residuals) `posterior` gave neither
    the "no degrees of freedom" warning nor the parameters held by a bound, which `speed` prints for
    the same best fit. A stand-in result with as many parameters as residuals and one parameter at a
    bound (adequacy.bound_warnings stubbed to say so: its own tests are in test_plausibility) gets both."""
    import types

    from workbench.fit import adequacy
    from workbench.fit.posterior import posterior_warnings

    monkeypatch.setattr(adequacy, "answer_warnings", lambda problem, x: [])
    monkeypatch.setattr(adequacy, "bound_warnings", lambda names, x, bounds, case=None: ["A.friction = 1 is at its bound"])
    rng = np.random.default_rng(1)
    res = types.SimpleNamespace(problem=types.SimpleNamespace(case=types.SimpleNamespace(alternatives=[], priors={}),
                                                              n_residuals=2, names=["e_n", "A.friction"],
                                                              model=types.SimpleNamespace(bounds=lambda: None)),
                                chain=rng.normal(size=(400, 16, 2)), burn=100, tau=np.array([1.0, 1.0]),
                                names=["e_n", "A.friction"], rhat=np.array([1.0, 1.0]), acceptance=np.full(16, 0.3),
                                derived={},
                                fit=types.SimpleNamespace(chi2=1.0, x=np.zeros(2)))
    w = posterior_warnings(res)
    assert any("no degrees of freedom are left" in m for m in w), w
    assert "the best fit: A.friction = 1 is at its bound" in w
    # and, as speed does, each sampled speed's 95 % ends are checked against the approach (session 35's probe
    # 3; the rule's own test is in test_alternatives): asked of the equal-tailed 2.5 and 97.5 % quantiles
    asked = []
    monkeypatch.setattr(adequacy, "end_approach_warnings", lambda case, names, x, name, ends: asked.append((name, ends))
                        or [f"{name}: unreachable"])
    res.names, res.derived = ["e_n", "A.speed_kmh"], {"A.speed_kmh": np.linspace(40.0, 60.0, 4001), "A.delta_v_kmh": np.ones(3)}
    assert "A.speed_kmh: unreachable" in posterior_warnings(res)
    ((name, ends),) = asked
    assert name == "A.speed_kmh" and list(ends.values()) == pytest.approx([40.5, 59.5])
    # a speed sampled in mph: asked by its own name, the km/h quantiles in mph (1 mph = 1.609344 km/h, exact)
    asked.clear()
    res.names = ["e_n", "A.speed_mph"]
    assert "A.speed_mph: unreachable" in posterior_warnings(res)
    ((name, ends),) = asked
    assert name == "A.speed_mph" and list(ends.values()) == pytest.approx([40.5 / 1.609344, 59.5 / 1.609344])


def test_the_benchmark_refuses_bad_sampler_options_before_its_best_fit():
    """benchmarks/bench_posterior.py checks --walkers as the command does (check_options), before the best fit's
    3000 evaluations: a usage error, exit 2 (it was a traceback after the fit, session 33's probe)."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_posterior.py"), "--walkers", "3"],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 2, out.stderr
    assert "--walkers: must be even and at least 30" in out.stderr and "Traceback" not in out.stderr


def test_the_acceptance_warning_allows_the_stretch_moves_own_acceptance_in_few_dimensions():
    """Session 34's probe: a healthy two-parameter posterior (acceptance 0.72) was warned of as "stuck or
    badly scaled": emcee's stretch move accepts more in few dimensions. Reference: emcee itself on a
    standard normal (32 walkers, 2000 steps, seed 0) in 1-3 dimensions, an independent run of the move:
    its acceptance lies within 0.03 of STRETCH_IDEAL_ACCEPTANCE (Monte Carlo spread at this length about
    0.01) and inside acceptance_range, which stays (0.15, 0.6) from five parameters up."""
    import emcee

    from workbench.fit.posterior import ACCEPTANCE_RANGE, STRETCH_IDEAL_ACCEPTANCE, acceptance_range

    for n in (1, 2, 3):
        sampler = emcee.EnsembleSampler(32, n, lambda x: -0.5 * np.sum(x * x, axis=1), vectorize=True)
        sampler.random_state = np.random.RandomState(0).get_state()
        sampler.run_mcmc(np.random.default_rng(0).standard_normal((32, n)), 2000, progress=False)
        acc = float(sampler.acceptance_fraction.mean())
        assert abs(acc - STRETCH_IDEAL_ACCEPTANCE[n]) < 0.03, (n, acc)
        lo, hi = acceptance_range(n)
        assert lo <= acc <= hi and acc > ACCEPTANCE_RANGE[1], (n, acc, hi)   # warned of before
    assert acceptance_range(5) == acceptance_range(15) == ACCEPTANCE_RANGE


def test_a_speed_sampled_in_mph_is_printed_in_mph_too(tmp_path, capsys):
    """Session 38 left alone: `posterior` printed every speed in km/h where `speed` prints a case's mph.
    The tracked case with B's impact speed sampled in mph (12.4 mph written, bounds 5-25 mph): the terminal
    gives B's speed in mph beside the km/h line, and the two medians agree by the definition of the mph
    (1 mph = 1.609344 km/h exactly; the km/h line is the impact model's speed, the mph one the sampled
    parameter, so only rounding to the printed 0.1 separates them). A, sampled in km/h, gets no mph line."""
    import re
    import shutil

    text = TRACKED.read_text()
    assert text.count("speed_kmh = 20.0") == text.count("\n[parameters]") == text.count("\n[truth]") == 1
    text = text.replace("speed_kmh = 20.0", "speed_mph = 12.4").replace(
        "\n[parameters]", '\n[parameters]\n"B.speed_mph" = [5.0, 25.0]  #').replace(
        "\n[truth]", '\n[truth]\n"B.speed_mph" = 12.4  #')
    shutil.copy(TRACKED.with_name("front-to-rear-tracked.trajectory.csv"), tmp_path)
    case = tmp_path / "mph.toml"
    case.write_text(text)
    assert main(["posterior", str(case), "--out", str(tmp_path / "post"), "--walkers", "24", "--steps", "30",
                 "--burn", "10", "--estimator", "scipy.least_squares", "--max-evals", "300", "--quiet"]) == 0
    out = capsys.readouterr().out
    kmh = float(re.search(r"B impact speed: ([0-9.]+) km/h", out).group(1))
    mph = float(re.search(r"impact speed in the case's mph: ([0-9.]+) mph", out).group(1))
    assert mph * 1.609344 == pytest.approx(kmh, abs=0.05 * 1.609344 + 0.05)
    assert out.count("in the case's mph") == 1


def test_a_case_with_one_unknown_draws_its_corner_plot(tmp_path, capsys):
    """Session 41's probe: a case whose only unknown is one speed sampled its whole chain, then exit 1
    (`'Axes' object is not subscriptable`: corner's truth lines on a single panel) and wrote nothing. The
    single-car slide with only A.speed_kmh free: exit 0 and the four files. The terminal's intervals: to 0.1
    a narrow 68 % and 95 % read alike ([89.9, 90.1] both); each printed end is now within a hundredth of its
    interval's width of posterior.json's value (and within 0.05 where the width is 1 km/h or more)."""
    import re

    import shutil

    src = ROOT / "experiments" / "cases" / "one-vehicle"
    text = (src / "single-car-slide.toml").read_text()
    shutil.copy(src / "single-car-slide.trajectory.csv", tmp_path)
    start, end = text.index("\n[parameters]"), text.index("\n[[observations.rest]]")
    case = tmp_path / "one.toml"
    case.write_text(text[:start] + '\n[parameters]\n"A.speed_kmh" = [40.0, 130.0]\n\n[truth]\n"A.speed_kmh" = 90.0\n'
                    + text[end:])
    out = tmp_path / "post"
    assert main(["posterior", str(case), "--out", str(out), "--walkers", "8", "--steps", "60", "--burn", "20",
                 "--estimator", "scipy.least_squares", "--max-evals", "200"]) == 0, capsys.readouterr().err
    for f in ("posterior.json", "chain.npz", "convergence.png", "corner.png"):
        assert (out / f).exists(), f
    printed = capsys.readouterr().out
    line = next(x for x in printed.splitlines() if "A initial speed" in x)
    d = json.loads((out / "posterior.json").read_text())["speeds_kmh"]["A"]
    for level in ("68", "95"):
        lo, hi = d[f"interval_{level}"]
        shown = re.search(rf"{level} % \[([0-9.]+), ([0-9.]+)\]", line)
        tol = 0.05 if hi - lo >= 1 else 0.01 * (hi - lo)   # (half a printed digit: 0.05, or 0.005 of the width)
        assert shown and float(shown.group(1)) == pytest.approx(lo, abs=tol + 1e-9), line
        assert float(shown.group(2)) == pytest.approx(hi, abs=tol + 1e-9), line
