"""The posterior of a case's parameters by ensemble MCMC (``workbench posterior``).

The profile intervals of :mod:`workbench.fit.speed` answer "which speeds fit the data?" one
speed at a time, by refitting the rest; the posterior answers it for every parameter at once and
for anything computed from them (delta-V), with every unknown, nuisance parameters included,
integrated over rather than optimised. Likelihood and priors are the wls objective's: with the
weighted residuals r(x) of :class:`~workbench.fit.objective.CaseProblem` (rest positions,
delta-v, tracked points over their sigmas, and the case's Gaussian ``[priors]`` as residuals),

    log p(x | data) = -chi2(x) / 2 + const   inside the ``[parameters]`` bounds, -inf outside,

so a parameter without a Gaussian prior has the uniform prior of its bounds. A candidate the
problem penalises (vehicles not approaching, non-finite numbers) is outside the support.

Sampler: emcee's affine-invariant ensemble (Goodman & Weare 2010, "Ensemble samplers with affine
invariance", Comm. App. Math. Comp. Sci. 5, 65; Foreman-Mackey et al. 2013, PASP 125, 306) with
``vectorize=True``: the stretch move updates the walkers in two halves, each against the other,
and each half is ONE call of the log-posterior, i.e. one batch through the compiled residual
kernel (:mod:`workbench.fit.residual_kernel`) - two batches of W/2 candidates per step, never one
simulation per call. Walkers start in a small ball around the least-squares best fit
(:func:`workbench.fit.search.best_fit`): a tenth of the Laplace approximation's spread (the
Gauss-Newton covariance of the residual Jacobian, regularised so that a direction the data do not
see still gets a spread), redrawn where a start falls outside the support.

Options (``--moves``, ``--coords``): emcee's differential-evolution moves (DEMove, and the
snooker move DESnookerMove; ter Braak & Vrugt 2008, "Differential Evolution Markov Chain with
snooker updater and fewer chains", Stat. Comput. 18, 435) alone or mixed with the stretch move,
as the emcee docs suggest for correlated posteriors; each is a red-blue move, so its walker
subsets are still one batch each. And sampling coordinates in which e_n is replaced by the normal
separation speed (:class:`SeparationCoords`): tracked post-impact motion pins the separation
speed, so the speed-restitution ridge e_n = s / g_n, curved in (speed, e_n), is straight in
(speed, s), which costs an affine-invariant move nothing.

Convergence (``posterior.json``, ``convergence.png``): emcee's integrated autocorrelation time
tau per parameter (Sokal's windowed estimator, as in emcee's ``get_autocorr_time``); the chain
after burn-in should be longer than 50 tau (emcee's own rule of thumb, the ``tol`` of
``get_autocorr_time``), else a warning. The acceptance fraction per walker after burn-in
(:func:`post_burn_acceptance`; 0.2-0.5 is healthy for the stretch move). Split R-hat (Gelman et al., Bayesian Data Analysis, 3rd ed., sec. 11.4):
the post-burn chain cut into four groups, two walker halves by two time halves; R-hat near 1
(below 1.01, Vehtari et al. 2021) says the groups agree.

Derived quantities: each vehicle's impact speed (a parameter's samples, or its fixed value) and
delta-V (the change of its CG velocity in the impact: the impact model on all samples in one
batch, :meth:`~workbench.physics.model.CaseModel.impact`), reported as medians with equal-tailed
68 % and 95 % credible intervals.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from workbench.cases.addressing import KMH, unit_of
from workbench.errors import InputError, Problem
from workbench.fit.objective import PENALTY_RESIDUAL, CaseProblem
from workbench.fit.search import BestFit, best_fit
from workbench.physics.impact import point_velocity
from workbench.physics.numba_cache import compiled_call

#: option defaults, stated once here (cli.py reads them)
WALKERS_PER_PARAMETER = 4
MIN_WALKERS = 32
STEPS = 3000
BURN = 1000
#: the chain after burn-in should be at least this many autocorrelation times long
MIN_TAU_MULTIPLE = 50
#: start ball: this fraction of the Laplace approximation's standard deviations
BALL = 0.1
#: the chain is kept in memory: at most this many numbers (walkers x steps x parameters, 8 bytes
#: each: 400 MB; the longest run measured, 48 x 40,000 x 15, is 29 million); 10^6 walkers x 100
#: steps asked for 9 GB before any step
MAX_CHAIN_NUMBERS = 50_000_000
#: split R-hat above this warns (Vehtari et al. 2021)
RHAT_LIMIT = 1.01
#: the mean acceptance fraction outside which the sampler is warned of (and the figure's shaded band), for
#: five parameters or more; fewer: see acceptance_range
ACCEPTANCE_RANGE = (0.15, 0.6)
#: emcee's stretch move on a well-scaled standard normal of 1-4 dimensions accepts this share (measured in
#: session 34: 32 walkers x 3000 steps, three seeds each, 0.80-0.81, 0.71-0.72, 0.65, 0.59; 0.55 at 5): a
#: higher acceptance in few dimensions is the move's own, not a stuck ensemble (two-parameter cases were
#: warned of at 0.72: session 34's probe)
STRETCH_IDEAL_ACCEPTANCE = {1: 0.81, 2: 0.72, 3: 0.65, 4: 0.59}


def acceptance_range(n_params: int) -> tuple[float, float]:
    """The mean acceptance outside which the sampler is warned of: ACCEPTANCE_RANGE, its upper end raised
    to 0.05 above the stretch move's acceptance on an ideal posterior of that dimension where that is more."""
    lo, hi = ACCEPTANCE_RANGE
    return lo, max(hi, STRETCH_IDEAL_ACCEPTANCE.get(n_params, 0.0) + 0.05)
