"""Effects the library lacks, for the mismatch study's data generator only (issue 11, point 6).

They are NOT registered (no entry point): the diagnosis must never be able to try them. The
study's data generator declares them through :func:`available`, which makes them loadable
by name while the data are made and takes them away again before any diagnosis runs. Each
is a hook of the kernel's one signature (workbench/effects/__init__.py):

- ``pole_strike``: a side strike against a fixed pole: a force pulse m delta_v / duration at a
  contact point ``lever_m`` ahead of the CG (body frame), so the car's velocity AND yaw rate
  step (a curb strike has no yaw moment; a curb strike on one car is its closest stand-in);
- ``side_wind``: a steady wind force ``force_n`` (N) towards ``direction_deg`` (global) at a
  centre of pressure ``cp_ahead_m`` ahead of the CG: the same force on both cars, whatever
  their mass, with a yaw moment (a grade is its closest stand-in);
- ``deflated_side``: one car's front tyre on one side deflated: the front axle's friction
  down by ``friction_loss`` (half the axle), and a drag ``drag_coefficient`` x the wheel's load
  against its travel at the wheel, track / 2 to that side (a pull and a yaw moment);
- ``grade_crest``: a road whose grade changes along ``direction_deg``: grade(s) =
  ``grade_percent`` - ``change_percent_per_m`` x s, s the distance from (x, y) along that
  direction (a crest: the rise flattens and falls), gravity's pull and normal loads as
  road_grade's, with the local grade.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
from numba import njit

from workbench import registry
from workbench.effects import (DT, FXB, FYB, FZF, FZR, G, HOOK_SIG, MUF, MZB, PHASE_FORCES, PHASE_LOADS,
                               Effect, M, body_velocity, to_body)
from workbench.params import ParamSpec


@njit(HOOK_SIG, cache=True)
def _pole_hook(phase, t, state, ctx, p, off):
    if phase != PHASE_FORCES:
        return
    t_start, t_end, acc, ux, uy, lever = p[off], p[off + 1], p[off + 2], p[off + 3], p[off + 4], p[off + 5]
    dt = ctx[DT]
    overlap = min(t, t_end) - max(t - dt, t_start)      # the pulse's share of the step ending at t
    if overlap <= 0.0:
        return
    f = ctx[M] * acc * overlap / dt
    fx, fy = to_body(state, f * ux, f * uy)
    ctx[FXB] += fx
    ctx[FYB] += fy
    ctx[MZB] += lever * fy                               # contact point (lever, 0) in the body frame


def _pole_pack(values, vehicle, gravity):
    t0 = np.asarray(values["time_s"], dtype=float)
    dur = np.asarray(values["duration_s"], dtype=float)
    d = np.asarray(values["direction_deg"], dtype=float)   # rad (SI by the suffix)
    dv = np.asarray(values["delta_v_kmh"], dtype=float)    # m/s
    return np.stack([t0, t0 + dur, dv / dur, np.cos(d), np.sin(d), np.asarray(values["lever_m"], dtype=float)], -1)


@njit(HOOK_SIG, cache=True)
def _wind_hook(phase, t, state, ctx, p, off):
    if phase != PHASE_FORCES:
        return
    fx, fy = to_body(state, p[off], p[off + 1])
    ctx[FXB] += fx
    ctx[FYB] += fy
    ctx[MZB] += p[off + 2] * fy


def _wind_pack(values, vehicle, gravity):
    f = np.asarray(values["force_n"], dtype=float)
    d = np.asarray(values["direction_deg"], dtype=float)
    return np.stack([f * np.cos(d), f * np.sin(d), np.asarray(values["cp_ahead_m"], dtype=float)], -1)


@njit(HOOK_SIG, cache=True)
def _deflated_hook(phase, t, state, ctx, p, off):
    loss, c_d, side = p[off], p[off + 1], p[off + 2]
    if phase == PHASE_LOADS:
        ctx[MUF] *= 1.0 - 0.5 * loss
        return
    vx, vy = body_velocity(state)
    u = vx - state[5] * side                               # the wheel's forward speed (rear of yaw)
    f = -c_d * 0.5 * ctx[FZF] * u / math.sqrt(u * u + 1e-4)
    ctx[FXB] += f
    ctx[MZB] += -side * f                                  # at (l_f, side): moment = -side * f_x


def _deflated_pack(values, vehicle, gravity):
    side = np.where(np.asarray(values["side"], dtype=float) >= 0, 1.0, -1.0) * 0.5 * vehicle.track_width
    return np.stack([np.asarray(values["friction_loss"], dtype=float),
                     np.asarray(values["drag_coefficient"], dtype=float), side], -1)


@njit(HOOK_SIG, cache=True)
def _crest_hook(phase, t, state, ctx, p, off):
    x0, y0, ux, uy, g0, slope = p[off], p[off + 1], p[off + 2], p[off + 3], p[off + 4], p[off + 5]
    s = (state[0] - x0) * ux + (state[1] - y0) * uy
    theta = math.atan(g0 - slope * s)                    # local rise towards (ux, uy)
    if phase == PHASE_LOADS:
        ctx[FZF] *= math.cos(theta)
        ctx[FZR] *= math.cos(theta)
    else:
        pull = -ctx[M] * ctx[G] * math.sin(theta)        # along (ux, uy): downhill is -(ux, uy) when rising
        fx, fy = to_body(state, pull * ux, pull * uy)
        ctx[FXB] += fx
        ctx[FYB] += fy


def _crest_pack(values, vehicle, gravity):
    d = np.asarray(values["direction_deg"], dtype=float)
    return np.stack([np.asarray(values["x"], dtype=float), np.asarray(values["y"], dtype=float), np.cos(d),
                     np.sin(d), np.asarray(values["grade_percent"], dtype=float) / 100.0,
                     np.asarray(values["change_percent_per_m"], dtype=float) / 100.0], -1)


def _p(name, unit, default, bounds, meaning):
    return ParamSpec(name, unit, default, bounds, meaning)


EFFECTS = {
    "pole_strike": Effect(
        name="pole_strike", description="side strike against a fixed pole: a velocity and yaw-rate step",
        params=(_p("time_s", "s", 1.0, (0.0, 20.0), "start of the contact"),
                _p("delta_v_kmh", "km/h", 6.0, (0.0, 50.0), "velocity change"),
                _p("direction_deg", "deg", 0.0, (-360.0, 360.0), "global direction of the push"),
                _p("lever_m", "m", 1.5, (-4.0, 4.0), "contact point ahead of the CG (body x)"),
                _p("duration_s", "s", 0.08, (0.01, 0.5), "length of the contact")),
        hook=_pole_hook, pack=_pole_pack, n_packed=6, per_vehicle=True),
    "side_wind": Effect(
        name="side_wind", description="a steady wind force at a centre of pressure ahead of the CG",
        params=(_p("force_n", "N", 400.0, (0.0, 5000.0), "wind force on a car"),
                _p("direction_deg", "deg", 0.0, (-360.0, 360.0), "global direction the wind pushes"),
                _p("cp_ahead_m", "m", 0.3, (-2.0, 2.0), "centre of pressure ahead of the CG")),
        hook=_wind_hook, pack=_wind_pack, n_packed=3),
    "deflated_side": Effect(
        name="deflated_side", description="one front tyre deflated: less front friction, a drag at that wheel",
        params=(_p("friction_loss", "1", 0.3, (0.0, 1.0), "relative friction loss of the deflated tyre"),
                _p("drag_coefficient", "1", 0.1, (0.0, 0.5), "drag over the wheel's load"),
                _p("side", "1", 1.0, (-1.0, 1.0), "+1 left, -1 right")),
        hook=_deflated_hook, pack=_deflated_pack, n_packed=3, per_vehicle=True, requires=("track_width",)),
    "grade_crest": Effect(
        name="grade_crest", description="a road whose grade changes along a direction (a crest)",
        params=(_p("x", "m", 0.0, (-1000.0, 1000.0), "origin, global x"),
                _p("y", "m", 0.0, (-1000.0, 1000.0), "origin, global y"),
                _p("direction_deg", "deg", 0.0, (-360.0, 360.0), "direction the road rises at the origin"),
                _p("grade_percent", "%", 6.0, (-30.0, 30.0), "grade at the origin"),
                _p("change_percent_per_m", "%/m", 0.8, (-10.0, 10.0), "fall of the grade per metre")),
        hook=_crest_hook, pack=_crest_pack, n_packed=6),
}


@contextlib.contextmanager
def available(names):
    """The named foreign effects loadable by ``registry.load`` while the block runs (data generation),
    and not listed by ``registry.names`` outside it (the diagnosis never sees them)."""
    from importlib.metadata import EntryPoint

    from workbench.physics.simulation import _registered_effects

    # the shared kernel's effects (cached per process) are the installed ones: taken before the foreign
    # ones are listed, or a process whose first kernel was the data generator's would run every later
    # diagnosis on a kernel holding the foreign hook too (switched off: the same numbers, but a
    # compilation per foreign effect and tyre model, 210 of a diagnosis's 333 s on a fresh cache)
    _registered_effects()
    eps = registry._entry_points("effects")   # the cached dict registry.load and names read
    added = []
    for n in names:
        if n in EFFECTS and n not in eps:
            eps[n] = EntryPoint(n, f"workbench.loop.foreign_effects:{n.upper()}", registry.KINDS["effects"])
            added.append(n)
    try:
        yield
    finally:
        for n in added:
            eps.pop(n, None)


POLE_STRIKE, SIDE_WIND, DEFLATED_SIDE, GRADE_CREST = (EFFECTS[n] for n in ("pole_strike", "side_wind",
                                                                             "deflated_side", "grade_crest"))
