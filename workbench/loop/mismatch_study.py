"""The mismatch study: the diagnosis on data made by settings the fit does not share (issue 11, point 6).

``workbench mismatch-study experiments/undeclared-effects-mismatch.toml [--smoke] [--workers N]
[--out DIR] [--seeds N] [--resume] [--force]`` (:func:`run_study`). Each task makes tracked data from a scenario with one
*mismatch* (another tyre model, the tyres' stiffness scaled, a finer time step, mass and yaw
inertia scaled: settings the fit keeps at the scenario's values), clean or with one effect:
a library effect, or one the library lacks (workbench/loop/foreign_effects.py, written only
into the data generator). The diagnosis then runs with the fit's own settings. Scored as the
issue asks:

- clean: a *false claim* is any kept effect;
- library effect: *found* when it, and only it, is kept and the RMS position error after is at
  most 1.5 x the noise level;
- foreign effect: *wrong* when an effect other than its listed physically equivalent stand-ins
  is kept, or a stand-in is kept without bringing the error to 1.5 x the noise.

Writes ``runs.csv`` (one row per task, appended as tasks finish; ``--resume`` runs only the
tasks it lacks) and ``summary.json`` (rates with their counts, from every row). ``--smoke``: a subset (:func:`smoke_tasks`: three clean cases, each effect
once), with the estimator budget of ``[smoke_settings]``, for a check in minutes.
"""

from __future__ import annotations

import csv
import dataclasses
import io as _io
import math
import os
import sys
import time
import tomllib
from pathlib import Path

from workbench.cases.case import load_case
from workbench.cases.plausibility import QUANTITIES, budget_problems
from workbench.cases.schema import sigma_problem
from workbench.errors import InputError, Problem
from workbench.loop.foreign_effects import EFFECTS as FOREIGN
from workbench.loop.foreign_effects import available
from workbench.loop.verdict import DELTA_BIC_THRESHOLD

COLUMNS = ["scenario", "mismatch", "kind", "effect", "seed", "max_evals", "verdict", "kept", "base_model_change",
           "rms_before_m", "rms_after_m", "noise_rms_m", "outcome", "delta_bic_kept", "best_candidate",
           "best_delta_bic", "best_at_noise", "wall_time_s"]


#: the study file's keys (anything else is a typo, refused with the nearest known key)
KEYS = ("format", "name", "title", "fit_tire_model", "estimator", "max_evals", "rate_hz", "noise", "scenarios",
        "seeds", "mismatch", "effects", "foreign", "smoke_settings", "clean")
MISMATCH_KEYS = ("label", "tire_model", "stiffness_scale", "dt", "mass_scale")
#: a stiffness or mass scale beyond this range is another vehicle, not a mismatch of this one
SCALE_RANGE = (0.1, 10.0)
EFFECT_KEYS = ("name", "vehicle", "params", "scenario")