#: credible levels, percent -> (lower, upper) quantiles (equal-tailed)
QUANTILES = {"68": (0.15865525393145707, 0.8413447460685429), "95": (0.025, 0.975)}
#: the ``--moves`` choices: emcee move mixtures, each (move class name, keyword arguments, weight)
MOVES = {
    "stretch": [("StretchMove", {}, 1.0)],
    # differential evolution (ter Braak & Vrugt 2008): 80 % DE, 20 % snooker, emcee's docs' mixture
    "de": [("DEMove", {}, 0.8), ("DESnookerMove", {}, 0.2)],
    "mix": [("StretchMove", {}, 0.5), ("DEMove", {}, 0.4), ("DESnookerMove", {}, 0.1)],
}
DEFAULT_MOVES = "stretch"
#: the ``--coords`` choices: the parameters themselves, or e_n replaced by the separation speed
COORDS = ("params", "separation")
DEFAULT_COORDS = "params"
#: m/s: the closing speed that scales e_n is floored here (a candidate barely approaching)
MIN_CLOSING = 0.1


def emcee_moves(name: str) -> list:
    """The emcee move list of a ``--moves`` choice (fresh objects: moves keep no state we share)."""
    import emcee

    return [(getattr(emcee.moves, cls)(**kw), w) for cls, kw, w in MOVES[name]]


def default_walkers(n_params: int) -> int:
    """At least MIN_WALKERS and 4 per parameter, even (the stretch move splits them in halves)."""
    w = max(MIN_WALKERS, WALKERS_PER_PARAMETER * n_params)
    return w + (w % 2)


class LogPosterior:
    """log p(x | data) of a problem, for a batch of candidates: ``self(X)`` (N, P) -> (N,).

    ``calls`` and ``rows`` count the batches and candidates evaluated (each call is one batch
    through the compiled kernel, for the candidates inside the bounds)."""

    def __init__(self, problem: CaseProblem):
        self.problem = problem
        b = problem.model.bounds()
        self.lower, self.upper = b[:, 0], b[:, 1]
        self.calls = 0
        self.rows = 0

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        self.calls += 1
        self.rows += X.shape[0]
        out = np.full(X.shape[0], -np.inf)
        inside = np.all((X >= self.lower) & (X <= self.upper), axis=1)
        if inside.any():
            r = self.problem.residuals(X[inside])
            valid = ~np.all(r == PENALTY_RESIDUAL, axis=1)
            out[inside] = np.where(valid, -0.5 * np.einsum("ij,ij->i", r, r), -np.inf)
        return out


