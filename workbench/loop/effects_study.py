"""The undeclared-effects study (``workbench effects-study CONFIG``; docs/diagnosis.md).

How well does ``workbench diagnose`` find an effect the case does not declare,
and how often does it claim one that is not there? A study file (TOML, e.g.
``experiments/undeclared-effects.toml``) names scenario cases, effects with
their sizes, noise levels and seeds. Three kinds of run:

``effect``       data made (in memory, :func:`workbench.loop.synth.make_synthetic`)
                 with one effect at one size, one noise level, one seed;
``clean``        data with no effect: the false-positive rate;
``calibration``  clean data on other seeds, to set the delta-BIC threshold
                 (its rows carry every candidate's delta-BIC, so the threshold
                 can be chosen from them and checked on the ``clean`` rows).

Every finished run is one row of ``DIR/runs.csv``, appended with one write and
a flush as it finishes; a run already in ``runs.csv`` is not run again (a killed
study goes on where it stopped). Tables (``DIR/tables/*.csv``) and figures
(``DIR/plots/*.png``) are made from ``runs.csv`` alone (:func:`write_tables`).
"""

from __future__ import annotations

import csv
import io as _io
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from workbench import io
from workbench.cases.plausibility import MAX_STEPS
from workbench.cases.schema import SEED_LIMIT, near, read_toml, sigma_problem
from workbench.errors import InputError, Problem
# the tables and figures, made from runs.csv alone, live in effects_tables.py
from workbench.loop.effects_tables import TABLE_FILES, write_tables
from workbench.studies.execution import MAX_DIAGNOSES, execute, local_workers

KEY_COLUMNS = ["role", "scenario", "effect", "size", "noise_xy", "noise_yaw_deg", "seed"]
ROLES = ("calibration", "clean", "effect")


# --------------------------------------------------------------------------- the study file

