"""Model effects (workbench.effects): the plugin contract, and each effect's physics.

Part one is a conformance suite over every registered effect: a well-formed
declaration, a compiled hook, a pack of the right shape, the compiled kernel
agreeing with the plain-Python reference path, and the "switched off" value
changing nothing. Part two checks each effect's physics against a closed form
(constant deceleration, a v^2 drag law, a quasi-static moment balance,
momentum), on single runs of the front-to-rear case's car A with the Gim tyre.

Runs use free-rolling wheels (s = 0, no steering, no sideslip) where a closed
form needs the tyres out of the way: the tyre model then gives exactly no
force, and with friction 0 no tyre force at all (tire_models contract).
Heun's method integrates a constant acceleration exactly, so those references
hold to rounding; where a tolerance is wider, its docstring says why.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from workbench import registry
from workbench.cases.addressing import DEG, KMH, si_factor
from workbench.cases.case import EffectDecl, Vehicle, load_case
from workbench.effects import (AX, COS_STEER, COS_YAW, DT, FXB, FYB, FZF, FZR, G as G_SLOT, HOOK_SIG, IZ, LF, LR, M,
                               MUF, MUR, MZB, N_CTX, PHASE_FORCES, PHASE_LOADS, SF, SIN_STEER, SIN_YAW, SR, STEER,
                               Effect)
from workbench.errors import InputError
from workbench.physics.model import CaseModel
from workbench.params import param_table
from workbench.physics.reference import simulate_reference
from workbench.physics.simulation import V_STOP, run_batch

ROOT = Path(__file__).resolve().parents[1]
CASE = load_case(ROOT / "experiments" / "cases" / "front-to-rear.toml")
BASE = CaseModel(CASE, "gim")
TIRE = BASE.tire
CAR = CASE.vehicles[0]                      # 1250 kg, 1900 kg m^2, l_f 1.10, l_r 1.50, h 0.55, track 1.50
VEH, FZ, TP = BASE.veh[0], BASE.fz[0], BASE.tire_p[0]
MASS, L = CAR.mass, CAR.wheelbase
G = CASE.gravity
DT_CASE = 0.01
EFFECTS = registry.names("effects")

# parameter values (in each name's own unit) at which an effect does something in the
# sliding, spinning run below, and the values that switch it off
ACTIVE = {
    "road_grade": {"grade_percent": 6.0, "direction_deg": 30.0},
    "rolling_resistance": {"coefficient": 0.03},
    "aero_drag": {"cd_area": 2.0},
    "load_transfer": {"height_factor": 1.5},
    "friction_zone": {"x": 8.0, "y": 0.0, "normal_deg": 20.0, "friction": 0.3},
    "locked_wheel": {"wheel": 3.0, "friction_ratio": 0.9},
    "steering_change": {"time_s": 0.8, "steer_deg": -10.0},
    "curb_strike": {"time_s": 0.4, "delta_v_kmh": 15.0, "direction_deg": 100.0, "duration_s": 0.05},
}
STEER_DEG = 5.0                              # the sliding run's own steering angle
MU = 0.7
OFF = {
    "road_grade": [{"grade_percent": 0.0, "direction_deg": 30.0}],
    "rolling_resistance": [{"coefficient": 0.0}],
    "aero_drag": [{"cd_area": 0.0}],
    "load_transfer": [{"height_factor": 0.0}],
    "friction_zone": [{"x": 1000.0, "normal_deg": 0.0, "friction": 0.3},   # the zone beyond reach
                      {"friction": MU}],                                    # the vehicle's own friction
    "locked_wheel": [{"wheel": 2.0, "friction_ratio": 0.0}],
    "steering_change": [{"time_s": 0.8, "steer_deg": STEER_DEG}],           # the case's own angle
    "curb_strike": [{"delta_v_kmh": 0.0}],
}
# a post-impact slide that goes sideways and spins: x, y, yaw, VX, VY, R (global)
SLIDE = [0.0, 0.0, 0.3, 12.0 * math.cos(0.5), 12.0 * math.sin(0.5), 1.5]
SLIDE_INPUTS = [MU, STEER_DEG * DEG, 0.3, 0.2]


def effect(name) -> Effect:
    return registry.load("effects", name)


def values(e: Effect, given: dict, n: int = 1) -> dict:
    """``values`` as CaseModel hands them to pack: every declared name, (n,) arrays, SI by the name's suffix."""
    return {p.name: np.full(n, float(given.get(p.name, p.default)) * si_factor(f"{e.name}.{p.name}"))
            for p in e.params}


def pack(e: Effect, vehicle: Vehicle = CAR, **given) -> np.ndarray:
    return e.pack(values(e, given), vehicle, G)[0]


def run(state0, inp, effects=(), params=(), t_max=3.0, sample_times=None, dt=DT_CASE):
    """One run of car A through the compiled kernel: (final (6,), t_rest, samples (K, 6))."""
    effects = list(effects)
    ep = np.concatenate(params)[None] if effects else None
    final, t_rest, samples = run_batch(TIRE, np.array([state0], float), VEH[None], np.array([inp], float),
                                       FZ[None], TP[None], dt, t_max, sample_times, G, effects, ep)
    return final[0], t_rest[0], samples[0]


def grid(t_max, dt=DT_CASE):
    return dt * np.arange(int(round(t_max / dt)) + 1)


def lock_friction(mu, fz, axle=0):
    """A locked axle's force over its load, read off the tyre model itself (Gim: full_slip_friction_ratio x mu)."""
    fx, fy = TIRE.force(1.0, 0.0, fz, mu, 10.0, TP[axle])
    return math.hypot(fx, fy) / fz


def speed(states):
    return np.hypot(states[..., 3], states[..., 4])


# --------------------------------------------------------------------------- conformance, every registered effect

@pytest.mark.parametrize("name", EFFECTS)
def test_declaration_is_well_formed(name):
    """The entry point loads an Effect of the same name; every parameter is declared
    once with unit, meaning, finite bounds and a default inside them; required
    vehicle attributes exist; the hook is compiled with HOOK_SIG (and keeps its
    plain-Python py_func for the reference path)."""
    e = effect(name)
    assert isinstance(e, Effect) and e.name == name and e.description.strip()
    assert len(set(e.param_names)) == len(e.params) > 0
    for p in e.params:
        lo, hi = p.bounds
        assert math.isfinite(lo) and math.isfinite(hi) and lo < hi, p
        assert math.isfinite(p.default) and lo <= p.default <= hi, p
        assert p.unit.strip() and p.meaning.strip(), p
    fields = {f.name for f in dataclasses.fields(Vehicle)}
    assert set(e.requires) <= fields
    assert callable(e.hook.py_func)
    assert e.hook.signatures == [HOOK_SIG.args]
    assert e.n_packed > 0


