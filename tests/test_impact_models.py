"""Tests of the impact-model plugins (impact_models/; docs/impact-*.md).

Tolerances: the instantaneous models (ishikawa, impulse, crash3) are closed-form
2x2 solves in float64, so identities that hold exactly in exact arithmetic
(conservation laws, restitution targets, the kernel against the readable
reference) are checked to 1e-9 relative: round-off is ~1e-15 relative and a
wrong sign, factor or lever arm moves them by order 1. The time-step model
(smac) is checked against closed forms to tolerances derived from its step
DT, stated in each test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import impact_models
from impact_models import INFO, crash3, impulse, ishikawa, smac
from workbench import registry
from workbench.physics.impact import impact_kernel

RTOL = 1e-9
NAMES = ["ishikawa", "impulse", "crash3", "smac"]


class _Obj:
    def __init__(self, **kw):
        self.__dict__.update(kw)


def vehicles(crush=None):
    """Two car-like vehicles, yaw 0, with the attributes the models' pack functions read."""
    out = []
    for length, width in ((4.5, 1.8), (4.2, 1.7)):
        out.append(_Obj(cg_to_front_axle=1.1, front_overhang=0.9, length=length, width=width,
                        impact_state=_Obj(yaw=0.0),
                        crush=crush or dict(width=1.5, depths=[0.2, 0.3, 0.3, 0.2], stiffness_a=5e4,
                                            stiffness_b=5e5)))
    return out


def population(rng, n, m=(1500.0, 1200.0)):
    """A seeded population of front-to-rear/oblique approaches, vehicle 0 behind vehicle 1 along x."""
    m = np.array(m)
    inertia = m * np.array([1.5, 1.4]) ** 2
    cg = np.array([[-2.0, 0.0], [2.5, 0.3]])
    vel = np.zeros((n, 2, 2))
    vel[:, 0, 0] = rng.uniform(10, 20, n)
    vel[:, 1, 0] = rng.uniform(-5, 5, n)
    vel[:, 1, 1] = rng.uniform(-3, 3, n)
    w = rng.uniform(-0.3, 0.3, (n, 2))
    centre = np.array([0.2, 0.1]) + rng.uniform(-0.3, 0.3, (n, 2))
    normal = rng.uniform(-0.3, 0.3, n)
    return m, inertia, cg, vel, w, centre, normal


def momenta(m, inertia, cg, vel, w):
    """Linear momentum (N, 2) and angular momentum about the origin (N,) of both vehicles."""
    lin = m[0] * vel[:, 0] + m[1] * vel[:, 1]
    ang = sum(m[i] * (cg[i, 0] * vel[:, i, 1] - cg[i, 1] * vel[:, i, 0]) + inertia[i] * w[:, i] for i in range(2))
    return lin, ang


def after(r):
    """(N, 2, 2) velocities and (N, 2) yaw rates of an ImpactResult."""
    return np.stack([r.v1, r.v2], axis=1), np.stack([r.w1, r.w2], axis=1)


# --------------------------------------------------------------------------- every model


