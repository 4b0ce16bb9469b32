"""What ``workbench diagnose`` shows: the residual figures and report.md.

Owns: :func:`residual_figure` (residual against time and a plan view of a fit) and
:func:`report_markdown` (the report a reader follows from the verdict to the evidence).
The numbers come from diagnosis.json (:meth:`workbench.loop.verdict.Diagnosis.to_json`).
"""

from __future__ import annotations

import math

import numpy as np

from workbench.loop.refit import BASE_RANDOM_STARTS, CHI2_LEVEL, ModelFit, fit_summary, residual_parts
from workbench.loop.verdict import AMBIGUITY_GAP, Diagnosis


def _fitted_paths(fit: ModelFit):
    """Fitted CG paths on a fine time grid: times (K,), samples (2, K, 6), t_rest (2,)."""
    case = fit.case
    from workbench.physics.simulation import n_steps_for

    n = n_steps_for(case.t_max, case.dt)   # every step of the run, to its end (the first step at or past t_max)
    t_end = n * case.dt
    times = case.dt * np.arange(n + 1)
    sim = fit.problem.model.simulate(fit.x[None, :], times)
    return times, sim.samples[0], np.where(sim.at_rest[0], sim.t_rest[0], t_end), sim.rest[0]


def _share(fraction: float) -> str:
    """A share absorbed, in percent, rounded down to 0.1: 99.95 % read "100.0 %", all of the signature
    mimicked, which a share below 1 is not (session 33's probe)."""
    return f"{math.floor(1000.0 * fraction + 1e-9) / 10.0:.1f}"   # (+1e-9: 0.999 is 998.99999 in binary)


