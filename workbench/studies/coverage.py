"""Coverage of the posterior's credible intervals, measured (``workbench coverage``).

A credible interval is only worth quoting if it covers the truth as often as it says. The
study checks it where the truth is known: it draws synthetic cases from the case's own priors
(every parameter's truth: uniform within its ``[parameters]`` bounds where it has no prior, the
``[priors]`` normal, truncated to the bounds, where it has one: the assumptions), makes each
case's observations from its truth with Gaussian noise and at a finer integration step than the
fit uses (``data_dt``: data the fitted model did not make), fits it (least squares from the
written start and a few Latin-hypercube starts, :func:`workbench.fit.search.best_fit`), samples
its posterior (:func:`workbench.fit.posterior.sample`) and counts how often each vehicle's 68 %
and 95 % intervals of the impact speed contain the speed that made the data.

When the truth is drawn from the prior and the data from the model, Bayesian credible
intervals cover the truth at their nominal rate on average over the draws (the calibration
argument of Cook, Gelman & Rubin 2006, "Validation of software for Bayesian models using
posterior quantiles", J. Comp. Graph. Stat. 15, 675): a rate far off the nominal one says the
sampler, the likelihood or the intervals are wrong, or that the finer data step matters. The
rates carry a Clopper-Pearson 95 % interval for the number of cases drawn.

File (TOML; paths relative to it)::

    name = "coverage"                 # a slug: the default output folder results/<name>
    title = "..."                     # optional
    case = "cases/coverage-front-to-rear.toml"   # the case: its vehicles, observations kinds and times,
                                      # [parameters] and [priors]; its written values are the fit's start
    tire = "gim"                      # tyre model of the data and of the fit (default gim)
    cases = 30                        # synthetic cases drawn
    seed = 0                          # draws, noise and chains (default 0)
    data_dt = 0.0025                  # s, integration step of the data (the fit uses the case's dt)
    noise = { xy = 0.03, yaw_deg = 1.0 }   # Gaussian noise of positions (m) and headings (deg)
    walkers = 32                      # posterior per case (default: as `workbench posterior`)
    steps = 1500
    burn = 500
    starts = 4                        # Latin-hypercube starts of the least-squares fit (default 4)
    moves = "stretch"                 # the posterior's --moves and --coords (defaults as `workbench posterior`)
    coords = "params"
    held = []                         # parameters drawn for the data but held at their written values
                                      # in the fit (the practice of fixing assumptions: a contrast)
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from workbench import io, registry
from workbench.cases.schema import Key, Walker, number, positive, read_toml, sigma, within
from workbench.errors import InputError, Problem
from workbench.fit.posterior import DEFAULT_COORDS, DEFAULT_MOVES, default_walkers

#: at most this many synthetic cases in one study (each samples a posterior: 3-7 s of one core)
MAX_CASES = 100_000
#: Latin-hypercube starts of each case's best fit, at most (a million were taken)
MAX_STARTS = 1000

SCHEMA = {
    "format": Key("integer", default=1),   # (as an experiment file's: `format = 1` was "unknown key", session 39)
    "name": Key("string", required=True, check=io.slug_problem),
    "title": Key("string"),
    "case": Key("string", required=True),
    "tire": Key("string", default="gim"),
    "cases": Key("integer", required=True, check=within(1, MAX_CASES, "synthetic cases, each a posterior "
                                                                       "sampled: a week of one core")),
    "seed": Key("integer", default=0, check=lambda v: None if v >= 0 else "must not be negative"),
    "data_dt": Key("number", required=True, check=positive),
    "noise": Key("table", required=True, schema={
        "xy": Key("number", required=True, check=sigma("m")),   # the synthetic cases' sigmas: the loader's limits
        "yaw_deg": number(required=True, check=sigma("deg"), to="yaw_deg", convert=False)}),   # kept in degrees
    "walkers": Key("integer"),
    "steps": Key("integer", default=1500),
    "burn": Key("integer", default=500),
    "starts": Key("integer", default=4, check=lambda v: None if v >= 0 else "must not be negative"),  # <= MAX_STARTS
    "held": Key("strings", default=[]),
    "moves": Key("string", default=DEFAULT_MOVES),
    "coords": Key("string", default=DEFAULT_COORDS),
}
LEVELS = ("68", "95")
#: the study's targets (issue 12): the share of intervals covering the truth
TARGETS = {"68": (0.63, 0.73), "95": (0.93, 0.97)}


@dataclasses.dataclass
class Study:
    path: Path
    name: str
    title: str
    case_path: Path
    tire: str
    cases: int
    seed: int
    data_dt: float
    noise: dict
    walkers: int | None
    steps: int
    burn: int
    starts: int
    held: list[str]
    moves: str = DEFAULT_MOVES
    coords: str = DEFAULT_COORDS


def load_study(path: str | Path) -> tuple[Study, object]:
    """The study file and its case, every problem in one round (InputError)."""
    from workbench.cases.case import load_case
    from workbench.fit.posterior import check_options

    path = Path(path)
    file = str(path)
    _, data = read_toml(path, "coverage study")
    w = Walker(file)
    d = w.table(data, SCHEMA, "")
    problems: list[Problem] = list(w.problems)
    if d["tire"] and d["tire"] not in registry.names("tire_models"):
        problems.append(Problem(file, "tire", f"unknown tyre model {d['tire']!r}"
                                + registry.suggest(d["tire"], registry.names("tire_models"))))
    case = None
    if d["case"]:
        case_path = (path.parent / d["case"]).resolve()
        if case_path.is_dir():
            problems.append(Problem(file, "case", f"{d['case']!r} is a folder, not a case file"))
        elif not case_path.is_file():
            problems.append(Problem(file, "case", f"no case file {d['case']!r} beside the study"))
        else:
            try:
                case = load_case(case_path)
            except InputError as e:
                problems += e.problems
    if case is not None:
        from workbench.fit.search import speed_names

        if not case.parameters:
            problems.append(Problem(file, "case", "the case has no [parameters] to draw"))
        if not speed_names(case):
            problems.append(Problem(file, "case", "the case estimates no impact speed ('<id>.speed_kmh' or "
                                    "'<id>.speed_mph')"))
        if case.observations is None or case.observations.delta_v:
            problems.append(Problem(file, "case", "the case needs observations (rest positions or a trajectory), "
                                    "without delta-v (not remade from a drawn speed)"))
        # the data's step: finer than the fit's (data the fit did not make), within the step limit and
        # the work budget (0.5 s, 1e-7 s and a step coarser than the fit's were taken)
        from workbench.cases.plausibility import QUANTITIES, budget_problems

        dd = d["data_dt"]
        ok = w.clean("data_dt")   # a key the walker refused holds a placeholder (NaN): not said again
        msg = None if not ok else (QUANTITIES["dt"].hard_problem(dd) or "; ".join(m for _, m in budget_problems(case, dd)))
        if ok and (msg or dd >= case.dt):   # (the fit's own step too: its own model's data, session 41's probe)
            problems.append(Problem(file, "data_dt", msg or f"{dd:g} s is {'the fit' if dd == case.dt else 'coarser than the fit'}'s "
                                    f"own step, the case's dt = {case.dt:g} s: the data must be made finer than the fit"))
        if len(set(d["held"] or [])) != len(d["held"] or []):
            problems.append(Problem(file, "held", "a parameter is listed twice"))
        if w.clean("starts") and d["starts"] > MAX_STARTS:   # (a refused -1 or "two" was exit 1 here: session 34)
            problems.append(Problem(file, "starts", f"{d['starts']:,} least-squares starts per case is over "
                                                    f"{MAX_STARTS} (each a fit; the sampler starts from the best)"))
        for name in d["held"] or []:
            if name not in case.parameters:
                problems.append(Problem(file, "held", f"{name!r} is not under the case's [parameters]"))
            elif name.endswith((".speed_kmh", ".speed_mph")):
                problems.append(Problem(file, "held", f"{name!r}: the speeds are what the study measures"))
        try:
            if d["steps"] is not None and d["burn"] is not None and w.clean("walkers", "steps", "burn", "moves",
                                                                                     "coords"):
                n_fit = len(case.parameters) - len(set(d["held"] or []) & set(case.parameters))
                check_options(n_fit, d["walkers"], d["steps"], d["burn"], d["moves"], d["coords"],
                              [n for n in case.parameters if n not in (d["held"] or [])])
        except InputError as e:
            problems += [Problem(file, p.key.lstrip("-"), p.message) for p in e.problems]
    if problems:
        raise InputError(problems)
    study = Study(path=path, name=d["name"], title=d["title"] or d["name"], case_path=case.path, tire=d["tire"],
                  cases=d["cases"], seed=d["seed"], data_dt=d["data_dt"], noise={k: d["noise"][k] for k in ("xy", "yaw_deg")},
                  walkers=d["walkers"], steps=d["steps"], burn=d["burn"], starts=d["starts"],
                  held=list(d["held"]), moves=d["moves"], coords=d["coords"])
    return study, case


def noise_warnings(study: Study, case) -> list[str]:
    """Where the study's noise is not the sigma the case states for an observation: the data then
    carry noise the fit's likelihood does not, and the coverage measured is not that of the posterior
    the case defines (the shipped study put 1 deg on rest headings whose sigma was 0.5: session 34's
    probe). A warning: a deliberate mismatch is a study of its own."""
    obs, out = case.observations, []
    if obs is None:
        return out
    for key, unit, noise, given in (
            ("xy", "m", study.noise["xy"], [(f"rest sigma_xy of {r.vehicle}", r.sigma_xy) for r in obs.rest]
             + ([("tracked sigma_xy", float(v)) for v in np.unique(obs.trajectory.sigma_xy)] if obs.trajectory else [])),
            ("yaw_deg", "deg", study.noise["yaw_deg"],
             [(f"rest sigma_yaw_deg of {r.vehicle}", math.degrees(r.sigma_yaw)) for r in obs.rest]
             + ([("tracked sigma_yaw_deg", math.degrees(v)) for v in np.unique(obs.trajectory.sigma_yaw)]
                if obs.trajectory else []))):
        off = [f"{what} {v:g}" for what, v in given if not math.isclose(v, noise, rel_tol=1e-6)]
        if off:
            out.append(f"noise {key} = {noise:g} {unit}, but the case states {', '.join(off)} {unit}: the data get "
                       "noise its likelihood does not state, so the coverage is not that of a calibrated posterior "
                       f"(make the study's noise and the case's sigmas equal)")
    return out


def draw_truth(case, rng) -> dict[str, float]:
    """Every parameter's truth from its prior: the [priors] normal truncated to the bounds, else uniform.

    The truncated normal by redrawing where at least half its mass lies inside the bounds (the draws of
    every study so far), else by its inverse distribution function, exact for any prior the case
    loader accepts (a mean up to 3 sd outside a bound: 0.2 % inside; redrawing 1000 times then failed
    at the case that met it, and --resume met it again: session 34's probe)."""
    from scipy.special import ndtr, ndtri

    out = {}
    for name, (lo, hi) in case.parameters.items():
        if name in case.priors:
            mean, sd = case.priors[name]
            a, b = ndtr((lo - mean) / sd), ndtr((hi - mean) / sd)   # the prior's mass below each bound
            v = math.nan
            for _ in range(1000 if b - a >= 0.5 else 0):    # redrawn until inside (at most 2^-1000 fails)
                v = rng.normal(mean, sd)
                if lo <= v <= hi:
                    break
            if not lo <= v <= hi:
                v = min(max(mean + sd * ndtri(a + (b - a) * rng.uniform()), lo), hi)
        else:
            v = rng.uniform(lo, hi)
        out[name] = float(v)
    return out


def one_case(study: Study, case, k: int, rng) -> tuple[list[dict], dict]:
    """Draw, simulate, fit and sample synthetic case ``k``: one row per vehicle with an unknown speed."""
    from workbench.fit.objective import CaseProblem
    from workbench.fit.posterior import sample
    from workbench.fit.search import best_fit, speed_parameter
    from workbench.studies.experiment import synthesize

    truth = draw_truth(case, rng)
    noise_seed = int(rng.integers(2 ** 31))
    made = synthesize(dataclasses.replace(case, truth=truth, dt=study.data_dt), study.tire,
                      noise={"xy": study.noise["xy"], "yaw_deg": study.noise["yaw_deg"]}, seed=noise_seed)
    # the fit at the case's own step; a held parameter at its written value (not the drawn truth)
    keep = [n for n in case.parameters if n not in study.held]
    fitted = dataclasses.replace(made, dt=case.dt, truth={n: truth[n] for n in keep},
                                 parameters={n: case.parameters[n] for n in keep},
                                 priors={n: p for n, p in case.priors.items() if n in keep})
    problem = CaseProblem(fitted, study.tire, "wls")
    fit = best_fit(problem, "scipy.least_squares", study.seed, 1500, n_starts=study.starts, scan_values=0)
    res = sample(problem, walkers=study.walkers, steps=study.steps, burn=study.burn, seed=study.seed * 100_003 + k,
                 fit=fit, moves=study.moves, coords=study.coords)
    d = res.as_dict()
    rows = []
    for v in case.vehicles:
        if speed_parameter(case, v.id) is None:
            continue
        s = d["speeds_kmh"][v.id]
        row = {"case": k, "vehicle": v.id, "truth_kmh": truth_kmh(truth, v.id), "median_kmh": s["median"],
               "low_68": s["interval_68"][0], "high_68": s["interval_68"][1],
               "low_95": s["interval_95"][0], "high_95": s["interval_95"][1]}
        for level in LEVELS:
            row[f"in_{level}"] = bool(row[f"low_{level}"] <= row["truth_kmh"] <= row[f"high_{level}"])
        row.update({"chi2_best": fit.chi2, "n_residuals": problem.n_residuals,
                    "tau_max_steps": d["convergence"]["tau_max_steps"],
                    "chain_over_tau": d["convergence"]["chain_over_tau"], "converged": d["convergence"]["converged"],
                    "noise_seed": noise_seed, "wall_time_s": res.wall_time_s})
        row.update({f"truth.{n}": t for n, t in truth.items()})
        rows.append(row)
    return rows, truth


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact binomial interval of a rate k/n (Clopper & Pearson 1934)."""
    from scipy.stats import beta

    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def summarise(rows: list[dict]) -> dict:
    """The coverage rates per level, with their Clopper-Pearson intervals and the targets."""
    out = {}
    n = len(rows)
    for level in LEVELS:
        k = sum(r[f"in_{level}"] for r in rows)
        lo, hi = clopper_pearson(k, n)
        t_lo, t_hi = TARGETS[level]
        # meets_target: the rate itself in the band (12 intervals can never meet 93-97 %, and a
        # calibrated interval meets it at 60 intervals about 63 % of the time: session 28's probe);
        # consistent_with_nominal: the nominal level inside the rate's Clopper-Pearson interval, the
        # test the number of cases can carry
        out[level] = {"covered": k, "intervals": n, "rate": k / n, "rate_interval_95": [lo, hi],
                      "target": [t_lo, t_hi], "meets_target": bool(t_lo <= k / n <= t_hi),
                      "consistent_with_nominal": bool(lo <= int(level) / 100 <= hi)}
    return out


def figure(study: Study, rows: list[dict], one_vehicle: bool = False):
    """Each speed's 68 % and 95 % intervals minus the truth, case by case, one panel per vehicle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from matplotlib.ticker import MaxNLocator

    speed = "initial speed (t = 0)" if one_vehicle else "impact speed"   # a one-vehicle case has no impact
    vids = sorted({r["vehicle"] for r in rows})
    fig, axes = plt.subplots(len(vids), 1, figsize=(10, 3.2 * len(vids)), squeeze=False)
    for ax, vid in zip(axes[:, 0], vids):
        rs = [r for r in rows if r["vehicle"] == vid]
        x = np.arange(len(rs))
        t = np.array([r["truth_kmh"] for r in rs])
        for level, lw, colour in (("95", 1.0, "tab:blue"), ("68", 3.5, "tab:orange")):
            lo = np.array([r[f"low_{level}"] for r in rs]) - t
            hi = np.array([r[f"high_{level}"] for r in rs]) - t
            ax.vlines(x, lo, hi, lw=lw, color=colour, label=f"{level} % credible interval")
        ax.plot(x, np.array([r["median_kmh"] for r in rs]) - t, "k.", label="posterior median")
        miss = [i for i, r in enumerate(rs) if not r["in_95"]]
        ax.plot(miss, np.zeros(len(miss)), "rx", ms=8, label="95 % interval misses the truth")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))   # case numbers (ticks at 0.25 before)
        ax.set(xlabel="synthetic case", ylabel=f"{vid} {speed} - truth, km/h",
               title=f"{vid}: {sum(r['in_95'] for r in rs)} of {len(rs)} 95 % intervals and "
                     f"{sum(r['in_68'] for r in rs)} of {len(rs)} 68 % intervals cover the truth")
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    fig.suptitle(f"{study.title}: credible intervals of the {speed}s against the truth that made the data "
                 f"(data at dt = {study.data_dt:g} s)")
    fig.tight_layout()
    return fig