@pytest.mark.parametrize("name", NAMES)
def test_registered_kernel_equals_reference(name):
    """Each model's compiled kernel equals its plain reference solve (same physics, two codes).

    Reference: the model's own readable numpy path. Tolerance 1e-9 relative to
    the speeds: the two differ only by round-off in the instantaneous models;
    smac's reference enumerates the outline corners where the kernel projects
    in closed form, and the same DT, so it too agrees to round-off.
    """
    model = registry.load("impact_models", name)
    assert model.name == name and set(model.param_names)
    args = population(np.random.default_rng(1), 40 if name != "smac" else 8)
    p = np.tile(model.si_row(), (args[3].shape[0], 1))
    data = model.pack(vehicles())
    r, x = model.solve(*args, p, data)
    rr, xr = model.reference(*args, p, data)
    scale = np.max(np.abs(args[3]))
    for f in ("v1", "v2", "g_n_after", "g_t_after"):
        np.testing.assert_allclose(getattr(r, f), getattr(rr, f), rtol=0, atol=RTOL * scale)
    for f in ("w1", "w2"):
        np.testing.assert_allclose(getattr(r, f), getattr(rr, f), rtol=0, atol=RTOL * scale)
    np.testing.assert_allclose(r.impulse_n, rr.impulse_n, rtol=RTOL, atol=RTOL * np.max(np.abs(rr.impulse_n)))
    np.testing.assert_array_equal(r.physical, rr.physical)
    assert list(x) == list(model.extras)
    for k in model.extras:
        np.testing.assert_allclose(x[k], xr[k], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_momentum_conserved(name):
    """Linear momentum is unchanged by every model, to 1e-9 of its size (Newton's third law).

    The instantaneous models also keep the angular momentum about any point
    (their one impulse acts at C on both bodies). smac's force acts at a point
    that moves during the contact while its history of CG positions is not
    returned, so only linear momentum is checked for it. The angular tolerance is
    the linear one times 5 m, the size of the lever arms (CGs within 2.5 m of the origin).
    """
    model = registry.load("impact_models", name)
    m, inertia, cg, vel, w, centre, normal = population(np.random.default_rng(2), 8)
    p = np.tile(model.si_row(), (8, 1))
    r, _ = model.solve(m, inertia, cg, vel, w, centre, normal, p, model.pack(vehicles()))
    v_after, w_after = after(r)
    lin0, ang0 = momenta(m, inertia, cg, vel, w)
    lin1, ang1 = momenta(m, inertia, cg, v_after, w_after)
    size = np.max(np.abs(lin0))
    np.testing.assert_allclose(lin1, lin0, rtol=0, atol=1e-9 * size)
    if name != "smac":
        np.testing.assert_allclose(ang1, ang0, rtol=0, atol=1e-9 * size * 5.0)


def test_ishikawa_plugin_bit_for_bit():
    """The ishikawa plugin returns exactly what workbench.physics.impact.impact_kernel returns.

    Reference: the kernel the workbench used before impact models were plugins,
    called directly. Tolerance: none (array_equal): the plugin must not change
    a single bit.
    """
    m, inertia, cg, vel, w, centre, normal = population(np.random.default_rng(3), 64)
    rng = np.random.default_rng(4)
    e_n, e_t = rng.uniform(-0.2, 1, 64), rng.uniform(-1, 1, 64)
    state, info = np.empty((64, 2, 3)), np.empty((64, 8))
    impact_kernel(m[0], inertia[0], m[1], inertia[1], cg, vel, w, centre, normal, e_n, e_t, state, info)
    r, _ = ishikawa.MODEL.solve(m, inertia, cg, vel, w, centre, normal, np.column_stack([e_n, e_t]))
    v_after, w_after = after(r)
    assert np.array_equal(v_after, state[:, :, :2]) and np.array_equal(w_after, state[:, :, 2])
    for j, f in enumerate(INFO[:7]):
        assert np.array_equal(getattr(r, f), info[:, j]), f
    assert np.array_equal(r.physical, info[:, 7] > 0.5)


# --------------------------------------------------------------------------- impulse


def test_impulse_sticking_equals_ishikawa_with_zero_tangential_restitution():
    """With friction to spare, the impulse model is Ishikawa's with e_n = restitution, e_t = 0.

    Reference: the ishikawa kernel (an independent code path) at e_t = 0.
    contact_friction = 2 (its upper bound) covers every impulse ratio of this
    population (checked: all below 2). Tolerance 1e-9 relative (round-off).
    """
    args = population(np.random.default_rng(5), 50)
    e = np.random.default_rng(6).uniform(0, 1, 50)
    ish, _ = ishikawa.MODEL.solve(*args, np.column_stack([e, np.zeros(50)]))
    assert np.all(ish.impulse_ratio < 2.0)
    imp, _ = impulse.MODEL.solve(*args, np.column_stack([e, np.full(50, 2.0)]))
    scale = np.max(np.abs(args[3]))
    for f in ("v1", "v2", "w1", "w2", "g_n_after", "g_t_after"):
        np.testing.assert_allclose(getattr(imp, f), getattr(ish, f), rtol=0, atol=RTOL * scale)
    np.testing.assert_allclose(imp.g_t_after, 0.0, atol=RTOL * scale)


def test_impulse_sliding_at_the_friction_limit():
    """With little contact friction the impulse lies on the friction-cone edge and restitution still holds.

    Which candidates slide is decided by the sticking solve (Ishikawa's kernel at
    e_t = 0, an independent code path): those whose sticking impulse ratio
    exceeds mu. For them the model's defining conditions |P_t| = mu P_n and
    g_n' = -e g_n are checked on the outcome (velocities), and friction brings
    the tangential velocity at C towards zero from where a frictionless impact
    (mu = 0) leaves it, without reversing it (in an eccentric impact the normal
    impulse itself changes g_t, so the comparison is with mu = 0, not with the
    g_t before); the others stick (g_t' = 0).
    Tolerance 1e-9 relative (round-off).
    """
    args = population(np.random.default_rng(7), 50)
    mu, e = 0.05, 0.3
    r, _ = impulse.MODEL.solve(*args, np.array([e, mu]))
    stick, _ = ishikawa.MODEL.solve(*args, np.array([e, 0.0]))
    sliding = stick.impulse_ratio > mu
    assert 10 < sliding.sum() < 50  # both regimes present
    np.testing.assert_allclose(np.abs(r.impulse_t[sliding]), mu * r.impulse_n[sliding], rtol=RTOL)
    np.testing.assert_allclose(r.g_n_after, -e * r.g_n, rtol=0, atol=RTOL * np.max(np.abs(r.g_n)))
    free, _ = impulse.MODEL.solve(*args, np.array([e, 0.0]))
    assert np.all(np.abs(r.g_t_after[sliding]) < np.abs(free.g_t_after[sliding]))
    assert np.all(r.g_t_after[sliding] * free.g_t_after[sliding] > 0)
    np.testing.assert_allclose(r.g_t_after[~sliding], 0.0, atol=RTOL * np.max(np.abs(r.g_n)))


def test_impulse_sliding_that_breaks_coulomb_is_not_called_physical():
    """Session 28's probe: the sliding side is the one sticking asked for, which, where W couples the
    normal and tangential directions, can be the side of the sliding itself: friction then pushed
    along the sliding and the sliding ended reversed (g_t 1.28 -> -1.01 m/s, P_t / P_n = +0.331)
    while the result said ``physical``. Coulomb's law (friction opposes the sliding; the model's
    constant impulse direction admits no reversal, docs/impact-impulse.md) is the reference: the
    probe's configuration is flagged, and over a seeded population of eccentric approaches, every
    sliding impact still called physical has P_t g_t <= 0 and g_t' g_t >= 0 (rounding: 1e-9 of
    |g|), while some sliding impacts are flagged and some are not (both branches are reached)."""
    m, inertia = np.array([1906.66, 1253.45]), np.array([2755.53, 1393.23])
    cg, centre = np.array([[0.8727, 1.6527], [3.1496, 4.4993]]), np.array([[2.0093, 2.4088]])
    vel, w = np.array([[[1.9530, 11.2095], [-4.1562, 9.3436]]]), np.array([[-0.0807, -0.1558]])
    r, _ = impulse.MODEL.solve(m, inertia, cg, vel, w, centre, np.array([0.43316]), np.array([0.395, 0.331]))
    assert r.g_t[0] > 1.0 and r.g_t_after[0] < -1.0 and not r.physical[0]
    rng = np.random.default_rng(28)
    n = 4000
    m, inertia = np.array([1500.0, 1200.0]), np.array([1500.0, 1200.0]) * np.array([1.5, 1.4]) ** 2
    cg = np.array([[-2.0, 0.0], [2.5, 0.3]])
    vel = rng.uniform(-15, 15, (n, 2, 2))
    vel[:, 0, 0] += 15.0                                          # vehicle 0 towards vehicle 1, mostly
    w = rng.uniform(-1.0, 1.0, (n, 2))
    centre = rng.uniform(-1.5, 1.5, (n, 2)) + np.array([0.25, 0.15])
    normal = rng.uniform(-np.pi, np.pi, n)
    p = np.column_stack([rng.uniform(0, 1, n), rng.uniform(0.05, 0.6, n)])
    r, _ = impulse.MODEL.solve(m, inertia, cg, vel, w, centre, normal, p)
    ok = r.g_n < 0                                                # approaching at the centre
    sliding = ok & (np.abs(r.impulse_t) >= p[:, 1] * r.impulse_n * (1 - 1e-9)) & (r.impulse_n > 0)
    tol = 1e-9 * np.hypot(r.g_n, r.g_t)
    called = sliding & r.physical
    assert np.all(r.impulse_t[called] * r.g_t[called] <= tol[called] * np.abs(r.impulse_t[called]))
    assert np.all(r.g_t_after[called] * r.g_t[called] >= -tol[called] * np.abs(r.g_t[called]))
    broken = sliding & ((r.impulse_t * r.g_t > 0) | (r.g_t_after * r.g_t < 0)) \
        & (np.abs(r.g_t) > tol) & (np.abs(r.g_t_after) > tol)
    assert broken.sum() > 0 and called.sum() > 0, (broken.sum(), called.sum())
    assert not r.physical[broken].any()


def test_impulse_full_impact_energy_loss():
    """A sticking full impact loses 1/2 g^T W^-1 g - 1/2 e^2 g_n^2 n^T W^-1 n, measured from the velocities.

    Reference: the energy-loss formula of a full impact (after it the relative
    velocity at C is -e g_n n: Kudlich's full impact), against the kinetic
    energy 1/2 m v^2 + 1/2 I w^2 computed directly from the velocities before
    and after. In a centred collinear impact it reduces to the textbook
    1/2 mu (1 - e^2) g_n^2 with mu = m0 m1 / (m0 + m1), checked too.
    Tolerance 1e-9 relative (round-off).
    """
    m, inertia, cg, vel, w, centre, normal = population(np.random.default_rng(8), 30)
    e = 0.25
    r, _ = impulse.MODEL.solve(m, inertia, cg, vel, w, centre, normal, np.array([e, 2.0]))
    v_after, w_after = after(r)
    ke = lambda v, om: 0.5 * (m * np.sum(v**2, axis=-1)).sum(-1) + 0.5 * (inertia * om**2).sum(-1)  # noqa: E731
    direct = ke(vel, w) - ke(v_after, w_after)
    for k in range(30):
        rp = np.column_stack([-(centre[k, 1] - cg[:, 1]), centre[k, 0] - cg[:, 0]])
        W = (1 / m[0] + 1 / m[1]) * np.eye(2) + sum(np.outer(rp[i], rp[i]) / inertia[i] for i in range(2))
        n = np.array([np.cos(normal[k]), np.sin(normal[k])])
        g = vel[k, 1] + w[k, 1] * rp[1] - vel[k, 0] - w[k, 0] * rp[0]
        formula = 0.5 * g @ np.linalg.solve(W, g) - 0.5 * e**2 * (g @ n) ** 2 * n @ np.linalg.solve(W, n)
        assert direct[k] == pytest.approx(formula, rel=RTOL)
    # centred collinear: CGs on the line of n through C, no rotation
    cg_c = np.array([[-2.0, 0.0], [2.0, 0.0]])
    v_c = np.array([[[15.0, 0.0], [5.0, 0.0]]])
    r, _ = impulse.MODEL.solve(m, inertia, cg_c, v_c, np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1),
                               np.array([e, 0.6]))
    mu = m[0] * m[1] / m.sum()
    assert r.energy_loss[0] == pytest.approx(0.5 * mu * (1 - e**2) * 10.0**2, rel=RTOL)
    # the central collinear delta-V, dV1 = (1 + e) W2 / (W1 + W2) (V10 - V20): the relation McHenry & McHenry,
    # 'Crash damage analysis' (NAPARS 2004) state (their transcription found here is garbled; standard result)
    assert 15.0 - r.v1[0, 0] == pytest.approx((1 + e) * m[1] / m.sum() * 10.0, rel=RTOL)