def residual_figure(fit: ModelFit, title: str):
    """x/y residual against time per vehicle (top), and a plan view of the fit (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench.plots import COLOURS, draw_vehicle

    case = fit.case
    problem = fit.problem
    parts = residual_parts(problem, fit.r)
    obs = case.observations
    tr = problem.traj
    times, samples, t_rest, rest = _fitted_paths(fit)
    # constrained layout: tight_layout cannot place the equal-aspect plan view beside twin axes (a warning
    # on every diagnosis, a wide empty band, the plan view's title on car A's axis label: session 33's
    # probes); it keeps car A's right-hand (yaw) axis label off car B's left-hand one (session 32's)
    fig = plt.figure(figsize=(11, 9.5), layout="constrained")
    fig.get_layout_engine().set(wspace=0.06)
    gs = fig.add_gridspec(2, len(case.vehicles), height_ratios=[1, 1.6])  # a residual panel per vehicle
    for i, v in enumerate(case.vehicles):
        ax = fig.add_subplot(gs[0, i])
        if tr is not None and np.any(tr.vehicle == v.id):
            m = tr.vehicle == v.id
            t = tr.t[m]
            ax.fill_between(t, -100 * tr.sigma_xy[m], 100 * tr.sigma_xy[m], color="0.85", label="+-1 sigma")
            ax.plot(t, 100 * parts["traj_dx"][m], ".-", color="tab:red", ms=3, lw=0.8, label="x (east)")
            ax.plot(t, 100 * parts["traj_dy"][m], ".-", color="tab:green", ms=3, lw=0.8, label="y (north)")
        # the yaw residual on a right-hand axis of its own: the report names yaw among the channels
        # that hold the residual, and the figure showed only positions (session 31's probe)
        yaw_ax = ax.twinx()
        handles = []
        if tr is not None and np.any(tr.vehicle == v.id):
            handles += yaw_ax.plot(t, parts["traj_dyaw"][m], "--", color="0.35", lw=0.8, label="yaw (deg, right axis)")
        for j, ro in enumerate(obs.rest):
            if ro.vehicle == v.id:
                tr_i = t_rest[i]
                ax.plot([tr_i], [100 * parts["rest"][j, 0]], "s", color="tab:red", mfc="none", ms=7, label="rest x")
                ax.plot([tr_i], [100 * parts["rest"][j, 1]], "s", color="tab:green", mfc="none", ms=7, label="rest y")
                handles += yaw_ax.plot([tr_i], [parts["rest"][j, 2]], "D", color="0.35", mfc="none", ms=6,
                                       label="rest yaw (deg, right axis)")
        # the axes span at least +-1.2 sigma of the vehicle's observations: a rest-only fit at the noise
        # autoscaled to 1e-8 cm, numerical noise read as a residual (session 32's probe)
        mine = [ro for ro in obs.rest if ro.vehicle == v.id]
        tracked = tr is not None and np.any(tr.vehicle == v.id)
        sig_xy = [100 * ro.sigma_xy for ro in mine] + ([100 * float(np.max(tr.sigma_xy[m]))] if tracked else [])
        sig_yaw = [math.degrees(ro.sigma_yaw) for ro in mine] + (
            [float(np.degrees(np.max(tr.sigma_yaw[m])))] if tracked else [])
        if mine and not tracked:
            ax.axhspan(-max(sig_xy), max(sig_xy), color="0.85", label="+-1 sigma (rest)")
        for a_, sig in ((ax, sig_xy), (yaw_ax, sig_yaw)):
            if sig:
                lo, hi = a_.get_ylim()
                a_.set_ylim(min(lo, -1.2 * max(sig)), max(hi, 1.2 * max(sig)))
        yaw_ax.set_ylabel("yaw, fitted - observed (deg)", fontsize=8)
        yaw_ax.tick_params(labelsize=7)
        ax.axhline(0.0, color="0.3", lw=0.6)
        ax.set_xlabel("t from the initial state (s)" if case.one_vehicle else "t after impact (s)")
        ax.set_ylabel("position, fitted - observed (cm)")
        ax.set_title(f"vehicle {v.id}: residual", fontsize=10)
        ax.grid(True, alpha=0.4)
        h, lab = ax.get_legend_handles_labels()
        # below the panel: "best" placed it by the left-hand axis alone, over the yaw curve and the rest
        # yaw marker of the right-hand one (session 33's probe)
        ax.legend(h + handles, lab + [x.get_label() for x in handles], fontsize=6.5, ncol=3, loc="upper center",
                  bbox_to_anchor=(0.5, -0.22))
    ax = fig.add_subplot(gs[1, :])
    ax.set_facecolor("#f2f2f2")
    for i, (v, colour) in enumerate(zip(case.vehicles, COLOURS)):
        keep = times <= t_rest[i] + 1e-9
        ax.plot(samples[i, keep, 0], samples[i, keep, 1], "-", color=colour, lw=1.2, label=f"{v.id}: fitted CG path")
        if tr is not None:
            m = tr.vehicle == v.id
            ax.plot(tr.x[m], tr.y[m], "o", color=colour, ms=2.5, mfc="none", alpha=0.8,
                    label=f"{v.id}: tracked (observed)")
        st = v.impact_state
        draw_vehicle(ax, v, st.x, st.y, st.yaw, colour, fill=True)
        draw_vehicle(ax, v, *rest[i], colour, style="--")
        for ro in obs.rest:
            if ro.vehicle == v.id:
                draw_vehicle(ax, v, ro.x, ro.y, ro.yaw, "0.25", style=":")
    ax.plot([], [], "--", color="0.4", label="rest, fitted")
    ax.plot([], [], ":", color="0.25", label="rest, observed")
    pts = [samples[i, times <= t_rest[i] + 1e-9, :2] for i in range(len(case.vehicles))]
    pts += [np.array([[v.impact_state.x, v.impact_state.y] for v in case.vehicles])]
    if tr is not None:
        pts.append(np.column_stack([tr.x, tr.y]))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0) - 3.0, allp.max(axis=0) + 3.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x, east (m)")
    ax.set_ylabel("y, north (m)")
    ax.set_title("plan view: fitted paths and rest positions against the observations", fontsize=10)
    ax.grid(True, color="white")
    ax.legend(fontsize=7, loc="best", framealpha=0.85)
    s = fit_summary(fit)
    cpd = s["chi2_per_dof"]
    fig.suptitle(f"{title}\nchi2/dof {cpd:.2f}, RMS position error {100 * s['rms_position_m']:.1f} cm "
                 f"(noise level {100 * s['noise_rms_position_m']:.1f} cm)" if cpd is not None else title,
                 fontsize=11)
    return fig


# --------------------------------------------------------------------------- the report

def _fmt(v, spec=".3g"):
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "-"
    return format(v, spec)


def _params_text(params: dict) -> str:
    return ", ".join(f"{k} = {_fmt(v, '.4g')}" for k, v in params.items())


def report_markdown(d: Diagnosis, data: dict) -> str:
    case = d.case
    obs = case.observations
    b, a = data["before"], data["after"]
    lines = [f"# Diagnosis of `{case.name}`", ""]
    if case.title and case.title != case.name:
        lines += [f"*{case.title}*", ""]
    change = ((data.get("base_model") or {}).get("chosen") or {}).get("change")
    verdict_text = {
        "none": ("**none**: the case's own model fits the observations to their stated noise; no missing "
                 "effect is needed to explain them" + (" (by the correlation-corrected test; the plain chi-square "
                 "test does not agree: see below)." if b["chi2_critical"] is not None and b["dof"] > 0
                 and b["chi2"] > b["chi2_critical"] else ".") if not change else
                 f"**none**: the case's own model does not fit the observations to their stated noise "
                 f"(chi2/dof {_fmt(b['chi2_per_dof'], '.3g')}), but with a change of the base model itself, the "
                 f"{change}, it does; no missing effect is needed to explain them."),
        "explained": ("**explained**: the base model left a significant residual; adding "
                      if data["before"]["consistent_with_noise"] is False else
                      "**explained**: the base model's residual passed the chi-square test, but not by a wide "
                      "margin, and adding ")
                     + " and ".join(f"`{s['effect']}`" for s in data["selected"])
                     + " brings it down to the noise level.",
        "unexplained": "**unexplained**: " + (
            "the data cannot detect a missing effect (see below)." if not d.detectable else
            "the data cannot tell the candidates apart (see below)." if d.ambiguous else
            "the residual is significant and no candidate effect"
            + (" (only those named with --candidates were tried)" if any(
                n.startswith("candidates restricted to") for n in d.notes) else "")
            + " brings it to the noise level; nothing is "
            "kept (the best candidates are listed below as suggestions, with what they leave)."),
    }[d.verdict]
    lines += [f"Verdict: {verdict_text}", ""]

    # what was fitted
    tr = obs.trajectory
    n_tr = {vid: int(np.sum(tr.vehicle == vid)) for vid in case.vehicle_ids} if tr is not None else {}
    what = [f"{len(obs.rest)} rest position{'' if len(obs.rest) == 1 else 's'}"]
    if tr is not None:
        what.append(f"{len(tr.t)} tracked positions ("
                    + ", ".join(f"{k}: {v}" for k, v in n_tr.items()) + ")")
    if obs.delta_v:
        what.append(f"{len(obs.delta_v)} delta-v values")
    if case.priors:
        what.append(f"priors on {', '.join(case.priors)}")
    info = d.base_info
    lines += ["## What was fitted", "",
              f"The case's own model ({', '.join(e.name for e in case.effects) or 'no declared effects'}; "
              f"{d.tire} tyre model) with its {b['n_parameters']} unknowns "
              f"({', '.join(f'`{n}`' for n in case.parameters)}) was fitted to "
              + "; ".join(what) + f": {b['n_residuals']} residuals, each over its stated sigma (wls). "
              f"Fit: `{d.estimator}` ({info['estimator_nfev']} evaluations, chi2 {info['estimator_fun']:.4g}), "
              f"then least squares (`scipy.least_squares`, trf) from its best point, from the values "
              f"written in the case and from {BASE_RANDOM_STARTS} seeded random points, raced "
              f"({info['polish_nfev']} evaluations).", ""]
    if d.base_refits:
        lines += [f"The base model was refitted {d.base_refits} time(s) from a candidate's base parameters and "
                  "improved: the first fit had stopped in a local minimum, and the comparisons below use the "
                  "improved base fit.", ""]

    # what the residual showed
    lines += ["## What the residual showed", ""]
    if b["dof"] > 0:
        plain = b["chi2_critical"] is not None and b["chi2"] <= b["chi2_critical"]
        nt = b.get("noise_test") or {}
        # both tests said as what they are: the plain one's numbers beside the corrected one's word read
        # "chi2 381.4 ... limit 377.4: consistent with the noise" (session 32's probe)
        lines += [f"chi2 = {b['chi2']:.1f} for {b['dof']} degrees of freedom (chi2/dof {b['chi2_per_dof']:.2f}; "
                  f"p = {_fmt(b['p_value'], '.2g')}); the {100 * CHI2_LEVEL:.0f} % limit of pure noise is "
                  f"{b['chi2_critical']:.1f}: by this plain test (every residual independent) the residual is "
                  + ("within the noise" if plain else "above the noise") + "."
                  + (f" Counting each tracked channel by its effective sample size (correlated residuals are "
                     f"not independent evidence), chi2_eff = {nt['chi2_eff']:.1f} for {nt['dof_eff']:.1f} "
                     f"degrees of freedom, limit {nt['chi2_eff_critical']:.1f}: "
                     if nt.get("chi2_eff") is not None and nt.get("chi2_eff_critical") is not None else " ")
                  + ("**consistent with the noise**" if b["consistent_with_noise"] else "**significant**")
                  + " (the test the diagnosis decides by)."
                  + f" RMS position error {100 * b['rms_position_m']:.1f} cm over tracked points and rest "
                  f"positions (the noise alone gives about {100 * b['noise_rms_position_m']:.1f} cm).", ""]
        if b["consistent_with_noise"] and not plain:
            lines += ["The two tests disagree: the residual is above the noise when every residual counts as "
                      "independent, within it when correlated ones are discounted. A small effect may be in "
                      "it (its signature is correlated in time, as a mismatched model's is too); the "
                      "diagnosis, built to hold on data from another simulator, goes by the corrected test, so "
                      "nothing is refitted. Lower noise or more observations would tell them apart.", ""]
    else:
        lines += [f"chi2 = {b['chi2']:.3g} with {b['n_residuals']} residuals for {b['n_parameters']} unknowns: "
                  "no degrees of freedom are left to judge a residual by.", ""]
    if b["rest_distance_m"]:
        lines += ["Rest positions: fitted minus observed, " + ", ".join(
            f"{vid} {100 * dist:.1f} cm" for vid, dist in b["rest_distance_m"].items()) + ".", ""]
    struct = data.get("residual_structure", {})
    if struct:
        lines += ["Structure in time (tracked points, base fit; the lag-1 autocorrelation is descriptive: "
                  "white noise gives about 0, a systematic drift close to 1):", "",
                  "| vehicle | points | RMS x (cm) | RMS y (cm) | largest (cm) | lag-1 autocorr. x | y |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for vid, s in struct.items():
            lines.append(f"| {vid} | {s['n_points']} | {100 * s['rms_x_m']:.1f} | {100 * s['rms_y_m']:.1f} | "
                         f"{100 * s['max_m']:.1f} | {_fmt(s['lag1_autocorr_x'], '.2f')} | "
                         f"{_fmt(s['lag1_autocorr_y'], '.2f')} |")
        lines.append("")
    loc = data.get("residual_location", {})
    if loc.get("before", {}).get("text") and d.detectable:
        lines += [f"Where the base fit's residual is (share of chi2 by vehicle and channel; for tracked "
                  f"channels the window holding the middle 80 % of it): {loc['before']['text']}.", ""]
    nt = b.get("noise_test") or {}
    if nt.get("lag1_rho"):
        lines += ["Evidence under correlated residuals: each tracked channel (a vehicle's position as one (x, y) "
                  "2-vector, or its yaw) counts as n (1 - rho) / (1 + rho) independent points, rho its lag-1 "
                  "autocorrelation (uncentred, clipped to [0, 0.98] and set to 0 below 3 / sqrt(m), m the products "
                  "summed, what white noise gives: not the centred values of the table above; " + ", ".join(
                      f"{k} {v:.2f}" for k, v in nt["lag1_rho"].items()) + f"): n_eff = {nt['n_eff']:.0f} of "
                  f"{b['n_residuals']}, chi2_eff = {nt['chi2_eff']:.1f} against the "
                  f"{100 * CHI2_LEVEL:.0f} % limit {_fmt(nt['chi2_eff_critical'], '.1f')}: "
                  + ("consistent with the noise." if b["consistent_with_noise"] else "significant.")
                  + " Each delta-BIC below is weighed the same way, with the weights of the model with the "
                  "effect (white residuals: weight 1).", ""]
    lines += ["![residual of the base fit](residual_before.png)", ""]
    bm = data.get("base_model") or {}
    if bm.get("tried"):
        lines += ["## The base model itself", "",
                  "Before any effect, what the base model may have wrong: every registered tyre model, a "
                  "tyre-stiffness scale (every stiffness of the tyre model, "
                  + ("both vehicles" if len(case.vehicle_ids) > 1 else "the one vehicle") + "; a grid, not an "
                  "addressable parameter) and the " + ("vehicles' masses and yaw inertias" if len(case.vehicle_ids) > 1
                                                       else "vehicle's mass and yaw inertia")
                  + " (freed as nuisances with "
                  f"priors around the written values), each refitted by least squares; rule: {bm['rule']}.", "",
                  "| tyre model | stiffness scale | masses, yaw inertias | chi2 | chi2/dof | delta-BIC |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for t in bm["tried"]:
            lines.append(f"| {t['tire_model']} | {t['stiffness_scale']:g} | "
                         f"{'freed' if t.get('mass_nuisances') else 'as written'} | {t['chi2']:.1f} | "
                         f"{_fmt(t['chi2_per_dof'], '.2f')} | {t['delta_bic']:.1f} |")
        ch, co = bm.get("chosen"), bm.get("contest")
        lines += ["", (f"Chosen: {ch['change']} (chi2 {bm['chi2_before']:.1f} -> {bm['chi2_after']:.1f}), at the "
                       "noise alone." if ch else
                       f"Set aside: {bm['set_aside']['change']} (chi2 {bm['chi2_before']:.1f} -> "
                       f"{bm['set_aside']['chi2']:.1f}), at the noise alone, but an effect does better (below)."
                       if bm.get("set_aside") else
                       f"None is better by the rule: the {bm['tire_model_before']} tyre model stays."), ""]
        if abs(bm["chi2_before"] - b["chi2"]) > 1e-6 * max(1.0, b["chi2"]):
            # the guard refitted the base later (diagnosis.py): this table was made against the fit before it
            lines += [f"This table compares with the base fit as it was then (chi2 {bm['chi2_before']:.1f}); a "
                      f"later refit of the base from a candidate's base parameters brought it to {b['chi2']:.1f} "
                      "(the `before` above), against which the effects below are judged.", ""]
        if co:
            lines += [f"A change that alone reaches the noise can absorb a real effect, so the effects were "
                      f"refitted on the case's own base model and weighed against it ({co['rule']}): "
                      + (f"the best, `{co['effect']}`{' (' + co['variant'] + ')' if co.get('variant') else ''}, "
                         f"chi2 {co['effect_chi2']:.1f}, delta-BIC {co['effect_delta_bic']:.1f} against the "
                         f"change's {co['change_delta_bic']:.1f}" + (", at the noise" if co[
                             "effect_consistent_with_noise"] else ", above the noise") if co["effect"] else
                         "no refitted, unflagged effect")
                      + (": the change is set aside and the effects are judged on the written base model (what they"
                         " keep, if anything, below)." if co["winner"] == "effect" else ": the change is kept."), ""]
        for s in data["selected"]:
            bc = s.get("base_model_change")
            if bc:
                lines += [f"With `{s['effect']}` added, the same question was asked again (neither alone brought "
                          f"the fit to the noise): the {bc['change']} with it brings chi2 {bc['chi2_before']:.1f} "
                          f"-> {bc['chi2_after']:.1f}, to the noise, and is part of the model kept.", ""]
        if bm.get("tyre_round"):
            lines += ["No first-round candidate reached the noise on this tyre model, with a base change or "
                      "without, so the best effects were asked on each other tyre model's own base fit (fitted as "
                      "the base fit was, the base refitted from the best candidate's base parameters where that "
                      "fits better); a candidate there is compared only when it passes what a joint model must "
                      "(against the model with neither, the tyre model against the same effect on this one, the "
                      "effect against that tyre model's base, both noise tests).", "",
                      "| tyre model | its base chi2 | effect | chi2 | delta-BIC | effect given the tyre model "
                      "| tyre model given the effect | compared |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
            for t in bm["tyre_round"]:
                base = f"{t['base_chi2']:.1f}" + (f" -> {t['base_chi2_refitted']:.1f}" if "base_chi2_refitted" in t else "")
                for c in t["candidates"] or [{"effect": "-", "chi2": math.nan, "compared": False}]:
                    what = c["effect"] + (f" ({c['variant']})" if c.get("variant") else "")
                    lines.append(f"| {t['tire_model']} | {base} | {what} | {_fmt(c['chi2'], '.1f')} | "
                                 f"{_fmt(c.get('delta_bic'), '.1f')} | "
                                 f"{_fmt(c.get('delta_bic_effect_given_tyre_model'), '.1f')} | "
                                 f"{_fmt(c.get('delta_bic_tyre_model_given_effect'), '.1f')} | "
                                 + ("yes" if c["compared"] else "no" + (" (" + "; ".join(c["flags"]) + ")"
                                                                       if c.get("flags") else "")) + " |")
            lines.append("")

    # candidates
    lines += ["## Effects tried", ""]
    if not data["rounds"]:
        lines += ["None: " + ("with no more observed numbers than unknowns there is nothing to test an effect "
                              "against." if not d.detectable else "no registered effect could be tried.")
                  + "", ""]
    # what was done, said only where it was (session 31's probe: a rest-only case, with no round, and a
    # base fit at the noise, with nothing refitted, were told every effect "was tried ... then refitted")
    refitted = any(c.get("chi2") is not None for rd in data["rounds"] for c in rd)
    lines += [] if not data["rounds"] else [
              ("Every registered effect the case does not declare was tried." if not d.restricted else
               "The effects named by --candidates were tried (the others were not).") + " *Score*: the chi2 drop that one "
              "linearised step in the base and effect parameters together predicts, from the effect's best start "
              "(what the base parameters can mimic is no evidence for an effect; negative where even that step "
              "leaves more than the base fit: the starts lie far from any improvement). *L1*: the candidate's weight in a sparse "
              "non-negative fit of the residual over all candidates' projected signatures at once "
              "(sigma units; 0: not needed). *Absorbed*: the share of the effect's signature (at its start "
              "values) that the base parameters can mimic. " + (
                  "Then each was refitted (least squares from "
                  "several starts) and judged by delta-BIC = BIC(without) - BIC(with), BIC = chi2_eff + k ln n_eff "
                  "(each tracked point weighed by its channel's n_eff / n, the weights of the model with the effect; "
                  "with white residuals chi2 + k ln n); "
                  f"selection needs delta-BIC > {d.threshold:g} (calibrated on clean data, docs/diagnosis.md)."
                  if refitted else "None was refitted (the table says why for each)."), ""]
    per_vehicle = sorted({c["effect"] for rd in data["rounds"] for c in rd if c.get("vehicle") is not None
                          or any(v.get("vehicle") is not None for v in c.get("other_variants", []))})
    if per_vehicle:
        lines += ["Per-vehicle variants: " + ", ".join(f"`{n}`" for n in per_vehicle) + " were each tried on "
                  + ", ".join(f"{v} only" for v in case.vehicle_ids) + " and on both vehicles (every variant "
                  "scored; per effect the best few refitted); the table shows each effect's best variant, the "
                  "others are in diagnosis.json (`other_variants`). Event times, directions and zone lines were "
                  "first scanned over their whole range in one batch (`scanned`: grid points).", ""]
    for r_i, rd in enumerate(data["rounds"]):
        # against the forward selection's effects so far, kept or not (selected is empty unless explained)
        ref = "the base model" if r_i == 0 else "the model with " + ", ".join(f"`{n}`" for n in d.path[:r_i])
        lines += [f"Round {r_i + 1}, against {ref}:", "",
                  "| effect | variant | score | L1 | absorbed | refit chi2 | delta-BIC | fitted parameters | flags |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for c in rd:
            absorbed = [x["absorbed_fraction"] for x in c["absorbed"] if x["absorbed_fraction"] is not None]
            ab = f"{_share(min(absorbed))}-{_share(max(absorbed))} %" if absorbed else "-"
            lines.append(f"| `{c['effect']}` | {c['variant'] or '-'} | {_fmt(c['score'], '.1f')} | "
                         f"{_fmt(c['l1_weight'], '.2f')} | {ab} | "
                         f"{_fmt(c['chi2'], '.1f')} | {_fmt(c['delta_bic'], '.1f')} | "
                         f"{_params_text(c['params']) or c['note']} | {'; '.join(c.get('flags', [])) or '-'} |")
        lines.append("")
    # why
    if data["selected"]:
        for i, s in enumerate(data["selected"]):
            unc = ", ".join(f"{k} = {_fmt(s['params'][k], '.4g')} +- {_fmt(v, '.2g')}"
                            for k, v in s["uncertainty"].items())
            rd = data["rounds"][i] if i < len(data["rounds"]) else []
            others = [c for c in rd if c["effect"] != s["effect"] and c["delta_bic"] is not None]
            runner = (f" The runner-up, `{others[0]['effect']}`, reached delta-BIC {others[0]['delta_bic']:.1f}: "
                      f"{s['delta_bic'] - others[0]['delta_bic']:.1f} less (a BIC difference above 6 is "
                      "strong evidence, Kass and Raftery 1995)." if others else "")
            lines += [f"**Kept `{s['effect']}`**: delta-BIC {s['delta_bic']:.1f} > {d.threshold:g}, and no other "
                      f"candidate within {AMBIGUITY_GAP:g} of it.{runner} Estimate (sd from the least-squares "
                      f"Jacobian at the refit): {unc}.", ""]
    if d.ambiguous:
        for amb in data["ambiguous"]:
            (x, y), g = amb["effects"], amb["delta_bic_gap"]
            fx, fy = amb["fits"][x], amb["fits"][y]
            lines += [f"**Cannot tell `{x}` from `{y}`**: both explain the residual (delta-BIC {fx['delta_bic']:.1f} "
                      f"and {fy['delta_bic']:.1f}, above {d.threshold:g}) and differ by only {g:.1f} "
                      f"(< {AMBIGUITY_GAP:g}): the data do not say which effect it is, so neither is claimed. "
                      f"With `{x}` ({_params_text(fx['params'])}) the RMS position error would be "
                      f"{100 * fx['rms_position_m']:.1f} cm, with `{y}` ({_params_text(fy['params'])}) "
                      f"{100 * fy['rms_position_m']:.1f} cm. Observations that would separate them: paths that "
                      "change direction, a second vehicle crossing the same road area, lower noise, or a "
                      "measured value of one of them.", ""]
    for s in data["selected"]:
        close = [v for v in s.get("other_variants", []) if v["delta_bic"] is not None
                 and s["delta_bic"] - v["delta_bic"] < AMBIGUITY_GAP]
        if close:
            lines += [f"Which variant of `{s['effect']}` it is cannot be told: "
                      + ", ".join(f"{v['variant']} (delta-BIC {v['delta_bic']:.1f})" for v in close)
                      + f" come within {AMBIGUITY_GAP:g} of {s['variant']} (delta-BIC {s['delta_bic']:.1f}).", ""]
    if not d.detectable:
        said = " ".join(n for n in d.notes if "observed numbers" in n)
        lines += ["**Nothing can be detected here.** " + said[:1].upper() + said[1:].rstrip(".") + "."
                  + " The verdict therefore claims no effect.", ""]
    elif not data["selected"] and not d.ambiguous and data["rounds"]:
        best = data["rounds"][0][0] if data["rounds"][0] else None
        if d.verdict == "none" and not refitted:
            lines += ["The base fit is at the noise level, so no candidate was refitted; the signatures above "
                      "say what these data could hide.", ""]
        elif d.verdict == "none":
            lines += [f"The changed base model ({change}) reaches the noise, and no effect refitted against the "
                      "case's own model did better by the evidence rule (the round above): none is kept.", ""]
        elif best is not None and best["delta_bic"] is not None and best["delta_bic"] > d.threshold:
            # (session 29's probe: this said "no candidate reached the threshold" at delta-BIC 2981.8)
            lines += [f"Candidates pass the threshold (best: `{best['effect']}`, delta-BIC "
                      f"{_fmt(best['delta_bic'], '.1f')} > {d.threshold:g}), but none, alone or with those chosen "
                      "after it, brings the residual to the noise level, so none is kept (suggestions below).", ""]
        elif best is not None:
            lines += [f"No candidate reached the threshold (best: `{best['effect']}`, delta-BIC "
                      f"{_fmt(best['delta_bic'], '.1f')}).", ""]
        hidden = []
        # room: what a residual may add before the plain test notices (its limit minus the noise's
        # expectation, the degrees of freedom): an effect whose part the base parameters cannot mimic
        # exceeds it would show (session 32's probe: a zone was listed as hidden at chi2 25,914 left)
        room = (b["chi2_critical"] - b["dof"]) if b.get("chi2_critical") is not None else math.inf
        # ... a room only a fit at the noise has (session 35's probe: quoted beside chi2 395 for a limit of 201)
        room = room if b.get("consistent_with_noise") else -math.inf
        for c in data["rounds"][0]:
            ok = [x for x in c["absorbed"] if x["absorbed_fraction"] is not None]
            x = max(ok, key=lambda x: x["absorbed_fraction"]) if ok else None
            if x is not None and x["absorbed_fraction"] > 0.95 and x["projected_chi2"] < room:
                hidden.append(f"`{c['effect']}` ({_share(x['absorbed_fraction'])} %, leaving chi2 "
                              f"{x['projected_chi2']:.3g})")
        if hidden:
            lines += ["What these data could hide: effects whose signature the base parameters mimic almost "
                      "entirely (largest share absorbed, and what they cannot mimic below the "
                      f"{room:.3g} of chi2 the noise test leaves room for) -- " + ", ".join(hidden) + ". An effect "
                      "of that kind would be absorbed into the fitted friction, steering and slips rather than "
                      "show in the residual" + ("; the fit is then still good for prediction, but those "
                                                "parameters carry it." if d.verdict == "none" else "."), ""]
    if data.get("suggestions"):
        lines += ["## Suggestions (not kept)", "",
                  "Nothing is kept unless it brings the residual to the noise level. What came closest, and "
                  "what it would leave:", ""]
        for sg in data["suggestions"]:
            with_ = (" with " + ", ".join(f"`{w}`" for w in sg["with"])) if sg["with"] else ""
            lines.append(f"- `{sg['effect']}`{' (' + sg['variant'] + ')' if sg['variant'] else ''}{with_}: "
                         f"{_params_text(sg['params'])}; delta-BIC {_fmt(sg['delta_bic'], '.1f')}; leaves chi2/dof "
                         f"{_fmt(sg['chi2_per_dof'], '.2f')}, RMS {100 * sg['rms_position_m']:.1f} cm "
                         f"({'consistent' if sg['consistent_with_noise'] else 'not consistent'} with the noise), "
                         f"located: {sg['leaves']['text']}"
                         + (f". Flagged: {'; '.join(sg['flags'])}" if sg["flags"] else "") + ".")
        lines.append("")
    other = [n for n in d.notes if "observed numbers" not in n]
    if other:
        lines += ["Notes:", ""] + [f"- {n}" for n in other] + [""]
    if data.get("warnings"):
        lines += ["Warnings (the case's values and observations; the final fit's parameters at a bound; the data):",
                  ""] + [
            f"- {w}" for w in data["warnings"]] + [""]

    ne = data.get("nested_evidence") or {}
    if ne.get("models"):
        lines += ["## Nested-sampling evidence (`--evidence nested`)", "",
                  f"ln Z by {ne['method']}, {ne['nlive']} live points, stopped at dlogz {ne['dlogz']:g} or "
                  f"{ne['max_calls']} calls. Likelihood: -chi2 / 2 with the {ne['weights']}; prior: {ne['prior']}. "
                  "ln B = ln Z(model) - ln Z(base model) depends on those prior ranges (a wider range costs an "
                  "effect more); it is reported beside delta-BIC, which decides.", "",
                  "| model | variant | ln Z | +- | ln B vs base | delta-BIC / 2 | calls | converged |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in ne["models"]:
            lines.append(f"| {r['model']} | {r.get('variant') or ''} | {r['ln_z']:.1f} | {r['ln_z_err']:.1f} | "
                         + (f"{r['ln_bayes_factor']:.1f}" if "ln_bayes_factor" in r else "") + " | "
                         + (f"{r['delta_bic'] / 2:.1f}" if "delta_bic" in r else "") + f" | {r['calls']} | "
                         + ("yes" if r["converged"] else "no (budget)") + " |")
        lines.append("")

    # before / after
    lines += ["## Before and after", "",
              "| | before | after |", "| --- | --- | --- |",
              f"| model | {b['model']} | {a['model']}{' (' + change + ')' if change else ''} |",
              f"| tyre model | {b.get('tire_model', '')} | {a.get('tire_model', '')} |",
              f"| chi2 (fun) | {b['fun']:.1f} | {a['fun']:.1f} |",
              f"| chi2 / dof | {_fmt(b['chi2_per_dof'], '.3f')} | {_fmt(a['chi2_per_dof'], '.3f')} |",
              f"| BIC | {b['bic']:.1f} | {a['bic']:.1f} |",
              f"| RMS position error (m) | {_fmt(b['rms_position_m'], '.4f')} | {_fmt(a['rms_position_m'], '.4f')} |",
              f"| noise level (m) | {_fmt(b['noise_rms_position_m'], '.4f')} | "
              f"{_fmt(a['noise_rms_position_m'], '.4f')} |"]
    for vid in b["rest_distance_m"]:
        lines.append(f"| rest distance {vid} (m) | {b['rest_distance_m'][vid]:.4f} | "
                     f"{a['rest_distance_m'].get(vid, float('nan')):.4f} |")
    lines += ["", "Parameters:", "", "| parameter | before | after |", "| --- | --- | --- |"]
    for n in a["x"]:
        lines.append(f"| `{n}` | {_fmt(b['x'].get(n), '.4g')} | {_fmt(a['x'][n], '.4g')} |")
    if loc.get("after", {}).get("text") and d.verdict != "none" and d.detectable:   # (shares of an exact fit's nothing)
        lines += ["", f"Residual left after the diagnosis: {loc['after']['text']}."]
    lines += ["", "![residual after](residual_after.png)", "",
              f"Diagnosis time {d.wall_time_s:.1f} s. Files: `diagnosis.json`, `residual_before.png`, "
              "`residual_after.png`.", ""]
    return "\n".join(lines)
