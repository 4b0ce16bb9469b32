"""What each command found, in a few lines for the terminal (cli.py prints them).

Each ``*_lines`` function reads the outputs the command has just written (the
JSON is the record; the terminal shows a digest of it) and returns the lines
to print: the findings first, then the files written. Warnings are returned
separately, for standard error.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from workbench.cases.addressing import unit_of
from workbench.fit.profile_bands import interval_digits


def _num(v, fmt: str = ".3g", unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:{fmt}}" + (f" {unit}" if unit else "")


def _read(path: Path) -> dict:
    return json.loads(Path(path).read_text(encoding="utf-8"))


def _files(out: Path, names) -> str:
    return f"wrote {out}/: " + ", ".join(names)


def warning_lines(command: str, data: dict) -> list[str]:
    return [f"workbench {command}: warning: {w}" for w in data.get("warnings", [])]


def effects_text(effects: list[dict]) -> str:
    """Declared effects as summary.json lists them, each with its id where that is not its name and its
    vehicle where it acts on one: "road_grade, curb_strike (kerb) on A"."""
    return ", ".join(e["name"] + (f" ({e['id']})" if e["id"] != e["name"] else "")
                     + (f" on {e['vehicle']}" if e.get("vehicle") else "") for e in effects)


def simulate_lines(out: Path) -> tuple[list[str], list[str]]:
    """Rest positions, delta-v, the impact's energy loss, warnings; the three files."""
    s = _read(Path(out) / "summary.json")
    effects = effects_text(s.get("effects", []))
    lines = [f"simulate {s['case']} ({s['tire_model']} tyre model, dt = {s['dt']:g} s"
             + (f"; effects: {effects}" if effects else "") + "):"]
    for vid, r in s["rest"].items():
        when = f"at rest after {r['t_rest']:.2f} s" if r["at_rest"] else "STILL MOVING at t_max"
        dv = s.get("delta_v_kmh", {}).get(vid)
        where = "rest" if r["at_rest"] else "at t_max"   # (not "rest" for a car still moving: session 33's probe)
        lines.append(f"  {vid}: {where} x = {r['x']:.2f} m, y = {r['y']:.2f} m, yaw = {r['yaw_deg']:.1f} deg, {when}"
                     + (f"; delta-v {dv:.1f} km/h" if dv is not None else ""))
    imp = s.get("impact")
    if imp is not None:  # a one-vehicle case has none
        # the model named (session 31's README probe: `--impact-model impulse` was not said anywhere)
        lines.append(f"  impact ({s.get('impact_model') or 'ishikawa'} model): energy loss "
                     f"{_num(imp['energy_loss_J'] / 1000, '.1f', 'kJ')}, "
                     f"{'physical' if imp['physical'] else 'NOT physical'}")
    step = s.get("step_size_check")
    if step:
        worst = max((v["rest_shift_m"] for v in step["vehicles"].values() if v["rest_shift_m"] is not None),
                    default=None)
        lines.append(f"  step-size check (dt/2): rest positions move at most {_num(worst, '.3g', 'm')} "
                     f"({'converged' if step['converged'] else 'NOT converged'}, tolerance "
                     f"{step['tolerance_m']:g} m)")
    lines.append(f"  {len(s.get('warnings', []))} warning(s)")
    lines.append(_files(out, ("trajectory.csv", "summary.json", "trajectory.png")))
    return lines, warning_lines("simulate", s)


#: at most this many parameters on the terminal (all of them are in result.json)
MAX_PARAMS = 12


def polish_made_most(pol: dict) -> bool:
    """Whether the polish made most of an estimate: more evaluations than the estimator, and the objective
    lowered by over 1 % and by more than a rounding's worth (1e-6). Why said: --max-evals 1 with
    box_complex reported the polish's near-perfect fit as the estimator's (session 30's probe); why the
    floor: BOBYQA at 9.3e-13, polished to below it, was "most of this answer" (session 31's README probe)."""
    before, after = pol.get("fun_before"), pol.get("fun_after")
    return (pol.get("nfev_polish", 0) > pol.get("nfev_before", 0) and None not in (before, after)
            and before - after > max(0.01 * abs(before), 1e-6))