# --------------------------------------------------------------------------- crash3

LBF, INCH = 4.4482216152605, 0.0254


def test_crush_energy_uniform_and_profile():
    """Crush energy: uniform crush gives L (A C + B C^2/2 + G); a 6-point profile equals its integral.

    References: the CRASH3 force law F/w = A + B C integrated over the crush
    (energy per width A C + B C^2/2 + G, G = A^2/2B), and for a varying profile
    an independent numerical integral of that energy density over the width with
    the depths interpolated linearly (np.trapezoid on 600 001 points, error
    ~1e-11 relative). Tolerance 1e-9 / 1e-8 relative.
    """
    a, b, width = 4.0e4, 6.0e5, 1.6
    g = a * a / (2 * b)
    for n in (2, 4, 6):
        assert crash3.crush_energy(width, [0.3] * n, a, b) == pytest.approx(width * (a * 0.3 + b * 0.09 / 2 + g),
                                                                            rel=1e-9)
    depths = [0.05, 0.22, 0.41, 0.38, 0.20, 0.0]
    x = np.linspace(0, width, 600_001)
    c = np.interp(x, np.linspace(0, width, 6), depths)
    integral = np.trapezoid(a * c + b * c**2 / 2 + g, x)
    assert crash3.crush_energy(width, depths, a, b) == pytest.approx(integral, rel=1e-8)
    with pytest.raises(ValueError):
        crash3.crush_energy(width, [0.1, -0.1], a, b)
    with pytest.raises(ValueError):
        crash3.crush_energy(width, [0.1, 0.1, 0.1], a, b)


