"""Checks of a simulated answer: is it converged in the step size, did the cars stop, is the impact lossy?

Used by ``simulate`` and ``estimate`` on their final answer; each returns plain
messages that go to the terminal and under ``warnings`` in the outputs' JSON.
"""

from __future__ import annotations

import math

import numpy as np

from workbench import registry

#: a rest position that moves more than this when the step is halved is not converged in dt:
#: 0.1 m is twice the default sigma of an observed rest position (0.05 m, case-format.md), so a
#: larger integration error would be as large as the measurement error it is compared with
STEP_TOLERANCE_M = 0.10
#: likewise for the heading at rest (default sigma 1 deg)
STEP_TOLERANCE_DEG = 1.0
#: an impact "gains energy" when the kinetic energy after it exceeds that before by more than this
#: (the impact kernel's energy balance is exact to rounding, far below 1 J)
ENERGY_GAIN_J = 1.0


def step_size_check(case, model, x: np.ndarray, result, dt: float) -> tuple[dict, list[str]]:
    """Rerun candidate ``x`` (P,) at dt/2 and compare its rest positions with ``result`` (at dt).

    Returns a JSON-ready record and warnings. The error of a step-size-h integration of order p
    scales as h^p, so the change between h and h/2 is of the order of the error at h.
    """
    from workbench.physics.simulation import n_steps_for

    # both runs end at one time: the first step of dt at or past t_max (a t_max that is no whole number of
    # steps ended the dt/2 run 6 ms before the dt run, and a car rolling freely "moved 0.12 m": session 41)
    half = model.simulate(np.atleast_2d(x), None, dt=dt / 2, t_max=n_steps_for(case.t_max, dt) * dt)
    per_vehicle, warnings = {}, []
    rests = {r.vehicle: r for r in (case.observations.rest if case.observations is not None else ())}
    for i, v in enumerate(case.vehicles):
        a, b = result.rest[0, i], half.rest[0, i]
        # no looser than the observed rest's own sigmas (twice sigma_xy, one sigma_yaw, as the defaults'
        # 0.05 m and 1 deg give the fixed tolerances): RICSAC-3's rests have sigma 0.03 m, so 0.1 m let
        # an integration error of three sigmas pass (session 35's validate probe)
        tol_m, tol_deg = STEP_TOLERANCE_M, STEP_TOLERANCE_DEG
        if v.id in rests:
            tol_m = min(tol_m, 2.0 * rests[v.id].sigma_xy)
            tol_deg = min(tol_deg, float(np.degrees(rests[v.id].sigma_yaw)))
        dist = float(math.hypot(b[0] - a[0], b[1] - a[1]))
        dyaw = float(np.degrees(abs(np.angle(np.exp(1j * (b[2] - a[2]))))))  # wrapped to [0, 180]
        same_state = bool(result.at_rest[0, i]) == bool(half.at_rest[0, i])
        per_vehicle[v.id] = {"rest_shift_m": dist if math.isfinite(dist) else None,
                             "yaw_shift_deg": dyaw if math.isfinite(dyaw) else None,
                             "at_rest_at_half_dt": bool(half.at_rest[0, i]),
                             "tolerance_m": tol_m, "tolerance_deg": tol_deg}
        if not (dist <= tol_m and dyaw <= tol_deg and same_state):
            warnings.append(f"{v.id}: not converged in the step size: at dt/2 = {dt / 2:g} s its rest position "
                            f"moves {dist:.3g} m and {dyaw:.3g} deg (tolerance {tol_m:g} m, "
                            f"{tol_deg:g} deg)" + ("" if same_state else
                                                             ", and whether it comes to rest changes")
                            + "; use a smaller dt")
    record = {"dt": dt, "half_dt": dt / 2,   # (the tightest of the vehicles' tolerances)
              "tolerance_m": min((p["tolerance_m"] for p in per_vehicle.values()), default=STEP_TOLERANCE_M),
              "tolerance_deg": min((p["tolerance_deg"] for p in per_vehicle.values()), default=STEP_TOLERANCE_DEG),
              "converged": not warnings, "vehicles": per_vehicle}
    return record, warnings


def plugin_cause(model=None) -> str:
    """The other cause of a run that diverged, beside the case's values: its plugins, named where the
    CaseModel ``model`` is known (the divergence error and warning say it alike)."""
    return ("a plugin compiled into the run gives a force that is not finite at some state of it"
            + (f" ({model.plugins_text()})" if model is not None else " (its tyre model, an effect)"))


def same_outcome(a, b) -> bool:
    """Whether two runs (BatchResults) end alike: every rest position and rest time within 1e-9 (a run
    with an effect takes the scalar path, one without the lanes, 1e-12 apart); what an effect that
    changes nothing leaves (synth refuses one, simulate warns of one)."""
    same_time = np.allclose(np.nan_to_num(a.t_rest, nan=-1.0), np.nan_to_num(b.t_rest, nan=-1.0), rtol=0, atol=1e-9)
    return bool(same_time and np.allclose(a.rest, b.rest, rtol=0, atol=1e-9))


def moving_where_rest_observed(case, result, k: int = 0) -> list[str]:
    """The vehicles of candidate ``k`` still moving at t_max whose rest position the case observes.
    Why: the residual compares where a car is at t_max with its observed rest, so with t_max 3 s on a
    slide that ends at 3.9 s the fit matched the rest with a car passing through it at speed and said
    "success: yes" (session 35's probe: 78.9 km/h for a true 90)."""
    obs = case.observations
    observed = {r.vehicle for r in obs.rest} if obs is not None and obs.rest else set()
    return [v.id for i, v in enumerate(case.vehicles)
            if v.id in observed and np.all(np.isfinite(result.rest[k, i])) and not result.at_rest[k, i]]