@pytest.mark.parametrize("name", EFFECTS)
def test_pack_gives_one_finite_row_per_candidate(name):
    """pack maps (N,) candidates to (N, n_packed) finite SI values: defaults, both bounds, and random values inside."""
    e = effect(name)
    rng = np.random.default_rng(1)
    cand = {p.name: np.concatenate([[p.default, p.bounds[0], p.bounds[1]], rng.uniform(*p.bounds, 5)])
            * si_factor(f"{name}.{p.name}") for p in e.params}
    for vehicle in CASE.vehicles:
        out = np.asarray(e.pack(cand, vehicle, G))
        assert out.shape == (8, e.n_packed)
        assert np.isfinite(out).all()


@pytest.mark.parametrize("name", EFFECTS)
def test_kernel_with_effect_agrees_with_plain_reference(name):
    """Compiled kernel (hooks called as first-class functions) and simulate_reference
    (plain Python, hook.py_func) agree to 1e-8 at every step of a sliding, spinning
    run, as the base model's two paths do (test_simulation.py): same equations, so
    only rounding may differ. The effect must change the run (else the check says nothing)."""
    e = effect(name)
    p = pack(e, **ACTIVE.get(name, {}))
    t_max = 3.0
    times = grid(t_max)
    final, t_rest, samples = run(SLIDE, SLIDE_INPUTS, [e], [p], t_max, times)
    t_ref, states, tr = simulate_reference(TIRE, SLIDE, VEH, SLIDE_INPUTS, FZ, TP, DT_CASE, t_max, G, [e], p)
    n = len(t_ref)
    np.testing.assert_allclose(samples[:n], states, atol=1e-8, rtol=0)
    assert (tr is None) == np.isnan(t_rest)
    _, _, plain = run(SLIDE, SLIDE_INPUTS, t_max=t_max, sample_times=times)
    assert np.abs(plain - samples).max() > 1e-3


@pytest.mark.parametrize("tire", registry.names("tire_models"))
def test_all_effects_at_once_agree_with_plain_reference(tire):
    """Every registered effect declared together (each with its own block of the
    packed row, effect_offsets) on a slide that comes to rest, with every tyre model:
    kernel and reference agree to 1e-8 at every step and on the rest time (issue 9:
    "the kernel equals the plain reference path with every tyre model and effect")."""
    model = CaseModel(CASE, tire)
    tp = model.tire_p[0]
    es = [effect(n) for n in EFFECTS]
    ps = [pack(e, **ACTIVE.get(e.name, {})) for e in es]
    inp = [MU, STEER_DEG * DEG, 0.6, 0.5]
    t_max = 8.0
    times = grid(t_max)
    final, t_rest, samples = run_batch(model.tire, np.array([SLIDE], float), VEH[None], np.array([inp], float),
                                       FZ[None], tp[None], DT_CASE, t_max, times, G, es, np.concatenate(ps)[None])
    final, t_rest, samples = final[0], t_rest[0], samples[0]
    t_ref, states, tr = simulate_reference(model.tire, SLIDE, VEH, inp, FZ, tp, DT_CASE, t_max, G, es,
                                           np.concatenate(ps))
    assert tr is not None and t_rest == pytest.approx(tr, abs=1e-9)
    np.testing.assert_allclose(samples[:len(t_ref)], states, atol=1e-8, rtol=0)
    np.testing.assert_allclose(final[:3], states[-1, :3], atol=1e-8, rtol=0)


def test_the_residual_evaluation_of_a_lists_own_kernel_equals_the_shared_kernels(monkeypatch):
    """The compiled residual evaluation (workbench.fit.residual_kernel) of an effect list's own
    kernel, as a list the shared kernel cannot serve gets (a repeated effect, a hook outside the
    registry): forced here for a list the shared kernel does serve (a friction zone, then a
    steering change on B), the residuals of tracked data at 6 candidates must equal the shared
    kernel's bit for bit (tolerance 0: the same hooks run in the same order on the same numbers,
    the switched-off ones skipped). Placed before the next test, which runs the same list's own
    simulation kernel: in one process the two share the compiled run (one compilation, not two)."""
    from workbench.fit import residual_kernel
    from workbench.fit.objective import PENALTY_RESIDUAL, CaseProblem
    from workbench.loop.refit import with_effect

    case = load_case(ROOT / "experiments" / "cases" / "front-to-rear-tracked.toml")
    case, _ = with_effect(case, registry.load("effects", "friction_zone"))
    case, _ = with_effect(case, registry.load("effects", "steering_change"), vehicle=case.vehicle_ids[1])
    problem = CaseProblem(case, "gim", "wls")
    effects = [e for e, _ in problem.model.effects]
    assert residual_kernel.kernel_plan(effects)[1] is not None          # the shared kernel's list
    rng = np.random.default_rng(12)
    b = problem.model.bounds()
    x0 = problem.model.x0
    X = np.clip(x0 + 0.05 * (b[:, 1] - b[:, 0]) * rng.uniform(-1, 1, (6, len(x0))), b[:, 0], b[:, 1])
    i = problem.names.index
    X[:, i("friction_zone.x")], X[:, i("friction_zone.normal_deg")] = 2.0, 0.0   # a line the cars cross
    X[:, i("friction_zone.friction")] = 0.4
    X[:, i("steering_change_B.time_s")], X[:, i("steering_change_B.steer_deg")] = 0.5, 10.0
    shared_residuals = residual_kernel.CompiledResiduals(problem, PENALTY_RESIDUAL)
    shared = shared_residuals(X)
    monkeypatch.setattr(residual_kernel, "kernel_plan", lambda es: (tuple(es), None))   # every list its own
    own = residual_kernel.CompiledResiduals(problem, PENALTY_RESIDUAL)
    assert own.kernel is not shared_residuals.kernel                     # another compiled evaluation
    np.testing.assert_array_equal(own(X), shared)
    assert not np.array_equal(shared[0], shared[1])                      # the candidates differ
    assert (shared != PENALTY_RESIDUAL).any(axis=1).all()                # none penalised: the runs ran
    away = X.copy()
    away[:, i("friction_zone.x")] = 1000.0                               # the zone out of reach
    assert (np.abs(own(away) - shared).max(axis=1) > 1e-3).all()         # so the zone acted in every run


