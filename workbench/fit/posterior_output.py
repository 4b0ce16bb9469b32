"""``workbench posterior``: the files it writes (docs/interface.md) and its figures.

The sampling itself is :mod:`workbench.fit.posterior`; this module loads the case, checks the
options before anything is computed, and writes ``posterior.json``, ``chain.npz``,
``convergence.png`` and ``corner.png`` as one output set (workbench/io.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workbench import io, registry
from workbench.cases.addressing import unit_of
from workbench.fit.posterior import (acceptance_range, DEFAULT_COORDS, DEFAULT_MOVES, MIN_TAU_MULTIPLE, QUANTILES,
                                    RHAT_LIMIT, PosteriorResult, check_options, sample)

FILES = ["posterior.json", "chain.npz", "convergence.png", "corner.png"]


def label(name: str) -> str:
    """A parameter's axis label: its name and unit ('-' for a pure number)."""
    return f"{name} [{unit_of(name) or '-'}]"


def chain_npz(res: PosteriorResult) -> dict:
    """The chain file's arrays: chain (steps, walkers, P) with burn-in, log_prob, names, burn."""
    return {"chain": res.chain, "log_prob": res.log_prob, "names": np.array(res.names), "burn": np.array(res.burn),
            "units": np.array([unit_of(n) for n in res.names]), "acceptance": res.acceptance}