def test_crash3_barrier_closed_form():
    """Rigid barrier: Campbell's linear law v = b0 + b1 C makes the crush energy exactly 1/2 m v^2.

    Reference: Campbell (SAE 740565): with A = m b0 b1 / L, B = m b1^2 / L and
    G = A^2 / 2B, the uniform-crush energy L (A C + B C^2/2 + G) = 1/2 m (b0 +
    b1 C)^2; CRASH3's delta-V against a barrier (the second mass -> infinity,
    gamma = 1 on the centre line) is then b0 + b1 C. b0 = 2.2 m/s and b1 = 30 /s
    are illustrative values of the usual size (a 0.5 m crush at 62 km/h), not a
    published vehicle. Tolerance 1e-8 relative: the barrier is a 1e12 kg mass
    (relative error m / M = 1.5e-9).
    """
    m, width, b0, b1 = 1500.0, 1.5, 2.2, 30.0
    a, b = m * b0 * b1 / width, m * b1**2 / width
    for c in (0.1, 0.3, 0.5):
        energy = crash3.crush_energy(width, [c, c, c, c, c, c], a, b)
        assert energy == pytest.approx(0.5 * m * (b0 + b1 * c) ** 2, rel=1e-12)
        dv = crash3.delta_v(energy, [m, 1e12], [m * 1.5**2, 1e12 * 4], [0.0, 0.0])
        assert dv[0] == pytest.approx(b0 + b1 * c, rel=1e-8)


