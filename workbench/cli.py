"""The ``workbench`` command (docs/interface.md). Exit 0 ok, 2 bad input, 1 anything else."""

from __future__ import annotations

import argparse
import errno
import json
import logging
import os
import re
import sys
import traceback
import warnings
from pathlib import Path

from workbench import __version__, registry, summary
from workbench.errors import InputError, Problem, interrupted, terminated_as_interrupt


class _Parser(argparse.ArgumentParser):
    """argparse exits 2 on a bad option already; this only names the subcommand."""


def _print_summary(lines_and_warnings) -> None:
    """A command's summary (workbench/summary.py) on stdout, its warnings on stderr."""
    lines, warnings = lines_and_warnings
    for w in warnings:
        print(w, file=sys.stderr)
    print("\n".join(lines))


def _cmd_plugins(args) -> int:
    listing = {kind: registry.describe(kind) for kind in registry.KINDS}
    broken = [item["error"] for items in listing.values() for item in items if "error" in item]
    if args.json:   # the same exit status as the text listing (it was 0 with a plugin that cannot be loaded)
        print(json.dumps(listing, indent=2))
        for message in broken:
            print(f"workbench plugins: error: {message}", file=sys.stderr)
        return 2 if broken else 0
    for kind, items in listing.items():
        label = registry.SINGULAR[kind].replace(" ", "_")
        for item in items:
            print(f"{label} {item['name']}  {item['description']}")
    for message in broken:
        print(f"workbench plugins: error: {message}", file=sys.stderr)
    return 2 if broken else 0


def _cmd_precompile(args) -> int:
    from workbench.fit.precompile import precompile

    if args.workers < 1:
        raise InputError(f"must be a whole number >= 1, got {args.workers}", key="--workers")
    precompile(args.tire, workers=args.workers)
    return 0


def _cmd_simulate(args) -> int:
    from workbench.physics.simulate import simulate

    out = simulate(args.case, tire=args.tire, sets=args.set or [], dt=args.dt, out=args.out,
                   impact_model=args.impact_model, force=args.force, data_root=args.data_root)
    _print_summary(summary.simulate_lines(out))
    return 0


def _cmd_estimate(args) -> int:
    from workbench.fit.estimate import estimate

    out = estimate(args.case, tire=args.tire, estimator=args.estimator, objective=args.objective, seed=args.seed,
                   max_evals=args.max_evals, out=args.out, impact_model=args.impact_model, force=args.force,
                   data_root=args.data_root, polish=not args.no_polish)
    _print_summary(summary.estimate_lines(out))
    return 0


def _cmd_run(args) -> int:
    from workbench.studies.experiment import run_experiment

    out = run_experiment(args.experiment, args.out, resume=args.resume, workers=args.workers,
                         executor=args.executor, scheduler=args.scheduler, progress=not args.no_progress,
                         security=args.security, force=args.force, plots=not args.no_plots)
    lines, said = summary.run_lines(out, not args.no_plots)   # errors (runs ended in a fault: exit 1) and warnings
    _print_summary((lines, said))
    return 1 if any(w.startswith("workbench run: error:") for w in said) else 0


def _cmd_tire_curves(args) -> int:
    from workbench.fit.speed import tire_list
    from workbench.io import check_out_file, figure_formats, output_set
    from workbench.physics.tire_curves import check_options, plot_tire_curves

    # each --tire one name, a comma list or `all`, as speed's (`gim,sakai` was "did you mean 'sakai'?": session 34)
    # each name of each list once, `all` in a list too (session 40); an empty name: the whole list in the message
    names = list(dict.fromkeys(n for t in args.tire or ["all"] for p in t.split(",") for n in tire_list(p.strip() or t)))
    check_options(args.fz, args.friction)
    out = check_out_file(args.out, formats=figure_formats(), example="tire-curves.png")
    # through an output set like every command's files: a file of the user's (or one changed since
    # workbench drew it) is not replaced without --force, and a drawing that fails leaves the old one
    with output_set(out.parent, [out.name], force=args.force, command="tire-curves") as outs:
        _, warnings = plot_tire_curves(names, outs.path(out.name), fz=args.fz, mu=args.friction)
    print("".join(f"workbench tire-curves: warning: {w}\n" for w in warnings), end="", file=sys.stderr)
    print(f"wrote {out}")
    return 0