def _problems(cfg: dict, file: str) -> list:
    """Every problem of a study file's contents, each naming its key (none: an empty list)."""
    from workbench import registry
    from workbench.cases.plausibility import MAX_STEPS
    from workbench.cases.schema import near
    from workbench.errors import Problem
    from workbench.loop.synth import check_effect_params

    out = []

    def bad(key, msg):
        out.append(Problem(file, key, msg))

    def number(v, positive=True):
        return (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                and (v > 0 or not positive))

    def whole(v, least):
        from workbench.cases.schema import SEED_LIMIT

        return isinstance(v, int) and not isinstance(v, bool) and least <= v < SEED_LIMIT

    for k in cfg:
        if k not in KEYS and k != "_root":   # _root: the file's folder, added by load_config
            bad(k, "unknown key" + near(k, KEYS))
    for key, kind in (("fit_tire_model", "tire_models"), ("estimator", "estimators")):
        if key in cfg and cfg[key] not in registry.names(kind):
            bad(key, f"unknown {registry.SINGULAR[kind]} {cfg[key]!r}" + registry.suggest(str(cfg[key]), registry.names(kind)))
    from workbench.io import slug_problem   # the name makes results/<name>: "../x" or "" left results/

    if not isinstance(cfg.get("name", "mismatch"), str) or slug_problem(cfg.get("name", "mismatch")):
        bad("name", f"{cfg.get('name')!r}: " + (slug_problem(cfg["name"]) if isinstance(cfg.get("name"), str)
                                                else "must be a string"))
    if not isinstance(cfg.get("title", ""), str):   # (effects-study's check: any type passed here, unused)
        bad("title", f"must be a string, not {cfg['title']!r}")
    smoke_cfg = cfg.get("smoke_settings", {})
    if not isinstance(smoke_cfg, dict):   # (an int was exit 1; a misspelt key ran at the full budget)
        bad("smoke_settings", f"must be a table (max_evals = N), not {smoke_cfg!r}")
        smoke_cfg = {}
    for k in smoke_cfg:
        if k != "max_evals":
            bad(f"smoke_settings.{k}", "unknown key" + near(k, ["max_evals"]))
    for key, v in (("max_evals", cfg.get("max_evals", 1)), ("smoke_settings.max_evals", smoke_cfg.get("max_evals", 1))):
        if not whole(v, 1):
            bad(key, f"must be a positive whole number, not {v!r}")
    if not number(cfg.get("rate_hz", 10.0)):
        bad("rate_hz", f"must be a positive number (samples per second), not {cfg.get('rate_hz')!r}")
    noise = cfg.get("noise", [0.03, 0.5])
    if not (isinstance(noise, list) and len(noise) == 2 and all(number(x) for x in noise)):
        bad("noise", f"must be [sigma_xy_m, sigma_yaw_deg], both positive, not {noise!r}")
    elif any(sigma_problem(x, u) for x, u in zip(noise, ("m", "deg"))):   # 1e300 m gave exit 0, absurd rows
        bad("noise", "; ".join(m for x, u in zip(noise, ("m", "deg")) if (m := sigma_problem(x, u))))
    if not isinstance(cfg.get("clean", True), bool):
        bad("clean", f"must be true or false, not {cfg.get('clean')!r}")
    scen = cfg.get("scenarios")
    cases = {}
    if not (isinstance(scen, list) and scen and all(isinstance(x, str) for x in scen)):
        bad("scenarios", f"must be a non-empty list of case paths, not {scen!r}")
        scen = []
    elif len(set(scen)) != len(scen):
        bad("scenarios", "a scenario is listed twice")
    stems = [Path(rel).stem for rel in scen]
    for i, stem in enumerate(stems):
        if stem in stems[:i]:   # runs.csv knows a scenario by its file's stem: --resume took one for the other
            bad(f"scenarios[{i}]", f"another scenario's file is also named {Path(scen[i]).name}: rename one")
    for i, rel in enumerate(scen):
        try:
            cases[rel] = load_case(cfg["_root"] / rel)
        except InputError as exc:
            out += [Problem(file, f"scenarios[{i}]", str(q)) for q in exc.problems]
    ids = {v for c in cases.values() for v in c.vehicle_ids}
    seeds = cfg.get("seeds")
    if not (isinstance(seeds, dict) and set(seeds) <= {"first", "count"} and whole(seeds.get("first", 0), 0)
            and whole(seeds.get("count", 1), 1)):
        bad("seeds", f"must be {{ first = N >= 0, count = N >= 1 }}, not {seeds!r}")
    ms = cfg.get("mismatch")
    if not (isinstance(ms, list) and ms and all(isinstance(m, dict) for m in ms)):
        bad("mismatch", "must be a non-empty array of tables ([[mismatch]])")
        ms = []
    labels = []
    for i, m in enumerate(ms):
        where = f"mismatch[{i}]"
        for k in m:
            if k not in MISMATCH_KEYS:
                bad(f"{where}.{k}", "unknown key" + near(k, MISMATCH_KEYS))
        if not isinstance(m.get("label"), str):
            bad(f"{where}.label", "needs a label of its own (runs.csv keys tasks by it)")
        elif m["label"] in labels:   # (which one: session 39's probe)
            bad(f"{where}.label", f"{m['label']!r} is the label of mismatch[{labels.index(m['label'])}] too: each "
                                  "needs a label of its own (runs.csv keys tasks by it)")
        labels.append(m.get("label"))
        if "tire_model" in m and m["tire_model"] not in registry.names("tire_models"):
            bad(f"{where}.tire_model", f"unknown tyre model {m['tire_model']!r}")
        for k in ("stiffness_scale", "dt"):
            if k in m and not number(m[k]):
                bad(f"{where}.{k}", f"must be a positive number, not {m[k]!r}")
        if number(m.get("stiffness_scale", 1.0)) and not SCALE_RANGE[0] <= m.get("stiffness_scale", 1.0) <= SCALE_RANGE[1]:
            bad(f"{where}.stiffness_scale", f"must be within {SCALE_RANGE[0]:g}-{SCALE_RANGE[1]:g} (a mismatch of the "
                                            f"tyres, not another vehicle), not {m['stiffness_scale']!r}")
        if number(m.get("dt", 0.01)):   # 1e-9 ran far past the work budget, 1.0 stepped over the motion
            for rel, case in cases.items():
                msg = QUANTITIES["dt"].hard_problem(m.get("dt", 0.01)) or "; ".join(
                    t for _, t in budget_problems(case, m.get("dt", 0.01)))
                if msg:
                    bad(f"{where}.dt", f"{msg} (scenario {rel})")
                    break
        sc = m.get("mass_scale", 1.0)
        if not (number(sc) or (isinstance(sc, dict) and all(number(x) for x in sc.values()) and set(sc) <= ids)):
            bad(f"{where}.mass_scale", f"must be a positive number or {{ vehicle id = positive number }} (ids "
                f"{', '.join(sorted(ids))}), not {sc!r}")
        elif any(not SCALE_RANGE[0] <= x <= SCALE_RANGE[1] for x in (sc.values() if isinstance(sc, dict) else [sc])):
            bad(f"{where}.mass_scale", f"must be within {SCALE_RANGE[0]:g}-{SCALE_RANGE[1]:g} (a mismatch of the "
                                       f"masses, not another vehicle), not {sc!r}")
        # a mismatch that changes nothing the fit does not share makes clean data of the fit's own
        # settings, counted as mismatched (exit 0 before)
        same = (m.get("tire_model", cfg.get("fit_tire_model", "gim")) == cfg.get("fit_tire_model", "gim")
                and m.get("stiffness_scale", 1.0) == 1.0 and all(case.dt == m.get("dt", case.dt) for case in cases.values())
                and all(x == 1.0 for x in (sc.values() if isinstance(sc, dict) else [sc])))
        if same and isinstance(m.get("label"), str):
            bad(where, f"{m['label']!r} changes nothing the fit does not share (the fit's tyre model "
                       f"{cfg.get('fit_tire_model', 'gim')!r}, stiffness x1, the scenarios' dt, masses x1): its data "
                       "would be the fit's own; give tire_model, stiffness_scale, dt or mass_scale")
    for group, known in (("effects", registry.names("effects")), ("foreign", list(FOREIGN))):
        entries = cfg.get(group, [])
        if not (isinstance(entries, list) and all(isinstance(e, dict) for e in entries)):
            bad(group, f"must be an array of tables ([[{group}]])")
            continue
        names = []
        for i, e in enumerate(entries):
            where = f"{group}[{i}]"
            allowed = EFFECT_KEYS + (("stand_ins",) if group == "foreign" else ())
            for k in e:
                if k not in allowed:
                    bad(f"{where}.{k}", "unknown key" + near(k, allowed))
            name = e.get("name")
            if name not in known:
                bad(f"{where}.name", f"unknown {'effect' if group == 'effects' else 'foreign effect'} {name!r}"
                    + near(str(name), known, "known"))
                continue
            if name in names:
                bad(f"{where}.name", f"{name!r} is listed twice (runs.csv keys tasks by the effect's name)")
            names.append(name)
            if e.get("vehicle") is not None and e["vehicle"] not in ids:
                bad(f"{where}.vehicle", f"no scenario has a vehicle {e['vehicle']!r}")
            if "scenario" in e and e["scenario"] not in scen:
                bad(f"{where}.scenario", f"{e['scenario']!r} is not one of the study's scenarios")
            params = e.get("params", {})
            if not isinstance(params, dict):
                bad(f"{where}.params", f"must be a table of parameter = value, not {params!r}")
                continue
            try:
                with available([name] if group == "foreign" else []):
                    check_effect_params(name, params, key=f"{where}.params")
                    # declared on each scenario it runs in, as its tasks will declare it (session 35's probe:
                    # a road_grade given a vehicle passed here, and every task of it failed later)
                    runs_in = [rel for rel in ([e["scenario"]] if "scenario" in e else scen) if rel in cases]
                    for rel in runs_in:
                        _declare_check(cases[rel], name, params, e.get("vehicle"), rel, where)
                    if group == "effects" and runs_in and _inert_everywhere(cases, runs_in, name, params, e, cfg):
                        bad(f"{where}.params", f"{name} with {params or 'its defaults'} changes nothing in "
                            f"{', '.join(runs_in)} at the fit's own settings (every rest position and rest time as "
                            "without it): its tasks would test no effect; give it a size")
            except InputError as exc:
                out += [Problem(file, q.key, q.message) for q in exc.problems]
            stand = e.get("stand_ins", [])
            if not (isinstance(stand, list) and all(isinstance(x, str) for x in stand)):   # (5: exit 1; a string:
                bad(f"{where}.stand_ins", f"must be a list of effect names, not {stand!r}")   # one error a letter)
                stand = []
            for k, st in enumerate(stand):
                if st not in registry.names("effects"):
                    bad(f"{where}.stand_ins[{k}]", f"unknown effect {st!r}")
    if out:
        return out
    rate = float(cfg.get("rate_hz", 10.0))
    for rel, c in cases.items():
        if rate * c.t_max > MAX_STEPS:
            bad("rate_hz", f"{rate:g} Hz over {rel}'s t_max of {c.t_max:g} s is {rate * c.t_max:,.0f} samples per "
                f"vehicle, over the work budget of {MAX_STEPS:,}")
    per = len(ms) * seeds.get("count", 1)
    n = sum(per * (bool(cfg.get("clean", True)) + sum(e.get("scenario", sc) == sc for g in ("effects", "foreign")
                                                        for e in cfg.get(g, []))) for sc in scen)
    from workbench.studies.execution import MAX_DIAGNOSES

    if n > MAX_DIAGNOSES:
        bad("seeds", f"{n:,} tasks exceed {MAX_DIAGNOSES:,}, a month of one core at a minute per diagnosis")
    elif n == 0:
        bad("clean", "the study has no tasks (clean = false and no effects)")
    return out