def test_crash3_dissipates_the_crush_energy_and_conserves_momentum():
    """crash3 as an impact model: the kinetic energy lost equals the crush energy (x (1 + tan^2 alpha)).

    Reference: the kinetic energy 1/2 m v^2 + 1/2 I w^2 computed from the
    velocities before and after (not the model's own energy column), against
    the crush energy of the two profiles; only the candidates flagged physical
    (approach energy along d sufficient) are held to it. At the plastic limit
    (closing speed along d exactly sqrt(2E/mu)) the delta-V equals CRASH3's
    energy-only delta-V (sqrt(2 E mu)/m). Tolerance 1e-9 relative (round-off).
    """
    m, inertia, cg, vel, w, centre, normal = population(np.random.default_rng(9), 60)
    data = crash3.pack(vehicles(dict(width=1.2, depths=[0.1, 0.15, 0.1, 0.05], stiffness_a=3e4, stiffness_b=4e5)))
    alpha = np.radians(np.random.default_rng(10).uniform(-30, 30, 60))
    r, x = crash3.MODEL.solve(m, inertia, cg, vel, w, centre, normal, alpha[:, None], data)
    assert 10 < r.physical.sum() < 60
    v_after, w_after = after(r)
    ke = lambda v, om: 0.5 * (m * np.sum(v**2, axis=-1)).sum(-1) + 0.5 * (inertia * om**2).sum(-1)  # noqa: E731
    lost = ke(vel, w) - ke(v_after, w_after)
    expected = data.sum() * (1 + np.tan(alpha) ** 2)
    np.testing.assert_allclose(lost[r.physical], expected[r.physical], rtol=RTOL)
    np.testing.assert_allclose(x["crush_energy"], expected, rtol=RTOL)
    # plastic limit, centred collinear: closing speed chosen so that 2E/mu = g^2
    cg_c = np.array([[-2.0, 0.0], [2.0, 0.0]])
    mu = m.prod() / m.sum()
    closing = np.sqrt(2 * data.sum() / mu)
    v_c = np.array([[[closing + 2.0, 0.0], [2.0, 0.0]]])
    r, x = crash3.MODEL.solve(m, inertia, cg_c, v_c, np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1),
                              np.zeros((1, 1)), data)
    assert v_c[0, 0, 0] - r.v1[0, 0] == pytest.approx(x["delta_v_crash3_0"][0], rel=1e-7)
    assert r.g_n_after[0] == pytest.approx(0.0, abs=1e-6)


def test_crash3_published_stiffness_inputs():
    """The inputs of a published two-car example, carried through the force balance and the energy.

    Source: "Estimating absorbed energy", angelfire.com/on/GuideBook/energy2.html
    (a CRASH3-style worked example): A1 = 479.7 lb/in, B1 = 52.2 lb/in^2,
    A2 = 355.8 lb/in, B2 = 34.0 lb/in^2, C1 = 14 in, and the force balance
    A1 + B1 C1 = A2 + B2 C2 (its Eq. 2). The page's own results could not be
    read (only its opening was available), so no published result is asserted:
    C2 = (479.7 + 52.2 x 14 - 355.8) / 34.0 = 25.138 in is computed by hand
    here, and the energies of both vehicles over a common width are checked
    against the uniform closed form after converting units (1 lbf = 4.4482 N,
    1 in = 0.0254 m). Tolerance: 1e-3 in (the hand value's rounding), 1e-9 relative.
    """
    a1, b1, a2, b2, c1 = 479.7, 52.2, 355.8, 34.0, 14.0
    c2 = (a1 + b1 * c1 - a2) / b2
    assert c2 == pytest.approx(25.138, abs=1e-3)
    to_a, to_b = LBF / INCH, LBF / INCH**2
    width = 60 * INCH
    for a, b, c in ((a1, b1, c1), (a2, b2, c2)):
        e = crash3.crush_energy(width, [c * INCH] * 6, a * to_a, b * to_b)
        closed = width * (a * to_a * c * INCH + b * to_b * (c * INCH) ** 2 / 2 + (a * to_a) ** 2 / (2 * b * to_b))
        assert e == pytest.approx(closed, rel=1e-9)
    # the force per unit width is equal at the common crush (what Eq. 2 says), in SI
    assert (a1 * to_a + b1 * to_b * c1 * INCH) == pytest.approx(a2 * to_a + b2 * to_b * c2 * INCH, rel=1e-12)


# --------------------------------------------------------------------------- smac

def collinear(m=(1500.0, 1000.0), widths=(1.8, 1.6), offset=0.0, v=(15.0, 3.0)):
    """A front-to-rear impact along x: vehicle 0's front touches vehicle 1's rear at x = 0."""
    vs = [_Obj(cg_to_front_axle=1.1, front_overhang=0.9, length=4.5, width=wd, impact_state=_Obj(yaw=0.0))
          for wd in widths]
    m = np.array(m)
    cg = np.array([[-2.0, 0.0], [2.5, offset]])
    vel = np.array([[[v[0], 0.0], [v[1], 0.0]]])
    return m, m * 1.5**2, cg, vel, np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1), vs