# --- diagnosis commands (diagnose, synth, effects-study): workbench/loop/diagnosis.py, synth.py,
# --- effects_study.py; docs/diagnosis.md. Self-contained: build_parser calls _add_diagnosis_commands.

def _cmd_diagnose(args) -> int:
    from workbench.loop.diagnosis import diagnose

    cands = [c.strip() for c in args.candidates.split(",")] if args.candidates is not None else None
    out = diagnose(args.case, tire=args.tire, estimator=args.estimator, seed=args.seed, max_evals=args.max_evals,
                   out=args.out, quiet=args.quiet, candidates=cands, force=args.force, data_root=args.data_root,
                   evidence=args.evidence)
    _print_summary(summary.diagnose_lines(out))
    return 0


def _cmd_synth(args) -> int:
    from workbench.loop.synth import synth

    out = synth(args.case, effects=args.effect or [], noise=args.noise, rate=args.rate, seed=args.seed,
                out=args.out, tire=args.tire, force=args.force, data_root=args.data_root, dt=args.dt)
    _print_summary(summary.synth_lines(out))
    return 0


def _cmd_effects_study(args) -> int:
    from workbench.loop.effects_study import run_study

    out = run_study(args.config, args.out, workers=args.workers, only=args.only, progress=not args.no_progress,
                    smoke=args.smoke, force=args.force)
    from workbench.loop.effects_tables import summary_lines
    print("\n".join(summary_lines(Path(out) / "runs.csv") + [f"wrote {out}/runs.csv, {out}/tables/, {out}/plots/"]))
    return 0


def _cmd_mismatch_study(args) -> int:
    import json

    from workbench.loop.mismatch_study import run_study

    out, summary = run_study(args.config, args.out, workers=args.workers, smoke=args.smoke, resume=args.resume,
                             force=args.force, progress=not args.quiet, seeds=args.seeds)
    print(json.dumps(summary, indent=2))
    print(f"wrote {out}/runs.csv, {out}/summary.json")
    return 0