def estimate_lines(out: Path) -> tuple[list[str], list[str]]:
    """Objective, success, the estimated parameters with units; the files."""
    r = _read(Path(out) / "result.json")
    pol = r.get("polish") or {}
    # the polish's budget is on top of --max-evals: say whose evaluations they were ("1600" for --max-evals 100)
    split = (f" ({pol['nfev_before']} by {r['estimator']}, {pol['nfev_polish']} by the {pol['estimator']} polish)"
             if "nfev_polish" in pol else "")
    lines = [f"estimate {r['case']} ({r['estimator']}, {r['tire_model']} tyre model, {r['objective']} objective): "
             f"objective {_num(r['fun'], '.4g')} after {r['nfev']} evaluations{split}, {r['wall_time_s']:.1f} s of search",
             f"  success: {'yes' if r['success'] else 'NO'} ({r['message']})"]
    if polish_made_most(pol):
        lines.append(f"  the polish made most of this answer (objective {_num(pol['fun_before'], '.4g')} before it, "
                     f"{pol['nfev_polish']} of the {r['nfev']} evaluations): compare estimators with --no-polish")
    items = list(r["x"].items())
    for name, value in items[:MAX_PARAMS]:
        err = r.get("parameter_error", {}).get(name)
        lines.append(f"  {name} = {_num(value, '.4g', unit_of(name))}"
                     + (f"  (truth {_num(value - err, '.4g')})" if err is not None else ""))
    if len(items) > MAX_PARAMS:
        lines.append(f"  ... and {len(items) - MAX_PARAMS} more in result.json")
    for vid, e in r.get("rest_error", {}).items():
        # (a non-finite simulation, e.g. a plugin's NaN, leaves them null: "n/a", not a TypeError after the writing)
        lines.append(f"  {vid}: rest {_num(e['distance_m'], '.3f', 'm')} and {_num(e['yaw_deg'], '+.2f', 'deg')} "
                     "from the observed one")
    lines.append(f"  {len(r.get('warnings', []))} warning(s)")
    lines.append(_files(out, ("result.json", "history.csv", "fit.png")))
    return lines, warning_lines("estimate", r)