def load_study(path: str | Path) -> dict:
    """Read and check a study file; InputError names the file and key of every problem."""
    from workbench.cases.case import load_case
    from workbench.loop.synth import check_effect_params, load_effect

    path = Path(path)
    file = str(path)
    _, data = read_toml(path, "study")
    problems = []

    def need(d, key, kind, where, default=None):
        if key not in d:
            if default is None:
                problems.append(Problem(file, f"{where}{key}", "missing"))
            return default
        v = d[key]
        if kind is float and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if not isinstance(v, kind) or isinstance(v, bool):
            what = {int: "a whole number", float: "a number", str: "a string", list: "a list"}.get(kind, kind.__name__)
            problems.append(Problem(file, f"{where}{key}", f"must be {what}, not {v!r}"))
            return default
        return v

    known = {"format", "name", "title", "tire_model", "estimator", "max_evals", "rate_hz", "noise_levels", "clean",
             "calibration", "effects", "threshold"}
    for k in data:
        if k not in known:
            problems.append(Problem(file, k, "unknown key" + near(k, sorted(known))))
    study = {
        "path": path, "name": need(data, "name", str, ""),   # required: it names results/<name> (none wrote into results/)
        "title": need(data, "title", str, "", str(data.get("name", ""))),   # (a number was taken as a title)
        "tire_model": need(data, "tire_model", str, "", "gim"), "estimator": need(data, "estimator", str, "",
                                                                                "box_complex"),
        "max_evals": need(data, "max_evals", int, "", 3000), "rate_hz": need(data, "rate_hz", float, "", 10.0),
        "threshold": data.get("threshold"),
    }
    if study["name"] and (msg := io.slug_problem(study["name"])):
        problems.append(Problem(file, "name", msg))
    # the file's own keys named (they were reported as --max-evals and --rate, options the command has
    # not; a threshold "high" was a ValueError, nan and -1e9 were taken)
    from workbench.fit.estimate import MAX_EVALS

    if not 1 <= study["max_evals"] <= MAX_EVALS:
        problems.append(Problem(file, "max_evals", f"must be a whole number from 1 to {MAX_EVALS:,}, "
                                                   f"not {study['max_evals']!r}"))
    if not (math.isfinite(study["rate_hz"]) and study["rate_hz"] > 0):
        problems.append(Problem(file, "rate_hz", f"must be a positive number of samples per second, "
                                                 f"not {study['rate_hz']!r}"))
    from workbench import registry

    for key, kind in (("tire_model", "tire_models"), ("estimator", "estimators")):
        if study[key] and study[key] not in registry.names(kind):   # (named no file or key before)
            problems.append(Problem(file, key, f"unknown {kind[:-1].replace('_', ' ')} {study[key]!r}"
                                    + registry.suggest(study[key], registry.names(kind))))
    t = study["threshold"]
    if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float)) or not (math.isfinite(t) and t >= 0)):
        problems.append(Problem(file, "threshold", f"must be a delta-BIC, a number >= 0, not {t!r}"))
    levels = data.get("noise_levels", [[0.03, 0.5]])
    if not (isinstance(levels, list) and levels and all(isinstance(x, list) and len(x) == 2 and
                                                       all(isinstance(y, (int, float)) and not isinstance(y, bool)
                                                           and y > 0 for y in x)
                                                       for x in levels)):
        problems.append(Problem(file, "noise_levels", "must be a list of [sigma_xy_m, sigma_yaw_deg] pairs, "
                                "both positive"))
        levels = []
    study["noise_levels"] = [(float(a), float(b)) for a, b in levels]
    for j, (a, b) in enumerate(study["noise_levels"]):   # they become the data's sigmas: the loader's limits
        if msg := sigma_problem(a, "m") or sigma_problem(b, "deg"):
            problems.append(Problem(file, f"noise_levels[{j}]", msg))
    if len(set(study["noise_levels"])) != len(study["noise_levels"]):
        problems.append(Problem(file, "noise_levels", "a noise level is listed twice (its runs would count twice)"))
    cases: dict[str, object] = {}

    def case_at(rel, where):
        p = (path.parent / rel).resolve()
        if str(p) not in cases:
            if any(Path(c).stem == p.stem for c in cases):   # runs.csv knows a scenario by its file's stem
                problems.append(Problem(file, where, f"another scenario's file is also named {p.name}: rename one"))
            try:
                cases[str(p)] = load_case(p)
            except InputError as exc:
                problems.extend(Problem(file, where, str(q)) for q in exc.problems)
                return None
        return str(p)

    def whole(d, key, where, default):
        """A non-negative whole number (a seed, a count)."""
        v = need(d, key, int, where, default)
        if not 0 <= v < SEED_LIMIT:
            problems.append(Problem(file, f"{where}{key}", f"must not be negative, not {v}" if v < 0 else
                                    f"must be below 2**63, not {v}"))
            return default
        return v

    def unknown_keys(d, allowed, where):
        problems.extend(Problem(file, f"{where}{k}", "unknown key" + near(k, allowed)) for k in d if k not in allowed)

    for role in ("clean", "calibration"):
        d = data.get(role, {})
        if not isinstance(d, dict):
            problems.append(Problem(file, role, "must be a table"))
            d = {}
        unknown_keys(d, ("scenarios", "first_seed", "count"), f"{role}.")
        scen, paths = need(d, "scenarios", list, f"{role}.", []), []
        for i, sc in enumerate(scen):
            if isinstance(sc, str):
                paths.append(case_at(sc, f"{role}.scenarios[{i}]"))
            else:
                problems.append(Problem(file, f"{role}.scenarios[{i}]", f"must be a case path, not {sc!r}"))
        if len(set(filter(None, paths))) != len(list(filter(None, paths))):   # resolved: "./a/x.toml" is "a/x.toml"
            problems.append(Problem(file, f"{role}.scenarios", "a scenario is listed twice"))
        study[role] = {"scenarios": [p for p in paths if p], "first_seed": whole(d, "first_seed", f"{role}.", 0),
                       "count": whole(d, "count", f"{role}.", 0)}
        if study[role]["count"] and not scen:   # runs asked for on no scenario: none made, without a word
            problems.append(Problem(file, f"{role}.scenarios", f"count = {study[role]['count']} runs on no scenario: "
                                    "give the scenarios (case paths), or count = 0"))
        if scen and "count" not in d:   # ... and scenarios with no count: none made either (session 40's probe)
            problems.append(Problem(file, f"{role}.count", f"missing: how many {role} runs per scenario and noise "
                                    f"level ({len(scen)} scenario(s) listed; count = 0 to make none)"))
    effects, acting = [], []   # (acting: each size's key, scenario and effect, checked below to act at all)
    entries = data.get("effects", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        problems.append(Problem(file, "effects", "must be an array of tables ([[effects]])"))
        entries = []
    for i, e in enumerate(entries):
        where = f"effects[{i}]."
        unknown_keys(e, ("name", "scenario", "seeds", "sizes"), where)
        # each required: an entry without name, scenario, seeds or sizes was skipped (or run at seed 0)
        # without a word (session 31's probe)
        name = need(e, "name", str, where, None) or ""
        scen = need(e, "scenario", str, where, None) or ""
        seeds = need(e, "seeds", list, where, None)
        seeds = [0] if seeds is None else seeds   # (missing: said above; [0] keeps the checks below quiet)
        if not seeds:   # (the effect got no runs, and its detection table was missing, without a word)
            problems.append(Problem(file, f"{where}seeds", "must not be empty: an effect without seeds has no runs"))
        elif not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < SEED_LIMIT for x in seeds):
            problems.append(Problem(file, f"{where}seeds", f"must be a list of non-negative whole numbers, not {seeds!r}"))
            seeds = []
        elif len(set(seeds)) != len(seeds):
            problems.append(Problem(file, f"{where}seeds", "a seed is listed twice (its runs would count twice)"))
        sizes = need(e, "sizes", list, where, None) or []
        if "sizes" in e and not sizes:
            problems.append(Problem(file, f"{where}sizes", "must not be empty: an effect without sizes has no runs"))
        p = case_at(scen, f"{where}scenario") if scen else None
        known_name = bool(name)
        try:
            if name:
                load_effect(name, f"{where}name")
        except InputError as exc:
            problems.extend(Problem(file, q.key, q.message) for q in exc.problems)
            known_name = False
        checked = []
        for j, size in enumerate(sizes):
            if not isinstance(size, dict):
                problems.append(Problem(file, f"{where}sizes[{j}]", f"must be a table of parameter = value, not {size!r}"))
                continue
            size = dict(size)
            label = str(size.pop("label", j))
            if label in [c[0] for c in checked] + [c[0] for e in effects if (e["name"], e["scenario"]) == (name, p)
                                                   for c in e["sizes"]]:
                problems.append(Problem(file, f"{where}sizes[{j}].label", f"{label!r} is used twice for this effect "
                                        "and scenario (runs.csv keys runs by it)"))
            if not known_name:
                continue   # (no name or an unknown one: said once at effects[i].name, not at each size)
            try:
                spec = check_effect_params(name, size, key=f"{where}sizes[{j}]")
                checked.append((label, spec.params))
                acting.append((f"{where}sizes[{j}]", p, spec))
            except InputError as exc:
                problems.extend(Problem(file, q.key, q.message) for q in exc.problems)
        if p and name:
            effects.append({"name": name, "scenario": p, "sizes": checked, "seeds": list(seeds)})
    study["effects"] = effects
    study["cases"] = cases
    if not problems:  # counted, not listed: listing 10^9 runs is what hung
        levels = len(study["noise_levels"])
        n = sum(len(study[r]["scenarios"]) * levels * study[r]["count"] for r in ("clean", "calibration"))
        n += sum(len(e["sizes"]) * levels * len(e["seeds"]) for e in effects)
        if n == 0:
            problems.append(Problem(file, "", "the study has no runs (every count is 0 and no effect has a size)"))
        elif n > MAX_DIAGNOSES:
            problems.append(Problem(file, "", f"{n:,} runs (scenarios x noise levels x seeds, and effects x sizes x "
                                    f"noise levels x seeds) exceed {MAX_DIAGNOSES:,}, a month of one core at a minute "
                                    "per diagnosis; lower the counts"))
    clean, cal = study["clean"], study["calibration"]
    for sc in set(clean["scenarios"]) & set(cal["scenarios"]):
        lo, hi = max(clean["first_seed"], cal["first_seed"]), min(clean["first_seed"] + clean["count"],
                                                                   cal["first_seed"] + cal["count"])
        if lo < hi:   # the same data twice: the "independent" clean check would re-test the calibration
            problems.append(Problem(file, "clean.first_seed", f"the clean runs of {Path(sc).name} share seeds "
                                    f"{lo}-{hi - 1} with its calibration runs: the same data, so the false-positive "
                                    "check on clean data would re-test the calibration; give them other seeds"))
    for sc in {s for r in ("clean", "calibration") for s in study[r]["scenarios"]} | {e["scenario"] for e in effects}:
        c = cases.get(sc)
        if c is not None and study["rate_hz"] * c.t_max > MAX_STEPS:   # (was an error naming --rate, mid-study)
            problems.append(Problem(file, "rate_hz", f"{study['rate_hz']:g} samples per second over {Path(sc).name}'s "
                                    f"t_max = {c.t_max:g} s could be {study['rate_hz'] * c.t_max:.3g} samples per vehicle, "
                                    f"over the work budget of {MAX_STEPS:,}; lower the rate"))
            break
    # a size that changes nothing in its scenario (every rest position and time as without it: a curb
    # strike after the cars stop) makes clean data scored as an effect missed (session 35's probe); each
    # size whose scenario loaded and whose parameters passed is tried, whatever else the file has wrong
    if acting and study["tire_model"] in registry.names("tire_models"):
        from workbench.loop.synth import changes_nothing

        for key, sc, spec in acting:
            if sc in cases and changes_nothing(cases[sc], [spec], study["tire_model"], None):
                problems.append(Problem(file, key, f"changes nothing in {Path(sc).name} (every rest position and "
                                        "rest time as without it, e.g. it acts after the cars stop): its runs would "
                                        "score clean data as the effect missed"))
    if problems:
        raise InputError(problems)
    return study