def _add_diagnosis_commands(sub) -> None:
    sp = sub.add_parser("diagnose", help="fit the base model, trace the residual to missing effects, refit, report")
    sp.add_argument("case", help="case file (TOML) with observations (tracked positions make effects detectable)")
    sp.add_argument("--tire", default="gim", help="tyre model (default gim)")
    sp.add_argument("--estimator", default="box_complex",
                    help="estimator of the base fit, polished by least squares (default box_complex)")
    sp.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    sp.add_argument("--max-evals", type=int, default=3000, help="evaluation budget of the base estimator "
                    "(default 3000; the least-squares refits have their own)")
    sp.add_argument("--out", default=None, help="output folder (default results/<case name>/diagnose)")
    sp.add_argument("--candidates", default=None, metavar="NAME,...",
                    help="effects to try (default every registered effect the case does not declare)")
    sp.add_argument("--evidence", default="bic", metavar="bic|nested",
                    help="bic (default): delta-BIC with effective sample sizes decides; nested: also the "
                         "Bayesian evidence (ln Z, dynesty) of the base model and the two best candidates, "
                         "reported beside it (slow: up to 300000 simulations per model)")
    sp.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    _add_safety_options(sp)
    sp.set_defaults(func=_cmd_diagnose)

    sp = sub.add_parser("synth", help="make a new case with synthetic observations from an undeclared effect")
    sp.add_argument("case", help="case file (TOML); simulated with its [truth] where it has one")
    sp.add_argument("--effect", action="append", metavar="NAME:PARAM=VALUE,...",
                    help="an effect to put into the data, e.g. road_grade:grade_percent=5,direction_deg=90 "
                         "(repeatable; parameters not given take their defaults; none: clean data)")
    sp.add_argument("--noise", required=True, metavar="SIGMA_XY[,SIGMA_YAW_DEG]",
                    help="Gaussian noise, m (and deg, default 1.0); also the observations' sigmas")
    sp.add_argument("--rate", type=float, required=True, metavar="HZ", help="tracking rate, samples per second")
    sp.add_argument("--seed", type=int, required=True, help="noise seed")
    sp.add_argument("--tire", default="gim", help="tyre model that makes the data (default gim)")
    sp.add_argument("--dt", type=float, default=None, metavar="S",
                    help="integration step of the data, s (default the case's; the new case keeps its own)")
    sp.add_argument("--out", required=True, metavar="NEW_CASE.toml",
                    help="the new case; NEW_CASE.trajectory.csv and NEW_CASE.truth.json beside it")
    _add_safety_options(sp, what="case files")
    sp.set_defaults(func=_cmd_synth)

    sp = sub.add_parser("effects-study", help="detection study: effects x sizes x noise x seeds, and clean data")
    sp.add_argument("config", help="study file (TOML, e.g. experiments/undeclared-effects.toml)")
    sp.add_argument("--out", default=None, help="output folder (default results/<study name>)")
    sp.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    sp.add_argument("--only", action="append", choices=["calibration", "clean", "effect"],
                    help="run only these kinds of run (repeatable; default all)")
    sp.add_argument("--smoke", action="store_true",
                    help="a few runs of every kind (one per role and per effect, first noise level and seed, a "
                         "smaller budget) into results/<study name>-smoke: a try in minutes, not the study's rates")
    sp.add_argument("--no-progress", action="store_true", help="no progress line")
    _add_safety_options(sp, cases=False, what="tables and plots")
    sp.set_defaults(func=_cmd_effects_study)

    sp = sub.add_parser("mismatch-study", help="the diagnosis on data made with settings the fit does not share: "
                        "clean, library effects, effects the library lacks")
    sp.add_argument("config", help="study file (TOML, e.g. experiments/undeclared-effects-mismatch.toml)")
    sp.add_argument("--smoke", action="store_true", help="the smoke subset (first seed, clean data at three "
                    "mismatches, each effect once, [smoke_settings] budget) into results/<study name>-smoke")
    sp.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    sp.add_argument("--out", default=None, help="output folder (default results/<study name>[-smoke])")
    sp.add_argument("--resume", action="store_true", help="continue an interrupted run: keep every whole row of "
                    "DIR/runs.csv, run only the tasks it lacks")
    sp.add_argument("--seeds", type=int, default=None, metavar="N",
                    help="only the study's first N seeds (default all; --seeds 1 runs a third of a three-seed study)")
    sp.add_argument("--quiet", action="store_true", help="no progress line per finished task on stderr")
    sp.add_argument("--force", action="store_true", help="start over where DIR/runs.csv exists (it is replaced), "
                    "and replace a summary.json this workbench did not write (or that was changed since)")
    sp.set_defaults(func=_cmd_mismatch_study)

# --- end of the diagnosis commands


# --- measured-data commands (import-table, speed, validate): workbench/measured/import_table.py, speed.py,
# --- validate.py; docs/measured-data.md. Self-contained: build_parser calls _add_measured_commands.

def _cmd_import_table(args) -> int:
    from workbench.measured.import_table import import_test

    import_test(args.table, args.test, args.vehicles, args.out, force=args.force)
    _print_summary(summary.import_table_lines(args.out))
    return 0


def _cmd_speed(args) -> int:
    from workbench.fit.speed import speed_command, summary_lines

    log = None if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    out, res = speed_command(args.case, tire=args.tire, estimator=args.estimator, seed=args.seed,
                             max_evals=args.max_evals, out=args.out, force=args.force,
                             data_root=args.data_root, impact_model=args.impact_model, progress=log)
    lines, warnings = summary_lines(res)
    # its warnings on stderr in the commands' format, as every other command's (they were on stdout)
    _print_summary((lines, [f"workbench speed: warning: {w}" for w in warnings]))
    print(f"wrote {out}/speed.json")
    return 0


def _cmd_validate(args) -> int:
    from workbench.measured.validate import run_validation

    log = None if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    out, summary = run_validation(args.config, args.out, workers=args.workers, progress=log, force=args.force,
                                  resume=args.resume)
    print("\n".join(summary))
    print(f"wrote {out}/tables/validation.csv, {out}/validation.json, {out}/plots/speed_profiles.png")
    return 0