class SeparationCoords:
    """Sampling coordinates y = x with e_n replaced by s = e_n |g_n(x)|, the normal separation speed
    (m/s) that the impact model produces (Ishikawa: g_n' = -e_n g_n).

    Why: tracked post-impact motion pins the separation speed, not e_n, so with the closing speed
    g_n free along the speed ridge the posterior lies on the hyperbola e_n = s / g_n, which the
    affine-invariant moves cannot follow; in (.., s) the ridge is straight. g_n is the closing
    velocity of the impact centre along the impact normal (vehicle 0's point minus vehicle 1's, as
    in impact_models/_rigid.frame), computed from every parameter except e_n, so the map is a
    bijection for fixed other parameters, with Jacobian |d e_n / d s| = 1 / |g_n|; the sampled
    density is p(x(y)) / |g_n| (floored at MIN_CLOSING m/s, which keeps the map invertible). Any
    positive scale would be exact; this one is what straightens the ridge. Samples are mapped back
    to the parameters before anything is reported."""

    def __init__(self, problem: CaseProblem):
        self.model = problem.model
        self.j = problem.names.index("e_n")

    def closing(self, X: np.ndarray) -> np.ndarray:
        """|g_n| (m/s) of candidates X (parameter units): e_n's column is not used."""
        m = self.model
        c = m._cols
        v = m.value_matrix(X)
        speed, course, w = v[:, c["speed"]], v[:, c["course"]], v[:, c["yaw_rate"]]
        centre, normal = v[:, c["centre"]], v[:, c["normal"]]
        vel = np.stack([speed * np.cos(course), speed * np.sin(course)], -1)     # (N, 2, 2) CG velocities
        u = point_velocity(vel, w, centre[:, None, :] - m.cg[None, :, :])         # impact centre's, per vehicle
        g = u[:, 0] - u[:, 1]
        return np.maximum(np.abs(g[:, 0] * np.cos(normal) + g[:, 1] * np.sin(normal)), MIN_CLOSING)

    def to_params(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X, log |dX/dY|) of sampling coordinates Y (N, P)."""
        X = np.array(Y, dtype=float)
        g = self.closing(X)
        X[:, self.j] = Y[:, self.j] / g
        return X, -np.log(g)

    def from_params(self, X: np.ndarray) -> np.ndarray:
        Y = np.array(X, dtype=float)
        Y[:, self.j] = X[:, self.j] * self.closing(X)
        return Y


class CoordsPosterior:
    """The log posterior in sampling coordinates: log p(x(y)) + log |dx/dy|, one batch per call."""

    def __init__(self, log_post: LogPosterior, coords: SeparationCoords):
        self.log_post, self.coords = log_post, coords

    def __call__(self, Y: np.ndarray) -> np.ndarray:
        X, log_jac = self.coords.to_params(np.atleast_2d(Y))
        return self.log_post(X) + log_jac


def start_ball(problem: CaseProblem, log_post: LogPosterior, x: np.ndarray, n: int, rng) -> np.ndarray:
    """``n`` starts around ``x``: BALL x the Laplace spread, inside the support (redrawn, then shrunk)."""
    from workbench.fit.identifiability import observation_jacobian

    b = problem.model.bounds()
    span = b[:, 1] - b[:, 0]
    jac = observation_jacobian(problem, x)                               # (R_obs, P), per unit of range
    prior = np.zeros((len(problem.prior_index), len(x)))
    prior[np.arange(len(problem.prior_index)), problem.prior_index] = span[problem.prior_index] / problem.prior_sd
    J = np.vstack([jac, prior])
    # a weak regulariser (sd of half the range) keeps a direction the data do not see from a zero spread
    cov = np.linalg.inv(J.T @ J + np.eye(len(x)) / 0.5 ** 2)
    L = np.linalg.cholesky(0.5 * (cov + cov.T)) * span[:, None]
    out = np.empty((n, len(x)))
    todo = np.arange(n)
    scale = BALL
    for attempt in range(40):
        out[todo] = x + scale * rng.standard_normal((len(todo), len(x))) @ L.T
        out[todo] = np.clip(out[todo], b[:, 0], b[:, 1])
        todo = todo[~np.isfinite(log_post(out[todo]))]
        if not len(todo):
            return out
        if attempt % 10 == 9:
            scale /= 10
    raise RuntimeError("could not place the walkers: the best fit's neighbourhood is outside the support")


def post_burn_acceptance(chain: np.ndarray, burn: int) -> np.ndarray:
    """The acceptance fraction per walker after burn-in, (walkers,): the share of its post-burn steps
    at which it moved (a continuous proposal never lands where it was). Why not emcee's
    ``acceptance_fraction``: it counts the burn-in too, where a sampler still finding the posterior
    accepts more (RICSAC-7: 0.159 with the burn-in, inside the 0.15-0.6 band, 0.142 after it)."""
    seg = chain[max(burn - 1, 0):]
    moved = np.any(seg[1:] != seg[:-1], axis=2)
    return moved.mean(axis=0) if len(moved) else np.zeros(chain.shape[1])


def split_rhat(chain: np.ndarray) -> np.ndarray:
    """Split R-hat per parameter of a post-burn chain (steps, walkers, P): four groups, two walker
    halves by two time halves, each group's samples pooled (Gelman et al., BDA3 sec. 11.4)."""
    s, w, _ = chain.shape
    hs, hw = s // 2, w // 2
    groups = [chain[a:a + hs, c:c + hw].reshape(hs * hw, -1) for a in (0, hs) for c in (0, hw)]
    n = hs * hw
    means = np.array([g.mean(axis=0) for g in groups])
    within = np.mean([g.var(axis=0, ddof=1) for g in groups], axis=0)
    between = n * means.var(axis=0, ddof=1)
    var_plus = (n - 1) / n * within + between / n
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(within > 0, np.sqrt(var_plus / within), np.nan)