@pytest.mark.parametrize("e", [0.1, 0.4, 1.0])
def test_smac_centred_impact_is_two_masses_on_a_spring(e):
    """Centred 1-D impact against the closed form of two masses on a bilinear spring.

    Reference: reduced mass mu = m0 m1/(m0 + m1), spring k w (w = the narrower
    width, 1.6 m), omega = sqrt(k w / mu): peak crush g/omega, loading time
    pi/(2 omega), unloading (slope k/e^2) time e pi/(2 omega), separation speed
    e g. Tolerances from the step DT = 1e-4 s: velocity Verlet's relative error
    ~(omega DT)^2 = 3e-5 on the peak (1e-4 allowed); the duration is counted
    in whole steps (2 DT allowed); the unloading branch has omega DT / e <= 0.05,
    error ~(0.05)^2 = 2.5e-3 on the restitution (allowed), so 5e-3 of the relative
    kinetic energy on the loss 1/2 mu (1 - e^2) g^2. Momentum: 1e-9 relative.
    """
    m, inertia, cg, vel, w, centre, normal, vs = collinear()
    k = 1.0e6
    r, x = smac.MODEL.solve(m, inertia, cg, vel, w, centre, normal, np.array([k, e, 0.5]), smac.pack(vs))
    mu = m.prod() / m.sum()
    omega = np.sqrt(k * 1.6 / mu)
    g = 12.0
    assert x["contact_width"][0] == pytest.approx(1.6, rel=1e-12)
    assert x["max_crush"][0] == pytest.approx(g / omega, rel=1e-4)
    assert x["duration"][0] == pytest.approx(np.pi / (2 * omega) * (1 + e), abs=2 * smac.DT)
    assert r.g_n_after[0] / -r.g_n[0] == pytest.approx(e, abs=2.5e-3)
    assert x["crush_0"][0] + x["crush_1"][0] == pytest.approx(x["max_crush"][0] * (1 - e * e), rel=1e-12)
    lin0 = m[0] * vel[0, 0] + m[1] * vel[0, 1]
    lin1 = m[0] * r.v1[0] + m[1] * r.v2[0]
    np.testing.assert_allclose(lin1, lin0, rtol=0, atol=1e-9 * np.abs(lin0).max())
    assert r.physical[0] and r.energy_loss[0] == pytest.approx(0.5 * mu * (1 - e * e) * g * g,
                                                               abs=5e-3 * 0.5 * mu * g * g)


@pytest.mark.parametrize("stiffness,physical", [(1.0e4, False), (2.6e4, True), (1.0e5, True)])
def test_smac_a_crush_past_a_cars_cg_is_not_physical(stiffness, physical):
    """Session 35's probe: two cars head-on at 25 m/s closing at smac's lowest stiffness crushed 5.1 m, past
    both CGs, and were reported physical. Reference: the spring closed form above, peak crush g / omega,
    omega = sqrt(k w / mu) (w = 1.6 m, mu = 600 kg), against the sum of the distances from each CG to
    its face along n (vehicle 0's front 1.1 + 0.9 = 2.0 m ahead of its CG, vehicle 1's rear 4.5 - 2.0 =
    2.5 m behind its own: 4.5 m): at 1e4 N/m^2 the peak is 4.84 m (not physical), at 1e5 1.53 m
    (physical), the closed form holding both times (1e-3 for the softer spring's coarser step). The
    flag is the same at every stiffness_share (session 36's review: a per-car test made it depend on
    that reported-only value, physical at 0.5 and not at 0.1 or 0.9 for one crush): at 2.6e4 the peak
    is 3.0 m, which that rule called physical at share 0.5 (1.5 m each) and not at 0.9 (2.7 m in
    vehicle 0, past its 2.0 m), and which is physical at every share now."""
    m, inertia, cg, vel, w, centre, normal, vs = collinear(v=(25.0, 0.0))
    peak = 25.0 / np.sqrt(stiffness * 1.6 / (m.prod() / m.sum()))
    assert (peak < 4.5) == physical
    for share in (0.1, 0.5, 0.9):
        r, x = smac.MODEL.solve(m, inertia, cg, vel, w, centre, normal, np.array([stiffness, 0.5, share]),
                                smac.pack(vs))
        assert x["max_crush"][0] == pytest.approx(peak, rel=1e-3)
        assert bool(r.physical[0]) == physical, share
        ref = smac.reference(m, inertia, cg, vel, w, centre, normal, np.array([[stiffness, 0.5, share]]),
                             smac.pack(vs))
        assert bool(ref[0].physical[0]) == physical, share   # the readable path judges alike