def load_config(path: str | Path, smoke: bool = False, seeds: int | None = None) -> dict:
    """The study file, checked (every problem named by its key, exit 2); ``seeds``: only its first
    that many seeds (``--seeds``)."""
    from workbench.cases.schema import read_toml

    path = Path(path)
    _, cfg = read_toml(path, "study")
    cfg["_root"] = path.parent
    problems = _problems(cfg, str(path))
    if problems:
        raise InputError(problems)
    if seeds is not None:
        count = int(cfg["seeds"].get("count", 1))
        if not isinstance(seeds, int) or not 1 <= seeds <= count:
            raise InputError(f"must be a whole number from 1 to the study's {count} seeds, not {seeds!r}",
                             file=str(path), key="--seeds")
        cfg["seeds"] = {**cfg["seeds"], "count": seeds}
    cfg["smoke"] = smoke
    if smoke:
        cfg["max_evals"] = int(cfg.get("smoke_settings", {}).get("max_evals", 500))
    return cfg


def _inert_everywhere(cases: dict, runs_in: list, name: str, params: dict, entry: dict, cfg: dict) -> bool:
    """Whether a library effect entry changes nothing in every scenario it runs in, at the fit's settings (a
    grade with no params ran its whole study, each task 'no effect in the data', where effects-study
    refuses such an entry: session 40's probe)."""
    from workbench import registry
    from workbench.loop.synth import EffectSpec, changes_nothing

    tire = cfg.get("fit_tire_model", "gim")
    if tire not in registry.names("tire_models"):
        return False
    return all(changes_nothing(cases[rel], [EffectSpec(name, dict(params), entry.get("vehicle"))], tire, None)
               for rel in runs_in)