def outcome_warnings(case, result, k: int = 0, model=None) -> list[str]:
    """A car still moving at t_max; an impact that creates kinetic energy (none in a one-vehicle case).
    ``model``: the CaseModel that made ``result``, to name its plugins where a run diverged."""
    out = []
    moving = moving_where_rest_observed(case, result, k)
    for i, v in enumerate(case.vehicles):
        if not np.all(np.isfinite(result.rest[k, i])):
            # (session 32's plugin probe: a tyre force NaN at some states made `estimate` say only "never
            # comes to rest ... check friction and slip ratios"): the run itself failed
            out.append(f"{v.id}: its run diverged (non-finite positions): the values are outside what the model "
                       f"can integrate, or {plugin_cause(model)}")
        elif v.id in moving:
            out.append(f"{v.id}: never comes to rest before t_max = {case.t_max:g} s, yet the case observes its rest "
                       "position: a car still moving cannot match it, so any match there is of the car passing "
                       "through it (raise simulation.t_max so that it can stop, or check friction and slip ratios)")
        elif not result.at_rest[k, i]:
            out.append(f"{v.id}: never comes to rest before t_max = {case.t_max:g} s; its 'rest' position is "
                       "where it is at t_max (check friction and slip ratios, or raise simulation.t_max)")
    out += tyre_energy_warnings(case, result, k, model)
    if result.impact is None:
        return out
    loss = float(result.impact.energy_loss[k])
    if not math.isfinite(loss):
        out.append("impact: the energy balance is not finite")
    elif loss < -ENERGY_GAIN_J:
        params = [p.name for p in registry.load("impact_models", case.impact.model).params]   # the model's own
        out.append(f"impact: gains {-loss / 1000:.3g} kJ of kinetic energy (a real impact loses energy; "
                   f"check {', '.join(params + ['the impact normal'])})")   # ("e_n, e_t" for every model: session 34)
    out += impulse_warnings(result.impact, k)
    if not bool(result.impact.physical[k]):
        crush = case.impact is not None and "crush" in registry.load("impact_models", case.impact.model).requires
        out.append("impact: unphysical (it gains energy, pulls the cars together, or leaves them approaching "
                   "at the impact centre" + ("; with an energy-loss model: or the crush energy is more than the "
                                             "approach can dissipate (impact.extras.crush_energy in summary.json)" if crush else "")
                   + "; see impact.physical)")
    return out


#: a car of a case without effects whose kinetic energy rises this far above its post-impact value
#: (a share, plus 1 J) has a tyre force that drives it: tyre forces oppose the slip and only dissipate
TYRE_ENERGY_GAIN = 0.05


def tyre_energy_warnings(case, result, k: int = 0, model=None) -> list[str]:
    """Cars whose kinetic energy (translation and yaw) at the sample times rises above its value just
    after the impact, in a case that declares no effect (a grade or a curb's push may add energy; the
    tyres alone cannot). Why: session 39's plugin probe had a tyre force pushing forwards at slips the
    load-time grid did not try; the car sped up to 430 km/h after the impact and only "never comes to
    rest ... check friction and slip ratios" was said."""
    post = getattr(result, "post_impact", None)
    if case.effects or post is None or result.samples.shape[2] == 0:
        return []
    out = []
    for i, v in enumerate(case.vehicles):
        s = np.vstack([post[k, i][None, :], result.samples[k, i]])     # just after the impact, then the samples
        energy = 0.5 * v.mass * (s[:, 3] ** 2 + s[:, 4] ** 2) + 0.5 * v.yaw_inertia * s[:, 5] ** 2
        ke0, ke = energy[0], energy[1:]
        j = int(np.argmax(np.where(np.isfinite(ke), ke, -np.inf)))
        if np.isfinite(ke[j]) and ke[j] > (1 + TYRE_ENERGY_GAIN) * ke0 + 1.0:
            tyre = f"the tyre model {model.tire.name!r}" if model is not None else "the tyre model"
            out.append(f"{v.id}: its kinetic energy rises after the impact, from {ke0 / 1000:.3g} kJ to "
                       f"{ke[j] / 1000:.3g} kJ later: with no effect declared the tyres can only "
                       f"take energy away, so {tyre} drives the car at some slip (`workbench tire-curves` shows "
                       "where its force does not oppose the slip)")
    return out


def impulse_warnings(impact, k: int = 0) -> list[str]:
    """A normal separation at C faster than the approach (beyond elastic: e_n > 1 in effect), which an
    energy-loss model can give. Why: session 39's impact-model probe had a crash3 impact separating at 1.016
    of its approach reported physical, with no word. (The impulse ratio |P_t/P_n| is reported, not judged: a
    warning above 1 fired on the Sapporo case at its own written restitutions, 1.009, and on RICSAC-7's
    common-velocity solution, 1.19: the review of this session's diff.)"""
    out = []
    g_n, g_after = float(impact.g_n[k]), float(impact.g_n_after[k])
    if g_n < 0 and g_after > -g_n * (1 + 1e-9):
        out.append(f"impact: the cars separate at the impact centre faster than they approached along the normal "
                   f"({g_after:.3g} against {-g_n:.3g} m/s, an effective restitution of {g_after / -g_n:.3g} > 1)")
    return out