def _cmd_import_trajectory(args) -> int:
    from workbench.measured.import_trajectory import import_trajectory

    out, imp = import_trajectory(args.data, args.case, args.out, columns=args.columns, units=args.units,
                                 vehicle=args.vehicle, impact_time=args.impact_time, sigma_xy=args.sigma_xy,
                                 sigma_yaw_deg=args.sigma_yaw_deg, rest_speed=args.rest_speed,
                                 rest_window=args.rest_window, at_rest_ids=args.at_rest, force=args.force)
    declared = {v.strip() for v in (args.at_rest or "").split(",")}
    for vid in imp.at_rest:
        n = sum(r["vehicle"] == vid for r in imp.rows)
        print(f"{vid}: {n} tracked samples; {imp.end_summary(vid, declared)}")
    print("".join(f"{vid}: {n} tracked samples kept from the case (not in these data)\n" for vid, n in imp.carried.items()), end="")
    if imp.dropped_before_impact:
        print(f"dropped {imp.dropped_before_impact} samples before the impact (t < 0)")
    for w in imp.warnings:
        print(f"workbench import-trajectory: warning: {w}", file=sys.stderr)
    stem = out.name[: -len(".toml")]
    print(f"wrote {out}, {out.parent / (stem + '.trajectory.csv')}")
    return 0


def _cmd_posterior(args) -> int:
    from workbench.fit.posterior_output import posterior_command

    out, _ = posterior_command(args.case, tire=args.tire, estimator=args.estimator, seed=args.seed,
                               max_evals=args.max_evals, walkers=args.walkers, steps=args.steps, burn=args.burn,
                               progress=not args.quiet, out=args.out, force=args.force, data_root=args.data_root,
                               impact_model=args.impact_model, moves=args.moves, coords=args.coords)
    _print_summary(summary.posterior_lines(out))
    return 0


def _cmd_coverage(args) -> int:
    from workbench.studies.coverage import run_coverage, summary_lines

    log = None if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    out, record = run_coverage(args.study, args.out, n_cases=args.cases, seed=args.seed, force=args.force,
                               progress=log, resume=args.resume)
    for w in record["warnings"]:
        print(f"workbench coverage: warning: {w}", file=sys.stderr)
    print("\n".join(summary_lines(record)))
    print(f"wrote {out}/: coverage.csv, coverage.json, coverage.png")
    return 0