def convergence_figure(res: PosteriorResult):
    """Four panels: log posterior per walker against step, tau per parameter against the chain's
    length / 50, acceptance fraction per walker, split R-hat per parameter."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = res.names
    n_post = res.chain.shape[0] - res.burn
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    ax = axes[0, 0]
    steps = np.arange(res.chain.shape[0])
    ax.plot(steps, res.log_prob, color="tab:blue", lw=0.4, alpha=0.35)
    ax.axvline(res.burn, color="k", ls="--", label=f"end of burn-in ({res.burn} steps)")
    lp = res.log_prob[np.isfinite(res.log_prob)]
    if lp.size:
        top = float(np.max(lp))
        ax.set_ylim(max(float(np.min(lp)), top - 10 * max(len(names), 1) - 20), top + 2)
    ax.set(xlabel="step", ylabel="log posterior (= -chi2/2)", title="Log posterior of every walker")
    ax.legend(loc="lower right")
    y = np.arange(len(names))
    ax = axes[0, 1]
    ax.barh(y, res.tau, color="tab:orange", label="integrated autocorrelation time tau")
    ax.axvline(n_post / MIN_TAU_MULTIPLE, color="k", ls="--",
               label=f"post-burn chain / {MIN_TAU_MULTIPLE} = {n_post / MIN_TAU_MULTIPLE:.0f} steps")
    for j in np.flatnonzero(~np.isfinite(res.tau)):   # no bar is not a short one: said on the bar's row
        ax.text(0, j, " no estimate (chain too short, or not moving)", va="center", fontsize=8, color="tab:red")
    ax.set_yticks(y, names)
    # two empty rows below the last bar, where the legend goes (it covered the last parameter's bar,
    # the one read against the line: session 32's probe); the axis inverted, parameters top down
    ax.set_ylim(len(names) + 1.5, -0.6)
    ax.set(xlabel="tau, steps", title="Autocorrelation time per parameter (converged: every bar drawn and left of the line)")
    ax.legend(loc="lower right", fontsize=8)
    ax = axes[1, 0]
    ax.bar(np.arange(len(res.acceptance)), res.acceptance, color="tab:green", label="walker")
    lo, hi = acceptance_range(len(names))   # the rule the warning applies to the mean (was 0.2-0.5: session 30)
    ax.axhspan(lo, hi, color="0.85", zorder=0, label=f"mean warned of outside {lo:g}-{hi:g}")
    ax.set(xlabel="walker", ylabel="acceptance fraction", ylim=(0, 1),
           title=f"Acceptance fraction per walker (mean {np.mean(res.acceptance):.2f})")
    ax.legend(loc="upper right")
    ax = axes[1, 1]
    ax.barh(y, np.nan_to_num(res.rhat - 1.0, nan=0.0), color="tab:purple", label="split R-hat - 1")
    ax.axvline(RHAT_LIMIT - 1.0, color="k", ls="--", label=f"R-hat = {RHAT_LIMIT}")
    ax.set_yticks(y, names)
    ax.set_ylim(len(names) + 1.5, -0.6)   # (as above: the legend below the last bar)
    ax.set(xlabel="split R-hat - 1 (two walker halves x two chain halves)", title="Split R-hat per parameter")
    ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"{res.problem.case.name}: MCMC convergence ({res.chain.shape[1]} walkers, "
                 f"{res.chain.shape[0]} steps, {res.tire} tyres)")
    fig.tight_layout()
    return fig


def corner_figure(res: PosteriorResult):
    """The corner plot of the post-burn samples: every parameter's marginal and each pair, the
    15.87/50/84.13 % quantiles marked (one normal sd each side), the best fit (and the truth where
    the case has one) as lines."""
    import corner
    import matplotlib

    matplotlib.use("Agg")

    flat = res.samples
    truth = res.problem.case.truth
    truths = [truth.get(n) for n in res.names] if truth else list(res.fit.x)
    # the 68 % interval's own quantiles (posterior.QUANTILES: one normal sd each side), not corner's 0.16/0.84
    q68 = [QUANTILES["68"][0], 0.5, QUANTILES["68"][1]]
    colour = "tab:red" if truth else "tab:blue"
    one = flat.shape[1] == 1   # corner's truth lines fail on a single panel (corner 2.3: 'Axes' not subscriptable)
    fig = corner.corner(flat, labels=[label(n) for n in res.names], quantiles=q68,
                        truths=None if one else truths, truth_color=colour, label_kwargs={"fontsize": 8})
    if one and truths[0] is not None:   # (a one-unknown case sampled its whole chain, then exit 1: session 41)
        fig.axes[0].axvline(truths[0], color=colour)
    # each marginal's title in plain text (corner's own titles are mathtext, which io draws as written)
    p = len(res.names)
    for j, name in enumerate(res.names):
        lo, med, hi = np.quantile(flat[:, j], q68)
        fig.axes[j * (p + 1)].set_title(f"{name} = {med:.4g} (-{med - lo:.2g} / +{hi - med:.2g})", fontsize=7)
    what = "lines: the least-squares best fit" if not truth else "lines: the truth that made the data" + (
        "" if all(t is not None for t in truths) else ", where the case gives one")   # (another impact model's)
    fig.suptitle(f"{res.problem.case.name}: posterior of the parameters ({flat.shape[0]} samples; "
                 f"dashed: 15.87/50/84.13 % quantiles; {what})", fontsize=11, y=1.0)
    return fig


def posterior_command(case_path: str, *, tire: str = "gim", estimator: str = "box_complex", seed: int = 0,
                      max_evals: int = 3000, walkers: int | None = None, steps: int, burn: int,
                      progress: bool = False, out: str | None = None, force: bool = False,
                      data_root: str | None = None, impact_model: str | None = None, moves: str = DEFAULT_MOVES,
                      coords: str = DEFAULT_COORDS) -> tuple[Path, PosteriorResult]:
    """``workbench posterior``: every option checked before the sampling; the four files as one set."""
    import impact_models
    from workbench.cases.case import load_case
    from workbench.fit.estimate import check_estimate_options
    from workbench.fit.objective import CaseProblem

    case = impact_models.use(load_case(case_path, data_root=data_root), impact_model)
    outs = io.output_set(Path(out) if out else Path("results") / case.name / "posterior", FILES, force=force,
                         command="posterior")
    registry.load("tire_models", tire)
    registry.load("estimators", estimator)
    check_estimate_options(seed, max_evals)
    problem = CaseProblem(case, tire, "wls")
    walkers = check_options(len(problem.names), walkers, steps, burn, moves, coords, problem.names)
    res = sample(problem, walkers=walkers, steps=steps, burn=burn, seed=seed, estimator=estimator,
                 max_evals=max_evals, progress=progress, moves=moves, coords=coords)
    import matplotlib.pyplot as plt

    with outs:
        outs.write_json("posterior.json", res.as_dict())
        with open(outs.path("chain.npz"), "wb") as fh:
            np.savez_compressed(fh, **chain_npz(res))
        for name, make in (("convergence.png", convergence_figure), ("corner.png", corner_figure)):
            fig = make(res)
            outs.save_figure(name, fig)
            plt.close(fig)
    return outs.out_dir, res