#: each finished case, one JSON line ({"case": k, "rows": [...]}), appended as it ends: what --resume
#: goes on from (an interrupted study lost every finished case)
FINISHED = "cases.jsonl"


def _finished_cases(path: Path) -> dict[int, list[dict]]:
    """The cases an earlier run finished (a line torn by a kill, the last, is left out)."""
    if not path.exists():
        return {}
    out = {}
    lines = path.read_text(encoding="utf-8").splitlines()
    for n, line in enumerate(lines):
        try:
            d = json.loads(line)
            out[int(d["case"])] = list(d["rows"])
        except (ValueError, KeyError, TypeError):
            if n == len(lines) - 1:
                break
            raise InputError(f"{path} line {n + 1} is not a finished case workbench wrote; the file was edited or "
                             "damaged: move it away (or --force to start over)", key="--out") from None
    return out


def truth_kmh(truth: dict, vid: str) -> float:
    """Vehicle ``vid``'s drawn impact speed in km/h (the posterior's unit), whichever unit it is drawn in."""
    from workbench.cases.case import in_unit

    return in_unit(truth, f"{vid}.speed_kmh")


def run_coverage(path: str | Path, out: str | Path | None = None, *, n_cases: int | None = None,
                 seed: int | None = None, force: bool = False, progress=None, resume: bool = False
                 ) -> tuple[Path, dict]:
    """``workbench coverage``: DIR/coverage.csv, DIR/coverage.json, DIR/coverage.png; each finished
    case kept in DIR/cases.jsonl as it ends, for ``resume``."""

    study, case = load_study(path)
    if n_cases is not None:
        if not 1 <= n_cases <= MAX_CASES:
            raise InputError(f"must be from 1 to {MAX_CASES:,}, not {n_cases}", key="--cases")
        study = dataclasses.replace(study, cases=n_cases)
    if seed is not None:
        if seed < 0:
            raise InputError(f"must not be negative, not {seed}", key="--seed")
        study = dataclasses.replace(study, seed=seed)
    outs = io.output_set(Path(out) if out else Path("results") / study.name,
                         ["coverage.csv", "coverage.json", "coverage.png"], force=force, command="coverage")
    with io.folder_lock(outs.out_dir):   # one runner per folder
        return _run(study, case, outs, force, progress, resume)