def _add_measured_commands(sub) -> None:
    sp = sub.add_parser("import-trajectory", help="make a case with tracked observations from a time history "
                        "(CSV of t, x, y, yaw per vehicle: a simulator's export or video tracking)")
    sp.add_argument("data", help="time history (CSV with a header)")
    sp.add_argument("--case", required=True, help="the case the data belong to (vehicles, impact, parameters)")
    sp.add_argument("--out", required=True, metavar="NEW_CASE.toml",
                    help="the new case; NEW_CASE.trajectory.csv beside it")
    sp.add_argument("--columns", default=None, metavar="Q=COLUMN,...",
                    help="column of each quantity vehicle, t, x, y, yaw, e.g. t=time,x=X,y=Y,yaw=heading "
                         "(default: columns named so)")
    sp.add_argument("--units", default=None, metavar="Q=UNIT,...",
                    help="t in s|ms, x and y in m|ft|in|cm|mm, yaw in deg|rad (default s, m, deg)")
    sp.add_argument("--vehicle", default=None, metavar="ID", help="the vehicle of a file without a vehicle column")
    sp.add_argument("--impact-time", type=float, default=0.0, metavar="T",
                    help="the impact's time on the data's clock, s (default 0): subtracted from every "
                         "time; earlier samples are dropped")
    from workbench.measured import import_trajectory as it  # its defaults, stated once there

    sp.add_argument("--sigma-xy", type=float, default=it.SIGMA_XY,
                    help=f"position sigma of each sample, m (default {it.SIGMA_XY:g})")
    sp.add_argument("--sigma-yaw-deg", type=float, default=it.SIGMA_YAW_DEG,
                    help=f"heading sigma, deg (default {it.SIGMA_YAW_DEG:g})")
    sp.add_argument("--rest-speed", type=float, default=it.REST_SPEED, metavar="M_PER_S",
                    help="a car is at rest where its speed stays below this over the last --rest-window "
                         f"seconds of its data (default {it.REST_SPEED:g} m/s; more where --sigma-xy makes a parked "
                         "car's speed more: 3 standard errors)")
    sp.add_argument("--rest-window", type=float, default=it.REST_WINDOW_S, metavar="S",
                    help=f"default {it.REST_WINDOW_S:g} s")
    sp.add_argument("--at-rest", default=None, metavar="ID,...",
                    help="vehicles whose last sample is their rest position whatever their data's last "
                         "--rest-window shows: seen to stop, or an export whose rows end at the stop "
                         "(`workbench simulate`'s trajectory.csv)")
    _add_safety_options(sp, cases=False, what="case files")
    sp.set_defaults(func=_cmd_import_trajectory)

    sp = sub.add_parser("import-table", help="make a case from one row of a staged-test table and a "
                        "vehicle-specification file")
    sp.add_argument("table", help="test table (CSV, the RICSAC subset's columns; docs/measured-data.md)")
    sp.add_argument("--test", required=True, help="the row's test name, e.g. RICSAC-3")
    sp.add_argument("--vehicles", required=True, metavar="SPECS.toml",
                    help="vehicle specifications and impact geometries (experiments/cases/measured/vehicles.toml)")
    sp.add_argument("--out", required=True, metavar="CASE.toml", help="the case file to write")
    _add_safety_options(sp, cases=False, what="case files")
    sp.set_defaults(func=_cmd_import_table)

    sp = sub.add_parser("speed", help="impact speeds (a one-vehicle case: initial speeds) with profile-likelihood "
                                        "intervals (68 %% and 95 %%)")
    sp.add_argument("case", help="case file (TOML) with '<id>.speed_kmh' under [parameters]")
    _add_best_fit_options(sp, "estimator of the best fit, polished by least squares", "random seed",
                          "tyre model; several separated by commas, or 'all': compared as discrete alternatives, "
                          "the intervals profiled over the choice")
    sp.add_argument("--out", default=None, help="output folder (default results/<case name>/speed)")
    sp.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    _add_safety_options(sp)
    sp.set_defaults(func=_cmd_speed)

    from workbench.fit import posterior as post  # its defaults, stated once there

    sp = sub.add_parser("posterior", help="posterior of every parameter by ensemble MCMC (emcee): credible "
                        "intervals of the impact speeds and delta-Vs, chain, convergence and corner plots")
    sp.add_argument("case", help="case file (TOML) with observations and [parameters]")
    _add_best_fit_options(sp, "estimator of the best fit the walkers start around, polished by least squares",
                          "random seed of the best fit and the chain")
    sp.add_argument("--walkers", type=int, default=None, help=f"walkers, even, at least twice the parameters "
                    f"(default max({post.MIN_WALKERS}, {post.WALKERS_PER_PARAMETER} x parameters))")
    sp.add_argument("--steps", type=int, default=post.STEPS, help=f"steps of every walker (default {post.STEPS})")
    sp.add_argument("--burn", type=int, default=post.BURN,
                    help=f"first steps dropped as burn-in (default {post.BURN})")
    sp.add_argument("--moves", default=post.DEFAULT_MOVES, help=f"emcee moves: {', '.join(post.MOVES)} "
                    f"(default {post.DEFAULT_MOVES}; de: differential evolution with snooker, mix: all three)")
    sp.add_argument("--coords", default=post.DEFAULT_COORDS, help=f"sampling coordinates: {', '.join(post.COORDS)} "
                    f"(default {post.DEFAULT_COORDS}; separation: e_n sampled as the normal separation speed)")
    sp.add_argument("--quiet", action="store_true", help="no progress (the best fit's lines and the steps' bar) "
                    "on stderr")
    sp.add_argument("--progress", action="store_true", help="(the default now; kept for scripts that pass it)")
    sp.add_argument("--out", default=None, help="output folder (default results/<case name>/posterior)")
    _add_safety_options(sp)
    sp.set_defaults(func=_cmd_posterior)

    sp = sub.add_parser("coverage", help="how often the posterior's 68 %% and 95 %% speed intervals cover the "
                        "truth, on synthetic cases drawn from a case's priors")
    sp.add_argument("study", help="coverage study (TOML, e.g. experiments/coverage.toml)")
    sp.add_argument("--out", default=None, help="output folder (default results/<study name>)")
    sp.add_argument("--cases", type=int, default=None, help="draw this many cases instead of the file's")
    sp.add_argument("--seed", type=int, default=None, help="seed of the draws, noise and chains instead of the "
                    "file's")
    sp.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    sp.add_argument("--resume", action="store_true", help="go on from the cases an interrupted run finished "
                    "(kept in DIR/cases.jsonl as each ends); the same settings, or more --cases")
    _add_safety_options(sp, cases=False)
    sp.set_defaults(func=_cmd_coverage)

    sp = sub.add_parser("validate", help="reconstruct measured cases with each tyre model: speeds, intervals, "
                        "diagnosis; writes tables/validation.csv")
    sp.add_argument("config", help="validation file (TOML, e.g. experiments/measured-validation.toml)")
    sp.add_argument("--out", default=None, help="output folder (default results/<validation name>)")
    sp.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    sp.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    _add_safety_options(sp, cases=False)
    sp.add_argument("--resume", action="store_true", help="continue an interrupted run: keep the tasks "
                    "DIR/tasks/ holds from the same settings, run only the rest")
    sp.set_defaults(func=_cmd_validate)