def tasks(study: dict, only: list[str] | None = None) -> list[dict]:
    """Every run of the study, as plain dicts (picklable for worker processes)."""
    roles = set(only or ROLES)
    common = {"tire_model": study["tire_model"], "estimator": study["estimator"], "max_evals": study["max_evals"],
              "rate_hz": study["rate_hz"], "threshold": study["threshold"]}
    out = []
    for role in ("calibration", "clean"):
        if role not in roles:
            continue
        spec = study[role]
        for scen in spec["scenarios"]:
            for sxy, syaw in study["noise_levels"]:
                for seed in range(spec["first_seed"], spec["first_seed"] + spec["count"]):
                    out.append({**common, "role": role, "scenario": scen, "effect": "", "size": "", "params": {},
                                "noise_xy": sxy, "noise_yaw_deg": syaw, "seed": seed})
    if "effect" in roles:
        for e in study["effects"]:
            for label, params in e["sizes"]:
                for sxy, syaw in study["noise_levels"]:
                    for seed in e["seeds"]:
                        out.append({**common, "role": "effect", "scenario": e["scenario"], "effect": e["name"],
                                    "size": label, "params": params, "noise_xy": sxy, "noise_yaw_deg": syaw,
                                    "seed": seed})
    return out


#: evaluation budget of the base estimator in a smoke run (the study file's own is for the study)
SMOKE_MAX_EVALS = 500


