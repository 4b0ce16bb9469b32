"""Model-specific tests of Sakai's tyre model and the modified Sakai model.

The properties every model shares (zero force at zero slip, symmetry, friction
limit, locked wheel, continuity) are in tests/test_tire_conformance.py. These
tests check the values: the brush-model closed forms of docs/physics.md, the
reference numbers it gives, a direct numerical integration of the brush model
over the contact patch (written here, independent of the modules' closed forms
and root finder), the speed dependence of the modified model, and the
direction of the force.

Slip convention of both modules (docs/tire-sakai.md): the bristles deflect
with the theoretical slip sigma = (s, tan_a) / (1 - s), so the sliding fraction
is f = |(K_x s, K_y tan_a)| / (3 mu F_z (1 - s)). At s = 0 this is the seed's f.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from tire_models import V_REG
from tire_models.modified_sakai import MODEL as MODIFIED
from tire_models.modified_sakai import adhesion_edge
from tire_models.sakai import MODEL as SAKAI
from workbench.params import param_table

DOCS = Path(__file__).resolve().parents[1] / "docs" / "tire-sakai.md"


def sakai_params(kx=80000.0, ky=None, mu_d_ratio=1.0, mu_l_ratio=1.0):
    """Sakai parameter vector (declaration order), isotropic unless ``ky`` is given."""
    return np.array([kx, kx if ky is None else ky, mu_d_ratio, mu_l_ratio])


def modified_params(kx=80000.0, ky=None, n=4.0, mu0_ratio=1.0, slope=0.0):
    """Modified Sakai parameter vector (declaration order)."""
    return np.array([kx, kx if ky is None else ky, n, mu0_ratio, slope])


def resultant(fx, fy):
    return math.hypot(fx, fy)


def test_parameter_vectors_follow_declaration_order():
    """The helpers above build p in the order the modules declare (the tests below rely on it).

    Reference: the ParamSpec tuples. Exact: names.
    """
    assert SAKAI.param_names == ["longitudinal_stiffness", "cornering_stiffness",
                                 "sliding_friction_ratio", "lock_friction_ratio"]
    assert MODIFIED.param_names == ["longitudinal_stiffness", "cornering_stiffness", "pressure_order",
                                    "dynamic_friction_ratio", "friction_speed_slope"]


# --------------------------------------------------------------------------- Sakai


@pytest.mark.parametrize("mu_d_ratio", [1.0, 0.7])
def test_sakai_resultant_is_the_parabolic_brush_closed_form(mu_d_ratio):
    """|F| = F_z [3 mu_m f (1 - f)^2 + mu_d f^2 (3 - 2 f)] for f < 1, mu_d F_z for f >= 1.

    Reference: docs/physics.md (with mu_m = mu_d = mu) and the brush
    derivation in docs/tire-sakai.md (adhesion part 3 mu_m F_z f (1-f)^2,
    sliding part mu_d F_z f^2 (3-2f)), over combined slips on both sides of the
    critical slip. Isotropic stiffness, so both parts point the same way and
    their magnitudes add. Lock friction = sliding friction so that mu_d does
    not vary with s. Tolerance rtol 1e-12: the same formula evaluated in another
    order; only round-off differs.
    """
    kx, fz, mu = 80000.0, 4000.0, 0.8
    p = sakai_params(kx, mu_d_ratio=mu_d_ratio, mu_l_ratio=mu_d_ratio)
    n_sliding = 0
    for s in (0.0, 0.005, 0.02, 0.05, 0.1, 0.3, 0.9):
        for tan_a in (0.0, 0.003, 0.01, 0.03, 0.0875, 0.2, 1.0, -0.05):
            if s == 0.0 and tan_a == 0.0:
                continue
            f = kx * math.hypot(s, tan_a) / (3.0 * mu * fz * (1.0 - s))
            mu_d = mu_d_ratio * mu
            expected = fz * (3 * mu * f * (1 - f) ** 2 + mu_d * f * f * (3 - 2 * f)) if f < 1 else mu_d * fz
            n_sliding += f >= 1
            got = resultant(*SAKAI.force(s, tan_a, fz, mu, 0.0, p))
            assert got == pytest.approx(expected, rel=1e-12), (s, tan_a, f)
    assert n_sliding > 5  # the grid covers full sliding as well


def test_sakai_pure_side_slip_reference_value():
    """Pure side slip tan(5 deg), K = 90,000 N, F_z = 4,000 N, mu = 1: 3837.4 N.

    Reference: docs/physics.md ("the parabolic closed form"), given to 0.1 N.
    Tolerance 0.05 N: half the last printed digit.
    """
    p = sakai_params(90000.0)
    fx, fy = SAKAI.force(0.0, math.tan(math.radians(5.0)), 4000.0, 1.0, 0.0, p)
    assert fx == 0.0
    assert -fy == pytest.approx(3837.4, abs=0.05)


def test_sakai_peak_exceeds_mu_d_but_never_mu_m():
    """With mu_d < mu_m the force peaks above mu_d F_z near the critical slip and stays below mu_m F_z.

    Reference: docs/physics.md. The closed form 3 f (1-f)^2 + 0.7 f^2 (3-2f)
    peaks at 0.742 at f = 0.625 (found here on a fine grid of slip). Exact
    comparisons with a margin of 1e-12 for round-off on the upper bound.
    """
    fz, mu = 4000.0, 1.0
    p = sakai_params(90000.0, mu_d_ratio=0.7, mu_l_ratio=0.7)
    forces = [resultant(*SAKAI.force(0.0, t, fz, mu, 0.0, p)) for t in np.linspace(0.0, 0.3, 3001)]
    peak = max(forces)
    assert peak > 0.74 * mu * fz
    assert peak <= mu * fz * (1 + 1e-12)
    assert forces[-1] == pytest.approx(0.7 * mu * fz, rel=1e-12)  # full sliding at tan_a = 0.3


@pytest.mark.parametrize("stiffness", [1.0e3, 2.0e4, 1.6e5, 5.0e6])
def test_sakai_locked_wheel_slides_with_lock_friction(stiffness):
    """s = 1 gives |F| = mu_L F_z along -(1, tan_a), whatever the stiffness.

    Reference: seed section 2.2.1 ("when the tire is locked (S = 1), mu_L is
    used"), and the brush model: with theoretical slip, no tread moves through a
    locked wheel's patch, so it slides completely even at the lowest declared
    stiffness (1e3 N), where the seed's practical-slip f would leave it sticking.
    Tolerances: rtol 1e-12 on the magnitude, 1e-12 on the cross product of
    unit vectors (round-off only).
    """
    fz, mu = 4000.0, 0.8
    p = sakai_params(stiffness, ky=0.5 * stiffness, mu_d_ratio=0.95, mu_l_ratio=0.8)
    for tan_a in (0.0, 0.1, -0.5, 3.0, 1e4):
        fx, fy = SAKAI.force(1.0, tan_a, fz, mu, 0.0, p)
        assert resultant(fx, fy) == pytest.approx(0.8 * mu * fz, rel=1e-12)
        norm = math.hypot(1.0, tan_a)
        ux, uy = fx / resultant(fx, fy), fy / resultant(fx, fy)
        assert abs(ux * tan_a / norm - uy / norm) < 1e-12 and ux < 0.0


def test_sakai_sliding_friction_moves_linearly_from_mu_d_to_mu_l():
    """In full sliding, |F| = mu (r_d + (r_L - r_d) s) F_z: no jump just below lock.

    Reference: this module's documented choice (docs/tire-sakai.md, "Lock
    friction"); the seed switches to mu_L at s = 1 only. Tolerance rtol 1e-12.
    """
    fz, mu = 4000.0, 0.8
    p = sakai_params(80000.0, mu_d_ratio=1.0, mu_l_ratio=0.85)
    for s in (0.2, 0.5, 0.9, 1.0 - 1e-9, 1.0):
        expected = mu * (1.0 + (0.85 - 1.0) * s) * fz
        assert resultant(*SAKAI.force(s, 2.0, fz, mu, 0.0, p)) == pytest.approx(expected, rel=1e-12)


# --------------------------------------------------------------------------- direct integration of the brush


def brush_by_quadrature(s, tan_a, fz, mu_s, mu_d, kx, ky, n):
    """Force of the order-n brush model, integrated numerically over the patch.

    Written from the physical model alone: bristles stick from the leading
    edge with stress 2 (K_x sigma_x, K_y sigma_y) u per unit u, sigma = (s, tan_a)/(1 - s),
    until that stress reaches mu_s q(u); from there to the trailing edge they
    slide with mu_d q(u) against the slip direction (s, tan_a). The edge is
    found with brentq, the integrals with quad; no closed form of the modules.
    """
    c = (n + 1.0) / n
    q = lambda u: c * fz * (1.0 - abs(2.0 * u - 1.0) ** n)
    sx, sy = kx * s / (1.0 - s), ky * tan_a / (1.0 - s)
    k = math.hypot(sx, sy)
    # the limit over the stress per unit u, q(u) / u -> 2 (n + 1) F_z at the leading edge
    h = lambda u: mu_s * q(u) / u - 2.0 * k
    u_h = brentq(h, 1e-12, 1.0, xtol=1e-15, rtol=4 * np.finfo(float).eps) if 2.0 * k < 2.0 * (n + 1.0) * mu_s * fz else 0.0
    adhesion = quad(lambda u: 2.0 * u, 0.0, u_h, epsabs=0, epsrel=1e-13)[0] if u_h > 0 else 0.0
    sliding = quad(q, u_h, 1.0, points=[0.5] if u_h < 0.5 else None, epsabs=0, epsrel=1e-13)[0]
    d = math.hypot(s, tan_a)
    fx = -(sx * adhesion + mu_d * sliding * s / d)
    fy = -(sy * adhesion + mu_d * sliding * tan_a / d)
    return fx, fy


@pytest.mark.parametrize("n,expected", [(2.0, 3837.4), (4.0, 3702.7)])
def test_modified_reference_values(n, expected):
    """tan(5 deg) side slip, K = 90,000 N, F_z = 4,000 N, mu = 1, a = 0: n = 2 gives 3837.4 N and n = 4 3702.7 N.

    References: docs/physics.md (values printed to 0.1 N: tolerance 0.05 N),
    and the direct quadrature above (tolerance rtol 1e-10: quad is asked for
    1e-13, brentq places the edge to ~1e-15, and the module's edge is exact
    to round-off, so 1e-10 leaves three orders for the integrands' kinks).
    """
    t = math.tan(math.radians(5.0))
    p = modified_params(90000.0, n=n, slope=0.0)
    fx, fy = MODIFIED.force(0.0, t, 4000.0, 1.0, 0.0, p)
    assert fx == 0.0
    assert -fy == pytest.approx(expected, abs=0.05)
    qx, qy = brush_by_quadrature(0.0, t, 4000.0, 1.0, 1.0, 90000.0, 90000.0, n)
    assert fy == pytest.approx(qy, rel=1e-10)


@pytest.mark.parametrize("n", [2.0, 2.5, 3.0, 4.0, 5.5, 8.0])
def test_modified_matches_direct_integration(n):
    """Combined slip, anisotropic stiffness and mu_d < mu_s: both force components agree with the quadrature.

    Reference: brush_by_quadrature (independent numerical integration of the
    same physical model). Slips cover the linear range, partial sliding near the
    critical slip (n + 1) mu_s F_z / |K sigma| and full sliding. Tolerance 1e-10
    of mu F_z on each component: the quadrature's accuracy (see the reference
    test) with margin; a wrong edge (e.g. the seed's n = 2 formula) is off by
    ~1e-2.
    """
    fz, mu, v_slip = 4000.0, 0.9, 8.0
    kx, ky = 90000.0, 70000.0
    p = modified_params(kx, ky, n=n, mu0_ratio=0.95, slope=0.005)
    mu_d = 0.95 * mu - 0.005 * v_slip
    for s in (0.0, 0.01, 0.04, 0.1, 0.3):
        for tan_a in (0.0, 0.005, 0.03, 0.08, 0.2, -0.12):
            if s == 0.0 and tan_a == 0.0:
                continue
            got = MODIFIED.force(s, tan_a, fz, mu, v_slip, p)
            ref = brush_by_quadrature(s, tan_a, fz, mu, mu_d, kx, ky, n)
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10 * mu * fz, err_msg=f"n={n} s={s} tan_a={tan_a}")


@pytest.mark.parametrize("n", [2.0, 2.5, 3.0, 4.0, 6.0, 7.3, 8.0])
def test_adhesion_edge_against_brentq(n):
    """The adhesion length u_h solves c_n (1 - |2u - 1|^n) = 2 phi u over 0 <= phi < n + 1,
    including phi within 1e-15 of the critical n + 1 and near 0.

    Reference: brentq on the ratio form mu q(u) / u = 2 phi (no trivial root),
    evaluated with expm1/log so that it stays accurate near u = 0; the sliding
    share against quad over [u_h, 1]. Tolerance 1e-12 absolute on u_h and on the
    share: the force depends on them through F_z-sized terms, so this is 1e-12
    of mu F_z at most. brentq is asked for ~1e-15, quad for 1e-15 absolute (the
    share vanishes at small slip) or 1e-12 relative.
    """
    c = (n + 1.0) / n
    phis = np.concatenate([np.linspace(0.0, n + 1.0, 97)[:-1], (n + 1.0) * (1.0 - np.logspace(-15, -2, 14)),
                           np.logspace(-12, -2, 6)])
    for phi in phis:
        u_h, share = adhesion_edge(phi, n)
        if phi == 0.0:
            assert u_h == 1.0 and share == 0.0
            continue

        def ratio(w):  # Q(w) - phi with w = 1 - 2u
            return c * -math.expm1(n * math.log(abs(w))) / (1.0 - w) - phi if w != 0.0 else c - phi

        top = np.nextafter(1.0, 0.0)
        w_ref = 1.0 if ratio(top) < 0.0 else brentq(ratio, -1.0, top, xtol=1e-16, rtol=4 * np.finfo(float).eps)
        assert u_h == pytest.approx(0.5 * (1.0 - w_ref), abs=1e-12), phi
        sliding_load = quad(lambda u: c * (1.0 - abs(2.0 * u - 1.0) ** n), u_h, 1.0,
                            points=[0.5] if u_h < 0.5 else None, epsabs=1e-15, epsrel=1e-12, limit=200)[0]
        assert share == pytest.approx(sliding_load, abs=1e-12), phi


def test_seed_adhesion_length_breaks_local_limit_at_order_4():
    """The seed's l_h = (1 - K sigma / (3 mu F_z)) l is the n = 2 form: with n = 4 its sticking
    bristles carry up to 1.2 mu q(u), and it ends adhesion at K sigma = 3 mu F_z, not 5.

    Reference: the claim in docs/tire-sakai.md and docs/physics.md, checked
    with the order-4 pressure written out here. The ratio at the seed's edge is
    2 phi u / (c (1 - (2u - 1)^4)) with u = 1 - phi/3; its supremum is 1.2 as
    phi -> 3 (limit of the expression). Tolerance 1e-3 for the grid.
    """
    c = 5.0 / 4.0
    phis = np.linspace(1e-3, 3.0 - 1e-3, 3000)
    u = 1.0 - phis / 3.0
    ratio = 2.0 * phis * u / (c * (1.0 - (2.0 * u - 1.0) ** 4))
    assert ratio.max() == pytest.approx(1.2, abs=1e-3)
    # the derived edge still has adhesion between phi = 3 and 5
    assert adhesion_edge(4.0, 4.0)[0] > 0.05


# --------------------------------------------------------------------------- modified Sakai: n = 2 and speed


def test_modified_order_2_reproduces_sakai():
    """With n = 2, mu_0 = mu_d = mu_L and a = 0 the modified model is Sakai's, force for force.

    Reference: tire_models.sakai (the parabolic closed form). Grid over combined
    slip, lock and anisotropic stiffness. Tolerance 1e-12 of mu F_z: the same
    integrals through different algebra (u_h^2 and S_2 against (1-f)^2 and f^2 (3-2f)).
    """
    fz, mu = 5000.0, 0.75
    ps = sakai_params(100000.0, 70000.0, mu_d_ratio=0.9, mu_l_ratio=0.9)
    pm = modified_params(100000.0, 70000.0, n=2.0, mu0_ratio=0.9, slope=0.0)
    for s in (0.0, 0.003, 0.02, 0.08, 0.25, 0.6, 1.0):
        for tan_a in (0.0, 0.002, 0.02, 0.06, -0.1, 0.5, 1e4):
            a = SAKAI.force(s, tan_a, fz, mu, 3.0, ps)
            b = MODIFIED.force(s, tan_a, fz, mu, 3.0, pm)
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * mu * fz, err_msg=f"s={s} tan_a={tan_a}")


@pytest.mark.parametrize("slip", [(1.0, 0.0), (1.0, -0.7), (0.3, 2.0), (0.0, 1e4)])
def test_modified_full_sliding_force_falls_by_a_times_speed(slip):
    """In full sliding |F| = (mu_0 - a V_slip) F_z: each m/s of sliding speed takes exactly a F_z off.

    Reference: seed section 2.2.2, mu_d = mu_0 - a V_m with a = 0.005 s/m (the
    default). Tolerance rtol 1e-12 and 1e-9 N on the differences (round-off).
    """
    s, tan_a = slip
    fz, mu = 4000.0, 0.8
    p = MODIFIED.defaults(4000.0)
    a = p[4]
    speeds = (0.0, 2.0, 10.0, 25.0, 40.0)
    forces = [resultant(*MODIFIED.force(s, tan_a, fz, mu, v, p)) for v in speeds]
    for v, f in zip(speeds, forces):
        assert f == pytest.approx((p[3] * mu - a * v) * fz, rel=1e-12)
    for (v1, f1), (v2, f2) in zip(zip(speeds, forces), zip(speeds[1:], forces[1:])):
        assert f1 - f2 == pytest.approx(a * (v2 - v1) * fz, abs=1e-9)


def test_modified_partial_sliding_force_falls_with_speed():
    """Where part of the patch slides, a higher sliding speed gives a strictly smaller force;
    where none slides (tiny slip) the speed hardly matters.

    Reference: the model's structure, F = adhesion + mu_d(V) F_z S_n with
    S_n > 0 in partial sliding (docs/tire-sakai.md). Strict inequalities; at
    tiny slip the change is below S_n ~ 1e-9 of the force (tolerance rtol 1e-6).
    """
    fz, mu = 4000.0, 0.8
    p = MODIFIED.defaults(4000.0)
    for s, tan_a in ((0.02, 0.0), (0.0, 0.05), (0.05, 0.05)):
        forces = [resultant(*MODIFIED.force(s, tan_a, fz, mu, v, p)) for v in (0.0, 1.0, 5.0, 20.0)]
        assert all(f1 > f2 for f1, f2 in zip(forces, forces[1:])), (s, tan_a, forces)
    slow, fast = (resultant(*MODIFIED.force(0.0, 1e-6, fz, mu, v, p)) for v in (0.0, 20.0))
    assert fast == pytest.approx(slow, rel=1e-6)


# --------------------------------------------------------------------------- direction


@pytest.mark.parametrize("model", [SAKAI, MODIFIED], ids=lambda m: m.name)
def test_full_sliding_force_opposes_slip_velocity(model):
    """In full sliding the force points against the patch's slip velocity (s u, v).

    Reference: Coulomb friction against the sliding velocity (docs/physics.md:
    derive signs from the physics). The wheel centre moves at (u, v) with
    u = 20 m/s; the kernel passes tan_a = v / sqrt(u^2 + V_REG^2). The force is
    antiparallel to (s, tan_a) to round-off (1e-12 rad), hence to (s u, v) to within
    the regularisation: tan_a = (v / u) c with c = (1 + (V_REG / u)^2)^-1/2, and
    atan(t) - atan(c t) <= (1 - c) / 2 <= (V_REG / u)^2 / 4 = 6.25e-6 rad (1e-12 added for rounding).
    """
    fz, mu, u = 4000.0, 0.8, 20.0
    p = model.defaults(4000.0)
    for s in (0.0, 0.3, 0.7, 1.0):
        for v in (-15.0, -4.0, 3.0, 9.0, 30.0):
            tan_a = v / math.sqrt(u * u + V_REG * V_REG)
            v_slip = math.hypot(s * u, v)
            fx, fy = model.force(s, tan_a, fz, mu, v_slip, p)
            f = resultant(fx, fy)
            for dx, dy, tol in ((s, tan_a, 1e-12), (s * u, v, (V_REG / u) ** 2 / 4 + 1e-12)):
                d = math.hypot(dx, dy)
                angle = math.atan2(abs(fx * dy - fy * dx) / (f * d), -(fx * dx + fy * dy) / (f * d))
                assert angle <= tol, (s, v, angle)


def test_partial_sliding_direction_with_isotropic_stiffness():
    """With K_x = K_y the adhesion stress is along the slip too, so the force opposes (s, tan_a) at any slip.

    Reference: the brush model (both parts along (s, tan_a) when stiffness is
    isotropic, Sakai's original eq. 3 with one K_x). With K_y < K_x the
    adhesion part turns towards the stiffer direction: checked as an
    inequality. Tolerance 1e-12 rad.
    """
    fz, mu = 4000.0, 0.8
    for model, p_iso, p_aniso in ((SAKAI, sakai_params(90000.0), sakai_params(90000.0, 50000.0)),
                                  (MODIFIED, modified_params(90000.0), modified_params(90000.0, 50000.0))):
        for s, tan_a in ((0.01, 0.01), (0.03, 0.01), (0.005, 0.05)):
            fx, fy = model.force(s, tan_a, fz, mu, 0.0, p_iso)
            assert abs(math.atan2(-fy, -fx) - math.atan2(tan_a, s)) < 1e-12
            fx, fy = model.force(s, tan_a, fz, mu, 0.0, p_aniso)
            assert math.atan2(-fy, -fx) < math.atan2(tan_a, s)  # weaker laterally


# --------------------------------------------------------------------------- edges and documentation


@pytest.mark.parametrize("model", [SAKAI, MODIFIED], ids=lambda m: m.name)
def test_continuity_at_the_critical_slip(model):
    """No jump where the last bristle lets go: just below and just above the critical slip the forces agree.

    Reference: the brush model, whose adhesion part vanishes as (1 - f)^2 (u_h^2)
    at the critical slip |K sigma| = (n + 1) mu F_z. Tolerance: the change over
    a slip step of 2e-9 relative is below K |sigma| 2e-9 ~ 1e-5 N; 1e-4 N allows
    round-off.
    """
    fz, mu = 4000.0, 0.8
    p = model.defaults(4000.0)
    n = p[2] if model is MODIFIED else 2.0
    k = p[1]
    t_crit = (n + 1.0) * mu * fz / k
    below = model.force(0.0, t_crit * (1 - 1e-9), fz, mu, 0.0, p)
    above = model.force(0.0, t_crit * (1 + 1e-9), fz, mu, 0.0, p)
    assert np.allclose(below, above, rtol=0, atol=1e-4)
    assert resultant(*above) == pytest.approx(p[3] * mu * fz if model is MODIFIED else p[2] * mu * fz, rel=1e-12)


@pytest.mark.parametrize("model", [SAKAI, MODIFIED], ids=lambda m: m.name)
def test_degenerate_inputs(model):
    """Zero load, zero friction, zero slip speed, huge tan_a, any pressure order: finite, and zero without load.

    Reference: the contract (tire_models/__init__.py). Exact checks.
    """
    orders = (2.0, 2.5, 4.0, 8.0) if model is MODIFIED else (None,)
    for n in orders:
        p = model.defaults(8000.0)
        if n is not None:
            p[2] = n
        for s in (0.0, 1e-12, 0.5, 1.0):
            for tan_a in (0.0, 1e-12, -1e4, 1e4):
                for fz, mu in ((0.0, 0.8), (4000.0, 0.0), (4000.0, 0.8), (1e-9, 1.0)):
                    fx, fy = model.force(s, tan_a, fz, mu, 0.0, p)
                    assert math.isfinite(fx) and math.isfinite(fy)
                    if fz == 0.0 or mu == 0.0:
                        assert fx == 0.0 and fy == 0.0


def test_docs_carry_the_current_parameter_tables():
    """docs/tire-sakai.md shows each model's parameter table as param_table prints it.

    Reference: the ParamSpec declarations (one place declares each parameter;
    the page must not drift from it). Exact text match.
    """
    text = DOCS.read_text()
    for model in (SAKAI, MODIFIED):
        assert param_table(model.params) in text, f"regenerate the {model.name} table in {DOCS.name}"