def test_shared_kernel_gives_the_numbers_of_the_lists_own_kernel():
    """Registered effects in registry order run in the one kernel per tyre model that holds
    every registered effect's hook (simulation.kernel_plan, which saves a compilation per
    effect list). Checked against a kernel compiled for the list alone (an independent
    compilation of the same hooks in the same order): bit for bit equal (tolerance 0: the
    switched-off hooks are skipped, so the arithmetic is the same), on two runs, the second
    with the first effect switched off as for an effect declared for the other vehicle;
    and a list in another order, or with an effect twice, gets a kernel of its own."""
    from workbench.physics.simulation import kernel_plan, kernels

    es = [effect("friction_zone"), effect("steering_change")]
    ep = np.concatenate([pack(e, **ACTIVE[e.name]) for e in es])[None]
    on = np.array([[1.0, 1.0], [0.0, 1.0]])
    state0 = np.array([SLIDE, SLIDE], float)
    inp = np.array([SLIDE_INPUTS, SLIDE_INPUTS], float)
    times = grid(4.0)
    shared = run_batch(TIRE, state0, VEH[None], inp, FZ[None], TP[None], DT_CASE, 4.0, times, G, es, ep, on)
    hooks, positions = kernel_plan(es)
    assert len(hooks) == len(EFFECTS) and positions.tolist() == [EFFECTS.index(e.name) for e in es]
    own = [np.empty((2, 6)), np.empty(2), np.empty((2, len(times), 6))]
    kernels(TIRE, tuple(es)).simulate_runs(state0, VEH[None], inp, FZ[None], TP[None], DT_CASE, 4.0, times, own[2],
                                           own[0], own[1], G, ep, on, np.array([0, es[0].n_packed]))
    for a, b in zip(shared, own):
        assert np.array_equal(a, b, equal_nan=True)
    assert not np.array_equal(shared[0][0], shared[0][1])  # the switch acted
    assert kernel_plan(es[::-1]) == (tuple(es[::-1]), None)
    assert kernel_plan(es + es[:1]) == (tuple(es + es[:1]), None)


def test_the_order_of_two_effects_changes_the_motion_only_by_rounding_but_load_transfer_with_grade():
    """Every pair of registered effects, both active, on the sliding, spinning run, in registry
    order and reversed, through the plain reference (simulate_reference: the hooks run in the
    list's order). The diagnosis puts an added effect at its registry place (refit.in_registry_order:
    the shared kernel) instead of after those selected before it, so the order must not matter:
    the states agree within 1e-9 (m, rad, m/s: rounding of sums taken in another order, far below
    any noise) for every pair but load transfer with a road grade, where one scales the normal
    loads the other shifts: the difference there is the shift times 1 - cos(grade angle) (6 %:
    0.18 % of the shift), so it must be nonzero and small: under 1 cm in a 3 s slide. (Measured:
    27 of the 28 pairs bit for bit equal, two terms added in either order; the odd pair 2.8 mm.)"""
    t_max = 3.0
    es = {n: effect(n) for n in EFFECTS}
    ps = {n: pack(es[n], **ACTIVE[n]) for n in EFFECTS}
    worst = {}
    for i, a in enumerate(EFFECTS):
        for b in EFFECTS[i + 1:]:
            runs = [simulate_reference(TIRE, SLIDE, VEH, SLIDE_INPUTS, FZ, TP, DT_CASE, t_max, G,
                                       [es[u], es[v]], np.concatenate([ps[u], ps[v]]))[1] for u, v in ((a, b), (b, a))]
            n = min(len(runs[0]), len(runs[1]))
            worst[(a, b)] = float(np.max(np.abs(runs[0][:n] - runs[1][:n])))
    odd = ("load_transfer", "road_grade")
    assert {k: v for k, v in worst.items() if k != odd and v > 1e-9} == {}
    assert 0.0 < worst[odd] < 0.01


def test_an_effect_the_diagnosis_adds_joins_the_shared_kernel():
    """refit.with_effect (each candidate of a diagnosis) puts the added effect at its registry place
    among registered effects in registry order, so the list runs in the shared kernel
    (kernel_plan gives positions) instead of compiling its own; the added effect's parameters stay
    the last of the parameter vector (the diagnosis slices the base parameters off the front). A
    case whose own declarations are not in registry order keeps them, the effect appended."""
    from workbench.loop.refit import with_effect
    from workbench.physics.simulation import kernel_plan

    grade = effect("road_grade")
    decl = EffectDecl(name="road_grade", id="road_grade", params={p.name: float(p.default) for p in grade.params})
    selected = dataclasses.replace(CASE, effects=(decl,))
    case, added = with_effect(selected, effect("curb_strike"), vehicle="B")
    assert [e.name for e in case.effects] == ["curb_strike", "road_grade"]
    assert kernel_plan([registry.load("effects", e.name) for e in case.effects])[1] is not None
    names = CaseModel(case, "gim").param_names
    assert names[-len(added.free):] == added.free
    steer = effect("steering_change")
    own = dataclasses.replace(CASE, effects=(EffectDecl(name="steering_change", id="steering_change", params={
        p.name: float(p.default) for p in steer.params}), decl))
    case, _ = with_effect(own, effect("curb_strike"))
    assert [e.name for e in case.effects] == ["steering_change", "road_grade", "curb_strike"]


@pytest.mark.parametrize("name", EFFECTS)
def test_switched_off_changes_nothing(name):
    """At its switched-off value (grade 0, coefficient 0, cd_area 0, height_factor 0,
    a friction zone out of reach or with the vehicle's own friction, the case's own
    steering angle, delta_v 0, friction_ratio 0) an effect leaves the run bitwise
    what it is with no effect declared: the hooks add exact zeros or write back the
    same number, and the effect path of the kernel has the same arithmetic."""
    if name not in OFF:
        pytest.fail(f"effect {name!r}: add its switched-off parameter values to OFF in this file")
    e = effect(name)
    inp = [MU, STEER_DEG * DEG, 0.3, 0.2]
    times = grid(6.0)
    plain = run(SLIDE, inp, t_max=6.0, sample_times=times)
    for off in OFF[name]:
        with_effect = run(SLIDE, inp, [e], [pack(e, **off)], t_max=6.0, sample_times=times)
        for a, b in zip(plain, with_effect):
            np.testing.assert_array_equal(a, b)