def _declare_check(case, name: str, params: dict, vehicle, rel: str, key: str) -> None:
    """InputError, naming the scenario, where synth would refuse to declare the effect on it (a road
    effect given a vehicle, a vehicle the scenario lacks, a property it needs)."""
    from workbench.loop.synth import EffectSpec, declare_effects

    try:
        declare_effects(case, [EffectSpec(name, dict(params), vehicle)], key=f"{key}.vehicle")
    except InputError as exc:   # (a problem of the scenario's file, e.g. a property it lacks: the entry's name)
        raise InputError([Problem("", q.key if q.key.startswith(key) else f"{key}.name",
                                  f"{q.message} (in scenario {rel})") for q in exc.problems]) from None


def tasks(cfg: dict) -> list[dict]:
    """Every task of the study (the ``--smoke`` subset: :func:`smoke_tasks`). An effect entry with a
    ``scenario`` runs only there (rolling resistance and drag show only on a rolling car)."""
    first = cfg["seeds"].get("first", 0)
    seeds = range(first, first + cfg["seeds"].get("count", 1))
    out = []
    for sc in cfg["scenarios"]:
        for m in cfg["mismatch"]:
            jobs = ([{"kind": "clean"}] if cfg.get("clean", True) else [])
            jobs += [{"kind": "library", **e} for e in cfg.get("effects", [])]
            jobs += [{"kind": "foreign", **e} for e in cfg.get("foreign", [])]
            for j in jobs:
                if j.get("scenario", sc) != sc:
                    continue
                for s in seeds:
                    out.append({"scenario": str(cfg["_root"] / sc), "mismatch": m, "seed": s, "job": j,
                                "noise": tuple(cfg.get("noise", (0.03, 0.5))), "rate": float(cfg.get("rate_hz", 10)),
                                "tire": cfg.get("fit_tire_model", "gim"), "estimator": cfg.get("estimator", "box_complex"),
                                "max_evals": int(cfg.get("max_evals", 3000))})
    return out if not cfg.get("smoke") else smoke_tasks(cfg, out)


