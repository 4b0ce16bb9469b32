"""The report of ``workbench validate``: the tyre-envelope rows (the tyre model profiled out), the
profiles' figure and the terminal table with its warnings. Split from :mod:`workbench.measured.validate`
(the file, its tasks and the running), which writes what these make.
"""

from __future__ import annotations

import numpy as np


def fit_caveats(speed: dict) -> list[str]:
    """What else makes speed.json's reliable_95 false, of the best fit (session 38): a parameter held by
    its [parameters] range, a car still moving at t_max where its rest is observed. ``speed``: speed.json's
    dict (a record resumed from before session 39 has neither key: nothing said)."""
    out = []
    if speed.get("held_by_range"):
        out.append(f"the best fit's {', '.join(speed['held_by_range'])} held by the [parameters] range, not the data")
    if speed.get("still_moving_at_t_max"):
        out.append(f"{', '.join(speed['still_moving_at_t_max'])} still moving at t_max where a rest is observed")
    return out


def _offset(speed: dict) -> float:
    """What puts a record's profile on the common -2 ln L scale of every tyre model's records: 0 for
    a plain case; for a case with [[alternatives]] its best member's penalty (its grid is on that
    member's scale, workbench.fit.alternatives.combine)."""
    return next((a["penalty"] for a in speed.get("alternatives", []) if a.get("best")), 0.0)