def test_switched_off_effects_declared_in_a_case_change_nothing():
    """Through CaseModel (EffectDecl -> pack per vehicle per candidate -> kernel): the
    case with every effect declared at its switched-off value gives bitwise the rest
    positions and samples of the plain case, for both vehicles and several candidates.
    (The case's own steering angle is 0 for both cars, hence steer_deg 0.)"""
    decls = []
    for name in EFFECTS:
        off = dict(OFF.get(name, [{}])[0])
        if name == "steering_change":
            off["steer_deg"] = 0.0
        e = effect(name)
        decls.append(EffectDecl(name, name, {p.name: float(off.get(p.name, p.default)) for p in e.params}))
    with_effects = CaseModel(dataclasses.replace(CASE, effects=tuple(decls)), "gim", BASE.param_names)
    X = np.array([BASE.x0, [CASE.truth[n] for n in BASE.param_names]])
    X[:, BASE.param_names.index("A.steer_deg")] = 0.0
    X[:, BASE.param_names.index("B.steer_deg")] = 0.0
    times = np.linspace(0.0, 3.0, 7)
    a, b = BASE.simulate(X, times), with_effects.simulate(X, times)
    np.testing.assert_array_equal(a.rest, b.rest)
    np.testing.assert_array_equal(a.t_rest, b.t_rest)
    np.testing.assert_array_equal(a.samples, b.samples)


def test_case_model_refuses_an_effect_whose_vehicle_data_is_missing():
    """load_transfer requires cg_height: a case declaring it for a car without one is an InputError naming it."""
    cars = (dataclasses.replace(CAR, cg_height=None), CASE.vehicles[1])
    decl = EffectDecl("load_transfer", "lt", {"height_factor": 1.0})
    case = dataclasses.replace(CASE, vehicles=cars, effects=(decl,))
    with pytest.raises(InputError, match="cg_height"):
        CaseModel(case, "gim")


def test_docs_show_each_effects_parameter_table():
    """docs/effects.md carries param_table(effect.params) of every registered effect, verbatim (no drift)."""
    text = (ROOT / "docs" / "effects.md").read_text()
    for name in EFFECTS:
        assert f"`{name}`" in text
        assert param_table(effect(name).params) in text, name


# --------------------------------------------------------------------------- physics, one effect at a time

def test_road_grade_releases_a_free_rolling_car_and_it_rolls_at_g_sin_theta():
    """A car at rest with free-rolling wheels on a 5 % grade, facing downhill: the
    hold rule must release it (no braked axle holds the pull), and it then
    accelerates at g sin(theta), theta = atan(0.05): v = g sin(theta) t,
    s = g sin(theta) t^2 / 2. Reference: Newton along the slope. Tolerance 1e-9
    relative: the tyres give no force (s = 0, no sideslip) and Heun's method is
    exact for a constant acceleration. The same car with its brakes locked stays
    where it is (held: friction 0.8 > tan(theta))."""
    e = effect("road_grade")
    yaw = 0.4
    p = pack(e, grade_percent=5.0, direction_deg=math.degrees(yaw) + 180.0)   # rises behind the car
    t_max = 2.0
    times = grid(t_max)
    final, t_rest, samples = run([0, 0, yaw, 0, 0, 0], [0.8, 0, 0, 0], [e], [p], t_max, times)
    a = G * math.sin(math.atan(0.05))
    assert np.isnan(t_rest)
    np.testing.assert_allclose(speed(samples), a * times, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.hypot(samples[:, 0], samples[:, 1]), 0.5 * a * times**2, rtol=1e-9, atol=1e-12)
    assert np.arctan2(final[1], final[0]) == pytest.approx(yaw, abs=1e-9)
    _, t_rest, _ = run([0, 0, yaw, 0, 0, 0], [0.8, 0, 1, 1], [e], [p], t_max)
    assert t_rest == 0.0


@pytest.mark.parametrize("grade", [-6.0, 6.0])
def test_road_grade_changes_a_locked_slides_stopping_distance(grade):
    """A locked-wheel slide from 15 m/s up (down) a 6 % grade stops at
    v0^2 / (2 g (mu_L cos(theta) + sin(theta))) (minus sin(theta) downhill),
    mu_L the tyre model's lock friction at the loads m g cos(theta); uphill is
    shorter than on the level, downhill longer. Tolerance 2 cm as for the level
    slide in test_simulation.py (the stop at V_STOP leaves < 0.2 mm; Heun is exact
    for the constant deceleration)."""
    e = effect("road_grade")
    theta = math.atan(grade / 100.0)
    v0, mu = 15.0, 0.8
    p = pack(e, grade_percent=grade, direction_deg=0.0)          # rises along +x, the direction of travel
    final, t_rest, _ = run([0, 0, 0, v0, 0, 0], [mu, 0, 1, 1], [e], [p], t_max=10.0)
    level, _, _ = run([0, 0, 0, v0, 0, 0], [mu, 0, 1, 1], t_max=10.0)
    mu_l = sum(lock_friction(mu, FZ[k] * math.cos(theta), k) * FZ[k] for k in (0, 1)) / FZ.sum()
    expected = v0**2 / (2 * G * (mu_l * math.cos(theta) + math.sin(theta)))
    assert np.isfinite(t_rest)
    assert final[0] == pytest.approx(expected, abs=0.02)
    assert (final[0] < level[0]) if grade > 0 else (final[0] > level[0])


def test_rolling_resistance_slows_a_coasting_car_at_c_g():
    """A car coasting on free-rolling wheels (s = 0) from 2 m/s with coefficient
    0.05: the resistance is c (F_zf + F_zr) = c m g, a deceleration c g.
    Reference: v = v0 - c g t while moving; it reaches V_STOP at (v0 - V_STOP) / (c g),
    after v0^2 / (2 c g) = 4.08 m, and stays at rest (the force vanishes at rest). Tolerances: speed 1e-4 m/s
    over the first 2 s (the smooth sign u / sqrt(u^2 + 0.01^2) takes off less
    than 5e-5 of the force above 1 m/s, 5e-5 m/s after 2 s; Heun is otherwise
    exact); distance 5 mm (the run stops at V_STOP = 0.05 m/s, which
    leaves V_STOP^2 / (2 c g) = 2.5 mm, and the smooth sign weakens the force below ~0.05 m/s)."""
    e = effect("rolling_resistance")
    c, v0 = 0.05, 2.0
    times = grid(2.0)
    final, t_rest, samples = run([0, 0, 0, v0, 0, 0], [0.8, 0, 0, 0], [e], [pack(e, coefficient=c)], 10.0, times)
    np.testing.assert_allclose(speed(samples), v0 - c * G * times, atol=1e-4, rtol=0)
    assert np.isfinite(t_rest) and t_rest == pytest.approx((v0 - V_STOP) / (c * G), abs=0.02)
    assert final[0] == pytest.approx(v0**2 / (2 * c * G), abs=0.005)
    assert final[1] == 0.0 and final[2] == 0.0