@pytest.mark.parametrize("offset", [0.0, 0.5])
def test_smac_crush_fed_to_crash3_gives_the_delta_v_back(offset):
    """SMAC's residual crush, fed to crash3, gives back SMAC's delta-V within 10 %.

    Mapping (docs/impact-smac.md): a linear law with restitution e dissipates
    1/2 k w delta_p^2 / (1 - e^2) for a residual crush delta_p, so each vehicle
    gets CRASH3 coefficients A = 0, B_i = k / (share_i (1 - e^2)) over the
    contact width, with its own residual crush as a uniform profile; crash3 then
    runs with the same pre-impact velocities, the impact centre at SMAC's
    contact point, force along the normal. Reference: SMAC's delta-V of vehicle 0.
    Tolerance: the brief's 10 %; the centred case agrees to ~1e-5 (both conserve
    momentum and dissipate the same energy), the offset one (0.5 m, rotation
    during the contact that crash3's instantaneous impulse does not see) is
    the case the margin is for.
    """
    m, inertia, cg, vel, w, centre, normal, vs = collinear(offset=offset)
    k, e, share = 1.0e6, 0.2, 0.4
    r, x = smac.MODEL.solve(m, inertia, cg, vel, w, centre, normal, np.array([k, e, share]), smac.pack(vs))
    crush = [dict(width=x["contact_width"][0], depths=[x[f"crush_{i}"][0]] * 2, stiffness_a=0.0,
                  stiffness_b=k / (s * (1 - e * e))) for i, s in enumerate((share, 1 - share))]
    data = crash3.pack([_Obj(crush=c) for c in crush])
    y_mid = 0.5 * (max(-0.9, offset - 0.8) + min(0.9, offset + 0.8))
    c_point = np.array([[0.0, y_mid]])
    rc, _ = crash3.MODEL.solve(m, inertia, cg, vel, w, c_point, normal, np.zeros((1, 1)), data)
    dv_smac = np.hypot(*(vel[0, 0] - r.v1[0]))
    dv_crash3 = np.hypot(*(vel[0, 0] - rc.v1[0]))
    assert rc.physical[0]
    assert dv_crash3 == pytest.approx(dv_smac, rel=0.10)
    if offset == 0.0:
        assert dv_crash3 == pytest.approx(dv_smac, rel=1e-3)


@pytest.mark.parametrize("masses", [(1500.0, 1000.0), (1500.0, 1200.0)])
def test_smac_elastic_centred_impact_is_physical_whatever_the_masses(masses):
    """Probe (session 29): e = 1, the top of the documented range, centred: the exact loss is 0, but
    velocity Verlet at DT = 1e-4 s errs by about (omega DT)^2 in energy (here about 1e-7 of it), and
    with the rounding tolerance 1e-9 the flag depended on the masses (1500/1200: 'not physical').
    The test now allows smac.ENERGY_RTOL (1e-3) of the energy before: the loss is within 1e-6 of it
    either way (the measured 1e-7 with a factor 10) and the flag is set."""
    m, inertia, cg, vel, w, centre, normal, vs = collinear(m=masses, widths=(1.6, 1.6))
    r, _ = smac.MODEL.solve(m, inertia, cg, vel, w, centre, normal, np.array([1.0e6, 1.0, 0.5]), smac.pack(vs))
    ke = 0.5 * float(m @ (vel[0] ** 2).sum(axis=1))
    assert abs(r.energy_loss[0]) < 1e-6 * ke and r.physical[0]


def test_smac_contact_that_widens_while_unloading_gains_energy_and_is_flagged():
    """Probe (session 29): the force f(delta) w acts with the width w of the moment, so a contact whose
    overlap widens as it unloads returns more than it stored (docs/impact-smac.md, "Energy"): this
    oblique elastic contact (the probe's example; width 1.17 m at peak crush, 1.47 m while unloading)
    gains 33 kJ of 438 kJ. That is no integration error (the same contact with the width frozen loses
    18 J, the probe's instrumented copy): the flag says it is not physical."""
    m = np.array([2244.720297895522, 2321.525027859046])
    inertia = np.array([4828.698870481582, 5624.9924985387215])
    cg = np.array([[-2.0, 0.0], [2.5, 0.14098581552548306]])
    vel = np.array([[[19.627958735670113, 1.2367593581757892], [1.4922666972116483, 0.68464167895418]]])
    w = np.array([[0.4369572814945619, 0.17920078605242507]])
    outlines = np.array([2.0, 2.5, 0.9, -0.18087972406186986, 2.0, 2.2, 0.85, -0.09443611559767695])
    r, _ = smac.MODEL.solve(m, inertia, cg, vel, w, np.array([[0.15, 0.0]]), np.array([-0.19303294202935783]),
                            np.array([[5962810.606274278, 1.0, 0.5]]), outlines)
    ke = 0.5 * float(m @ (vel[0] ** 2).sum(axis=1) + inertia @ w[0] ** 2)
    assert r.energy_loss[0] < -0.05 * ke and not r.physical[0]