def credible(samples: np.ndarray) -> dict:
    """Median and equal-tailed 68 % and 95 % credible intervals of 1-D ``samples``."""
    q = np.quantile(samples, [0.5] + [p for lo_hi in QUANTILES.values() for p in lo_hi])
    return {"median": float(q[0]), "interval_68": [float(q[1]), float(q[2])],
            "interval_95": [float(q[3]), float(q[4])]}


@dataclass
class PosteriorResult:
    problem: CaseProblem
    fit: BestFit
    chain: np.ndarray            # (steps, walkers, P), burn-in included
    log_prob: np.ndarray         # (steps, walkers)
    acceptance: np.ndarray       # (walkers,)
    burn: int
    seed: int
    tau: np.ndarray              # (P,) steps, from the post-burn chain
    rhat: np.ndarray             # (P,)
    derived: dict[str, np.ndarray]   # "<id>.speed_kmh" / "<id>.delta_v_kmh" -> samples (km/h)
    fixed: dict[str, bool]           # derived name -> held fixed by the case (not a parameter)
    calls: int
    rows: int
    wall_time_s: float
    tire: str
    estimator: str
    moves: str = DEFAULT_MOVES
    coords: str = DEFAULT_COORDS
    warnings: list[str] = field(default_factory=list)

    @property
    def names(self) -> list[str]:
        return self.problem.names

    @property
    def samples(self) -> np.ndarray:
        """(walkers x (steps - burn), P): the post-burn chain, flattened."""
        return self.chain[self.burn:].reshape(-1, self.chain.shape[2])

    @property
    def converged(self) -> bool:
        n = self.chain.shape[0] - self.burn
        return bool(np.all(np.isfinite(self.tau)) and n >= MIN_TAU_MULTIPLE * np.max(self.tau)
                    and np.all(self.rhat < RHAT_LIMIT))

    def as_dict(self) -> dict:
        from workbench import io

        case = self.problem.case
        n_post = self.chain.shape[0] - self.burn
        flat = self.samples
        out = {
            "case": case.name, "tire_model": self.tire, "estimator": self.estimator, "objective": "wls",
            "seed": self.seed, "provenance": io.provenance(case.sha256),
            "method": f"emcee ensemble sampler ({self.moves} moves, vectorised, sampled in {self.coords} "
                      "coordinates): log posterior = -chi2/2 inside the bounds; medians and equal-tailed credible "
                      "intervals of the post-burn samples",
            "moves": self.moves, "coords": self.coords,
            "walkers": int(self.chain.shape[1]), "steps": int(self.chain.shape[0]), "burn": int(self.burn),
            "n_samples": int(flat.shape[0]), "wall_time_s": self.wall_time_s,
            "log_prob_calls": self.calls, "candidates_evaluated": self.rows,
            "best_fit": {n: float(v) for n, v in zip(self.names, self.fit.x)}, "chi2_best": self.fit.chi2,
            "n_residuals": int(self.problem.n_residuals),
            "parameters": {n: {**credible(flat[:, j]), "unit": unit_of(n)} for j, n in enumerate(self.names)},
            "speed_is": case.speed_is,
            "speeds_kmh": {}, "delta_v_kmh": {},
            "convergence": {
                "tau_steps": {n: _finite(t) for n, t in zip(self.names, self.tau)},
                "tau_max_steps": _finite(np.max(self.tau[np.isfinite(self.tau)], initial=-np.inf)),
                "chain_over_tau": _finite(n_post / np.max(self.tau)) if np.all(self.tau > 0) else None,
                "min_tau_multiple": MIN_TAU_MULTIPLE,
                "acceptance_mean": float(np.mean(self.acceptance)),
                "acceptance_min": float(np.min(self.acceptance)),
                "acceptance_max": float(np.max(self.acceptance)),
                "split_rhat": {n: _finite(r) for n, r in zip(self.names, self.rhat)},
                "split_rhat_max": _finite(np.nanmax(self.rhat)) if np.any(np.isfinite(self.rhat)) else None,
                "converged": self.converged},
            "warnings": list(self.warnings),
        }
        for name, s in self.derived.items():
            vid, what = name.split(".", 1)
            key = "speeds_kmh" if what == "speed_kmh" else "delta_v_kmh"
            d = {**credible(s), "fixed": self.fixed[name]}
            if (m := case.measured_value(name)) is not None:   # (km/h: a measured speed in mph converted)
                d["measured"] = m
                d["measured_in_95"] = bool(d["interval_95"][0] <= m <= d["interval_95"][1])
            if (t := case.truth_value(name)) is not None:   # (km/h: a truth in mph converted)
                d["truth"] = t
            out[key][vid] = d
        return out