# --- end of the measured-data commands


def _add_best_fit_options(sp, estimator_help: str, seed_help: str, tire_help: str = "tyre model") -> None:
    """--tire, --estimator, --seed, --max-evals, --impact-model of the commands that start from a best fit."""
    sp.add_argument("--tire", default="gim", help=f"{tire_help} (default gim)")
    sp.add_argument("--estimator", default="box_complex", help=f"{estimator_help} (default box_complex)")
    sp.add_argument("--seed", type=int, default=0, help=f"{seed_help} (default 0)")
    sp.add_argument("--max-evals", type=int, default=3000, help="budget of the estimator (default 3000)")
    _add_impact_model_option(sp)


def _add_impact_model_option(sp) -> None:
    """--impact-model, the same on every command that simulates or estimates."""
    sp.add_argument("--impact-model", default=None, help="impact model (default: the case's [impact] model, "
                    "else ishikawa; see `workbench plugins`)")


def _add_safety_options(sp, cases: bool = True, what: str = "output files") -> None:
    """--force (replace files workbench did not write) and, where cases are read, --data-root."""
    sp.add_argument("--force", action="store_true", help=(
        "replace existing case files (without it an existing case file is never replaced, even one this "
        "command made before)" if what == "case files" else
        f"replace existing {what} that this workbench did not write (or that were changed since); without "
        "it such files are never replaced"))
    if cases:
        sp.add_argument("--data-root", default=None, metavar="DIR", help="a folder the case's data files "
                        "(trajectory) may lie in besides the case's own folder")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="workbench", description="Reconstruct traffic accidents and compare the estimators that do it.")
    p.add_argument("--version", action="version", version=f"workbench {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sp = sub.add_parser("plugins", help="list registered tyre models, estimators, effects and impact models")
    sp.add_argument("--json", action="store_true", help="print JSON instead of one line per plugin")
    sp.set_defaults(func=_cmd_plugins)

    sp = sub.add_parser("precompile", help="compile the kernels every command uses into numba's cache (once after "
                        "installing; `make setup` runs it): later commands load them instead of compiling")
    sp.add_argument("--tire", action="append", help="tyre model (repeatable; default every registered one)")
    sp.add_argument("--workers", type=int, default=1, help="tyre models compiled side by side (default 1)")
    sp.set_defaults(func=_cmd_precompile)

    sp = sub.add_parser("simulate", help="simulate a case forward with the values written in it")
    sp.add_argument("case", help="case file (TOML, docs/case-format.md)")
    sp.add_argument("--tire", default="gim", help="tyre model (default gim; see `workbench plugins`)")
    sp.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="override a parameter, e.g. --set A.friction=0.7 (repeatable)")
    sp.add_argument("--dt", type=float, default=None, help="integration step, s (default: the case's [simulation] dt; 0.01 where it gives none)")
    _add_impact_model_option(sp)
    sp.add_argument("--out", default=None, help="output folder (default results/<case name>/simulate)")
    _add_safety_options(sp)
    sp.set_defaults(func=_cmd_simulate)

    sp = sub.add_parser("estimate", help="estimate a case's [parameters] from its observations")
    sp.add_argument("case", help="case file (TOML)")
    sp.add_argument("--estimator", default="box_complex", help="estimator (default box_complex)")
    sp.add_argument("--tire", default="gim", help="tyre model (default gim)")
    sp.add_argument("--objective", default=None, choices=["paper", "wls"],
                    help="paper (seed eq. 30) or wls (chi-square); default wls where the case has sigmas, "
                         "delta-v, a trajectory or priors, else paper")
    sp.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    sp.add_argument("--max-evals", type=int, default=3000, help="evaluation budget (default 3000)")
    _add_impact_model_option(sp)
    sp.add_argument("--out", default=None, help="output folder (default results/<case name>/estimate)")
    _add_safety_options(sp)
    sp.add_argument("--no-polish", action="store_true", help="report the estimator's own answer: no local "
                    "least-squares polish after it (result.json records both where it runs)")
    sp.set_defaults(func=_cmd_estimate)

    sp = sub.add_parser("run", help="run an experiment file (cases x tyre models x estimators x seeds x budgets)")
    sp.add_argument("experiment", help="experiment file (TOML, docs/experiments.md)")
    sp.add_argument("--out", default=None, help="output folder (default results/<experiment name>)")
    sp.add_argument("--resume", action="store_true", help="continue an interrupted run: keep every whole row "
                    "of runs.csv, drop a torn last line, run only what is missing")
    sp.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    sp.add_argument("--executor", default="local", choices=["local", "dask"],
                    help="local processes, or a Dask distributed cluster (optional extra 'cluster')")
    sp.add_argument("--scheduler", default=None, help="Dask scheduler address, tls:// only, with --security "
                    "(default: start a local cluster with TLS on loopback)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    sp.add_argument("--no-plots", action="store_true", help="write runs.csv and the tables, draw no figures "
                    "(a later --resume of the finished run draws them)")
    sp.add_argument("--security", default=None, metavar="FILE", help="TLS credentials for a tls:// --scheduler "
                    "(TOML: ca_file, cert, key); a local cluster makes its own")
    _add_safety_options(sp, cases=False, what="tables and plots")
    sp.set_defaults(func=_cmd_run)

    sp = sub.add_parser("tire-curves", help="plot the force curves of tyre models side by side")
    sp.add_argument("--tire", action="append", help="tyre model to include: a name, NAME,NAME or all (repeatable; default all)")
    sp.add_argument("--fz", type=float, default=4000.0, help="normal load per axle, N (default 4000)")
    sp.add_argument("--friction", type=float, default=0.8, help="peak friction coefficient (default 0.8)")
    sp.add_argument("--out", default="tire-curves.png", help="output figure: .png, .pdf, .svg, ... "
                    "(default tire-curves.png)")
    _add_safety_options(sp, cases=False, what="figure files")
    sp.set_defaults(func=_cmd_tire_curves)
    _add_diagnosis_commands(sub)  # diagnose, synth, effects-study
    _add_measured_commands(sub)  # import-table, speed, validate
    return p