def test_rolling_resistance_is_weighted_by_one_minus_slip():
    """A locked axle does not roll: called directly, the hook's force is
    c F_z (1 - s) per axle, against the travel (front and rear checked with
    s_f = 1, s_r = 0.25; reference: the effect's definition in docs/case-format.md;
    1e-6 for the smooth sign at 10 m/s, which is 1 - 5e-7)."""
    e = effect("rolling_resistance")
    ctx = context(sf=1.0, sr=0.25)
    state = np.array([0.0, 0.0, 0.0, 10.0, 0.0, 0.0])
    e.hook(PHASE_FORCES, 0.0, state, ctx, pack(e, coefficient=0.02), 0)
    assert ctx[FXB] == pytest.approx(-0.02 * FZ[1] * 0.75, rel=1e-6)
    assert ctx[FYB] == 0.0 and ctx[MZB] == 0.0


def test_aero_drag_follows_the_v_squared_law_against_the_velocity():
    """With friction 0 (no tyre force at all) a car sliding at 30 m/s, 45 deg to its
    heading, feels only the drag 0.5 rho CdA v^2 against its velocity: the initial
    deceleration is 0.5 rho CdA v0^2 / m and the speed follows the closed form of
    dv/dt = -k v^2 / m, v = v0 / (1 + k v0 t / m), while the direction of the
    velocity does not change. Tolerances: 1e-3 relative on the first step's mean
    deceleration (it differs from the initial one by dt k v0 / m ~ 1e-4); 1e-7 on
    the speed over 5 s (Heun's global error ~ (k v0 dt / m)^2); 1e-12 rad on the direction."""
    e = effect("aero_drag")
    cd_area, rho, v0, course = 0.7, 1.2, 30.0, 0.9
    k = 0.5 * rho * cd_area
    times = grid(5.0)
    _, _, samples = run([0, 0, course - math.pi / 4, v0 * math.cos(course), v0 * math.sin(course), 0],
                        [0.0, 0, 0, 0], [e], [pack(e, cd_area=cd_area, air_density=rho)], 5.0, times)
    a0 = k * v0**2 / MASS
    assert (v0 - speed(samples[1])) / DT_CASE == pytest.approx(a0, rel=1e-3)
    np.testing.assert_allclose(speed(samples), v0 / (1 + k * v0 * times / MASS), rtol=1e-7)
    np.testing.assert_allclose(np.arctan2(samples[:, 4], samples[:, 3]), course, atol=1e-12)


def context(fzf=FZ[0], fzr=FZ[1], mu=0.8, steer=0.0, sf=0.0, sr=0.0, ax=0.0, yaw=0.0):
    """A hook's ctx for car A, as the kernel fills it (``yaw``: the state's, ``state[2]``)."""
    ctx = np.zeros(N_CTX)
    ctx[[FZF, FZR, MUF, MUR, STEER, SF, SR]] = fzf, fzr, mu, mu, steer, sf, sr
    ctx[[COS_YAW, SIN_YAW, COS_STEER, SIN_STEER]] = math.cos(yaw), math.sin(yaw), math.cos(steer), math.sin(steer)
    ctx[[M, IZ, LF, LR, G_SLOT, DT]] = *VEH, G, DT_CASE
    ctx[AX] = ax
    return ctx