def _finite(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def derived_quantities(problem: CaseProblem, samples: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, bool]]:
    """Each vehicle's impact speed and delta-V (km/h) for every sample, the impact model run once on
    all of them (impact speeds that are not parameters are the case's fixed values). A one-vehicle
    case has no impact: its initial speed, and no delta-V."""
    model = problem.model
    v = model.value_matrix(samples)
    _, post = compiled_call(lambda: model.impact(v), model.plugin_fault)   # (numba's cache told apart)
    out, fixed = {}, {}
    cols = model._cols
    for i, veh in enumerate(problem.case.vehicles):
        speed, course = v[:, cols["speed"][i]], v[:, cols["course"][i]]
        before = np.stack([speed * np.cos(course), speed * np.sin(course)], -1)
        out[f"{veh.id}.speed_kmh"] = speed / KMH
        fixed[f"{veh.id}.speed_kmh"] = not any(n in problem.names for n in (f"{veh.id}.speed_kmh",
                                                                            f"{veh.id}.speed_mph"))
        if problem.case.one_vehicle:
            continue
        out[f"{veh.id}.delta_v_kmh"] = np.hypot(*(post[:, i, 3:5] - before).T) / KMH
        fixed[f"{veh.id}.delta_v_kmh"] = False
    return out, fixed


