"""What the subcommands do, apart from parsing their arguments (cli.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from workbench import io, registry
from workbench.cases import addressing, plausibility
from workbench.physics.approach import approach
from workbench.cases.case import Case, load_case
from workbench.errors import InputError, Problem
from workbench.physics import checks
from workbench.physics.model import BatchResult, CaseModel
from workbench.physics.simulation import n_steps_for


def parse_sets(case: Case, sets: list[str]) -> dict[str, float]:
    """``NAME=VALUE`` options to a dict, checked against the case's parameter names."""
    offered = addressing.addressable(case)
    out, problems = {}, []
    for item in sets:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            problems.append(Problem("--set", item, "expected NAME=VALUE"))
            continue
        if name not in offered:
            problems.append(Problem("--set", name, "unknown parameter" + registry.suggest(name, sorted(offered))))
            continue
        try:
            v = float(value)
        except ValueError:
            problems.append(Problem("--set", name, f"value {value!r} is not a number"))
            continue
        if not math.isfinite(v):
            problems.append(Problem("--set", name, f"value {value!r} is not finite"))
            continue
        msg = plausibility.check_value(case, name, v)
        if msg:
            problems.append(Problem("--set", name, msg))
            continue
        if name in out:   # the later one silently won
            problems.append(Problem("--set", name, f"given twice ({out[name]:g} and {v:g}); set it once"))
            continue
        out[name] = v
    for name in [n for n in out if n.endswith(".speed_mph") and n[:-4] + "_kmh" in out]:
        problems.append(Problem("--set", name, f"{name[:-4]}_kmh is set too: one speed in two units; set one"))
    for v in case.vehicles if not problems else ():   # limits of two values, as a written case's (check_case)
        names = [n for n in (f"{v.id}.mass", f"{v.id}.yaw_inertia") if n in out]
        msg = names and plausibility.inertia_limit_problem(v, out.get(f"{v.id}.mass", v.mass),
                                                           out.get(f"{v.id}.yaw_inertia", v.yaw_inertia))
        if msg:   # (session 30's probe: --set A.yaw_inertia=1e9 was exit 0 without a word, written exit 2)
            problems.append(Problem("--set", names[-1], msg))
    if not problems and case.impact is not None and len(case.vehicles) == 2:
        problems += impact_set_problems(case, out)
    if problems:
        raise InputError(problems)
    return out


def impact_set_problems(case: Case, values: dict[str, float]) -> list[Problem]:
    """The checks the loader makes of a written impact configuration, on the case with ``values``
    (--set) in place of what it writes: the vehicles approach each other at the impact centre, the
    centre lies at the cars, and each ``pre_impact`` approach can reach the impact state. Why:
    ``--set A.speed_kmh=0`` or ``--set impact.normal_deg=180`` gave exit 0 with one "unphysical"
    warning, and ``--set A.speed_kmh=180`` (a 3.8 g approach) exit 0 without a word, where the same
    values written in the case are exit 2."""
    from workbench.cases.approach_checks import approach_problems
    from workbench.cases.loader import closing_speed

    names = [n for n in values if n in addressing.IMPACT_NAMES or n.split(".", 1)[-1] in addressing.VEHICLE_NAMES
             and addressing.VEHICLE_NAMES[n.split(".", 1)[-1]][0] == "impact_state"]
    if not names:
        return []
    moved_case = addressing.with_values(case, values)
    key = ", ".join(names)
    out = []
    closing = closing_speed(*moved_case.vehicles, moved_case.impact)
    if not closing > 0:
        out.append(Problem("--set", key, f"with these values the vehicles are not approaching each other at the "
                                         f"impact centre: closing speed along the normal {closing:+.3f} m/s (must "
                                         "be positive, as for a written case)"))
    out += [Problem("--set", key, msg) for _, msg in plausibility.geometry_problems(moved_case)]
    out += [Problem("--set", key, f"{where}: {msg}") for where, msg in approach_problems(moved_case)[0]]
    return out


def trajectory_frame(case: Case, result: BatchResult, times: np.ndarray, dt: float) -> pd.DataFrame:
    """Rows ``vehicle,t,x,y,yaw_deg,vx,vy,yaw_rate_deg_s`` of candidate 0, approach included."""
    frames = []
    for i, v in enumerate(case.vehicles):
        pre = approach(v, dt)
        if pre is not None:
            frames.append(pd.DataFrame({"vehicle": v.id, "t": pre["t"], "x": pre["x"], "y": pre["y"],
                                        "yaw_deg": np.degrees(pre["yaw"]), "vx": pre["vx"], "vy": pre["vy"],
                                        "yaw_rate_deg_s": np.degrees(pre["yaw_rate"])}))
        s = result.samples[0, i]
        t_rest = result.t_rest[0, i]
        # until it rests, else to the run's end: the first step at or past t_max (n_steps_for)
        keep = times <= (t_rest if np.isfinite(t_rest) else n_steps_for(case.t_max, dt) * dt) + 1e-9
        s, t = s[keep], times[keep]
        c, sn = np.cos(s[:, 2]), np.sin(s[:, 2])
        frames.append(pd.DataFrame({"vehicle": v.id, "t": np.round(t, 9), "x": s[:, 0], "y": s[:, 1],
                                    "yaw_deg": np.degrees(s[:, 2]),
                                    "vx": c * s[:, 3] + sn * s[:, 4], "vy": -sn * s[:, 3] + c * s[:, 4],
                                    "yaw_rate_deg_s": np.degrees(s[:, 5])}))
    return pd.concat(frames, ignore_index=True)