def diagnose_lines(out: Path) -> tuple[list[str], list[str]]:
    """The verdict, the errors before and after, the effects kept; the files."""
    d = _read(Path(out) / "diagnosis.json")
    before, after = d["before"], d["after"]
    lines = [f"diagnose {d['case']} ({d['tire_model']} tyre model): residual verdict {d['residual_verdict']}"
             + ("" if d.get("detectable", True) else " (effects not detectable from these observations)")]
    for label, f in (("before", before), ("after", after)):
        plain_fails = f.get("chi2_critical") is not None and f.get("chi2", 0) > f["chi2_critical"]
        lines.append(f"  {label}: rms position error {_num(f.get('rms_position_m'), '.3f', 'm')}, "
                     f"chi2/dof {_num(f.get('chi2_per_dof'), '.3g')}, "
                     + ("consistent with the noise" + (" (correlation-corrected test; the plain chi2 test "
                                                       "fails)" if plain_fails else "")
                        if f.get("consistent_with_noise") else "NOT consistent "
                        "with the noise" if f.get("consistent_with_noise") is False else "no test"))
    bm = d.get("base_model") or {}
    if bm.get("tried"):
        ch = bm.get("chosen")
        lines.append(f"  base model: {len(bm['tried'])} tyre model / stiffness / mass changes tried; "
                     + (f"chosen {ch['change']} (chi2 {bm['chi2_before']:.1f} -> {bm['chi2_after']:.1f})" if ch
                        else f"{bm['set_aside']['change']} set aside for an effect that does better" if bm.get("set_aside")
                        else f"none adopted (a change must pass the evidence rule AND bring the fit to the noise "
                             f"alone; chi2 {bm['chi2_before']:.1f} stays)"))
        co = bm.get("contest")
        if co and co.get("effect"):
            lines.append(f"  weighed against the best effect on the written base model, {co['effect']}: delta BIC "
                         f"{co['effect_delta_bic']:.1f} against the change's {co['change_delta_bic']:.1f}; "
                         + ("the change is set aside and the effects are judged on the written base model"
                            if co["winner"] == "effect" else "the change is kept"))   # (what is kept: below)
    if d["selected"]:
        for s in d["selected"]:
            params = ", ".join(f"{k} = {_num(v, '.3g', unit_of(k))}" for k, v in s["params"].items())
            bc = s.get("base_model_change")
            lines.append(f"  kept: {s['effect']}{' (' + s['variant'] + ')' if s.get('variant') else ''} "
                         f"({params}), delta BIC {s['delta_bic']:.1f}"
                         + (f", with the {bc['change']} (chi2 {bc['chi2_before']:.1f} -> {bc['chi2_after']:.1f})"
                            if bc else ""))
    else:
        lines.append("  kept: no effect")
    for s in d.get("suggestions", [])[:3]:
        params = ", ".join(f"{k} = {_num(v, '.3g', unit_of(k))}" for k, v in s["params"].items())
        with_ = f" with {', '.join(s['with'])}" if s.get("with") else ""
        dbic = s.get("delta_bic")   # (a suggestion at delta-BIC -21.5 read like evidence: session 32's probe)
        lines.append(f"  suggestion (not kept): {s['effect']}{' (' + s['variant'] + ')' if s.get('variant') else ''}"
                     f"{with_} ({params}): leaves chi2/dof {_num(s['chi2_per_dof'], '.3g')}"
                     + ("" if dbic is None else f", delta BIC {dbic:.1f}"
                        + (" (no better than the base model)" if dbic <= 0 else ""))
                     + (f"; flagged: {'; '.join(s['flags'])}" if s.get("flags") else ""))
    restricted = [n for n in d.get("notes", []) if n.startswith("candidates restricted to")]
    if restricted:
        lines.append(f"  {restricted[0].replace('`', '')} (--candidates): the verdict is about these alone")
    locs = d.get("residual_location") or {}
    # an exact fit of too few data (no degrees of freedom) has no residual worth locating; a base fit
    # at the noise (verdict none, nothing changed) none either
    if d.get("detectable", True) and (locs.get("before") or {}).get("text") and not (
            d["residual_verdict"] == "none" and before.get("consistent_with_noise")):
        lines.append(f"  residual of the base fit: {locs['before']['text']}")
    loc = locs.get("after")
    if loc and loc.get("text") and d["residual_verdict"] != "none" and d.get("detectable", True):
        same = loc["text"] == (locs.get("before") or {}).get("text")   # nothing kept: the base fit's own
        lines.append("  residual left: " + ("the same (nothing kept)" if same else loc["text"]))
    for a in d.get("ambiguous", []):
        lines.append(f"  ambiguous: {' or '.join(a['effects'])} (delta BIC gap {a['delta_bic_gap']:.1f})")
    if (d.get("nested_evidence") or {}).get("skipped"):
        lines.append(f"  nested evidence: not computed ({d['nested_evidence']['skipped']})")
    for r in (d.get("nested_evidence") or {}).get("models", []):
        lines.append(f"  nested evidence: {r['model']}{' (' + r['variant'] + ')' if r.get('variant') else ''} "
                     f"ln Z {r['ln_z']:.1f} +- {r['ln_z_err']:.1f}"
                     + (f", ln B against the base model {r['ln_bayes_factor']:.1f}" if "ln_bayes_factor" in r else "")
                     + ("" if r["converged"] else " (NOT converged: budget reached)"))
    lines.append(_files(out, ("diagnosis.json", "report.md", "residual_before.png", "residual_after.png")))
    return lines, warning_lines("diagnose", d)