def test_load_transfer_moves_m_a_h_over_l_to_the_front_under_braking():
    """Called directly: braking at a_x = -6 m/s^2 moves m |a_x| h / L from the rear
    axle to the front (h = cg_height x height_factor = 0.55 x 1.2), accelerating
    moves it back, the sum is kept, and an axle's load is clamped at zero (a_x
    beyond what lifts an axle). Reference: moment balance about the CG; exact but
    for rounding (1e-9 relative)."""
    e = effect("load_transfer")
    p = pack(e, height_factor=1.2)
    h = CAR.cg_height * 1.2
    for ax in (-6.0, 3.0):
        ctx = context(ax=ax)
        e.hook(PHASE_LOADS, 0.0, np.zeros(6), ctx, p, 0)
        shift = MASS * -ax * h / L
        assert ctx[FZF] == pytest.approx(FZ[0] + shift, rel=1e-9)
        assert ctx[FZR] == pytest.approx(FZ[1] - shift, rel=1e-9)
    for ax, front, rear in ((-100.0, FZ.sum(), 0.0), (100.0, 0.0, FZ.sum())):
        ctx = context(ax=ax)
        e.hook(PHASE_LOADS, 0.0, np.zeros(6), ctx, p, 0)
        assert (ctx[FZF], ctx[FZR]) == pytest.approx((front, rear), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_load_transfer_makes_front_braking_stronger_and_rear_braking_weaker(axle):
    """One axle locked, the other rolling free: the deceleration a solves
    m a = mu_L (F_z,static +- m a h / L) (+ for the front axle, which gains load
    under braking; - for the rear), i.e. a = mu_L F_z / (m (1 -+ mu_L h / L)).
    Measured over 0.5-1.5 s of a slide from 20 m/s. The kernel's one-evaluation lag
    in a_x is a fixed-point iteration with factor mu_L h / L ~ 0.15 that has
    converged long before; Heun is exact for the constant deceleration: 1e-6 relative."""
    e = effect("load_transfer")
    h = CAR.cg_height
    k = 0 if axle == "front" else 1
    sign = 1.0 if axle == "front" else -1.0
    inp = [0.8, 0, 1, 0] if axle == "front" else [0.8, 0, 0, 1]
    times = np.array([0.5, 1.5])
    _, _, samples = run([0, 0, 0, 20.0, 0, 0], inp, [e], [pack(e)], 2.0, times)
    _, _, plain = run([0, 0, 0, 20.0, 0, 0], inp, t_max=2.0, sample_times=times)
    a = 0.0
    for _ in range(100):                  # fixed point, with the tyre's own lock friction at the shifted load
        fz = FZ[k] + sign * MASS * a * h / L
        a = lock_friction(0.8, fz, k) * fz / MASS
    measured = (samples[0, 3] - samples[1, 3]) / (times[1] - times[0])
    assert measured == pytest.approx(a, rel=1e-6)
    without = (plain[0, 3] - plain[1, 3]) / (times[1] - times[0])
    assert (measured > without) if axle == "front" else (measured < without)


def test_friction_zone_sets_the_deceleration_where_the_axles_are():
    """A locked slide at 20 m/s along +x into a zone x > 10 m of friction 0.3 (own
    0.8): the deceleration is mu_L(0.8) g before the front axle reaches the line
    (CG x < 10 - l_f), (mu_L(0.3) F_zf + mu_L(0.8) F_zr) / m while the car straddles
    it, and mu_L(0.3) g once both axles are in (CG x > 10 + l_r). The rest position
    is the closed form v0^2 = 2 sum a_i dx_i over the three stretches. Tolerances:
    1e-5 relative on the decelerations above 3 m/s (constant there, Heun exact;
    the smooth sign of the braking force differs from 1 by < 6e-6); 1 cm on the
    rest position (the zone is averaged over each evaluation's half-steps, so a
    crossing is first-order exact; measured error < 1 mm at dt = 0.01 s)."""
    e = effect("friction_zone")
    v0, mu, mu_zone, x0 = 20.0, 0.8, 0.3, 10.0
    times = grid(8.0)
    final, t_rest, s = run([0, 0, 0, v0, 0, 0], [mu, 0, 1, 1], [e],
                           [pack(e, x=x0, y=-3.0, normal_deg=0.0, friction=mu_zone)], 8.0, times)
    lf, lr = CAR.cg_to_front_axle, CAR.cg_to_rear_axle
    out_f, out_r = lock_friction(mu, FZ[0], 0), lock_friction(mu, FZ[1], 1)
    in_f, in_r = lock_friction(mu_zone, FZ[0], 0), lock_friction(mu_zone, FZ[1], 1)
    a_out, a_mid, a_in = ((out_f * FZ[0] + out_r * FZ[1]) / MASS, (in_f * FZ[0] + out_r * FZ[1]) / MASS,
                          (in_f * FZ[0] + in_r * FZ[1]) / MASS)
    x, vx = s[:, 0], s[:, 3]
    decel = -np.diff(vx) / DT_CASE
    for lo, hi, a in ((0.0, x0 - lf - 0.5, a_out), (x0 - lf + 0.5, x0 + lr - 0.5, a_mid), (x0 + lr + 0.5, 1e9, a_in)):
        seg = (x[:-1] > lo) & (x[1:] < hi) & (vx[1:] > 3.0)
        assert seg.sum() > 5
        np.testing.assert_allclose(decel[seg], a, rtol=1e-5)
    d1, d2 = x0 - lf, lf + lr
    v2 = v0**2 - 2 * a_out * d1 - 2 * a_mid * d2
    expected = x0 + lr + v2 / (2 * a_in)
    assert np.isfinite(t_rest) and final[0] == pytest.approx(expected, abs=0.01)


def test_friction_zone_rest_position_moves_continuously_with_the_line():
    """Moving the line by 1 cm steps moves the rest position smoothly (each
    step by nearly the same amount), not in jumps of a step's travel: the
    averaging over half-steps (friction_zone.py). Reference: the slide's own
    sensitivity; allowed spread of the increments 1 mm (an unaveraged switch
    gives 0 cm, 0 cm, ... then 11 cm)."""
    e = effect("friction_zone")
    rest = [run([0, 0, 0, 20.0, 0, 0], [0.8, 0, 1, 1], [e], [pack(e, x=x0, friction=0.3)], 8.0)[0][0]
            for x0 in np.linspace(10.0, 10.06, 7)]
    steps = np.diff(rest)
    assert np.ptp(steps) < 1e-3
    assert (steps < 0).all()                         # a later zone of less friction: the car stops sooner


def test_steering_change_turns_the_car_after_time_s_and_not_before():
    """A car rolling free at 15 m/s, case steering 0, steering_change to +4 deg at
    t = 0.5 s: the run is bitwise the plain one up to t = 0.5 s (the hook is
    causal: it ramps over the step after time_s), then turns left (yaw rate and
    y rise). Reference for what follows: the same car steered at 4 deg from the
    start, delayed by time_s + dt / 2 (the ramp's mean delay, steering_change.py)
    and moved on by the distance covered meanwhile; it agrees within 1e-3 (m, rad,
    m/s, rad/s; measured 3e-4, the ramp's O(dt^2) difference from a clean step;
    without the dt / 2 the difference is 100 times larger). -4 deg mirrors the path (1e-9)."""
    e = effect("steering_change")
    times = grid(3.0)
    start = [0, 0, 0, 15.0, 0, 0]
    t_change = 0.5
    _, _, plain = run(start, [0.8, 0, 0, 0], t_max=3.0, sample_times=times)
    _, _, left = run(start, [0.8, 0, 0, 0], [e], [pack(e, time_s=t_change, steer_deg=4.0)], 3.0, times)
    _, _, right = run(start, [0.8, 0, 0, 0], [e], [pack(e, time_s=t_change, steer_deg=-4.0)], 3.0, times)
    before, after = times <= t_change, times > t_change
    np.testing.assert_array_equal(left[before], plain[before])
    assert (left[after, 5] > 0).all() and (np.diff(left[after, 1]) > 0).all()
    delay = t_change + DT_CASE / 2
    _, _, steered = run(start, [0.8, 4.0 * DEG, 0, 0], t_max=3.0,
                        sample_times=np.clip(times[after] - delay, 0.0, None))
    np.testing.assert_allclose(left[after], steered + [15.0 * delay, 0, 0, 0, 0, 0], atol=1e-3, rtol=0)
    np.testing.assert_allclose(right, left * [1, -1, -1, 1, -1, -1], atol=1e-9)


def test_locked_wheel_brakes_one_side_and_yaws_towards_it():
    """Called directly on a car at 15 m/s: a locked front-left wheel adds
    F = friction_ratio mu F_zf / 2 (1 - s_f) against the travel at +track/2, a yaw
    moment +F track / 2 (rear-right: F_zr, -track/2, moment -F track/2). In a
    run, a locked left wheel yaws the car left, a right one right, mirror images
    of each other (1e-9); the locked wheel also slows the car. Reference: the
    effect's definition; 1e-6 for the smooth sign at 15 m/s."""
    e = effect("locked_wheel")
    state = np.array([0.0, 0.0, 0.0, 15.0, 0.0, 0.0])
    tw = CAR.track_width
    for wheel, fz, side in ((1, FZ[0], 1.0), (4, FZ[1], -1.0)):
        ctx = context(mu=0.8, sf=0.2, sr=0.2)
        e.hook(PHASE_FORCES, 0.0, state, ctx, pack(e, wheel=wheel, friction_ratio=0.9), 0)
        f = 0.9 * 0.8 * fz / 2 * 0.8
        assert ctx[FXB] == pytest.approx(-f, rel=1e-6)
        assert abs(ctx[FYB]) < 1e-9
        assert ctx[MZB] == pytest.approx(side * f * tw / 2, rel=1e-6)
    times = grid(2.0)
    start = [0, 0, 0, 15.0, 0, 0]
    _, _, plain = run(start, [0.8, 0, 0, 0], t_max=2.0, sample_times=times)
    _, _, left = run(start, [0.8, 0, 0, 0], [e], [pack(e, wheel=1)], 2.0, times)
    _, _, right = run(start, [0.8, 0, 0, 0], [e], [pack(e, wheel=2)], 2.0, times)
    assert left[-1, 2] > math.radians(5) and (left[1:, 5] > 0).all()
    np.testing.assert_allclose(right, left * [1, -1, -1, 1, -1, -1], atol=1e-9)
    assert speed(left[-1]) < speed(plain[-1]) - 1.0


@pytest.mark.parametrize("time_s, duration_s", [(0.3, 0.05), (0.3037, 0.05), (0.3037, 0.004)])
def test_curb_strike_changes_the_velocity_by_delta_v_in_its_direction(time_s, duration_s):
    """Momentum: with friction 0 (no tyre force) the pulse is the only force, so
    the CG velocity after it is v0 + delta_v (cos, sin)(direction) exactly, for a
    pulse starting on or off the time grid and for one shorter than a step
    (each evaluation takes the pulse's mean over the step ending there, and
    Heun's weights tile time); before time_s nothing changes (causal), and no yaw
    rate appears (the force acts at the CG). Tolerance 1e-12 m/s: rounding."""
    e = effect("curb_strike")
    dv, direction = 18.0 * KMH, 120.0
    v0 = np.array([10.0, 0.0])
    times = grid(1.0)
    _, _, s = run([0, 0, 0.3, *v0, 0], [0.0, 0, 0, 0], [e],
                  [pack(e, time_s=time_s, delta_v_kmh=18.0, direction_deg=direction, duration_s=duration_s)],
                  1.0, times)
    before = times <= time_s
    np.testing.assert_array_equal(s[before, 3:5], np.broadcast_to(v0, (before.sum(), 2)))
    after = times >= time_s + duration_s + DT_CASE
    expected = v0 + dv * np.array([math.cos(math.radians(direction)), math.sin(math.radians(direction))])
    np.testing.assert_allclose(s[after, 3:5], np.broadcast_to(expected, (after.sum(), 2)), atol=1e-12, rtol=0)
    assert (s[:, 5] == 0.0).all()


def test_hold_rule_sees_no_load_transfer_at_rest():
    """A car braking on its front axle only up an 18 % grade (friction 0.3) comes to
    rest; whether it is held depends on the front load. At rest the total force,
    and so a_x, is zero: the hold rule should see no transfer, as the reference
    path does (it rolls back). A kernel that kept the last evaluation's a_x
    (about -3.4 m/s^2 with height_factor 3) would add ~2.7 kN to the front axle
    and hold the car (the first version did)."""
    lt, rg = effect("load_transfer"), effect("road_grade")
    ps = [pack(lt, height_factor=3.0), pack(rg, grade_percent=18.0, direction_deg=0.0)]
    inp = [0.3, 0, 1.0, 0.0]
    _, t_rest, _ = run([0, 0, 0, 3.0, 0, 0], inp, [lt, rg], ps, 4.0)
    _, _, t_ref = simulate_reference(TIRE, [0, 0, 0, 3.0, 0, 0], VEH, inp, FZ, TP, DT_CASE, 4.0, G, [lt, rg],
                                     np.concatenate(ps))
    assert (t_ref is None) == bool(np.isnan(t_rest))


def test_effect_declared_for_one_vehicle_acts_on_that_vehicle_only(tmp_path):
    """[[effects]] with vehicle = "B": a steering change then moves only B's rest position
    (A's is bitwise the base model's); the loader refuses a vehicle id no vehicle has."""
    from workbench.errors import InputError

    text = (ROOT / "experiments" / "cases" / "front-to-rear.toml").read_text().replace("[parameters]", '[[effects]]\nname = "steering_change"\nvehicle = "B"\n'
                                         'time_s = 0.3\nsteer_deg = 20.0\n\n[parameters]', 1)
    p = tmp_path / "one.toml"
    p.write_text(text)
    case = load_case(p)
    x = np.array([[case.truth[n] for n in case.parameters]])
    with_effect = CaseModel(case, "gim").simulate(x).rest
    base = CaseModel(dataclasses.replace(case, effects=()), "gim").simulate(x).rest
    assert (with_effect[0, 0] == base[0, 0]).all()
    assert np.hypot(*(with_effect[0, 1, :2] - base[0, 1, :2])) > 0.5
    p.write_text(text.replace('vehicle = "B"', 'vehicle = "C"'))
    with pytest.raises(InputError, match=r"effects\[0\]\.vehicle: no vehicle has id 'C'"):
        load_case(p)
    # probe (session 29): a grade given `vehicle = "A"` tilted A's road and not B's, exit 0; a
    # property of the road (Effect.road) takes no vehicle; a car's own drag may be one car's
    grade = text.replace('name = "steering_change"\nvehicle = "B"\ntime_s = 0.3\nsteer_deg = 20.0',
                         'name = "road_grade"\nvehicle = "A"\ngrade_percent = 4.0')
    assert grade != text
    p.write_text(grade)
    with pytest.raises(InputError, match=r"effects\[0\]\.vehicle: 'road_grade' is a property of the road"):
        load_case(p)
    p.write_text(grade.replace('"road_grade"', '"aero_drag"').replace("grade_percent = 4.0", "cd_area = 0.7"))
    assert load_case(p).effects[0].vehicle == "A"
    assert [n for n in EFFECTS if effect(n).road] == (["road_grade"] if "road_grade" in EFFECTS else [])


@pytest.mark.parametrize("name", EFFECTS)
def test_every_effect_declared_for_one_vehicle_leaves_the_other_bitwise_alone(name):
    """Each registered effect declared on B only, at values where it acts: A's rest position is
    bitwise the base model's, B's is not. A's post-impact run sees no hook (CaseModel packs an
    effect's parameters only for the vehicles it acts on, and the kernel runs a hook only where it
    is switched on), and the impact comes before the effects; so any difference in A's rest
    means an effect leaked onto the wrong car. B's rest moves: the values act (ACTIVE)."""
    e = effect(name)
    decl = EffectDecl(name, name, {p.name: float(ACTIVE[name].get(p.name, p.default)) for p in e.params},
                      vehicle="B")
    case = dataclasses.replace(CASE, effects=(decl,))
    x = np.array([[CASE.truth[n] for n in CASE.parameters]])
    with_effect = CaseModel(case, "gim").simulate(x).rest
    base = BASE.simulate(x).rest
    assert (with_effect[0, 0] == base[0, 0]).all()
    assert np.abs(with_effect[0, 1] - base[0, 1]).max() > 1e-6


@njit(HOOK_SIG, cache=True)
def _slots_checker(phase, t, state, ctx, p, off):
    """A test hook: pushes the car hard (and in the hold test, off its rest) wherever the kernel's
    cosines and sines in ctx are not exactly those of the yaw and of the steering angle in force."""
    wrong = ctx[COS_YAW] != math.cos(state[2]) or ctx[SIN_YAW] != math.sin(state[2])
    if phase == PHASE_FORCES:
        wrong = wrong or ctx[COS_STEER] != math.cos(ctx[STEER]) or ctx[SIN_STEER] != math.sin(ctx[STEER])
        if wrong:
            ctx[FXB] += 1.0e6
            ctx[FYB] += 1.0e6


def test_the_kernel_gives_hooks_the_cosines_and_sines_of_the_yaw_and_the_steering_it_uses():
    """Hooks read cos and sin of the yaw (COS_YAW, SIN_YAW) and of the steering angle the tyre
    forces used (COS_STEER, SIN_STEER) from ctx instead of computing them (workbench.effects).
    Reference: math.cos and math.sin of state[2] and of ctx[STEER], which must be the same
    numbers exactly (the kernel computes them from the same doubles). A spinning car whose
    steering changes mid-run (a hook that steers, so the kernel's cached angle is used) and that
    comes to rest (with a hook on, the hold test calls the hooks too): with a hook on that pushes
    the car by 1 MN wherever a slot is off, the run is bit for bit the run without it."""
    sc = effect("steering_change")
    checker = Effect(name="slots_checker", description="test", params=(), hook=_slots_checker,
                     pack=lambda values, vehicle, gravity: np.zeros((1, 0)), n_packed=0)
    ps = [pack(sc, time_s=0.4, steer_deg=12.0)]
    start, inp, times = [0, 0, 0.7, 9.0, 4.0, 2.0], [0.8, math.radians(-6.0), 0.1, 0.2], grid(4.0)
    with_checker = run(start, inp, [sc, checker], ps, 4.0, times)
    without = run(start, inp, [sc], ps, 4.0, times)
    assert not np.isnan(without[1])                  # it comes to rest: the hold test ran
    assert abs(without[0][2] - start[2]) > 1.0       # it turned: the yaw's slots changed
    for a, b in zip(with_checker, without):
        np.testing.assert_array_equal(a, b)


def test_an_effect_on_one_car_needs_that_car_s_data_alone(tmp_path):
    """Session 33's probe: a locked wheel declared on B alone was refused because A gives no
    track_width, though the effect's pack never runs for A (docs/case-format.md lets a car's own
    property be given for that car only). Reference: the same case with A's track width given
    simulates to the same numbers exactly (A's value is never read), and an effect on both cars
    still needs it of both (exit 2, naming the key)."""
    import json

    from workbench.cli import main

    base = (ROOT / "experiments" / "cases" / "front-to-rear.toml").read_text()
    effect = '\n[[effects]]\nname = "locked_wheel"\nvehicle = "B"\nwheel = 2\nfriction_ratio = 0.5\n'
    given, lacking = tmp_path / "given.toml", tmp_path / "lacking.toml"
    given.write_text(base + effect)
    lacking.write_text(base.replace("track_width = 1.50\n", "", 1) + effect)
    outs = []
    for case in (given, lacking):
        assert main(["simulate", str(case), "--out", str(tmp_path / case.stem)]) == 0
        summary = json.loads((tmp_path / case.stem / "summary.json").read_text())
        outs.append({k: summary[k] for k in ("rest", "post_impact_velocity", "delta_v_kmh")})
    assert outs[0] == outs[1]
    both = tmp_path / "both.toml"
    both.write_text(lacking.read_text().replace('vehicle = "B"\n', "", 1))
    assert main(["simulate", str(both), "--out", str(tmp_path / "both")]) == 2


def test_the_hold_rule_takes_the_force_whole_not_by_direction():
    """Session 33's probe. (1) Both axles braked (slip 1), friction 0.25, on a 30 % grade: the pull
    m g sin(theta) = 0.287 m g (tan theta = 0.3) is above the grip mu m g cos(theta) = 0.239 m g, so the
    car slides whatever its heading; at 45 deg to the slope each component (0.203 m g) was below the
    grip and the car was held. A braked axle holds up to its grip in any direction (a disc), so the
    reference is that closed form: it leaves its place at 0, 45 and 90 deg alike, in the kernel and in
    the readable reference path. (2) Free-rolling (slip 0) across a 5 % slope: the pull is all lateral,
    0.05 m g against a grip of 0.75 m g, so it is held at once, where cos(90 deg)'s 4e-14 N of rounding
    along the heading (which a free-rolling axle cannot hold) let it creep for ever."""
    rg = effect("road_grade")
    for direction in (0.0, 45.0, 90.0):
        ps = [pack(rg, grade_percent=30.0, direction_deg=direction)]
        final, t_rest, _ = run([0, 0, 0, 0, 0, 0], [0.25, 0.0, 1.0, 1.0], [rg], ps, 3.0)
        assert math.hypot(final[0], final[1]) > 1.0, (direction, final)
        _, ref_states, _ = simulate_reference(TIRE, [0, 0, 0, 0, 0, 0], VEH, [0.25, 0.0, 1.0, 1.0], FZ, TP,
                                              DT_CASE, 3.0, G, [rg], np.concatenate(ps))
        assert math.hypot(*ref_states[-1, :2]) > 1.0, (direction, ref_states[-1])
    ps = [pack(rg, grade_percent=5.0, direction_deg=90.0)]
    final, t_rest, _ = run([0, 0, 0, 0, 0, 0], [0.75, 0.0, 0.0, 0.0], [rg], ps, 3.0)
    assert t_rest == 0.0 and (final[:3] == 0.0).all(), (t_rest, final)


def test_a_steering_change_at_its_null_time_is_none_in_a_long_run():
    """Session 33's probe: the null value of steering_change (20 s, the bound of time_s) is "no change",
    but a case may run to t_max 100 s, and a car still moving then turned (17 m off at 30 s). Reference:
    the same run without the effect, bit for bit: a free-rolling car (slip 0, no losses) coasting at
    2 m/s to t_max = 30 s, the change (20 deg) at 20 s."""
    sc = effect("steering_change")
    state0, inp = [0, 0, 0, 2.0, 0, 0], [0.75, 0.0, 0.0, 0.0]
    base, t_base, _ = run(state0, inp, (), (), 30.0)
    final, t_rest, _ = run(state0, inp, [sc], [pack(sc, time_s=20.0, steer_deg=20.0)], 30.0)
    assert np.isnan(t_base) and np.isnan(t_rest) and base[0] > 50.0   # still coasting at t_max
    np.testing.assert_array_equal(final, base)
    moved, _, _ = run(state0, inp, [sc], [pack(sc, time_s=19.0, steer_deg=20.0)], 30.0)
    assert abs(moved[1] - base[1]) > 1.0    # a change before the bound still acts