def _run(study: Study, case, outs, force: bool, progress, resume: bool) -> tuple[Path, dict]:
    import matplotlib.pyplot as plt
    import pandas as pd

    from workbench.studies.settings import check_and_record

    kept = outs.out_dir / FINISHED
    done = {} if force else _finished_cases(kept)
    if done and not resume:
        raise InputError(f"{kept} holds {len(done)} finished case(s) of an earlier run: --resume goes on from "
                         "them, --force starts over", key="--out")
    # every setting but the number of cases (more cases: the study grows); the files by their hashes
    settings = {k: v for k, v in dataclasses.asdict(study).items() if k not in ("cases", "path")}
    check_and_record(outs.out_dir, "coverage", settings, [study.path, study.case_path], Path(study.path).parent,
                     rows=bool(done), restart=force, rows_file=FINISHED,
                     force_starts_over=True)
    if force and kept.exists():
        kept.unlink()
    if kept.exists():   # a line torn by a kill is cut, so the next case's line starts a line of its own
        text = kept.read_text(encoding="utf-8")
        if text and not text.endswith("\n"):
            io.write_text(kept, text[: text.rfind("\n") + 1])
    early = noise_warnings(study, case)   # (said once, with the others at the end: session 34's review saw it twice)
    t0 = time.perf_counter()
    rng = np.random.default_rng([study.seed, 104729])
    rows, converged, sampled = [], [], []
    for k in range(study.cases):
        if k in done:   # the draws of a finished case replayed (the later cases' draws follow them), not run
            truth, noise_seed = draw_truth(case, rng), int(rng.integers(2 ** 31))
            r = done[k]
            if any(x["noise_seed"] != noise_seed or x["truth_kmh"] != truth_kmh(truth, x["vehicle"]) for x in r):
                raise InputError(f"{kept}: case {k} was not drawn with these settings; move the file away (or "
                                 "--force to start over)", key="--out")
        else:
            r, _ = one_case(study, case, k, rng)
            with open(kept, "a", encoding="utf-8") as fh:
                fh.write(json.dumps({"case": k, "rows": r}, default=io._jsonable) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
        rows += r
        sampled.append(float(r[0]["wall_time_s"]) if r else 0.0)   # the case's own time, kept or run now
        converged.append(all(x["converged"] for x in r))
        if progress:
            covered = sum(x["in_95"] for x in rows)
            progress(f"coverage: case {k + 1}/{study.cases}, {covered} of {len(rows)} 95 % intervals cover"
                     + (" (finished before)" if k in done else ""))
    summary = summarise(rows)
    not_converged = converged.count(False)
    warnings = list(early)
    beyond = sorted(k for k in done if k >= study.cases)
    if beyond:   # (--resume with fewer --cases rewrote the tables for them without a word: session 33's probe)
        warnings.append(f"{len(beyond)} finished case(s) beyond --cases {study.cases} ({kept.name} keeps them) are "
                        "left out of these tables: give --cases "
                        f"{max(beyond) + 1} to count them")
    if not_converged:
        warnings.append(f"{not_converged} of {study.cases} chains are not converged (shorter than 50 "
                        "autocorrelation times or split R-hat >= 1.01): lengthen steps")
    record = {"name": study.name, "title": study.title, "study": str(study.path), "case": case.name,
              "provenance": io.provenance(case.sha256), "tire_model": study.tire, "cases": study.cases,
              "seed": study.seed, "data_dt": study.data_dt, "fit_dt": case.dt, "noise": study.noise,
              # the count the chains ran with (the file may leave it to the default: "null" said nothing, session 41)
              "walkers": study.walkers or default_walkers(len(set(case.parameters) - set(study.held))),
              "steps": study.steps, "burn": study.burn, "starts": study.starts,
              "held": study.held, "moves": study.moves, "coords": study.coords,
              "coverage": summary, "wall_time_s": time.perf_counter() - t0,
              "speed_is": case.speed_is,
              # wall_time_s is this run's (a resumed one's covers only the cases it ran: session 28's
              # probe saw "2 s" for a 6-case study); sampling_time_s sums every case's own time
              "sampling_time_s": float(sum(sampled)), "warnings": warnings, "chains_not_converged": not_converged}
    with outs:
        outs.write_csv("coverage.csv", pd.DataFrame(rows))
        outs.write_json("coverage.json", record)
        fig = figure(study, rows, case.one_vehicle)
        outs.save_figure("coverage.png", fig)
        plt.close(fig)
    return outs.out_dir, record


def summary_lines(record: dict) -> list[str]:
    """The rates against their targets, for the terminal."""
    lines = [f"study {record['name']}: {record['cases']} synthetic cases of {record['case']} "
             f"(data at dt = {record['data_dt']:g} s, fit at {record['fit_dt']:g} s), {record['wall_time_s']:.0f} s"
             + (f" this run, the cases' sampling {record['sampling_time_s']:.0f} s in all"
                if record.get("sampling_time_s", 0.0) > record["wall_time_s"] + 1.0 else "")]
    if record.get("speed_is", "").startswith("initial"):
        lines.append(f"  the speeds covered: {record['speed_is']}")
    if record["held"]:
        lines.append(f"  held at their written values in the fit: {', '.join(record['held'])}")
    for level, c in record["coverage"].items():
        lo, hi = c["rate_interval_95"]
        t_lo, t_hi = c["target"]
        lines.append(f"  {level} % intervals: {c['covered']} of {c['intervals']} cover the truth = "
                     f"{100 * c['rate']:.0f} % (95 % CI {100 * lo:.0f}-{100 * hi:.0f} %; target "
                     f"{100 * t_lo:.0f}-{100 * t_hi:.0f} %{'' if c['meets_target'] else ', not met'}; "
                     f"{'consistent' if c.get('consistent_with_nominal', True) else 'NOT consistent'} with "
                     f"{level} % at this number of intervals)")
    if record.get("chains_not_converged"):   # (the verdicts above said nothing of it: session 38's probe)
        lines.append(f"  these rates rest on {record['chains_not_converged']} of {record['cases']} chains not converged: "
                     "their intervals are not yet the posterior's, so neither verdict is one on the method")
    return lines
