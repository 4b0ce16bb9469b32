"""Properties every registered tyre model must have (the contract in tire_models/__init__.py).

Every test is parametrised over ``workbench.registry.names("tire_models")``: a
newly installed plugin is checked at once, with no edit here. The references
are physical laws of a tyre that slides on the road (Coulomb friction bounds
the force, the force opposes the sliding, a free-rolling wheel with no slip
carries no force, mirror symmetry of the slip angle), not values of any one
model; model-specific values live in tests/test_tire_<model>.py.

Inputs are made consistent with the kernel's kinematics: the wheel centre
moves at ``SPEED`` m/s in the direction of the slip angle, (u, v) = SPEED
(cos alpha, sin alpha) with tan alpha = tan_a, and the contact patch slides at
v_slip = sqrt((s u)^2 + v^2) <= SPEED, so a model whose friction depends on
sliding speed sees what the simulator would give it. (Taking v = tan_a sqrt(u^2
+ V_REG^2) at a fixed u instead would make tan_a = 1e6 a slide at 1e7 m/s: no
simulated car does that; |tan_a| is huge only when u is near zero.) Parameters are each
model's defaults resolved at a static axle load FZ_STATIC; the dynamic load
``fz`` is varied around it (load transfer) and, for the finiteness test, far
beyond.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from tire_models import TireModel
from workbench import registry
from workbench.params import ParamSpec

MODEL_NAMES = registry.names("tire_models")

#: static axle load the parameters are resolved at (N): a passenger car axle,
#: docs/physics.md 3-4 kN per wheel
FZ_STATIC = 8000.0
#: speed of the wheel centre (m/s) used to build consistent v_slip values
SPEED = 10.0

#: slip ratios: free rolling to locked, with small slips for the linear range
SLIP_RATIOS = np.unique(np.concatenate([np.linspace(0.0, 1.0, 21), [1e-4, 0.01, 0.03, 0.05, 0.08, 0.12]]))
#: slip angles from 0 to 90 deg (tan(90 deg) = 1.6e16 in floating point), plus
#: huge tangents of a wheel sliding sideways at u ~ 0; mirrored to negative below
_TAN_POS = np.unique(np.concatenate([np.tan(np.radians(np.arange(1.0, 90.1, 2.5))), np.tan(np.radians([0.5, 90.0])),
                                     [1e-3, 1e4, 1e6]]))
TAN_ALPHA = np.concatenate([-_TAN_POS[::-1], [0.0], _TAN_POS])
#: dynamic axle loads (N) around FZ_STATIC: load transfer of a braking, sliding car
LOADS = (0.0, 0.5 * FZ_STATIC, FZ_STATIC, 1.5 * FZ_STATIC)
#: road friction: ice to a dry, grippy road
FRICTIONS = (0.0, 0.1, 0.5, 0.8, 1.2)


def _model(name: str) -> TireModel:
    return registry.load("tire_models", name)


def _v_slip(s, tan_a, speed=SPEED):
    """Slip speed of the patch of a wheel moving at ``speed`` along the slip angle atan(tan_a)."""
    alpha = np.arctan(tan_a)
    return speed * np.sqrt((s * np.cos(alpha)) ** 2 + np.sin(alpha) ** 2)


def _forces(model: TireModel, s, tan_a, fz, mu, v_slip, p):
    """Compiled force over broadcast arrays (a plain loop: the dispatcher is scalar)."""
    s, tan_a, fz, mu, v_slip = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (s, tan_a, fz, mu, v_slip)))
    fx = np.empty(s.shape)
    fy = np.empty(s.shape)
    f = model.force
    for i in np.ndindex(s.shape):
        fx[i], fy[i] = f(float(s[i]), float(tan_a[i]), float(fz[i]), float(mu[i]), float(v_slip[i]), p)
    return fx, fy


@lru_cache(maxsize=None)
def _grid(name: str):
    """Forces on the full grid, axes (fz, mu, s, tan_a); computed once per model."""
    model = _model(name)
    p = model.defaults(FZ_STATIC)
    fz = np.asarray(LOADS)[:, None, None, None]
    mu = np.asarray(FRICTIONS)[None, :, None, None]
    s = SLIP_RATIOS[None, None, :, None]
    t = TAN_ALPHA[None, None, None, :]
    fx, fy = _forces(model, s, t, fz, mu, _v_slip(s, t), p)
    return fz, mu, s, t, fx, fy


@pytest.fixture(params=MODEL_NAMES)
def name(request):
    return request.param


# --------------------------------------------------------------------------- registration and parameters


def test_registered_object(name):
    """The entry point loads a TireModel named like the entry point, with a description.

    Reference: registry.py (entry-point name == plugin name) and the contract's
    dataclass. Exact: names and types admit no tolerance.
    """
    model = _model(name)
    assert isinstance(model, TireModel)
    assert model.name == name
    assert str(model.description).strip()


def test_param_specs_well_formed(name):
    """Each parameter is declared once, with a unit, a meaning, finite bounds lo < hi and a
    default inside them (a per_load default times a typical static axle load).

    Reference: workbench/params.py; typical axle loads 6-8 kN (docs/physics.md:
    3-4 kN per wheel). Exact comparisons: bounds are declarations, not results.
    """
    specs = _model(name).params
    assert isinstance(specs, tuple)
    names = [p.name for p in specs]
    assert len(names) == len(set(names)), f"duplicate parameter names in {names}"
    for spec in specs:
        assert isinstance(spec, ParamSpec)
        assert spec.name.isidentifier(), spec.name
        assert spec.unit.strip() and spec.meaning.strip(), spec.name
        lo, hi = spec.bounds
        assert math.isfinite(lo) and math.isfinite(hi) and lo < hi, (spec.name, spec.bounds)
        assert math.isfinite(spec.default), spec.name
        for static_load in ((6000.0, 8000.0) if spec.per_load else (1.0,)):
            value = spec.default * static_load
            assert spec.check(value) is None, f"{spec.name}: default {value} at F_z = {static_load} N: {spec.check(value)}"
    for static_load in (6000.0, 8000.0):
        p = _model(name).defaults(static_load)
        assert p.shape == (len(specs),) and np.all(np.isfinite(p))


def test_force_is_compiled_and_matches_python(name):
    """The force function is numba-compiled (has ``py_func``) and the plain-Python function
    gives the same forces as the compiled one.

    Reference: the model's own ``py_func`` (reference.simulate_reference uses
    it). Tolerance 1e-12 of the force scale mu F_z: both run the same IEEE
    operations; only libm and LLVM intrinsics (sqrt, pow) may differ in the last
    bits, ~1e-16 relative. Relative to each component would be ill-posed where
    a component is zero.
    """
    model = _model(name)
    assert hasattr(model.force, "py_func"), "force must be a numba dispatcher (@numba.njit)"
    p = model.defaults(FZ_STATIC)
    for fz in (0.0, 4000.0, FZ_STATIC, 12000.0):
        for mu in (0.0, 0.3, 0.8, 1.2):
            for s in (0.0, 1e-4, 0.05, 0.1, 0.3, 0.7, 1.0):
                for tan_a in (-1e6, -2.0, -0.1, -1e-3, 0.0, 0.02, 0.2, 1.0, 5.0, 1e4):
                    v_slip = float(_v_slip(s, tan_a))
                    compiled = model.force(s, tan_a, fz, mu, v_slip, p)
                    python = model.force.py_func(s, tan_a, fz, mu, v_slip, p)
                    np.testing.assert_allclose(python, compiled, rtol=1e-12, atol=1e-12 * mu * fz + 1e-300,
                                               err_msg=f"s={s} tan_a={tan_a} fz={fz} mu={mu}")


# --------------------------------------------------------------------------- physical properties


def test_zero_force_at_zero_slip(name):
    """A free-rolling wheel going straight (s = 0, tan_a = 0, v_slip = 0) carries no force.

    Reference: no slip, no deflection of the tread, no friction. Tolerance
    1e-12 mu F_z: a brush model gives exactly zero; the margin is for rounding.
    """
    model = _model(name)
    p = model.defaults(FZ_STATIC)
    for fz in LOADS + (12000.0,):
        for mu in FRICTIONS:
            fx, fy = model.force(0.0, 0.0, fz, mu, 0.0, p)
            assert abs(fx) <= 1e-12 * mu * fz and abs(fy) <= 1e-12 * mu * fz, (fz, mu, fx, fy)


def test_finite_everywhere(name):
    """Forces are finite for every input the simulator can produce, and for the degenerate
    ones: zero load, zero friction, zero slip speed, s = 0 and 1, tan_a = +-1e6 and
    tan(90 deg), including inconsistent combinations (v_slip = 0 with s = 1).

    Reference: the contract ("never NaN"). Exact: finiteness has no tolerance.
    """
    model = _model(name)
    _, _, _, _, fx, fy = _grid(name)
    assert np.all(np.isfinite(fx)) and np.all(np.isfinite(fy))
    for static_load in (2000.0, FZ_STATIC, 40000.0):
        p = model.defaults(static_load)
        for fz in (0.0, 1e-9, 1.0, 4000.0, 1e5):
            for mu in (0.0, 1e-9, 0.8, 2.0):
                for v_slip in (0.0, 1e-9, 1.0, 60.0):
                    for s in (0.0, 1e-12, 0.5, 1.0):
                        for tan_a in (0.0, 1e-12, -1e-12, 1.0, -1.0, 1e6, -1e6, 1.6e16):
                            f = model.force(s, tan_a, fz, mu, v_slip, p)
                            assert all(math.isfinite(c) for c in f), (static_load, fz, mu, v_slip, s, tan_a, f)


def test_zero_load_or_friction_gives_zero_force(name):
    """No normal load or no friction: no tangential force (Coulomb).

    Reference: |F| <= mu F_z with either factor zero. Exact zero expected;
    the limit test below covers it to 1e-9 as well, this one names the cause.
    """
    _, mu, _, _, fx, fy = _grid(name)
    assert np.all(fx[0] == 0.0) and np.all(fy[0] == 0.0), "fz = 0 must give zero force"
    zero_mu = np.asarray(FRICTIONS) == 0.0
    assert np.all(fx[:, zero_mu] == 0.0) and np.all(fy[:, zero_mu] == 0.0), "mu = 0 must give zero force"


def test_symmetry_in_slip_angle(name):
    """fy is odd and fx even in tan_a: the tyre has no preferred side (planar, no camber,
    no conicity or ply-steer in the contract).

    Reference: mirror symmetry about the wheel plane. Tolerance 1e-12 mu F_z:
    a model that uses |tan_a| and a sign is exactly symmetric; the margin is
    for rounding in models that evaluate both sides through trigonometry.
    """
    fz, mu, _, _, fx, fy = _grid(name)
    scale = 1e-12 * mu * fz + 1e-300
    assert np.all(np.abs(fx - fx[..., ::-1]) <= scale), "fx must be even in tan_a"
    assert np.all(np.abs(fy + fy[..., ::-1]) <= scale), "fy must be odd in tan_a"


def test_friction_limit(name):
    """The resultant never exceeds the peak friction: sqrt(fx^2 + fy^2) <= mu F_z.

    Reference: Coulomb friction with the case's peak coefficient mu_m (a model
    with a lower sliding friction may approach but not pass mu_m F_z; physics-
    notes). Relative tolerance 1e-9 for rounding only: a force at the limit is
    a sum of a few terms of size mu F_z, ~1e-16 relative each.
    """
    fz, mu, s, t, fx, fy = _grid(name)
    resultant = np.hypot(fx, fy)
    excess = resultant - mu * fz * (1.0 + 1e-9)
    worst = np.unravel_index(np.argmax(excess), excess.shape)
    assert np.all(excess <= 0.0), (
        f"|F| = {resultant[worst]:.6g} N > mu F_z = {(mu * fz)[worst[:2]].item():.6g} N at "
        f"fz = {fz.flat[worst[0]]}, mu = {mu.flat[worst[1]]}, s = {s.flat[worst[2]]}, tan_a = {t.flat[worst[3]]}"
    )


def test_force_opposes_slip(name):
    """The braking force is never a driving force (fx <= 0) and the side force is never on
    the side the patch slides to: fy tan_a <= 0, and fy != 0 whenever the wheel slips
    sideways with load and friction.

    Reference: friction and the elastic tread force oppose the patch's sliding
    velocity (s u, v); the seed's literal signs are wrong (docs/physics.md).
    Tolerance 1e-12 mu F_z on the sign (rounding of a zero component).
    """
    fz, mu, s, t, fx, fy = _grid(name)
    scale = 1e-12 * mu * fz
    assert np.all(fx <= scale), "fx must be <= 0 (braking)"
    assert np.all(fy * np.sign(t) <= scale), "fy must not point the way tan_a does"
    loaded = (fz > 0) & (mu > 0) & (t != 0)
    loaded = np.broadcast_to(loaded, fy.shape)
    assert np.all(fy[loaded] * np.sign(np.broadcast_to(t, fy.shape)[loaded]) < 0.0), \
        "a loaded wheel slipping sideways must carry a side force against the slip"


def test_locked_wheel_force_against_sliding(name):
    """A locked wheel (s = 1) travelling forwards slides along (1, tan_a): its force is
    along -(1, tan_a), i.e. the angle between the force and -(1, tan_a) is < 1e-6 rad,
    with a magnitude above zero and at most mu F_z.

    Reference: the whole patch of a locked wheel slides over the road with the
    wheel centre's velocity (u, v) ~ (1, tan_a) u, and Coulomb friction opposes
    it. Tolerance 1e-6 rad: the direction is exact in a sliding brush model;
    the margin is for tan_a up to 1.6e16, where (1, tan_a) is normalised in
    floating point.
    """
    fz, mu, s, t, fx, fy = _grid(name)
    locked = np.flatnonzero(SLIP_RATIOS == 1.0)[0]
    fx, fy = fx[:, :, locked, :], fy[:, :, locked, :]
    t = t[:, :, 0, :]
    loaded = np.broadcast_to((fz[..., 0] > 0) & (mu[..., 0] > 0), fx.shape)
    # angle between F and d = -(1, tan_a): atan2(|F x d|, F . d), with d scaled to unit length
    norm = np.hypot(1.0, t)
    dx, dy = -1.0 / norm, -t / norm
    angle = np.arctan2(np.abs(fx * dy - fy * dx), fx * dx + fy * dy)
    magnitude = np.hypot(fx, fy)
    assert np.all(magnitude[loaded] > 0.0), "a loaded locked wheel must carry a force"
    bad = loaded & ~(angle < 1e-6)
    assert not np.any(bad), (
        f"locked-wheel force off the sliding direction by up to {np.max(np.where(bad, angle, 0)):.3g} rad "
        f"(e.g. tan_a = {np.broadcast_to(t, bad.shape)[bad][0]:.3g})"
    )


def test_initial_growth_is_linear(name):
    """At small slip the force grows linearly from zero (the linear range of a brush
    model): F(2 eps) / F(eps) is close to 2 and the force is not zero.

    Reference: every model here is a brush model (docs/physics.md), whose force
    is C x slip (1 - theta + ...), theta = C slip / (3 mu F_z) ~ 2e-3 at
    eps = 1e-4. Band [1.98, 2 + 1e-9]: a linear start with a softening of up to
    1 %; a model that starts like sqrt(slip) (ratio 1.41), with a step (ratio 1)
    or stiffening (ratio > 2) fails. The slope itself is compared with the
    declared stiffness in the next test.
    """
    model = _model(name)
    p = model.defaults(FZ_STATIC)
    eps = 1e-4
    for fz, mu in ((FZ_STATIC, 0.8), (0.5 * FZ_STATIC, 0.3), (1.5 * FZ_STATIC, 1.2)):
        fx1 = model.force(eps, 0.0, fz, mu, float(_v_slip(eps, 0.0)), p)[0]
        fx2 = model.force(2 * eps, 0.0, fz, mu, float(_v_slip(2 * eps, 0.0)), p)[0]
        fy1 = model.force(0.0, eps, fz, mu, float(_v_slip(0.0, eps)), p)[1]
        fy2 = model.force(0.0, 2 * eps, fz, mu, float(_v_slip(0.0, 2 * eps)), p)[1]
        for f1, f2, what in ((fx1, fx2, "fx(s)"), (fy1, fy2, "fy(tan_a)")):
            assert f1 < 0.0, f"{what} must start against the slip, got {f1} at slip {eps}"
            assert 1.98 <= f2 / f1 <= 2.0 + 1e-9, f"{what}: F(2 eps)/F(eps) = {f2 / f1:.6g} (fz={fz}, mu={mu})"


#: parameter names by which a model declares its zero-slip stiffnesses (N per unit slip):
#: dF_x/ds at free rolling and dF_y/d(tan_a) at zero slip
STIFFNESS_NAMES = {"longitudinal_stiffness": 0, "cornering_stiffness": 1}


@pytest.mark.parametrize("stiffness", sorted(STIFFNESS_NAMES))
def test_linear_range_matches_declared_stiffness(name, stiffness):
    """At small slip the force is the declared stiffness times the slip: -fx / s ->
    longitudinal_stiffness as s -> 0 (tan_a = 0), -fy / tan_a -> cornering_stiffness.

    Reference: the parameter's declared meaning (the slope at zero slip) and
    the brush model, whose force leaves its tangent by the relative amount
    theta = C slip / (3 mu F_z) ~ 1e-5 at slip 1e-6 (C = 20 F_z, mu = 0.3).
    Tolerance 1e-3 relative: two orders above that, while a wrong stiffness
    (per-load resolution, a factor 2 or 3, (1 - s) factors) is off by >= 1e-2.
    A model that does not declare a parameter of this name is skipped: the
    name is this suite's convention, not part of the contract.
    """
    model = _model(name)
    if stiffness not in model.param_names:
        pytest.skip(f"{name} declares no {stiffness!r}")
    p = model.defaults(FZ_STATIC)
    declared = p[model.param_names.index(stiffness)]
    eps = 1e-6
    for mu in (0.3, 1.2):
        if STIFFNESS_NAMES[stiffness] == 0:
            slope = -model.force(eps, 0.0, FZ_STATIC, mu, float(_v_slip(eps, 0.0)), p)[0] / eps
        else:
            slope = -model.force(0.0, eps, FZ_STATIC, mu, float(_v_slip(0.0, eps)), p)[1] / eps
        assert slope == pytest.approx(declared, rel=1e-3), (stiffness, mu)


# --------------------------------------------------------------------------- continuity

#: directions of slip rays, the angle of (s, tan_a) in degrees (0: pure braking,
#: 90: pure side slip), negative for a wheel slipping to its right
RAY_ANGLES_DEG = (0.0, 10.0, 30.0, 45.0, 60.0, 80.0, 90.0, -30.0)
#: (fz, mu) pairs for the continuity rays, around FZ_STATIC
RAY_CONDITIONS = ((FZ_STATIC, 0.8), (0.5 * FZ_STATIC, 0.3), (1.5 * FZ_STATIC, 1.2))
N_COARSE = 200
N_BISECT = 30


def _ray(angle_deg: float):
    """Slip (s, tan_a) = lam (cos phi, sin phi), lam in [0, lam_max], s <= 1 and |tan_a| <= 3."""
    phi = math.radians(angle_deg)
    c, sn = math.cos(phi), math.sin(phi)
    lam_max = min(1.0 / c if c > 1e-12 else math.inf, 3.0)
    return c, sn, lam_max


def _ray_force(model, c, sn, lam, fz, mu, p):
    s = np.minimum(lam * c, 1.0)
    t = lam * sn
    fx, fy = _forces(model, s, t, fz, mu, _v_slip(s, t), p)
    return np.stack([fx, fy], axis=-1)


@pytest.mark.parametrize("angle_deg", RAY_ANGLES_DEG)
def test_continuity_along_slip_rays(name, angle_deg):
    """The force is continuous along rays of combined slip, across the adhesion/sliding
    boundary (the critical slip) and everywhere else: no jump of more than 1e-6 mu F_z.

    Method: the ray is cut into N_COARSE intervals; each is bisected N_BISECT
    times, always keeping the half over which the force changes more. A jump J
    inside an interval survives every bisection (the half holding it changes
    by >= J minus the smooth part), while a continuous force changes by at most
    L w over the final width w = lam_max / 200 / 2^30 ~ 1e-11, with L <= the
    largest stiffness ~ 2e5 N per unit slip: ~2e-6 N, well under the tolerance
    1e-6 mu F_z (1.2e-3 N at 4 kN, mu 0.3). The critical slip lies in one of
    the intervals whatever the model, so the test finds it numerically and
    would catch a jump there of 1e-6 mu F_z or more.
    """
    model = _model(name)
    p = model.defaults(FZ_STATIC)
    c, sn, lam_max = _ray(angle_deg)
    for fz, mu in RAY_CONDITIONS:
        lo = np.linspace(0.0, lam_max, N_COARSE + 1)
        hi = lo[1:].copy()
        lo = lo[:-1]
        f_lo = _ray_force(model, c, sn, lo, fz, mu, p)
        f_hi = _ray_force(model, c, sn, hi, fz, mu, p)
        for _ in range(N_BISECT):
            mid = 0.5 * (lo + hi)
            f_mid = _ray_force(model, c, sn, mid, fz, mu, p)
            left = np.linalg.norm(f_mid - f_lo, axis=-1) >= np.linalg.norm(f_hi - f_mid, axis=-1)
            hi = np.where(left, mid, hi)
            f_hi = np.where(left[:, None], f_mid, f_hi)
            lo = np.where(left, lo, mid)
            f_lo = np.where(left[:, None], f_lo, f_mid)
        jump = np.linalg.norm(f_hi - f_lo, axis=-1)
        k = int(np.argmax(jump))
        assert jump[k] <= 1e-6 * mu * fz, (
            f"force jumps by {jump[k]:.6g} N at slip (s, tan_a) = ({lo[k] * c:.12g}, {lo[k] * sn:.12g}) "
            f"along the {angle_deg} deg ray (fz={fz}, mu={mu})"
        )


# --------------------------------------------------------------------------- curves


def test_every_model_can_be_drawn(tmp_path):
    """workbench.physics.tire_curves tabulates and plots every registered model: finite forces in
    the table, a PNG written whole under its name and no temporary file left.

    Reference: docs/interface.md (PNG outputs written whole or not at all). Exact checks.
    """
    from workbench.physics.tire_curves import plot_tire_curves, tire_curve_table

    table = tire_curve_table(MODEL_NAMES)
    assert set(table["model"]) == set(MODEL_NAMES)
    assert np.all(np.isfinite(table[["fx", "fy"]].to_numpy()))
    out, warnings = plot_tire_curves(MODEL_NAMES, tmp_path / "curves.png")
    assert warnings == []                         # the built-in models' curves: finite, within mu F_z, opposing
    assert out == tmp_path / "curves.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curves.png"]


@pytest.mark.parametrize("args,needle", [(["--fz", "1e12"], "--fz: must be in (0, 9.9e+06] N"),
                                         (["--fz", "-5"], "--fz: must be in"),
                                         (["--friction", "50"], "--friction: must be in (0, 3]"),
                                         # probe (session 29): the message named both options whichever was wrong
                                         (["--friction", "0"], "--friction: must be in (0, 3] (the physical "
                                                               "limit of a case's friction), not 0.0")])
def test_tire_curves_refuses_loads_and_frictions_no_tyre_has(args, needle, tmp_path, capsys):
    """`workbench tire-curves --fz 1e12` (10^12 N on an axle: more than any vehicle the limits allow
    weighs, 10^6 kg x 9.9 m/s^2) drew a plot, exit 0; now exit 2, nothing written, like a negative
    load or a friction of 50."""
    from workbench.cli import main

    out = tmp_path / "curves.png"
    code = main(["tire-curves", *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and err.count("error:") == 1, err
    assert not out.exists()


@pytest.mark.parametrize("name,needle", [(".", "is a folder; give a file name"),
                                         ("sub/", "is a folder; give a file name"),
                                         ("curves.txt", "the extension must be one of"),
                                         ("note.toml/curves.png", "is a file, not a folder")])
def test_tire_curves_out_that_cannot_be_a_figure_file_is_exit_2_before_drawing(name, needle, tmp_path, capsys,
                                                                              monkeypatch):
    """`--out .` drew the figure and then failed at the final rename (OSError, exit 1); `--out x.txt`
    drew it and then matplotlib refused the format (exit 1). Now exit 2 naming --out, before any
    drawing, and nothing is written; an extension in capitals is a format too (x.PDF is a PDF)."""
    from workbench.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "note.toml").write_text("x = 1\n")
    before = sorted(p.name for p in tmp_path.rglob("*"))
    code = main(["tire-curves", "--tire", "gim", "--out", name])
    err = capsys.readouterr().err
    assert code == 2 and "--out" in err and needle in err, err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before
    assert main(["tire-curves", "--tire", "gim", "--out", "curves.PDF"]) == 0
    assert (tmp_path / "curves.PDF").read_bytes()[:5] == b"%PDF-"


def test_curve_warnings_name_forces_no_tyre_can_give():
    """Session 34's probe: a plugin force that drives (F_x > 0) between the load-time check's 15 points,
    or is NaN at large slip angles, drew a curve that looked like zero force (the axis began at 0) or
    just ended, exit 0. curve_warnings names each model and curve, what is wrong and where. Reference:
    Gim's own table (no warning, test above), then its braking force made to drive at 0.4 < s < 0.6
    and its cornering force NaN past 63 deg: exactly those two warnings, counted by the rows changed."""
    from workbench.physics.tire_curves import curve_warnings, tire_curve_table

    table = tire_curve_table(["gim"])
    assert curve_warnings(table, 4000.0, 0.8) == []
    drive = (table["curve"] == "braking") & (table["s"] > 0.4) & (table["s"] < 0.6)
    table.loc[drive, "fx"] = 0.5 * 0.8 * 4000.0
    gone = (table["curve"] == "cornering") & (table["alpha_deg"] > 63.0)
    table.loc[gone, "fy"] = np.nan
    w = curve_warnings(table, 4000.0, 0.8)
    assert len(w) == 2, w
    assert w[0].startswith(f"gim, braking curve: its force does not oppose the slip (F_x > 0 or F_y tan_a > 0) at "
                           f"{int(drive.sum())} of 401 points (first at s = 0.4025"), w
    assert w[1].startswith(f"gim, cornering curve: its force is not finite at {int(gone.sum())} of 361 points"), w