def run_lines(out: Path, plots_drawn: bool = True) -> tuple[list[str], list[str]]:
    """How many runs the table holds (and how many succeeded); where the tables and plots are (with
    ``plots_drawn`` False, ``--no-plots``: that none were drawn; the figures of an earlier report were listed
    as this run's, session 31's probe); and, as the warnings, one line per estimator whose runs ended in
    a fault of the plugin (exit 1)."""
    import pandas as pd

    out = Path(out)
    runs = pd.read_csv(out / "runs.csv")
    lines = [f"run: {len(runs)} rows in {out}/runs.csv"]
    if "success" in runs:
        ok = runs["success"].astype(str).str.lower().isin(("true", "1")).sum()
        lines[0] += f", {ok} successful"
    from workbench import io

    # the report's own files (the manifest: a file of the user's in tables/ is no table of this run's)
    own = io._read_manifest(out)
    tables, plots = ([Path(r).name for r in sorted(own) if r.startswith(f"{d}/") and (out / r).is_file()
                      and (own[r] or {}).get("command") == "run"] for d in ("tables", "plots"))
    lines.append(f"  tables in {out}/tables/: {', '.join(tables) or 'none'}")
    lines.append(f"  plots in {out}/plots/: {', '.join(plots) or 'none'}" if plots_drawn else
                 f"  plots: none drawn (--no-plots)" + (f"; {out}/plots/ holds an earlier report's" if plots else ""))
    from workbench.studies.tables import DEFAULT_TARGETS

    fun = pd.to_numeric(runs["fun"], errors="coerce") if "fun" in runs else None
    if plots_drawn and "ecdf_runtime.png" not in plots and fun is not None and fun.map(math.isfinite).any() and \
            not (fun <= max(DEFAULT_TARGETS)).any():   # (rows with no finite objective have their own reason)
        # (left out without a word: session 39's probe, a wls study whose chi-squares stay near their residual count)
        lines.append(f"  (no ecdf_runtime.png: no run reached the runtime targets, objectives of {max(DEFAULT_TARGETS):g} "
                     "and below, which are absolute; estimator_summary.csv compares the runs)")
    from workbench.studies.runs_file import FAULT

    if not {"message", "estimator"} <= set(runs.columns):
        return lines, []
    faults = runs[runs["message"].fillna("").astype(str).str.startswith(FAULT)]
    warns = [f"workbench run: error: {len(g)} run(s) of estimator {name!r} ended in a fault of the plugin (in runs.csv, not usable; "
             f"--resume runs them again, after the plugin is mended): {g['message'].iloc[0][len(FAULT) + 2:]}"
             for name, g in faults.groupby("estimator")]
    if {"history", "nfev"} <= set(runs.columns):
        # runs whose search never beat its first point (`estimate` warns of it; run said nothing, and three seeds
        # at the start read as agreement in estimates.csv: session 39's probe)
        hist = runs["history"].fillna("").astype(str)
        # (not an unusable run, whose every candidate was penalised: it has its own reason, the review)
        usable = runs["usable"].astype(str).str.lower().isin(("true", "1")) if "usable" in runs else True
        stuck = runs[hist.str.fullmatch(r"1:[^;]*") & (pd.to_numeric(runs["nfev"], errors="coerce") > 1) & usable]
        warns += [f"workbench run: warning: {len(g)} run(s) of estimator {name!r} never improved on their first "
                  "evaluated point (the written start, for most estimators): their answer is that point, so their "
                  "spread in estimates.csv is no agreement; give a larger budget or another estimator"
                  for name, g in stuck.groupby("estimator")]
    return lines, warns


def synth_lines(case_file: Path) -> tuple[list[str], list[str]]:
    """What went into the data (effects, noise, samples); the three files."""
    case_file = Path(case_file)
    stem = case_file.name[: -len(".toml")]
    truth_file = case_file.parent / f"{stem}.truth.json"
    traj_file = case_file.parent / f"{stem}.trajectory.csv"
    t = _read(truth_file)
    n_rows = max(0, sum(1 for _ in traj_file.open(encoding="utf-8")) - 1)
    effects = t.get("effects") or []
    names = ", ".join(e.get("name", "?") if isinstance(e, dict) else str(e) for e in effects)
    import tomllib

    try:   # the case's own [[effects]] are in the data too (they stay declared in the new case)
        declared = [e.get("name", "?") for e in tomllib.loads(case_file.read_text(encoding="utf-8")).get("effects", [])]
    except (OSError, ValueError):
        declared = []
    if declared:
        names = ", ".join(filter(None, [names, f"{', '.join(declared)} (declared in the case)"]))
    names = names or "none (clean data)"
    lines = [f"synth {t.get('case', stem)}: {n_rows} tracked samples, effects in the data: {names}"]
    lines.append(f"wrote {case_file}, {traj_file.name}, {truth_file.name} (beside it)")
    return lines, []