def check_options(n_params: int, walkers: int | None, steps: int, burn: int, moves: str = DEFAULT_MOVES,
                  coords: str = DEFAULT_COORDS, names: list[str] | None = None) -> int:
    """The walker count to use; InputError (exit 2) naming each bad option."""
    problems = []
    if coords not in COORDS:
        problems.append(Problem("", "--coords", f"must be one of {', '.join(COORDS)}, not {coords!r}"))
    elif coords == "separation" and names is not None and "e_n" not in names:
        problems.append(Problem("", "--coords", "separation replaces e_n, which is not a parameter of this case"))
    if moves not in MOVES:
        problems.append(Problem("", "--moves", f"must be one of {', '.join(MOVES)}, not {moves!r}"))
    w = default_walkers(n_params) if walkers is None else walkers
    if walkers is not None and (walkers < 2 * n_params or walkers % 2):
        problems.append(Problem("", "--walkers", f"must be even and at least {2 * n_params} (twice the "
                                f"{n_params} parameters), not {walkers}"))
    if steps < 2:
        problems.append(Problem("", "--steps", f"must be at least 2, not {steps}"))
    if burn < 0 or (steps >= 2 and burn > steps - 2):   # (steps < 2 said above: not again through burn)
        problems.append(Problem("", "--burn", f"must be in [0, steps - 2] = [0, {max(steps - 2, 0)}], not {burn}"
                                + (f" (the default burn-in; with --steps {steps} give a smaller --burn, or at least "
                                   f"{BURN + 2} --steps)" if burn == BURN else "")))
    if not problems and w * steps * n_params > MAX_CHAIN_NUMBERS:
        problems.append(Problem("", "--walkers", f"{w:,} walkers x {steps:,} steps x {n_params} parameters is a chain "
                                f"of {w * steps * n_params:,} numbers, over the limit of {MAX_CHAIN_NUMBERS:,} "
                                f"(kept in memory); fewer walkers or steps (--steps)"))
    if problems:
        raise InputError(problems)
    return w


class _Interruptible:
    """The sampler's target, with Ctrl-C (or SIGTERM) inside it held until the step ends. Why: emcee
    wraps the target, and on any exception there prints a traceback and the walkers' array before it
    re-raises (session 31's probe: a coverage run interrupted inside the kernel printed both, where the
    contract is one line); here the step ends with -inf and the loop in :func:`sample` raises it."""

    def __init__(self, target):
        self.target, self.stopped = target, None

    def __call__(self, x):
        try:
            return self.target(x)
        except KeyboardInterrupt as exc:   # (errors.Terminated is one too)
            self.stopped = exc
            return np.full(len(np.atleast_2d(x)), -np.inf)


