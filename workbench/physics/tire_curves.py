"""Force curves of registered tyre models: compute a table, then plot from it.

:func:`tire_curve_table` evaluates each model at one axle load and friction,
with its default parameters resolved at that load, on three families of
curves:

``braking``
    pure braking, longitudinal force against slip ratio s in [0, 1], tan_a = 0;
``cornering``
    pure side slip, lateral force against slip angle 0-90 deg, s = 0;
``combined``
    lateral force against slip angle at slip ratios 0, 0.1, 0.3 and 1
    (a locked wheel), and the longitudinal force that goes with it.

Inputs follow the kernel's kinematics (tire_models/__init__.py): the wheel
centre moves at ``speed`` along the slip angle, (u, v) = speed (cos a, sin a),
and its contact patch slides at v_slip = sqrt((s u)^2 + v^2); only models with
speed-dependent friction care. :func:`plot_tire_curves` draws one row per
model (braking, cornering, combined) with the friction limit mu F_z, and
writes the PNG whole or not at all.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workbench.io import save_figure
import pandas as pd

from workbench import registry
from workbench.params import span

#: slip ratios of the combined-slip curves (1: locked wheel)
COMBINED_SLIP_RATIOS = (0.0, 0.1, 0.3, 1.0)
#: slip angles of the cornering curves, deg (90 deg is a wheel sliding sideways)
SLIP_ANGLES_DEG = np.linspace(0.0, 90.0, 361)
SLIP_RATIOS = np.linspace(0.0, 1.0, 401)


def tire_curve_table(model_names: list[str], fz: float = 4000.0, mu: float = 0.8, speed: float = 10.0) -> pd.DataFrame:
    """One row per evaluated point: ``model, curve, s, alpha_deg, tan_a, v_slip, fx, fy``.

    ``fz`` is the axle load (N), also the static load the per-load defaults
    are resolved at; ``mu`` the peak friction; ``speed`` the wheel speed (m/s).
    Forces in N in the wheel frame (fx <= 0 braking, fy against tan_a).
    """
    rows = []
    curves = [("braking", SLIP_RATIOS, np.zeros_like(SLIP_RATIOS)),
              ("cornering", np.zeros_like(SLIP_ANGLES_DEG), SLIP_ANGLES_DEG)]
    curves += [("combined", np.full_like(SLIP_ANGLES_DEG, s), SLIP_ANGLES_DEG) for s in COMBINED_SLIP_RATIOS]
    for name in model_names:
        model = registry.load("tire_models", name)
        p = model.defaults(fz)
        for curve, s, alpha_deg in curves:
            alpha = np.radians(alpha_deg)
            tan_a = np.tan(alpha)
            v_slip = speed * np.hypot(s * np.cos(alpha), np.sin(alpha))
            fx, fy = model.evaluate(s, tan_a, fz, mu, v_slip, p)
            rows.append(pd.DataFrame({"model": name, "curve": curve, "s": s, "alpha_deg": alpha_deg,
                                      "tan_a": tan_a, "v_slip": v_slip, "fx": fx, "fy": fy}))
    return pd.concat(rows, ignore_index=True)


def curve_warnings(table: pd.DataFrame, fz: float, mu: float) -> list[str]:
    """What the curves show a model doing that a tyre's friction cannot: a force that is not finite,
    that drives instead of braking (F_x > 0) or pushes along the slip (F_y tan_a > 0), or that exceeds
    mu F_z, with where (the load-time check of registry.py samples 15 points only; a model wrong
    between them drew a curve that looked like zero force, and NaN points just vanished: session
    34's probe). Tolerance 1e-9 mu F_z, the load-time check's."""
    tol = 1e-9 * mu * fz
    out = []
    for (name, curve), rows in table.groupby(["model", "curve"], sort=False):
        fx, fy = rows["fx"].to_numpy(), rows["fy"].to_numpy()
        for what, bad in (("is not finite", ~(np.isfinite(fx) & np.isfinite(fy))),
                          ("does not oppose the slip (F_x > 0 or F_y tan_a > 0)", (fx > tol) | (fy * rows["tan_a"] > tol)),
                          (f"exceeds mu F_z = {mu * fz:g} N", np.hypot(fx, fy) > mu * fz + tol)):
            if bad.any():
                first = rows[np.asarray(bad)].iloc[0]
                out.append(f"{name}, {curve} curve: its force {what} at {int(bad.sum())} of {len(rows)} points (first at "
                           f"s = {first['s']:g}, slip angle {first['alpha_deg']:g} deg)")
    return out


def check_options(fz: float, friction: float) -> None:
    """InputError naming --fz or --friction outside what a case allows (`workbench tire-curves`)."""
    from workbench.cases.plausibility import QUANTITIES
    from workbench.errors import InputError, Problem

    # an axle carries at most the whole weight of the heaviest vehicle the limits allow
    fz_max = QUANTITIES["mass"].hard[1] * QUANTITIES["gravity"].hard[1]
    mu_max = QUANTITIES["friction"].hard[1]   # the case's own physical limit, one place for it
    bad = ([Problem("", "--fz", f"must be in (0, {fz_max:.3g}] N (the weight of the heaviest vehicle the limits "
                                f"allow), not {fz!r}")] if not 0 < fz <= fz_max else []) \
        + ([Problem("", "--friction", f"must be in (0, {mu_max:g}] (the physical limit of a case's friction), not "
                                      f"{friction!r}")] if not 0 < friction <= mu_max else [])
    if bad:
        raise InputError(bad)


def plot_tire_curves(model_names: list[str], out_path, fz: float = 4000.0, mu: float = 0.8,
                     speed: float = 10.0) -> tuple[Path, list[str]]:
    """Plot braking, cornering and combined-slip curves of each model to ``out_path`` (PNG).

    Returns the path written and :func:`curve_warnings`. The file is written to a temporary name in
    the same folder and renamed over ``out_path``, so it is whole or absent. The force axis spans
    0 to 1.08 mu F_z, and farther where a curve goes beyond (a wrong sign shows as such).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    table = tire_curve_table(model_names, fz=fz, mu=mu, speed=speed)
    limit_kn = mu * fz / 1000.0
    braking, sideways = table[table["curve"] == "braking"], table[table["curve"] != "braking"]   # what is drawn
    combined = table[table["curve"] == "combined"]
    shown = np.concatenate([-braking["fx"], -sideways["fy"], np.hypot(combined["fx"], combined["fy"])]) / 1000.0
    shown = shown[np.isfinite(shown)]
    low, high = shown.min(initial=0.0), shown.max(initial=0.0)   # (beyond 1 % of mu F_z: not rounding)
    y_lo = 1.05 * low if low < -0.01 * limit_kn else 0.0
    y_hi = 1.05 * high if high > 1.08 * limit_kn else 1.08 * limit_kn
    n = len(model_names)
    fig = Figure(figsize=(15.0, 3.9 * n + 0.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(n, 3, squeeze=False, sharex="col", sharey=True)
    slip_colours = dict(zip(COMBINED_SLIP_RATIOS, ("tab:blue", "tab:green", "tab:orange", "tab:red")))
    for row, name in zip(axes, model_names):
        rows = table[table["model"] == name]
        ax_b, ax_c, ax_m = row
        braking = rows[rows["curve"] == "braking"]
        ax_b.plot(braking["s"], -braking["fx"] / 1000.0, color="tab:blue", label="braking force -F_x")
        ax_b.set_title(f"{name}: pure braking (tan \u03b1 = 0)")
        ax_b.set_xlabel("slip ratio s (-)  [0 free rolling, 1 locked]")
        cornering = rows[rows["curve"] == "cornering"]
        ax_c.plot(cornering["alpha_deg"], -cornering["fy"] / 1000.0, color="tab:green", label="side force -F_y")
        ax_c.set_title(f"{name}: pure side slip (s = 0)")
        ax_c.set_xlabel("slip angle \u03b1 (deg)")
        combined = rows[rows["curve"] == "combined"]
        for s, colour in slip_colours.items():
            part = combined[combined["s"] == s]
            ax_m.plot(part["alpha_deg"], -part["fy"] / 1000.0, color=colour, label=f"-F_y at s = {s:g}")
            ax_m.plot(part["alpha_deg"], np.hypot(part["fx"], part["fy"]) / 1000.0, color=colour, ls=":", lw=1.0)
        ax_m.plot([], [], color="0.2", ls=":", lw=1.0, label="resultant |F| (dotted)")
        ax_m.set_title(f"{name}: combined slip, side force at fixed s")
        ax_m.set_xlabel("slip angle \u03b1 (deg)")
        for ax in row:
            ax.axhline(limit_kn, color="0.4", ls="--", lw=1.0, label=f"\u03bc F_z = {limit_kn:.3g} kN")
            ax.set_ylim(y_lo, y_hi)
            ax.grid(True, alpha=0.3)
            ax.legend(loc="lower right", fontsize="small", ncols=2 if ax is ax_m else 1)
        ax_b.set_ylabel("force opposing the slip (kN)")
    fig.suptitle(f"Tyre force curves per axle: F_z = {fz / 1000.0:g} kN, \u03bc = {mu:g}, default parameters "
                 f"at this load, wheel speed {speed:g} m/s")

    return save_figure(fig, Path(out_path), dpi=110), curve_warnings(table, fz, mu) + load_warnings(model_names, fz)


def load_warnings(model_names: list[str], fz: float) -> list[str]:
    """A parameter given per newton of load (``per_load``: the stiffnesses, 20 and 17 x F_z) whose default at
    ``fz`` lies outside its declared bounds: the curves are then drawn with parameters no case could give
    (session 40's probe: --fz 1 drew a braking stiffness of 20 against bounds [5000, 5e6], without a word)."""
    out = []
    for name in model_names:
        for p in registry.load("tire_models", name).params:
            if getattr(p, "per_load", False) and p.default is not None:
                lo, hi = p.bounds
                if not lo <= p.default * fz <= hi:
                    out.append(f"{name}: at --fz {fz:g} N its default {p.name} ({p.default:g} x F_z = "
                               f"{p.default * fz:.3g}) lies outside its bounds {span(lo, hi)}: the curves use a "
                               "value no case could give")
    return out