#: the smoke subset's clean cases: at this many mismatches (the first ones of the file)
SMOKE_CLEAN = 3


def smoke_tasks(cfg: dict, full: list[dict]) -> list[dict]:
    """The ``--smoke`` subset of ``full``: the first seed only; clean data at the first
    :data:`SMOKE_CLEAN` mismatches (first scenario), and each library and foreign effect once, at
    the mismatches in turn (the k-th effect at mismatch k mod their number), in its scenario (the
    first where it runs). Every case is made with a setting the fit does not share."""
    labels = [m["label"] for m in cfg["mismatch"]]
    first_seed = cfg["seeds"].get("first", 0)
    out, k = [], 0
    effects = [("library", e["name"]) for e in cfg.get("effects", [])] + \
              [("foreign", e["name"]) for e in cfg.get("foreign", [])]
    for t in full:
        j = t["job"]
        if t["seed"] == first_seed and j["kind"] == "clean" and t["mismatch"]["label"] in labels[:SMOKE_CLEAN] \
                and t["scenario"] == full[0]["scenario"]:
            out.append(t)
    for kind, name in effects:
        mine = [t for t in full if t["seed"] == first_seed and t["job"]["kind"] == kind and t["job"]["name"] == name]
        if not mine:
            continue
        scen = mine[0]["scenario"]
        want = labels[k % len(labels)]
        k += 1
        out += [t for t in mine if t["scenario"] == scen and t["mismatch"]["label"] == want][:1]
    return out


def data_case(case, m: dict, fit_tire: str = "gim"):
    """The case as the data's world has it: tyre stiffness, time step, mass and yaw inertia changed;
    the data's tyre model is the mismatch's, else the fit's (``fit_tire``: a study fitting with
    another tyre model than Gim would otherwise make two mismatches of its dt and mass rows)."""
    from workbench.loop.base_model import scaled_tyres

    tire = m.get("tire_model", fit_tire)
    if "stiffness_scale" in m:
        case = scaled_tyres(case, tire, float(m["stiffness_scale"]))
    if "dt" in m:
        case = dataclasses.replace(case, dt=float(m["dt"]))
    if "mass_scale" in m:   # a number (every vehicle) or {vehicle id = scale}: one scale for both
        # cars changes nothing friction-limited (forces and inertia scale together, and so does the impact)
        sc = m["mass_scale"]
        sc = {v.id: float(sc) for v in case.vehicles} if not isinstance(sc, dict) else sc
        case = dataclasses.replace(case, vehicles=tuple(
            dataclasses.replace(v, mass=v.mass * float(sc.get(v.id, 1.0)),
                                yaw_inertia=v.yaw_inertia * float(sc.get(v.id, 1.0))) for v in case.vehicles))
    return case, tire


def _world(task: dict):
    """(the scenario as written, the data's world, the data's tyre model, the task's effects)."""
    from workbench.loop.synth import EffectSpec

    case = load_case(task["scenario"])
    j = task["job"]
    world, data_tire = data_case(case, task["mismatch"], task["tire"])
    effects = [] if j["kind"] == "clean" else [EffectSpec(j["name"], dict(j.get("params", {})), j.get("vehicle"))]
    return case, world, data_tire, effects