def sample(problem: CaseProblem, *, walkers: int | None = None, steps: int = STEPS, burn: int = BURN, seed: int = 0,
           estimator: str = "box_complex", max_evals: int = 3000, fit: BestFit | None = None, n_starts: int = 16,
           scan_values: int = 8, progress: bool = False, moves: str = DEFAULT_MOVES,
           coords: str = DEFAULT_COORDS) -> PosteriorResult:
    """Best fit (unless given), walkers in a ball around it, ``steps`` steps of emcee; the summaries."""
    import emcee

    t0 = time.perf_counter()
    walkers = check_options(len(problem.names), walkers, steps, burn, moves, coords, problem.names)
    if fit is None:
        if progress:
            print(f"best fit ({estimator} polished by least squares, and least squares from {n_starts} starts) ...",
                  file=sys.stderr, flush=True)
        fit = best_fit(problem, estimator, seed, max_evals, n_starts=n_starts, scan_values=scan_values)
        if progress:
            print(f"best fit chi2 {fit.chi2:.2f} ({time.perf_counter() - t0:.0f} s); {steps} steps of {walkers} "
                  "walkers:", file=sys.stderr, flush=True)
    from workbench.fit.speed import check_usable

    check_usable(problem, fit)  # bounds that exclude every impact: exit 2 naming [parameters], as for speed
    log_post = LogPosterior(problem)
    if not np.isfinite(log_post(fit.x[None, :])[0]):
        raise RuntimeError("the best fit is outside the posterior's support (a penalised candidate)")
    rng = np.random.default_rng([seed, 7919])
    p0 = start_ball(problem, log_post, fit.x, walkers, rng)
    log_post.calls = log_post.rows = 0
    target, transform = log_post, None
    if coords == "separation":
        transform = SeparationCoords(problem)
        target, p0 = CoordsPosterior(log_post, transform), transform.from_params(p0)
    target = _Interruptible(target)
    sampler = emcee.EnsembleSampler(walkers, len(problem.names), target, vectorize=True,
                                    moves=emcee_moves(moves))
    sampler.random_state = np.random.RandomState(rng.integers(2 ** 31)).get_state()   # same seed, same chain
    for _ in sampler.sample(p0, iterations=steps, progress=progress):   # (what run_mcmc does, step by step)
        if target.stopped is not None:
            raise target.stopped
    chain = sampler.get_chain()
    log_prob = sampler.get_log_prob()
    if transform is not None:   # back to the parameters' own units, and their log posterior
        flat, log_jac = transform.to_params(chain.reshape(-1, chain.shape[2]))
        chain, log_prob = flat.reshape(chain.shape), log_prob - log_jac.reshape(log_prob.shape)
    post = chain[burn:]
    with np.errstate(invalid="ignore", divide="ignore"):   # a parameter that never moves: 0 / 0, NaN (said below)
        tau = emcee.autocorr.integrated_time(post, tol=0, quiet=True)
    # an integrated autocorrelation time is 1 + 2 sum(rho) >= 1 for a chain whose steps correlate positively,
    # as a Metropolis chain's do; below 1 step (0, or -2e-16, from a 4-step chain) is no estimate: a 4-step
    # chain was "converged" with intervals of the walkers' starting spread (session 40's probe)
    tau = np.where(tau >= 1.0, tau, np.nan)
    rhat = split_rhat(post)
    derived, fixed = derived_quantities(problem, post.reshape(-1, post.shape[2]))
    res = PosteriorResult(problem=problem, fit=fit, chain=chain, log_prob=log_prob,
                          acceptance=post_burn_acceptance(chain, burn), burn=burn, seed=seed, tau=tau,
                          rhat=rhat, derived=derived, fixed=fixed, calls=log_post.calls, rows=log_post.rows,
                          wall_time_s=time.perf_counter() - t0, tire=problem.model.tire.name, estimator=estimator,
                          moves=moves, coords=coords)
    res.warnings = posterior_warnings(res)
    return res