def smoke_tasks(study: dict, only: list[str] | None = None) -> list[dict]:
    """A few runs of every kind, to try the study in minutes (``effects-study --smoke``).

    One run per role (``calibration``, ``clean``) and one per effect the study names (its first
    entry, size and seed), all at the first noise level, first scenario and first seed, with the
    base estimator's budget cut to :data:`SMOKE_MAX_EVALS`. What it shows is that every kind of
    run goes through and what its rows and tables look like, not the study's rates.
    """
    first_noise = study["noise_levels"][:1]
    picked, seen = [], set()
    for t in tasks({**study, "noise_levels": first_noise}, only):
        kind = (t["role"], t["effect"])
        if kind in seen:
            continue
        seen.add(kind)
        picked.append({**t, "max_evals": min(int(t["max_evals"]), SMOKE_MAX_EVALS)})
    return picked


def _check_roles_apart(todo: list[dict], done: set, runs_csv: Path) -> None:
    """InputError where a new clean or calibration run would remake the data of a finished run of the other
    role (same scenario, noise and seed): the study file's own seeds are kept apart when it is read, but a
    rerun with the seeds swapped counted the calibration's data as clean (session 40's probe)."""
    other = {"clean": "calibration", "calibration": "clean"}
    for t in todo:
        if t["role"] in other:
            twin = (other[t["role"]],) + task_key(t)[1:]
            if twin in done:
                raise InputError(f"a {t['role']} run of {Path(t['scenario']).stem} at seed {t['seed']} (noise "
                                 f"{float(t['noise_xy']):g} m, {float(t['noise_yaw_deg']):g} deg) would remake the data "
                                 f"of a finished {twin[0]} run in {runs_csv}: give the {t['role']} runs other seeds, "
                                 "or choose another --out", key=f"{t['role']}.first_seed")