def impact_summary(result: BatchResult, k: int = 0) -> dict:
    imp = result.impact
    # the impact model's own outputs (crash3: the crush energy used, its energy-only delta-Vs)
    extras = {name: (float(col[k]) if np.isfinite(col[k]) else None) for name, col in (imp.extras or {}).items()}
    return {"impulse_n": float(imp.impulse_n[k]), "impulse_t": float(imp.impulse_t[k]),
            "energy_loss_J": float(imp.energy_loss[k]), "physical": bool(imp.physical[k]),
            "impulse_ratio": float(imp.impulse_ratio[k]) if np.isfinite(imp.impulse_ratio[k]) else None,
            "closing_speed_n": float(-imp.g_n[k]), "separation_speed_n": float(imp.g_n_after[k]),
            **({"extras": extras} if extras else {})}


def delta_v_kmh(model: CaseModel, x: np.ndarray, result: BatchResult, k: int = 0) -> dict[str, float]:
    """Change of each vehicle's CG velocity in the impact, km/h (what an EDR or crash test reports)."""
    vals = model.values(x)
    out = {}
    for i, v in enumerate(model.case.vehicles):
        speed, course = vals[f"{v.id}.speed_kmh"][k], vals[f"{v.id}.course_deg"][k]  # SI
        before = speed * np.array([math.cos(course), math.sin(course)])
        out[v.id] = float(np.hypot(*(result.post_impact[k, i, 3:5] - before)) / addressing.KMH)
    return out


def rest_summary(case: Case, result: BatchResult, k: int = 0) -> dict:
    out = {}
    for i, v in enumerate(case.vehicles):
        x, y, yaw = result.rest[k, i]
        at_rest = bool(result.at_rest[k, i])
        out[v.id] = {"x": float(x), "y": float(y), "yaw_deg": float(np.degrees(yaw)),
                     "t_rest": float(result.t_rest[k, i]) if at_rest else None, "at_rest": at_rest}
    return out


#: the files of ``workbench simulate``
OUTPUTS = ["trajectory.csv", "summary.json", "trajectory.png"]


def check_finite(case: Case, result: BatchResult, model=None) -> None:
    """Exit 2 where the integration left finite numbers: a case whose values the model cannot integrate
    (``model``, the CaseModel: its plugins are named as the other cause, a force that is not finite
    at some state; session 32's plugin probe: a NaN tyre was blamed on the case alone)."""
    bad = [v.id for i, v in enumerate(case.vehicles)
           if not (np.all(np.isfinite(result.samples[0, i])) and np.all(np.isfinite(result.rest[0, i])))]
    if bad:
        plugins = "" if model is None else f"; or {checks.plugin_cause(model)}"
        raise InputError(f"the simulation of vehicle(s) {', '.join(bad)} diverged (non-finite positions or "
                         "speeds): the case's values are outside what the model can integrate; check masses, "
                         f"inertias, dimensions, friction and dt{plugins}", file=str(case.path))


def idle_effect_warnings(case: Case, tire: str, overrides: dict[str, float], result: BatchResult,
                         dt: float) -> list[str]:
    """Each declared effect whose run without it ends as ``result`` does (checks.same_outcome, synth's
    rule for an effect that changes nothing).
    Why: a steering change at 19.99 s, after both cars had stopped at 1.5 s, was exit 0 without a word,
    where synth refuses such an effect (session 35's probe)."""
    import dataclasses

    out = []
    for decl in case.effects:
        without = dataclasses.replace(case, effects=tuple(e for e in case.effects if e is not decl))
        names = [n for n in overrides if not n.startswith(f"{decl.id}.")]
        x = np.array([[overrides[n] for n in names]]) if names else np.zeros((1, 0))
        if checks.same_outcome(CaseModel(without, tire, param_names=names).simulate(x, dt=dt), result):
            out.append(f"{decl.id}: the effect changes nothing in this run (every rest position and rest time as "
                       "without it): it acts after the vehicles stop, or where none goes; check its parameters")
    return out