def tyre_envelope_rows(results: list[dict]) -> list[dict]:
    """Per case fitted with two or more tyre models, one row per estimated speed with the tyre
    model profiled out: the envelope D(v) = min over the models of their profile chi2 (workbench.fit.
    alternatives, equal priors, the same residuals), read from the tyre rows' own profiles, no refit.
    The interval at each level is the hull of the models' bands {v : chi2_T(v) <= min D + t}, min D
    this speed's lowest profile point over the models (as a single profile's interval is read from
    its own lowest point, workbench.fit.speed.profile: another speed's profile may have found a
    lower one); the estimate is that point, the other columns are the row of its model. Why: the
    measured speeds fall outside one tyre model's interval more often than outside this one
    (docs/measured-data.md)."""
    from workbench.fit.alternatives import union_of_bands
    from workbench.fit.speed import LEVELS

    by_case: dict[str, list[tuple[dict, list[dict]]]] = {}
    for r in results:
        by_case.setdefault(r["record"]["case"], []).append((r["record"], r["rows"]))
    out = []
    for case, recs in by_case.items():
        if len(recs) < 2:
            continue
        tyres = [rec["tire_model"] for rec, _ in recs]
        for vehicle_row in recs[0][1]:
            name = vehicle_row["speed_parameter"]
            if not name:
                continue
            pf = 1.609344 if name.endswith("_mph") else 1.0
            grids = []   # per tyre model: the speed's profile values and -2 ln L on the common scale
            for rec, _ in recs:
                sp = rec["speed"]["speeds"][name]
                grids.append((np.array([q["value"] for q in sp["profile"]]),
                              np.array([q["chi2"] for q in sp["profile"]]) + _offset(rec["speed"]),
                              bool(sp.get("jagged"))))
            lows = [float(c.min()) for _, c, _ in grids]
            k = int(np.argmin(lows))
            ref = lows[k]
            bands = {}
            for level in ("68", "95"):
                lo, hi, *_ = union_of_bands([(values, c - ref) for values, c, _ in grids], LEVELS[level])
                bands[level] = (None if lo is None else lo * pf, None if hi is None else hi * pf)
            row = next(r for r in recs[k][1] if r["vehicle"] == vehicle_row["vehicle"])
            env = dict(row)
            others = ", ".join(f"{t} +{d - ref:.1f}" for t, d in zip(tyres, lows) if t != tyres[k])
            env.update(tire_model=f"profiled: {tyres[k]}",
                       speed_estimated_kmh=float(grids[k][0][int(np.argmin(grids[k][1]))]) * pf,
                       speed_low_kmh=bands["95"][0], speed_high_kmh=bands["95"][1], speed_low68_kmh=bands["68"][0],
                       speed_high68_kmh=bands["68"][1],
                       speed_status="determined" if None not in bands["95"] else "not determined: runs to a bound",
                       speed_scale=None, speed_low_scaled_kmh=None,
                       speed_high_scaled_kmh=None, speed_status_scaled="n/a: tyre models profiled (no common scale)",
                       measured_in_95_scaled=None, rest_error_before_m=None, rest_error_after_m=None,
                       diagnosis_verdict=None, diagnosis_effects=None, diagnosis_detectable=None,
                       speed_after_diagnosis_kmh=None, speed_error_after_diagnosis_kmh=None,
                       note=f"tyre model profiled out over {', '.join(tyres)} (the others' lowest profile point "
                            f"above this one: {others}): the envelope of their profiles, no refit"
                            + (f"; its model's row: {row['note']}" if row.get("note") else ""))
            # the caveats are those of the models whose profile reaches into the 95 % band: one that lies wholly
            # above it shapes no interval (session 40's probe: Gim, +165.6 above Sakai, had its caveats listed)
            inside = [i for i, low in enumerate(lows) if low - ref <= LEVELS["95"]]
            env["speed_jagged"] = any(grids[i][2] for i in inside)
            if env["speed_jagged"]:
                env["speed_status"] += "; a tyre model's profile is jagged (not one clean interval)"
            # (over every model: an unsettled profile overstates chi2, so one above the band may yet reach it)
            if not all(rec["speed"].get("settled", True) for rec, _ in recs):
                env["speed_status"] += "; a tyre model's profiles did not settle"
            # the tyre rows' own caveats carried over (session 35's validate probe: the envelope row dropped them)
            held = sorted({tyres[i] for i in inside
                           if any(recs[i][0]["speed"]["speeds"][name].get("held_by_bounds_95", {}).values())})
            if held:
                env["speed_status"] += (f"; an end is held by a parameter at a bound for {', '.join(held)} "
                                        "(the [parameters] ranges, not the data)")
            env["speed_status"] += "".join(f"; {tyres[i]}: {c}" for i in inside for c in fit_caveats(recs[i][0]["speed"]))
            if any(r["n_residuals"] <= r["n_parameters"] for _, rows in recs for r in rows
                   if r.get("n_residuals") is not None and r.get("n_parameters") is not None):
                env["speed_status"] += "; no degrees of freedom (as many unknowns as numbers)"
            if not row["model_adequate"]:
                env["speed_status"] += (f"; the best model does not fit (chi2 {row['chi2_min']:.0f} for "
                                        f"{row['n_residuals']} residuals): the interval is too narrow, and the "
                                        "models' chi2 differences say little")
            m = row["speed_measured_kmh"]
            if m is not None:
                lo, hi = bands["95"]
                env["speed_error_kmh"] = env["speed_estimated_kmh"] - m
                env["speed_error_pct"] = 100.0 * env["speed_error_kmh"] / m if m > 0 else None
                env["measured_in_95"] = bool((lo is None or lo <= m) and (hi is None or m <= hi))
            out.append(env)
    return out