def test_smac_cars_passing_side_by_side_have_no_crush():
    """Session 33's probe: outlines that overlap along the normal but not on the tangent (vehicle 1
    0.175 m to the side of vehicle 0's outline: collinear()'s cars with vehicle 1 moved 1.9 m along
    y) never touch. The reference is geometry: no contact, so no force, no crush, no impulse and
    the velocities unchanged (exactly: nothing acts); smac reported a peak crush of 8.3 m and a
    residual crush of 4.1 m per car (the depth integrated at the closing speed for the whole
    MAX_CONTACT with a width of 0). It stays flagged not physical (the cars still approach)."""
    m, inertia, cg, vel, w, centre, normal, vs = collinear(widths=(1.8, 1.65), offset=1.9)
    for solve in (smac.MODEL.solve, smac.MODEL.reference):   # the kernel and its readable reference
        r, x = solve(m, inertia, cg, vel, w, centre, normal, np.array([[1.0e6, 0.1, 0.5]]), smac.pack(vs))
        for key in ("max_crush", "crush_0", "crush_1", "duration", "contact_width"):
            assert x[key][0] == 0.0, (key, x[key][0])
        assert r.impulse_n[0] == 0.0 and r.energy_loss[0] == 0.0 and not r.physical[0]
        np.testing.assert_array_equal(r.v1[0], vel[0, 0])
        np.testing.assert_array_equal(r.v2[0], vel[0, 1])


def test_a_plugins_post_impact_states_are_held_to_momentum(monkeypatch):
    """Session 34's probe: an impact model giving car 1 1.5 x its velocity ran as "energy loss 20.8 kJ,
    physical" (the plugin's own figures, copied) while its states gained 56.6 kJ. CaseModel.impact now
    checks a plugin model's states against the conservation of linear momentum (model.check_momentum,
    MOMENTUM_RTOL 1e-6; the built-in models keep it to about 1e-15). Through CaseModel: the front-to-rear
    case with the impulse model passes as it is; with its kernel wrapped to scale car 1's post-impact
    velocity by 1.5 (the probe's plugin), InputError naming the model."""
    import dataclasses

    from workbench.cases.case import load_case
    from workbench.errors import InputError
    from workbench.physics.model import CaseModel

    case = load_case(Path(__file__).resolve().parents[1] / "experiments" / "cases" / "front-to-rear.toml")
    case = impact_models.use(case, "impulse")
    model = CaseModel(case, "gim")
    v = model.value_matrix(np.repeat(model.x0[None, :], 4, axis=0))
    res, post = model.impact(v)                       # the impulse model as it is: momentum kept
    assert np.isfinite(post).all()
    bound = model._impact_bound
    real = bound.model.compiled()

    def gaining(m, i, cg, vel, w, centre, normal, p, data, out_state, info):
        real(m, i, cg, vel, w, centre, normal, p, data, out_state, info)
        out_state[:, 0, :2] *= 1.5

    fake = dataclasses.replace(bound.model, name="momentum_gain")
    object.__setattr__(fake, "compiled", lambda: gaining)
    model._impact_bound = dataclasses.replace(bound, model=fake)
    with pytest.raises(InputError, match="impact model 'momentum_gain': its post-impact states do not keep "
                                         "the cars' linear momentum .* in 4 of 4 candidates"):
        model.impact(v)
    # and before a fit: CaseProblem checks the written values once (the fits' compiled kernel does not)
    from workbench.fit.objective import CaseProblem

    CaseProblem(case, "gim")                                   # the real model: set up
    monkeypatch.setattr(impact_models, "bind", lambda c, column: dataclasses.replace(bound, model=fake))
    with pytest.raises(InputError, match="impact model 'momentum_gain': its post-impact states do not keep"):
        CaseProblem(case, "gim")


def test_simulate_with_another_impact_model_says_which_values_it_ran_at(tmp_path, capsys):
    """Session 40's probe: `simulate --impact-model impulse` ran at the model's declared defaults (restitution
    0.1, contact_friction 0.6), the case's e_n 0.2 and e_t 0.1 dropped, with "0 warning(s)". Now a warning, on
    stderr and in summary.json, names the defaults used and the case's values unused; a value given with --set
    is not among the defaults said, and with every parameter set nothing is said."""
    import json

    from workbench.cli import main

    case = Path(__file__).resolve().parents[1] / "experiments" / "cases" / "front-to-rear.toml"
    out = tmp_path / "s"
    assert main(["simulate", str(case), "--impact-model", "impulse", "--out", str(out)]) == 0
    said = [w for w in json.loads((out / "summary.json").read_text())["warnings"] if w.startswith("--impact-model")]
    assert said == ["--impact-model impulse: restitution 0.1, contact_friction 0.6 (its declared defaults; --set "
                    "NAME=VALUE to choose), the case's ishikawa values (e_n 0.2, e_t 0.1) unused"], said
    assert said[0] in capsys.readouterr().err
    assert main(["simulate", str(case), "--impact-model", "impulse", "--set", "restitution=0.3", "--out",
                 str(tmp_path / "t"), "--force"]) == 0
    assert "--impact-model impulse: contact_friction 0.6 (its declared defaults" in capsys.readouterr().err
    assert main(["simulate", str(case), "--impact-model", "impulse", "--set", "restitution=0.3", "--set",
                 "contact_friction=0.5", "--out", str(tmp_path / "u"), "--force"]) == 0
    assert "--impact-model impulse:" not in capsys.readouterr().err