def simulate(case_path: str, tire: str = "gim", sets: list[str] = (), dt: float | None = None,
             out: str | None = None, impact_model: str | None = None, force: bool = False,
             data_root: str | None = None) -> Path:
    import impact_models

    written = load_case(case_path, data_root=data_root)
    case = impact_models.use(written, impact_model)
    registry.load("tire_models", tire)
    overrides = parse_sets(case, list(sets))
    # the swapped model runs at its declared defaults where not --set: said, with the case's own values it leaves
    # unused (session 40's probe: --impact-model impulse ran at restitution 0.1, e_n = 0.2 dropped, "0 warning(s)")
    unset = {} if case.impact is None or case.impact.model == written.impact.model else \
        {k: v for k, v in case.impact.params.items() if k not in overrides}
    swapped = [f"--impact-model {case.impact.model}: {', '.join(f'{k} {v:g}' for k, v in unset.items())} (its declared "
               f"defaults; --set NAME=VALUE to choose), the case's {written.impact.model} values ("
               + ", ".join(f"{k} {v:g}" for k, v in written.impact.params.items()) + ") unused"] if unset else []
    if dt is not None:
        msg = plausibility.QUANTITIES["dt"].hard_problem(dt)
        if msg:
            raise InputError(msg, key="--dt")
        over = plausibility.budget_problems(case, dt)
        if over:
            raise InputError([Problem("", "--dt", f"{key}: {m}") for key, m in over])
    dt = case.dt if dt is None else dt
    outs = io.output_set(Path(out) if out else Path("results") / case.name / "simulate", OUTPUTS, force=force,
                         command="simulate")
    model = CaseModel(case, tire, param_names=list(overrides))
    x = np.array([[overrides[n] for n in model.param_names]]) if overrides else np.zeros((1, 0))
    # every step the run takes: to the first at or past t_max (simulation.n_steps_for; the grid stopped a step
    # short where dt does not divide t_max, and a rest at 3.64 s for t_max 3.635 was missing from the CSV)
    times = dt * np.arange(n_steps_for(case.t_max, dt) + 1)
    result = model.simulate(x, times, dt=dt)
    check_finite(case, result, model)
    values = {n: float(v[0]) for n, v in model.values(x).items()}
    step_check, step_warnings = checks.step_size_check(case, model, x[0], result, dt)
    warnings = (plausibility.warnings(case, addressing.values_used(case, overrides), dt=dt)
                + checks.outcome_warnings(case, result, model=model) + step_warnings
                + idle_effect_warnings(case, tire, overrides, result, dt) + swapped)
    traj = trajectory_frame(addressing.with_values(case, overrides), result, times, dt)   # the approach as set
    body = result.post_impact_body_velocity()[0]
    velocity = {v.id: {"vx": float(body[i, 0]), "vy": float(body[i, 1]),
                       "yaw_rate_deg_s": float(np.degrees(body[i, 2]))} for i, v in enumerate(case.vehicles)}
    summary = {
        "case": case.name,
        "tire_model": tire,
        "impact_model": None if case.one_vehicle else case.impact.model,
        "provenance": io.provenance(case.sha256),
        "dt": dt,
        "overrides": overrides,
        # the declared effects (the summary and the figure named none: session 41's plugin probe)
        "effects": [{"name": e.name, "id": e.id, "vehicle": e.vehicle} for e in case.effects],
        "rest": rest_summary(case, result),
    }
    if case.one_vehicle:  # no impact: the state it starts from
        summary["initial_velocity"] = velocity
        summary["initial_speed_kmh"] = {v.id: float(values[f"{v.id}.speed_kmh"] / addressing.KMH)
                                        for v in case.vehicles}
    else:
        # the impact model's parameters first (ishikawa: e_n, e_t), in their names' units
        imp = {n: values[n] / addressing.si_factor(n) for n in case.impact.params}
        imp.update(impact_summary(result))
        imp["model"] = case.impact.model
        summary.update({"post_impact_velocity": velocity, "impact": imp,
                        "delta_v_kmh": delta_v_kmh(model, x, result)})
    summary.update({"step_size_check": step_check, "warnings": warnings})
    from workbench.plots import scale_diagram  # matplotlib only when drawing
    from workbench.summary import effects_text

    paths = {v.id: (traj.x[(traj.vehicle == v.id) & (traj.t >= 0)].to_numpy(),
                    traj.y[(traj.vehicle == v.id) & (traj.t >= 0)].to_numpy()) for v in case.vehicles}
    pre = {v.id: (traj.x[(traj.vehicle == v.id) & (traj.t < 0)].to_numpy(),
                  traj.y[(traj.vehicle == v.id) & (traj.t < 0)].to_numpy()) for v in case.vehicles}
    rest = {v.id: tuple(result.rest[0, i]) for i, v in enumerate(case.vehicles)}
    observed = None
    if case.observations is not None and case.observations.rest:
        observed = {r.vehicle: (r.x, r.y, r.yaw) for r in case.observations.rest}
    timed = {v.id: tuple(traj[c][traj.vehicle == v.id].to_numpy() for c in ("t", "x", "y", "yaw_deg"))
             for v in case.vehicles}
    timed = {k: (t, x, y, np.radians(yaw)) for k, (t, x, y, yaw) in timed.items()}
    fig = scale_diagram(case, paths, rest, approach=pre, observed=observed, timed=timed,
                        impact_centre=None if case.one_vehicle else
                        (values["impact.x"], values["impact.y"], values["impact.normal_deg"]),
                        title=f"{case.title or case.name}: simulated with the {tire} tyre model"
                        + (f", effects {effects_text(summary['effects'])}" if case.effects else ""))
    with outs:
        outs.write_csv("trajectory.csv", traj)
        outs.write_json("summary.json", summary)
        outs.save_figure("trajectory.png", fig)
    return outs.out_dir