def task_key(row: dict) -> tuple:
    return (row["role"], Path(row["scenario"]).stem, row["effect"] or "", str(row["size"]),
            f"{float(row['noise_xy']):g}", f"{float(row['noise_yaw_deg']):g}", int(row["seed"]))


# --------------------------------------------------------------------------- one run

def run_one(task: dict) -> dict:
    """Make the data, diagnose it, and return one flat row."""
    from workbench import registry
    from workbench.cases.case import load_case
    from workbench.fit.objective import CaseProblem
    from workbench.loop.diagnosis import diagnose_case
    from workbench.loop.refit import time_ordered, with_effect
    from workbench.loop.verdict import AMBIGUITY_GAP
    from workbench.loop.synth import EffectSpec, make_synthetic

    t0 = time.perf_counter()
    case = load_case(task["scenario"])
    effects = [EffectSpec(task["effect"], dict(task["params"]))] if task["effect"] else []
    syn = make_synthetic(case, effects, task["noise_xy"], task["noise_yaw_deg"], task["rate_hz"], task["seed"],
                         task["tire_model"])
    d = diagnose_case(syn.case, task["tire_model"], task["estimator"], seed=0, max_evals=task["max_evals"],
                      threshold=task["threshold"])
    data = d.to_json()
    row = {"role": task["role"], "scenario": Path(task["scenario"]).stem, "effect": task["effect"],
           "size": task["size"], "params": json.dumps(task["params"], sort_keys=True),
           "noise_xy": task["noise_xy"], "noise_yaw_deg": task["noise_yaw_deg"], "seed": task["seed"]}
    sel = [s["effect"] for s in data["selected"]]
    row.update(verdict=data["residual_verdict"], selected=";".join(sel), n_selected=len(sel),
               ambiguous=";".join("/".join(a["effects"]) for a in data["ambiguous"]),
               threshold=d.threshold)
    if task["effect"]:
        row["detected"] = task["effect"] in sel
        row["correct"] = sel == [task["effect"]]
        row["wrong_effect"] = any(s != task["effect"] for s in sel)
    else:
        row["detected"] = ""
        row["correct"] = not sel and data["residual_verdict"] == "none"
        row["wrong_effect"] = bool(sel)
    first = data["rounds"][0] if data["rounds"] else []
    dbics = {c["effect"]: c["delta_bic"] for c in first}
    finite = [v for v in dbics.values() if v is not None]
    row["max_delta_bic"] = max(finite) if finite else ""
    row["best_candidate"] = first[0]["effect"] if first else ""
    for name in registry.names("effects"):
        row[f"delta_bic.{name}"] = dbics.get(name, "")
    b, a = data["before"], data["after"]
    row.update(chi2_before=b["chi2"], dof_before=b["dof"], chi2dof_before=b["chi2_per_dof"],
               chi2_after=a["chi2"], dof_after=a["dof"], chi2dof_after=a["chi2_per_dof"],
               rms_before_m=b["rms_position_m"], rms_after_m=a["rms_position_m"],
               noise_rms_m=b["noise_rms_position_m"])
    # the truth: rest positions without noise, and the chi2 of the true model at the true values
    truth_rest = syn.truth["rest"]

    def rest_err(fit):
        sim = fit.problem.model.simulate(fit.x[None, :])
        errs = [math.hypot(sim.rest[0, i, 0] - truth_rest[v.id]["x"], sim.rest[0, i, 1] - truth_rest[v.id]["y"])
                for i, v in enumerate(case.vehicles) if truth_rest[v.id]["at_rest"]]
        return float(np.mean(errs)) if errs else ""

    row["rest_truth_error_before_m"] = rest_err(d.base)
    row["rest_truth_error_after_m"] = rest_err(d.final)
    true_case = time_ordered(syn.case)
    names = list(true_case.parameters)
    x = [syn.truth["base_truth"][n] for n in names]
    for e in syn.truth["effects"]:
        eff = registry.load("effects", e["name"])
        fixed = {k: v for k, v in e["params"].items() if k in eff.fit_fixed}
        true_case, added = with_effect(true_case, eff, fixed)
        x += [e["params"][n.split(".", 1)[1]] for n in added.free]
        names += added.free
    r = CaseProblem(true_case, task["tire_model"], "wls").residuals(np.array([x]))[0]
    row["chi2_true_model"] = float(r @ r)
    # the true effect's parameters, where it was selected
    for s in data["selected"]:
        if s["effect"] == task["effect"]:
            for k, v in s["params"].items():
                if k in task["params"]:
                    row[f"est.{k}"] = v
                    err = v - task["params"][k]
                    if k.endswith("_deg") and ("direction" in k or "normal" in k):
                        err = (err + 180.0) % 360.0 - 180.0
                    row[f"err.{k}"] = err
                    row[f"sd.{k}"] = s["uncertainty"].get(k)
            if {"x", "y", "normal_deg"} <= set(task["params"]):  # a boundary line: where it is, not its point
                n = math.radians(s["params"]["normal_deg"])
                row["err.line_offset_m"] = ((task["params"]["x"] - s["params"]["x"]) * math.cos(n)
                                            + (task["params"]["y"] - s["params"]["y"]) * math.sin(n))
            if s.get("variant"):
                row["variant_close"] = any(v["delta_bic"] is not None and s["delta_bic"] - v["delta_bic"] < AMBIGUITY_GAP
                                           for v in s.get("other_variants", []))
    row["wall_time_s"] = time.perf_counter() - t0
    return row


