"""Validation against measured staged collisions (``workbench validate``).

A validation file (TOML) names measured cases (with ``[measured]`` speeds),
tyre models and an estimator. For every case and tyre model it reconstructs
the impact speeds with their profile-likelihood intervals
(:mod:`workbench.fit.speed`), then runs the diagnosis (:mod:`workbench.loop.diagnosis`,
where it is installed) and writes one row per vehicle to
``DIR/tables/validation.csv``: measured and estimated speed, the 95 % interval
and whether it is determined, the error, each car's delta-V estimated and
measured, its rest-position error before and after the diagnosis, the effects
the diagnosis added and its verdict. ``DIR/validation.json`` holds everything
(profiles, fits, diagnoses); ``DIR/plots/speed_profiles.png`` the profiles.

File format::

    format = 1
    name = "measured-validation"
    cases = ["cases/measured/ricsac-3.toml", "cases/measured/ricsac-7.toml"]  # relative to this file
    tire_models = ["gim", "modified_sakai", "sakai"]
    estimator = "box_complex"      # the global estimator; least squares polishes its result
    seed = 0
    max_evals = 3000               # the estimator's budget
    starts = 8                     # extra Latin-hypercube starts for least squares
    speed_scan = 8                 # each speed held at this many values across its range, the rest
                                   # refitted: starts in every speed basin (0: no scan)
    profile_steps = 24             # grid points per side of each speed profile (then on to the band's edge)
    refit_evals = 1500             # budget of each refit on the profile
    diagnose = true                # run the diagnosis where workbench.loop.diagnosis exists
    diagnosis_max_evals = 3000
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import pandas as pd

from workbench import io, registry
from workbench.cases.case import load_case
from workbench.cases.schema import Key, Walker, every, listed_once, nonnegative, read_toml, within
from workbench.errors import InputError, Problem, warn
from workbench.fit.search import speed_names
from workbench.measured.validate_report import fit_caveats, profile_figure, summary_lines, tyre_envelope_rows
from workbench.studies.execution import die_with_parent, local_workers
from workbench.studies.settings import file_hashes

#: the file's settings every task is run with (a task file made with others is run again on --resume)
TASK_SETTINGS = ("estimator", "seed", "max_evals", "starts", "speed_scan", "profile_steps", "refit_evals",
                 "diagnose", "diagnosis_max_evals")

COLUMNS = [
    "case", "tire_model", "vehicle", "speed_parameter", "speed_measured_kmh", "speed_estimated_kmh",
    "speed_low_kmh", "speed_high_kmh", "speed_low68_kmh", "speed_high68_kmh", "speed_status",
    "speed_scale", "speed_low_scaled_kmh", "speed_high_scaled_kmh", "speed_status_scaled",
    "speed_jagged", "speed_error_kmh", "speed_error_pct", "measured_in_95", "measured_in_95_scaled",
    "delta_v_measured_kmh", "delta_v_estimated_kmh", "delta_v_error_kmh",
    "rest_error_m", "rest_yaw_error_deg", "rest_error_before_m", "rest_error_after_m",
    "chi2_min", "n_residuals", "n_parameters", "model_adequate",
    "diagnosis_verdict", "diagnosis_effects", "diagnosis_detectable", "speed_after_diagnosis_kmh",
    "speed_error_after_diagnosis_kmh",
    "estimator", "wall_time_s", "note",
]

#: limits on the file's work settings: an evaluation at about 0.3 ms, a budget of 10^6 is five
#: minutes of one core per fit, and every profile point refits
_BUDGET = within(1, 1_000_000, "evaluations per fit; 10^6 is about five minutes of one core")
_STARTS = within(0, 1_000, "starting points per fit, each a local search")


def _nonempty(v):
    return None if v else "must not be empty"


SCHEMA = {
    "format": Key("integer", default=1),
    "name": Key("string", required=True, check=io.slug_problem),
    "title": Key("string"),
    "cases": Key("strings", required=True, check=every(_nonempty, listed_once)),
    "tire_models": Key("strings", default=["gim", "modified_sakai", "sakai"], check=every(_nonempty, listed_once)),
    "estimator": Key("string", default="box_complex"),
    "seed": Key("integer", default=0, check=nonnegative),
    "max_evals": Key("integer", default=3000, check=_BUDGET),
    "starts": Key("integer", default=8, check=_STARTS),
    "speed_scan": Key("integer", default=8, check=_STARTS),
    "profile_steps": Key("integer", default=24, check=within(1, 1_000, "points per speed profile, each a refit")),
    "refit_evals": Key("integer", default=1500, check=_BUDGET),
    "diagnose": Key("boolean", default=True),
    "diagnosis_max_evals": Key("integer", default=3000, check=_BUDGET),
}


def load_config(path: str | Path) -> dict:
    path = Path(path)
    file = str(path)
    _, data = read_toml(path, "validation")
    w = Walker(file)
    d = w.table(data, SCHEMA, "")
    if w.problems:
        raise InputError(w.problems)
    problems, d["warnings"] = [], []
    if not d["diagnose"] and "diagnosis_max_evals" in data:   # (it did nothing, without a word: session 39's probe;
        d["warnings"].append(f"{file}: diagnosis_max_evals: is the diagnosis's budget, and diagnose = false runs "  # a
                             "no diagnosis: it is not used")   # warning, not a refusal: turning the diagnosis off is one key, the review)
        warn(d["warnings"][-1])   # now, and with the table's warnings and in validation.json (session 41's probe)
    for t in d["tire_models"]:
        if t not in registry.names("tire_models"):
            problems.append(Problem(file, "tire_models", f"unknown tyre model {t!r}"
                                    + registry.suggest(t, registry.names("tire_models"))))
    if d["estimator"] not in registry.names("estimators"):
        problems.append(Problem(file, "estimator", f"unknown estimator {d['estimator']!r}"
                                + registry.suggest(d["estimator"], registry.names("estimators"))))
    cases, names, stems = [], {}, {}
    for i, rel in enumerate(d["cases"]):
        p = (path.parent / rel).resolve()
        try:
            case = load_case(p)
        except InputError as e:
            problems.extend(Problem(file, f"cases[{i}]", str(q)) for q in e.problems)
            continue
        if not case.measured:
            problems.append(Problem(file, f"cases[{i}]", f"{rel} has no [measured] values to validate against"))
        if not speed_names(case):   # (the speed's name in one place: search.speed_parameter)
            problems.append(Problem(file, f"cases[{i}]", f"{rel} estimates no speed ('<id>.speed_kmh' "
                                    "under [parameters])"))
        same = next((q for q in cases if os.path.samefile(q, p)), None)
        if same is not None:   # (written two ways, "a/../a/x.toml": every row came twice)
            problems.append(Problem(file, f"cases[{i}]", f"{rel} is listed twice (the same file as {same})"))
        # the tables' `case` column and the tyre-envelope row go by the case's name, the task files
        # by the file's stem: two cases sharing either would be merged or overwrite each other
        for key, value, taken in (("name", case.name, names), ("file name", p.stem, stems)):
            if same is None and value in taken:
                problems.append(Problem(file, f"cases[{i}]", f"{rel} has the same {key} {value!r} as {taken[value]}: "
                                        "the validation's rows and task files are keyed by both; rename one"))
            taken.setdefault(value, str(p))
        cases.append(str(p))
    if problems:
        raise InputError(problems)
    d["case_paths"] = cases
    d["path"] = path
    return d


def diagnosis_function():
    """``workbench.loop.diagnosis.diagnose_case`` where the diagnosis is installed, else None."""
    try:
        from workbench.loop import diagnosis
    except ImportError:
        return None
    return getattr(diagnosis, "diagnose_case", None)


def _delta_v(problem, x: np.ndarray) -> dict[str, float]:
    """|change of CG velocity| in the impact (km/h) per vehicle at parameters x; empty for a
    one-vehicle case (no impact: its 'delta-V' would be a confident 0)."""
    if problem.case.one_vehicle:
        return {}
    res = problem.model.simulate(np.atleast_2d(x))
    vals = problem.model.values(np.atleast_2d(x))
    out = {}
    for i, v in enumerate(problem.case.vehicles):
        sp, co = vals[f"{v.id}.speed_kmh"][0], vals[f"{v.id}.course_deg"][0]
        v0 = np.array([sp * math.cos(co), sp * math.sin(co)])
        out[v.id] = float(np.hypot(*(res.post_impact[0, i, 3:5] - v0)) * 3.6)
    return out


def _rest_errors(problem, x: np.ndarray) -> tuple[dict[str, tuple[float, float]], list[str]]:
    """(distance m, yaw deg) from each observed rest at parameters x, and the cars left out because
    they are still moving at t_max: where such a car is at t_max is not a rest position, so its
    'rest error' would be a number that means nothing (session 35's validate probe)."""
    from workbench.fit.estimate import rest_errors
    from workbench.physics.checks import moving_where_rest_observed

    res = problem.model.simulate(np.atleast_2d(x))
    moving = moving_where_rest_observed(problem.case, res)
    return {v: (e["distance_m"], e["yaw_deg"]) for v, e in rest_errors(problem.case, res).items()
            if v not in moving}, moving


def _status(p, level: str, unsettled: bool = False) -> str:
    """An interval's status as the table says it: determined or run to a bound, and (what speed.json's
    reliable_95 also asks) where the profile is jagged or the profiles did not settle. Why: a jagged,
    unsettled profile was "determined" in the CSV, the table people read, while the terminal said
    its intervals were not to be read as such (session 31's probe)."""
    sides = [s for s, b in (("low", p.low_at_bound[level]), ("high", p.high_at_bound[level])) if b]
    out = "determined" if not sides else "not determined: runs to the " + " and ".join(sides) + " bound"
    if p.jagged:
        out += "; jagged profile (refits in other minima: not one clean interval)"
    if unsettled:
        out += "; the profiles did not settle (refits kept finding better fits)"
    held = [f"{side} end held by {', '.join(names)} at a bound" for side, names in p.held.items() if names]
    if held and level.startswith("95"):   # (speed.json's reliable_95 asks it since session 33)
        out += "; " + ", ".join(held) + " (the [parameters] ranges, not the data)"
    return out


def run_task(task: dict) -> dict:
    """One case with one tyre model: speeds, intervals, diagnosis; rows and a JSON record."""
    from workbench.fit.speed import reconstruct_speeds

    t0 = time.perf_counter()
    case = load_case(task["case_path"])
    tire = task["tire"]
    res = reconstruct_speeds(case, tire, task["estimator"], task["seed"], task["max_evals"],
                             profile_steps=task["profile_steps"], refit_evals=task["refit_evals"],
                             starts=task["starts"], scan_values=task["speed_scan"])
    problem = res.problem
    dv_est = _delta_v(problem, res.fit.x)
    rest_err, moving = _rest_errors(problem, res.fit.x)
    dv_meas = {d.vehicle: d.delta_v * 3.6 for d in case.observations.delta_v}
    record = {"speed": res.as_dict()}
    diag_json, diag, note = None, None, ""
    fn = diagnosis_function() if task["diagnose"] else None
    if task["diagnose"] and fn is None:
        note = "diagnosis not available (workbench.loop.diagnosis has no diagnose_case)"
    elif fn is not None:
        try:
            diag = fn(case, tire=tire, estimator=task["estimator"], seed=task["seed"],
                      max_evals=task["diagnosis_max_evals"])
            diag_json = diag.to_json()
            record["diagnosis"] = diag_json
        except Exception as exc:  # noqa: BLE001 - a failing diagnosis must not lose the speed results
            note = f"diagnosis failed: {type(exc).__name__}: {exc}"
    speed_after = {}
    if diag is not None:
        try:
            vals = diag.final.values()
            speed_after = {n.split(".", 1)[0]: v * (1.609344 if n.endswith("_mph") else 1.0)
                           for n, v in vals.items() if n.endswith((".speed_kmh", ".speed_mph"))}
        except Exception:  # noqa: BLE001
            speed_after = {}
    from workbench.fit.search import speed_parameter

    rows = []
    for v in case.vehicles:
        vid = v.id
        name = speed_parameter(case, vid)
        measured = case.measured_value(f"{vid}.speed_kmh")   # km/h, given in either unit
        row = {c: None for c in COLUMNS}
        row.update(case=case.name, tire_model=tire, vehicle=vid, estimator=task["estimator"],
                   speed_parameter=name or "", speed_measured_kmh=measured,
                   chi2_min=res.chi2_min, n_residuals=res.n_residuals, n_parameters=res.n_parameters,
                   model_adequate=res.model_adequate, wall_time_s=None, note=note)
        pf = 1.609344 if (name or "").endswith("_mph") else 1.0
        if name is not None:
            p = res.profiles[name]
            row.update(speed_estimated_kmh=p.estimate * pf,
                       speed_low_kmh=None if p.low["95"] is None else p.low["95"] * pf,
                       speed_high_kmh=None if p.high["95"] is None else p.high["95"] * pf,
                       speed_low68_kmh=None if p.low["68"] is None else p.low["68"] * pf,
                       speed_high68_kmh=None if p.high["68"] is None else p.high["68"] * pf)
            row["speed_status"] = _status(p, "95", res.unsettled)
            row["speed_jagged"] = p.jagged
            if not res.model_adequate:
                row["speed_status"] += (f"; model does not fit (chi2 {res.chi2_min:.0f} for {res.n_residuals} "
                                        "residuals): the interval is too narrow")
            row["speed_status"] += "".join(f"; {c}" for c in fit_caveats(record["speed"]))
            if p.scale is not None:
                row.update(speed_scale=p.scale,
                           speed_low_scaled_kmh=None if p.low["95s"] is None else p.low["95s"] * pf,
                           speed_high_scaled_kmh=None if p.high["95s"] is None else p.high["95s"] * pf,
                           speed_status_scaled=_status(p, "95s", res.unsettled))
            else:
                row["speed_status_scaled"] = ("n/a: discrete alternatives profiled (no common scale)" if res.alternatives
                                              else "n/a: no degrees of freedom (as many unknowns as numbers)")
        else:
            row.update(speed_estimated_kmh=v.impact_state.speed * 3.6, speed_status="fixed (not estimated)")
        if measured is not None and row["speed_estimated_kmh"] is not None:
            row["speed_error_kmh"] = row["speed_estimated_kmh"] - measured
            row["speed_error_pct"] = (100.0 * row["speed_error_kmh"] / measured) if measured > 0 else None
            for col, lo, hi in (("measured_in_95", row["speed_low_kmh"], row["speed_high_kmh"]),
                                ("measured_in_95_scaled", row["speed_low_scaled_kmh"], row["speed_high_scaled_kmh"])):
                if name is None or (col.endswith("scaled") and row["speed_scale"] is None):
                    continue
                row[col] = bool((lo is None or lo <= measured) and (hi is None or measured <= hi))
        row["delta_v_measured_kmh"] = dv_meas.get(vid)
        row["delta_v_estimated_kmh"] = dv_est.get(vid)
        if vid in dv_meas and vid in dv_est:
            row["delta_v_error_kmh"] = dv_est[vid] - dv_meas[vid]
        if vid in rest_err:
            row["rest_error_m"], row["rest_yaw_error_deg"] = rest_err[vid]
        elif vid in moving:
            row["note"] = "; ".join(filter(None, (row["note"], f"{vid} is still moving at t_max = {case.t_max:g} s in "
                                                  "the best fit: no rest error (raise simulation.t_max)")))
        if diag_json is not None:
            row["rest_error_before_m"] = diag_json["before"]["rest_distance_m"].get(vid)
            row["rest_error_after_m"] = diag_json["after"]["rest_distance_m"].get(vid)
            row["diagnosis_verdict"] = diag_json.get("residual_verdict")
            row["diagnosis_effects"] = "; ".join(
                s["effect"] + "(" + ", ".join(f"{k}={val:.4g}" for k, val in s.get("params", {}).items()
                                            if isinstance(val, (int, float))) + ")"
                for s in diag_json.get("selected", [])) or "none"
            row["diagnosis_detectable"] = diag_json.get("detectable")
            if vid in speed_after:
                row["speed_after_diagnosis_kmh"] = speed_after[vid]
                if measured is not None:
                    row["speed_error_after_diagnosis_kmh"] = speed_after[vid] - measured
        rows.append(row)
    wall = time.perf_counter() - t0
    for row in rows:
        row["wall_time_s"] = wall
    record.update(case=case.name, tire_model=tire, wall_time_s=wall, note=note)
    return {"rows": rows, "record": record}


def _task_file(out_dir: Path, task: dict) -> Path:
    return out_dir / "tasks" / f"{Path(task['case_path']).stem}__{task['tire']}.json"


def _finished(out_dir: Path, task: dict) -> tuple[dict | None, str | None]:
    """A finished task's result from an earlier run with the same settings, else None, and why it
    is run again where a file was there (a file from other settings names the settings that differ;
    a resumed run said only "0 of 1 tasks already done": session 35's validate probe)."""
    import json

    from workbench.studies.settings import differences

    path = _task_file(out_dir, task)
    if not path.exists():
        return None, None
    try:
        data = json.loads(path.read_text())
        old = data["task"]
        result = data["result"]
    except (OSError, ValueError, KeyError, TypeError):
        return None, f"{path.name} is unreadable (torn by an interrupted run?)"
    if old == task:
        return result, None
    changed = differences(old, task, growth=()) if isinstance(old, dict) else ["task"]
    changed = ["the case file's contents" if c.startswith("files") else c for c in changed]
    return None, f"its settings differ from the earlier run's ({', '.join(dict.fromkeys(changed))})"


def run_validation(config: str | Path, out: str | Path | None = None, workers: int = 1, progress=None,
                   force: bool = False, resume: bool = False) -> tuple[Path, list[str]]:
    """Run a validation file; write DIR/tables/validation.csv, DIR/validation.json, DIR/plots/.

    Each finished task (a case with a tyre model) is also written to DIR/tasks/ as it ends;
    ``resume`` keeps those made with the same settings and runs only the rest. Returns the folder
    and the terminal summary (:func:`summary_lines`)."""
    cfg = load_config(config)
    workers = local_workers(workers)
    outs = io.output_set(Path(out) if out else Path("results") / cfg["name"],
                         ["tables/validation.csv", "validation.json", "plots/speed_profiles.png"], force=force,
                         command="validate")
    with io.folder_lock(outs.out_dir):   # one runner per folder: two would run every task twice
        return _validate(cfg, outs, workers, progress, force, resume)


def _validate(cfg: dict, outs, workers: int, progress, force: bool, resume: bool) -> tuple[Path, list[str]]:
    out_dir = outs.out_dir
    tasks = [{"case_path": p, "tire": t, **{k: cfg[k] for k in TASK_SETTINGS},
              # the case's contents (and its trajectory's, its alternatives'): a --resume after an edit of
              # the data reran nothing and printed the old speeds (session 26)
              "files": file_hashes([p], Path(p).parent)}
             for p in cfg["case_paths"] for t in cfg["tire_models"]]
    earlier = sorted((out_dir / "tasks").glob("*.json")) if not (resume or force) else []
    if earlier:   # as `run` and `coverage` do: without a word, a smaller config replaced a fuller table
        raise InputError(f"{out_dir / 'tasks'} holds {len(earlier)} finished task(s) of an earlier run: --resume "
                         "goes on from them (a task with other settings is run again), --force starts over",
                         key="--out")
    say = progress or (lambda msg: None)
    notes = list(cfg["warnings"]) + (_resume_warnings(cfg, out_dir, tasks) if resume else [])
    for w in notes[len(cfg["warnings"]):]:
        warn(w)
    found = [_finished(out_dir, t) if resume else (None, None) for t in tasks]
    results: list[dict | None] = [r for r, _ in found]
    todo = [k for k, r in enumerate(results) if r is None]
    if resume:
        say(f"resuming: {len(tasks) - len(todo)} of {len(tasks)} tasks already done")
        for t, (_, why) in zip(tasks, found):
            if why:
                say(f"  run again: {Path(t['case_path']).stem} {t['tire']}: {why}")
    t0 = time.perf_counter()

    def done(k: int, result: dict, n: int) -> None:
        results[k] = result
        io.write_json(_task_file(out_dir, tasks[k]), {"task": tasks[k], "result": result})
        say(f"[{n}/{len(todo)}] {Path(tasks[k]['case_path']).stem} {tasks[k]['tire']} "
            f"({time.perf_counter() - t0:.0f} s)")

    if workers == 1:
        for n, k in enumerate(todo, 1):
            done(k, run_task(tasks[k]), n)
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent) as pool:
            futs = {pool.submit(run_task, tasks[k]): k for k in todo}
            for n, fut in enumerate(as_completed(futs), 1):
                done(futs[fut], fut.result(), n)
    rows = [row for r in results for row in r["rows"]] + tyre_envelope_rows(results)
    frame = pd.DataFrame(rows, columns=COLUMNS)
    diag_available = diagnosis_function() is not None
    # what made the rows, beside them (validation.json named the config file only: session 35's probe)
    settings = {"tire_models": cfg["tire_models"], **{k: cfg[k] for k in TASK_SETTINGS}}
    data = {"name": cfg["name"], "title": cfg["title"] or cfg["name"], "config": str(cfg["path"]),
            "settings": settings, "files": file_hashes([cfg["path"], *cfg["case_paths"]], Path(cfg["path"]).parent),
            "provenance": io.provenance(None), "diagnosis_available": diag_available,
            "interval": "95 % profile-likelihood interval (delta chi2 <= 3.84); 68 % (<= 1) beside it",
            "wall_time_s": time.perf_counter() - t0, "warnings": notes, "runs": [r["record"] for r in results]}
    with outs:
        outs.write_csv("tables/validation.csv", frame)
        outs.write_json("validation.json", data)
        outs.save_figure("plots/speed_profiles.png", profile_figure([r["record"] for r in results], data["title"]))
    # (``notes`` went to stderr as they arose, and are in validation.json: not a second time here, the review)
    return outs.out_dir, summary_lines(rows, [r["record"] for r in results])


def _resume_warnings(cfg: dict, out_dir: Path, tasks: list[dict]) -> list[str]:
    """What a --resume into ``out_dir`` changes without refusing: a validation of another name replaces the
    table there, and finished tasks this file does not ask for are left out of it (session 41's probe: a
    6-row table became another file's 2 rows, exit 0; `run` warns of the one, `coverage` of the other)."""
    import json

    out = []
    try:
        was = json.loads((out_dir / "validation.json").read_text(encoding="utf-8")).get("name")
    except (OSError, ValueError, AttributeError):
        was = None
    if was is not None and was != cfg["name"]:
        out.append(f"{out_dir} holds the table of the validation {was!r}; it is replaced by {cfg['name']!r}'s "
                   "(its finished tasks stay in tasks/; choose another --out to keep both tables)")
    asked = {_task_file(out_dir, t).name for t in tasks}
    beyond = sorted(p.stem for p in (out_dir / "tasks").glob("*.json") if p.name not in asked)
    if beyond:
        out.append(f"{len(beyond)} finished task(s) in {out_dir / 'tasks'} that this file does not ask for are left "
                   f"out of its table: {', '.join(beyond)}")
    return out