def study_data(task: dict):
    """The case the fit sees for ``task``: the scenario as written (the fit's own settings) with
    the observations the study's generator made with the mismatch's settings and the task's effect."""
    from workbench.loop.synth import make_synthetic

    case, world, data_tire, effects = _world(task)
    j = task["job"]
    with available([j["name"]] if j["kind"] == "foreign" else []):
        syn = make_synthetic(world, effects, *task["noise"], task["rate"], seed=task["seed"], tire=data_tire)
    return dataclasses.replace(case, observations=syn.case.observations)


def effect_is_inert(task: dict) -> bool:
    """Whether the task's effect changes nothing in its data's world (every rest position and rest
    time as without it, synth.changes_nothing: e.g. it acts after the cars stop); False for clean data.
    Two runs of the world's base values, whatever the seed and noise."""
    from workbench.loop.synth import changes_nothing

    _, world, data_tire, effects = _world(task)
    j = task["job"]
    with available([j["name"]] if j["kind"] == "foreign" else []):
        return bool(effects) and changes_nothing(world, effects, data_tire, None)


def run_one(task: dict) -> dict:
    from workbench.loop.diagnosis import diagnose_case

    t0 = time.perf_counter()
    j, m = task["job"], task["mismatch"]
    if effect_is_inert(task):   # the data hold no effect to find: not a test of finding it (session 35's probe scored a curb
        # strike at 15 s, after both cars stopped, as "missed"); nothing diagnosed, the row says so
        return {**{c: "" for c in COLUMNS}, "scenario": Path(task["scenario"]).stem, "mismatch": m["label"],
                "kind": j["kind"], "effect": j.get("name", ""), "seed": task["seed"], "max_evals": task["max_evals"],
                "outcome": INERT, "wall_time_s": round(time.perf_counter() - t0, 1)}
    fit_case = study_data(task)
    d = diagnose_case(fit_case, task["tire"], task["estimator"], task["seed"], task["max_evals"])
    data = d.to_json()
    kept = [s["effect"] for s in data["selected"]]
    # where the data's effect happens to one car, what is kept must act on that car (alone): a curb
    # strike of A kept on B or on both is another effect (session 29's probe: the vehicle was ignored)
    # (in a one-car scenario the diagnosis names no vehicle: the effect acts on the only car, which the
    # study's `vehicle = "A"` names; session 30's probe: a right find scored `wrong` there)
    sole = fit_case.vehicle_ids[0] if len(fit_case.vehicle_ids) == 1 else None
    right_car = all((s.get("vehicle") or sole) == j["vehicle"] for s in data["selected"]) if j.get("vehicle") else True
    after, noise = data["after"]["rms_position_m"], data["after"]["noise_rms_position_m"]
    at_noise = after <= 1.5 * noise
    if j["kind"] == "clean":
        outcome = "false claim" if kept else "right"
    elif j["kind"] == "library":
        outcome = "found" if kept == [j["name"]] and right_car and at_noise else ("wrong" if kept else "missed")
    else:
        ok = set(j.get("stand_ins", []))
        outcome = ("wrong" if kept and (not set(kept) <= ok or not right_car or not at_noise) else
                   "stand-in" if kept else "not kept")
    chosen = (data.get("base_model") or {}).get("chosen")
    joint = [s["base_model_change"]["change"] for s in data["selected"] if s.get("base_model_change")]
    if not chosen and joint:
        chosen = {"change": " and ".join(joint) + " (with the effect)"}
    # what the selection threshold is weighed on (docs/diagnosis.md, "The threshold on mismatched data"):
    # the kept effects' delta-BIC, and the first round's best refitted, unflagged candidate
    first = [c for c in (data["rounds"][0] if data["rounds"] else [])
             if c.get("delta_bic") is not None and not c.get("flags")]
    top = max(first, key=lambda c: c["delta_bic"], default=None)
    return {"scenario": Path(task["scenario"]).stem, "mismatch": m["label"], "kind": j["kind"],
            "effect": j.get("name", ""), "seed": task["seed"], "max_evals": task["max_evals"], "verdict": data["residual_verdict"],
            "kept": ";".join(s["effect"] + (f" on {s['vehicle']}" if s.get("vehicle") else "")
                             for s in data["selected"]), "base_model_change": chosen["change"] if chosen else "",
            "rms_before_m": data["before"]["rms_position_m"], "rms_after_m": after, "noise_rms_m": noise,
            "outcome": outcome, "delta_bic_kept": ";".join(f"{s['delta_bic']:.6g}" for s in data["selected"]),
            "best_candidate": top["effect"] if top else "", "best_delta_bic": f"{top['delta_bic']:.1f}" if top else "",
            "best_at_noise": "" if top is None else bool(top.get("consistent_with_noise")),
            "wall_time_s": round(time.perf_counter() - t0, 1)}