def profile_figure(records: list[dict], title: str = ""):
    """The speeds' profiles, a panel per case and speed, a line per tyre model; ``title``: the validation's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(r["case"], name, r) for r in records for name in r["speed"]["speeds"]]
    keys = list(dict.fromkeys((c, n) for c, n, _ in panels))
    fig, axes = plt.subplots(1, max(len(keys), 1), figsize=(4.2 * max(len(keys), 1), 3.6), squeeze=False)
    for ax, (case, name) in zip(axes[0], keys):
        meas = None
        for c, n, r in panels:
            if (c, n) != (case, name):
                continue
            s = r["speed"]["speeds"][n]
            pts = s["profile"]
            chi0 = min(p["chi2"] for p in pts)
            ax.plot([p["value"] for p in pts], [p["chi2"] - chi0 for p in pts], ".-", label=r["tire_model"])
            meas = s.get("measured", meas)
        ax.axhline(1.0, color="0.6", lw=0.8, ls=":", label="68 % level (1)")
        ax.axhline(3.84, color="0.4", lw=0.8, ls="--", label="95 % level (3.84)")
        if meas is not None:
            ax.axvline(meas, color="k", lw=1.0, label="measured")
        ax.set_ylim(0, 12)
        # the parameter's own unit (a case may estimate the speed in mph; the axis said km/h for both)
        ax.set_xlabel(f"{name} ({'mph' if name.endswith('_mph') else 'km/h'})")
        ax.set_ylabel("profile chi2 - its minimum, per tyre model (unscaled)", fontsize=8)
        ax.set_title(f"{case}: {name.split('.')[0]}", fontsize=9)
        ax.legend(fontsize=7)
    # a figure title as every command's figures have (there were only the panels': session 34's probe)
    fig.suptitle(f"{title + ': ' if title else ''}profile chi-square of each impact speed against the measured "
                 "speed (km/h or mph)", fontsize=10)
    fig.tight_layout()
    return fig


def summary_lines(rows: list[dict], records: list[dict]) -> list[str]:
    """The terminal table of ``workbench validate``: one line per estimated speed, then warnings
    (model inadequate, no degrees of freedom, a best-fit parameter on a bound, an interval that
    runs to a bound or has an end held by a parameter at a bound, a jagged profile)."""
    # the scaled interval beside the plain one: where the model does not fit it is the one to quote
    # (docs/interface.md), and the table showed the plain one alone (session 31's probe)
    # as wide as the longest case name (the shipped ricsac-7-nuisance pushed its rows out of line: session 41)
    wc = max([12] + [len(r["case"]) for r in rows])
    head = f"{'case':<{wc}} {'tyre':<24} {'car':<3} {'measured':>8} {'estimate':>8} {'95 % interval':>16} " \
           f"{'95 % scaled':>16} {'error':>7} {'in 95':>5} {'chi2/n':>10}"
    lines = [head, "-" * len(head)]
    warnings = []
    fmt = (lambda v: "bound" if v is None else f"{v:.1f}")
    for r in rows:
        if not r["speed_parameter"]:
            continue
        interval = f"[{fmt(r['speed_low_kmh'])}, {fmt(r['speed_high_kmh'])}]"
        meas = "" if r["speed_measured_kmh"] is None else f"{r['speed_measured_kmh']:.1f}"
        err = "" if r["speed_error_kmh"] is None else f"{r['speed_error_kmh']:+.1f}"
        inside = {True: "yes", False: "no", None: ""}[r["measured_in_95"]]
        scaled = "n/a" if r.get("speed_scale") is None else \
            f"[{fmt(r['speed_low_scaled_kmh'])}, {fmt(r['speed_high_scaled_kmh'])}]"
        lines.append(f"{r['case']:<{wc}} {r['tire_model']:<24} {r['vehicle']:<3} {meas:>8} "
                     f"{r['speed_estimated_kmh']:>8.1f} {interval:>16} {scaled:>16} {err:>7} {inside:>5} "
                     f"{r['chi2_min']:>6.0f}/{r['n_residuals']:<3}")
        what = f"{r['case']} {r['tire_model']} {r['vehicle']}"
        if r["speed_low_kmh"] is None or r["speed_high_kmh"] is None:
            warnings.append(f"{what}: the 95 % interval runs to a bound (the speed is not determined on that side)")
        if r["speed_jagged"]:
            warnings.append(f"{what}: jagged profile (refits end in different local minima): a rough interval")
    for rec in records:
        s = rec["speed"]
        if "fit_warnings" in s:  # the fit's own: inadequate model, no degrees of freedom, a parameter on a bound
            warnings += [f"{rec['case']} {rec['tire_model']}: {w}" for w in s["fit_warnings"]]
        elif not s["model_adequate"]:  # a record resumed from an older run
            warnings.append(f"{rec['case']} {rec['tire_model']}: model inadequate, chi2 {s['chi2_min']:.0f} for "
                            f"{s['n_residuals']} residuals: the intervals are too narrow")
        warnings += [f"{rec['case']} {rec['tire_model']} {w}" for w in s.get("approach_warnings", [])]
        # the profiles' own (speed prints them; validate's terminal did not: session 35's validate probe)
        for name, sp in s.get("speeds", {}).items():
            for side, names in sp.get("held_by_bounds_95", {}).items():
                warnings.append(f"{rec['case']} {rec['tire_model']} {name}: the 95 % interval's {side} end is held "
                                f"by {', '.join(names)} at a bound, not by the data")
    return lines + [f"warning: {w}" for w in warnings]