# --------------------------------------------------------------------------- running

#: how every runs.csv of this command begins (run_one's first columns): a file without one newline is
#: our header torn by a kill only where it agrees with this as far as it goes
HEADER_START = "role,scenario,effect,size,params,noise_xy,noise_yaw_deg,seed"


def _read_rows(path: Path) -> list[dict]:
    """The whole rows of runs.csv (a torn last line, after the last newline, left out); the file is
    never changed here (:func:`_cut_torn` does that once every check has passed). Why: the torn line
    was cut before the checks, so a refused command (a foreign runs.csv, other settings) had already
    dropped a row and turned CRLF into LF (session 31's probe)."""
    if not path.exists():
        return []
    raw = path.read_bytes()
    whole = raw[: raw.rfind(b"\n") + 1]
    foreign = InputError(f"{path} was not written by effects-study (its columns differ); left as it is: move "
                         "it away or choose another --out", key="--out")
    if not whole:
        if raw and not (HEADER_START.startswith(raw.decode("utf-8", "replace")) or
                        raw.decode("utf-8", "replace").startswith(HEADER_START)):
            raise foreign
        return []
    try:
        reader = csv.DictReader(_io.StringIO(whole.decode("utf-8"), newline=""))
        fields = reader.fieldnames or ()
    except (UnicodeDecodeError, csv.Error):
        raise foreign from None
    if not set(KEY_COLUMNS) <= set(fields):
        # (a `workbench run` folder's runs.csv ended in KeyError: 'role', exit 1)
        raise foreign
    rows = list(reader)
    for n, row in enumerate(rows, 2):   # only a torn last line is a kill's; a short row inside, an edit
        if None in row or None in row.values():
            raise InputError(f"{path} line {n} does not have the header's {len(reader.fieldnames)} values: "
                             "the file was edited or damaged; mend or remove that line", key="--out")
    return rows


def _cut_torn(path: Path) -> None:
    """Cut what follows runs.csv's last newline (a line torn by a kill), bytes as they are."""
    if path.exists():
        raw = path.read_bytes()
        whole = len(raw[: raw.rfind(b"\n") + 1])
        if whole != len(raw):
            with open(path, "r+b") as fh:
                fh.truncate(whole)