def posterior_warnings(res: PosteriorResult) -> list[str]:
    """What a reader must know before trusting the intervals: convergence and model adequacy."""
    from workbench.fit.adequacy import fit_adequacy_warnings

    out = []
    alts = res.problem.case.alternatives
    if alts:
        out.append(f"the case lists {len(alts)} discrete alternatives ([[alternatives]]): this posterior samples the "
                   "case's own configuration only; `workbench speed` profiles the choice among them")
    n_post = res.chain.shape[0] - res.burn
    # no autocorrelation time: a parameter no walker moved, or a chain too short to estimate one
    # (session 29's probe: 15 post-burn steps, every parameter moving, were reported as stuck)
    moved = np.ptp(res.chain[res.burn:], axis=(0, 1)) > 0 if n_post > 0 else np.zeros(len(res.names), bool)
    stuck = [n for n, t, m in zip(res.names, res.tau, moved) if not np.isfinite(t) and not m]
    short = [n for n, t, m in zip(res.names, res.tau, moved) if not np.isfinite(t) and m]
    if stuck:
        out.append(f"the chain of {', '.join(stuck)} has no autocorrelation time: no walker moved it after burn-in "
                   "(a value pinned at a bound, or a posterior far narrower than the walkers' steps); its "
                   "interval is no posterior")
    if short:
        out.append(f"the chain of {', '.join(short)} has no autocorrelation time although walkers moved it after "
                   f"burn-in: the {n_post} post-burn steps are too few to estimate one (it came out below 1 step), or "
                   "some walker never moved it; the intervals are not converged; run more --steps")
    finite = res.tau[np.isfinite(res.tau)]
    tau_max = float(np.max(finite)) if finite.size else math.nan
    if finite.size and n_post < MIN_TAU_MULTIPLE * tau_max:
        worst = res.names[int(np.argmax(np.where(np.isfinite(res.tau), res.tau, -np.inf)))]
        out.append(f"the chain after burn-in ({n_post} steps) is shorter than {MIN_TAU_MULTIPLE} autocorrelation "
                   f"times (tau up to {tau_max:.1f} steps, {worst}): the intervals are not converged; run more "
                   f"--steps (at least {int(np.ceil(MIN_TAU_MULTIPLE * tau_max)) + res.burn}, likely more: tau "
                   "estimated from a chain this short is a lower bound)")
    bad = [f"{n} {r:.3f}" for n, r in zip(res.names, res.rhat) if not r < RHAT_LIMIT]
    if bad:
        out.append(f"split R-hat at or above {RHAT_LIMIT}: {', '.join(bad)}: walker halves and chain halves disagree")
    acc = float(np.mean(res.acceptance))
    lo, hi = acceptance_range(len(res.names))
    if not lo <= acc <= hi:
        out.append(f"mean acceptance fraction {acc:.2f} is outside {lo:g}-{hi:g}: "
                   "the ensemble is stuck or the posterior is badly scaled")
    out += fit_adequacy_warnings(res.fit.chi2, res.problem.n_residuals, len(res.names),
                                 "the credible intervals are too narrow by an unknown factor",
                                 n_priors=len(res.problem.case.priors), problem=res.problem, x=res.fit.x)
    from workbench.fit.adequacy import answer_warnings, bound_warnings, end_approach_warnings, prior_share_warning

    out += [f"the best fit: {w}" for w in answer_warnings(res.problem, res.fit.x)]
    out += [f"the best fit: {w}" for w in bound_warnings(res.problem.names, res.fit.x, res.problem.model.bounds(),
                                                         res.problem.case)]
    from workbench.cases.case import unit_twin

    # each sampled speed's 95 % ends that no approach reaches, as speed says of its intervals (the derived
    # speeds are km/h; a case may sample the speed in mph: its twin, unit_twin's factor turns mph into km/h)
    for name, s in res.derived.items():
        twin = unit_twin(name)
        own, f = (name, 1.0) if name in res.names or twin is None else (twin[0], 1.0 / twin[1])
        if name.endswith(".speed_kmh") and own in res.names:
            lo, hi = credible(s)["interval_95"]
            out += end_approach_warnings(res.problem.case, res.names, res.fit.x, own, {
                "95 % credible interval's low": lo * f, "95 % credible interval's high": hi * f})
            prior = res.problem.case.priors.get(own)
            if (w := prior_share_warning(own, prior, lo * f, hi * f, "95 % credible interval")) is not None:
                out.append(w)
    return out