#: selection thresholds at which the study's rates are read again from the recorded delta-BICs
#: (:func:`at_threshold`; the diagnosis' own is verdict.DELTA_BIC_THRESHOLD, 2)
THRESHOLDS = (2.0, 6.0, 10.0, 20.0, 50.0, 100.0)
#: what a task's outcome becomes when nothing is kept
NOTHING_KEPT = {"clean": "right", "library": "missed", "foreign": "not kept"}
#: the outcome of a task whose effect changes nothing in its data (not diagnosed, left out of the rates)
INERT = "no effect in the data"


def at_threshold(row: dict, threshold: float) -> str:
    """The task's outcome had the selection threshold been ``threshold`` (at least the run's): read
    off the recorded delta-BICs, not rerun. A kept effect whose delta-BIC is not above it would not
    have been selected, and what was kept with it would not have brought the residual to the noise
    alone, so nothing is kept (exact for a single kept effect, the usual case; the base-model and
    joint steps use the threshold too, which this reading does not follow)."""
    kept = [float(v) for v in str(row.get("delta_bic_kept") or "").split(";") if v]
    if threshold <= DELTA_BIC_THRESHOLD:   # the diagnosis' own: its outcome (a 2.04 written "2.0" was dropped: session 40)
        return row["outcome"]
    if kept and min(kept) <= threshold:
        return NOTHING_KEPT[row["kind"]]
    return row["outcome"]


def summarise(rows: list[dict]) -> dict:
    def rate(sel, what, outcome=lambda r: r["outcome"]):
        n = len(sel)
        k = sum(1 for r in sel if outcome(r) in what)
        return {"count": k, "of": n, "rate": k / n if n else None}

    clean, library, foreign = ([r for r in rows if r["kind"] == kind and r["outcome"] != INERT]
                               for kind in ("clean", "library", "foreign"))
    table = [{"threshold": t,
              "clean_false_claims": rate(clean, {"false claim"}, lambda r: at_threshold(r, t)),
              "library_found_first_alone": rate(library, {"found"}, lambda r: at_threshold(r, t)),
              "foreign_wrong": rate(foreign, {"wrong"}, lambda r: at_threshold(r, t))} for t in THRESHOLDS]
    return {"clean_false_claims": rate(clean, {"false claim"}), "library_found_first_alone": rate(library, {"found"}),
            "foreign_wrong": rate(foreign, {"wrong"}), "threshold_table": table,
            "no_effect_in_the_data": sum(1 for r in rows if r["outcome"] == INERT),
            "by_mismatch": {m: {o: sum(1 for r in rows if r["mismatch"] == m and r["outcome"] == o)
                                for o in sorted({r["outcome"] for r in rows})}
                            for m in sorted({r["mismatch"] for r in rows})}}


def task_key(row: dict) -> tuple:
    """A task's identity from its runs.csv row (or from :func:`task_row_key` for a task): what
    --resume compares; the budget is part of it, so a smoke row is never taken for the study's."""
    return (str(row["scenario"]), str(row["mismatch"]), str(row["kind"]), str(row["effect"] or ""),
            int(row["seed"]), int(row["max_evals"]))


def task_row_key(task: dict) -> tuple:
    return task_key({"scenario": Path(task["scenario"]).stem, "mismatch": task["mismatch"]["label"],
                     "kind": task["job"]["kind"], "effect": task["job"].get("name", ""), "seed": task["seed"],
                     "max_evals": task["max_evals"]})


def row_settings(cfg: dict) -> dict:
    """What changes a row without being part of its identity (workbench/studies/settings.py): the fit's
    settings, the noise, and each labelled mismatch's, effect's and foreign effect's definition."""
    return {"fit": {k: cfg.get(k) for k in ("fit_tire_model", "estimator", "max_evals", "rate_hz", "noise", "smoke")},
            "mismatch": {m["label"]: m for m in cfg["mismatch"]},
            "effects": {e["name"]: e for e in cfg.get("effects", [])},
            "foreign": {e["name"]: e for e in cfg.get("foreign", [])}}