def run_study(config: str, out: str | None = None, workers: int = 1, only: list[str] | None = None,
              progress: bool = True, smoke: bool = False, force: bool = False) -> Path:
    """Run the study (or, with ``smoke``, :func:`smoke_tasks` into ``results/<name>-smoke``: a smoke
    run has a smaller budget, so its rows must never be taken for the study's on resuming)."""
    study = load_study(config)
    if not (smoke_tasks if smoke else tasks)(study, only):
        raise InputError(f"the study has no runs of the kinds asked for ({', '.join(only or ROLES)}): their counts "
                         "are 0 or their lists empty", file=str(study["path"]), key="--only")
    workers = local_workers(workers)
    # --out checked (a file, a system folder, unwritable) before any work; the tables' output set too
    out_dir = io.output_set(Path(out) if out else Path("results") / (study["name"] + ("-smoke" if smoke else "")),
                            TABLE_FILES, force=force, command="effects-study").out_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    with io.folder_lock(out_dir):  # one runner per folder: two would run every run twice
        return _run_study(study, out_dir, workers, only, progress, smoke, force)


def _run_study(study: dict, out_dir: Path, workers: int, only, progress: bool, smoke: bool, force: bool) -> Path:
    from workbench.studies.settings import (EFFECTS_STUDY_GROWTH, check_and_record, effects_study_canonical,
                                            effects_study_settings)

    runs_csv = out_dir / "runs.csv"
    done = {task_key(r) for r in _read_rows(runs_csv)}
    todo = [t for t in (smoke_tasks if smoke else tasks)(study, only) if task_key(t) not in done]
    _check_roles_apart(todo, done, runs_csv)   # (before anything is written or cut: the review of session 40)
    check_and_record(out_dir, "effects-study" + (" --smoke" if smoke else ""), effects_study_settings(study),
                     list(study["cases"]), Path(study["path"]).parent, rows=bool(done), growth=EFFECTS_STUDY_GROWTH,
                     canonical=effects_study_canonical)
    _cut_torn(runs_csv)   # the checks passed: now the torn line may go
    header = None
    if runs_csv.exists() and runs_csv.stat().st_size:
        with open(runs_csv, encoding="utf-8") as fh:
            header = next(csv.reader(fh), None)
    t_start = time.perf_counter()
    n_done = 0
    took: dict[bool, list[float]] = {}   # an effect run or not -> the finished runs' times
    kinds = {kind: sum((t["role"] == "effect") == kind for t in todo) for kind in (True, False)}
    if progress and todo:   # (nothing was shown before the first run ended)
        print(f"{len(todo)} runs to make ({kinds[True]} with an effect) ...", file=sys.stderr, flush=True)

    def finished(row: dict) -> None:
        nonlocal header, n_done
        if header is None:
            header = list(row)
            with open(runs_csv, "w", encoding="utf-8", newline="") as fh:
                csv.writer(fh).writerow(header)
        extra = [k for k in row if k not in header]
        if extra:  # a column no earlier row had (e.g. est.<param>): rewrite the file with it
            rows = _read_rows(runs_csv)
            header = header + extra
            buf = _io.StringIO()
            w = csv.DictWriter(buf, fieldnames=header, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
            io.write_text(runs_csv, buf.getvalue())
        buf = _io.StringIO()
        csv.DictWriter(buf, fieldnames=header, extrasaction="ignore").writerow(row)
        with open(runs_csv, "a", encoding="utf-8", newline="") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())
        n_done += 1
        took.setdefault(row["role"] == "effect", []).append(float(row.get("wall_time_s") or 0.0))
        if progress:
            # by kind of run: an effect run takes minutes, a clean one seconds, and the clean ones come
            # first, so one mean over all said "about 0.0 min to go" before the effect runs (session 33)
            el = time.perf_counter() - t_start
            left = {kind: n - len(took.get(kind, ())) for kind, n in kinds.items()}
            unknown = any(n and kind not in took for kind, n in left.items())
            eta = (sum(n * sum(took[kind]) / len(took[kind]) for kind, n in left.items() if kind in took)
                   / max(1, min(workers, sum(left.values()))))   # (fewer runs left than workers: not all busy)
            print(f"\r{n_done}/{len(todo)} runs, {el / 60:.1f} min, "
                  + (f"{'at least ' if unknown else 'about '}{eta / 60:.1f} min to go"
                     + (" (no effect run finished yet)" if unknown else "")) + " ", end="", file=sys.stderr, flush=True)

    execute(todo, run_one, finished, workers)
    if progress and todo:
        print(file=sys.stderr)
    write_tables(runs_csv, out_dir, force=force, title=(study.get("title") or study.get("name") or "")
                 + (" (smoke run)" if smoke else ""))
    return out_dir