def import_table_lines(case_file: Path) -> tuple[list[str], list[str]]:
    """The case made (vehicles, impact speeds measured), the file."""
    from workbench.cases.case import load_case

    case = load_case(case_file)
    lines = [f"import-table {case.name}: " + ", ".join(f"{v.id} {v.label} {v.mass:g} kg" for v in case.vehicles)]
    if case.measured:
        lines.append("  measured: " + ", ".join(f"{k} = {_num(v, '.4g', unit_of(k))}"
                                                for k, v in case.measured.items()))
    if case.parameters:
        lines.append(f"  {len(case.parameters)} parameters to estimate: {', '.join(case.parameters)}")
    lines.append(f"wrote {case_file}")
    from workbench.cases.plausibility import case_warnings

    # what `simulate` would say of it (a curb weight of 24,000 lb for a Pinto: momenta 8 x apart)
    return lines, [f"workbench import-table: warning: {w}" for w in case_warnings(case)]


def posterior_lines(out: Path) -> tuple[list[str], list[str]]:
    """Each vehicle's impact speed and delta-V with its credible intervals, the convergence; the files."""
    d = _read(Path(out) / "posterior.json")
    c = d["convergence"]
    lines = [f"posterior {d['case']} ({d['tire_model']} tyre model): {d['walkers']} walkers x {d['steps']} steps "
             f"({d['burn']} burn-in), {d['n_samples']} samples, {d['wall_time_s']:.1f} s"]

    def row(label: str, r: dict, unit: str = "km/h") -> str:
        if r.get("fixed"):
            return f"  {label}: {r['median']:.1f} {unit} (fixed by the case)"
        (a, b), (lo, hi) = r["interval_68"], r["interval_95"]
        # (to 0.1 a narrow 68 % and 95 % read alike, [89.9, 90.1] both: session 41's probe)
        d68, d95 = interval_digits(a, b), interval_digits(lo, hi)
        dm = max(d68, d95)
        extra = "".join(f"   {k} {r[k]:.{dm}f}" for k in ("truth", "measured") if k in r)
        return (f"  {label}: {r['median']:.{dm}f} {unit}   68 % [{a:.{d68}f}, {b:.{d68}f}]   "
                f"95 % [{lo:.{d95}f}, {hi:.{d95}f}]{extra}")

    what = "initial speed" if d.get("speed_is", "").startswith("initial") else "impact speed"
    for vid, r in d["speeds_kmh"].items():
        lines.append(row(f"{vid} {what}", r))
        if (m := d.get("parameters", {}).get(f"{vid}.speed_mph")) is not None:
            # the case samples this speed in mph, as `speed` prints it (session 38 left the km/h line alone)
            lines.append(row(f"{' ' * len(vid)} {what} in the case's mph", {k: m[k] for k in ("median", "interval_68",
                                                                                          "interval_95")}, "mph"))
    for vid, r in d["delta_v_kmh"].items():
        lines.append(row(f"{vid} delta-V", r))
    lines.append(f"  convergence: tau up to {_num(c['tau_max_steps'], '.1f')} steps (chain / tau = "
                 f"{_num(c['chain_over_tau'], '.0f')}, wanted >= {c['min_tau_multiple']}), split R-hat up to "
                 f"{_num(c['split_rhat_max'], '.3f')}, acceptance {c['acceptance_mean']:.2f}: "
                 + ("converged" if c["converged"] else "NOT converged"))
    lines.append(f"  {len(d.get('warnings', []))} warning(s)")
    lines.append(_files(out, ("posterior.json", "chain.npz", "convergence.png", "corner.png")))
    return lines, warning_lines("posterior", d)