def run_study(config: str, out: str | None = None, workers: int = 1, smoke: bool = False, resume: bool = False,
              force: bool = False, progress: bool = True, seeds: int | None = None) -> tuple[Path, dict]:
    """``workbench mismatch-study``: run (or, with ``resume``, continue) the study into ``out``
    (default ``results/<name>[-smoke]``); returns the folder and the summary.

    The run-folder machinery of ``workbench run`` (docs/interface.md, "Outputs, paths and
    locks"): ``--out`` checked before any task, the folder locked while the study runs, one
    row of runs.csv written and flushed per finished task, ``--resume`` keeping every whole row
    (a torn last line cut off) and running only the rest, summary.json from all the rows
    written through the output set at the end. A runs.csv already there is never replaced
    without ``--force`` (start over) and never continued without ``--resume``.
    """
    from workbench import io
    from workbench.studies.execution import execute, local_workers
    from workbench.studies.runs_file import read_done
    from workbench.studies.settings import check_and_record, recorded_by

    workers = local_workers(workers)
    cfg = load_config(config, smoke, seeds)
    outs = io.output_set(Path(out) if out else Path("results") / (cfg.get("name", "mismatch") + ("-smoke" if smoke else "")),
                         ["summary.json"], force=force, command="mismatch-study")
    out_dir = outs.out_dir
    todo = tasks(cfg)
    runs_csv = out_dir / "runs.csv"
    header_only = runs_csv.exists() and runs_csv.read_bytes() in (b"", (",".join(COLUMNS) + "\n").encode())
    if runs_csv.exists() and not header_only:   # (a header alone: a run that made no row)
        with open(runs_csv, encoding="utf-8", errors="replace") as fh:
            ours = fh.readline().rstrip("\r\n") == ",".join(COLUMNS) or recorded_by(out_dir, "mismatch-study")
        if not ours and not resume:   # with --force too: it deleted a `run`'s runs.csv (session 33's probe);
            # (with --resume its columns are named below)
            raise InputError(f"{runs_csv} is not a mismatch study's (its header differs): move it away or choose "
                             "another --out (starting over replaces only a mismatch study's own runs.csv)",
                             key="--out")
        if not (resume or force):
            raise InputError(f"{out_dir} already holds runs.csv of an earlier run: add --resume to continue it, "
                             "--force to start over, or choose another --out", key="--out")
    out_dir.mkdir(parents=True, exist_ok=True)
    with io.folder_lock(out_dir):   # one runner per folder: two would run every task twice
        if runs_csv.exists() and not resume:
            runs_csv.unlink()       # --force: start over
        done = (read_done(runs_csv, COLUMNS, {task_row_key(t) for t in todo}, key=task_key, what="study")
                if runs_csv.exists() else set())
        check_and_record(out_dir, "mismatch-study", row_settings(cfg),
                         [cfg["_root"] / sc for sc in cfg["scenarios"]], cfg["_root"], rows=bool(done),
                         growth=(("mismatch",), ("effects",), ("foreign",)),   # another label, effect: new rows
                         force_starts_over=True)
        todo = [t for t in todo if task_row_key(t) not in done]
        t0, n_done = time.perf_counter(), 0
        with open(runs_csv, "a", encoding="utf-8", newline="") as fh:
            if fh.tell() == 0:
                fh.write(",".join(COLUMNS) + "\n")
                fh.flush()

            def finished(row: dict) -> None:
                nonlocal n_done
                buf = _io.StringIO()
                csv.DictWriter(buf, COLUMNS, lineterminator="\n").writerow(row)
                fh.write(buf.getvalue())   # one write per row, then flush: a kill loses no whole row
                fh.flush()
                os.fsync(fh.fileno())
                n_done += 1
                if progress:   # (with the time to go at this pace: a study runs for hours)
                    el = time.perf_counter() - t0
                    togo = el / n_done * (len(todo) - n_done)
                    print(f"{n_done}/{len(todo)} ({el / 60:.1f} min, about {togo / 60:.0f} min to go): "
                          f"{row['mismatch']} / {row['effect'] or 'clean'} "
                          f"seed {row['seed']}: {row['outcome']} (kept {row['kept'] or 'nothing'}, verdict "
                          f"{row['verdict']})", file=sys.stderr, flush=True)

            execute(todo, run_one, finished, workers)
        with open(runs_csv, encoding="utf-8", newline="") as fh:
            summary = summarise(list(csv.DictReader(fh)))
        with outs:   # provenance as every JSON output (docs/interface.md); the summary returned stays the rates
            outs.write_json("summary.json", {**summary, "provenance": io.provenance(None)})
    return out_dir, summary