def main(argv: list[str] | None = None) -> int:
    with terminated_as_interrupt():
        try:
            return _main(argv)
        except KeyboardInterrupt as exc:   # while the parser was built (it imports numba, 1-5 s): a traceback,
            return interrupted(exc)         # and SIGTERM exit 1 (session 33's probe)


def _main(argv: list[str] | None) -> int:
    for stream in (sys.stdout, sys.stderr):
        # a non-UTF-8 terminal (LC_ALL=C) failed on a non-ASCII file name, exit 1: such characters print as escapes
        if (getattr(stream, "encoding", None) or "utf-8").lower().replace("-", "") != "utf8" and hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    args = build_parser().parse_args(_negative_lists_joined(sys.argv[1:] if argv is None else argv))

    def show(message, category, filename, lineno, file=None, line=None):
        # a library's warning (numpy, matplotlib, corner) in the command's own format, one line, on stderr
        print(f"workbench {args.command}: warning: {category.__name__} from "
              f"{Path(filename).parent.name}/{Path(filename).name}: {message}", file=sys.stderr)

    shown, warnings.showwarning = warnings.showwarning, show
    # a library's logging warning too (corner: "Too few points to create valid contours"), one line each,
    # named by its logger, or where that is the root logger (corner's) by its file, as `show` names it
    logged = logging.StreamHandler(sys.stderr)
    logged.addFilter(lambda r: setattr(r, "source", r.name if r.name != "root" else
                                       f"{Path(r.pathname).parent.name}/{Path(r.pathname).name}") or True)
    logged.setFormatter(logging.Formatter(f"workbench {args.command}: warning: %(source)s: %(message)s"))
    logged.setLevel(logging.WARNING)
    logging.getLogger().addHandler(logged)
    from workbench import errors
    from workbench.cases import schema

    errors.COMMAND = args.command
    schema.INPUTS_READ.clear()   # the files this command reads: never replaced by its outputs
    try:
        for option in ("out", "data_root", "scheduler", "security"):
            # an empty value fell back to the default without a word (`--out ""` from an unset shell variable)
            if getattr(args, option, None) == "":
                raise InputError("is empty; give a value or leave the option out", key="--" + option.replace("_", "-"))
        registry.check_command_options(args)   # --estimator, --impact-model, --tire, --data-root
        return args.func(args)
    except InputError as exc:
        for problem in exc.problems:
            print(f"workbench {args.command}: error: {problem}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        # the commands that keep their finished tasks say how to go on (effects-study goes on from
        # its runs.csv by itself, without --resume)
        how = ("; run the same command with --resume to go on from any finished tasks" if hasattr(args, "resume")
               else "; run the same command again to go on from any finished runs" if args.command == "effects-study"
               else "")
        return interrupted(exc, args.command, how)
    except OSError as exc:
        where = exc.filename2 or exc.filename   # (a rename's target: the user's file, not the staged copy)
        if exc.errno not in (errno.EACCES, errno.EPERM, errno.EROFS) or not where:
            return _failed(args, exc)
        # a file the user's setting denies (an immutable runs.csv, a read-only --out): exit 2, not 1
        print(f"workbench {args.command}: error: {where}: {exc.strerror.lower()}: this command must read or "
              "write it; change its permissions or choose another --out", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - the contract is exit 1 with a message
        if isinstance(exc, RuntimeError) and str(exc).startswith("Symlink loop"):
            # pathlib's resolve() on a link that leads back to itself (--out, a case, a trajectory): bad input
            print(f"workbench {args.command}: error: a loop of symbolic links at {str(exc)[len('Symlink loop from '):]}"
                  ": the link leads back to itself; fix or remove it", file=sys.stderr)
            return 2
        return _failed(args, exc)
    finally:
        warnings.showwarning, errors.COMMAND = shown, ""
        logging.getLogger().removeHandler(logged)


def _negative_lists_joined(argv: list[str]) -> list[str]:
    """``--noise -1,0.5`` as ``--noise=-1,0.5``: argparse takes a value starting with '-' for an option unless it
    is one plain negative number, and said "expected one argument" (session 40's probe); joined, the option's
    own check names the bad value."""
    out = list(argv)
    for i in range((out.index("--") if "--" in out else len(out)) - 1, 0, -1):   # (options only: not after --)
        if out[i - 1].startswith("--") and "=" not in out[i - 1] and re.fullmatch(r"-[\d.][^,\s]*(,[^,\s]*)+", out[i]):
            out[i - 1:i + 1] = [f"{out[i - 1]}={out[i]}"]
    return out


def _failed(args, exc: BaseException) -> int:
    """Exit 1: a failure that is not the input's (a bug, a broken plugin, a full disk)."""
    print(f"workbench {args.command}: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
    if os.environ.get("WORKBENCH_DEBUG"):
        traceback.print_exc()   # called inside the except clause: the exception being handled
    return 1


if __name__ == "__main__":
    sys.exit(main())
