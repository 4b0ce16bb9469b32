"""Planar car-to-car impact with normal and tangential restitution (seed, section 2.1).

The model of the seed (after Ishikawa, SAE papers 930654 and 940564; the
titles were not checked against the papers here) treats each vehicle as a
rigid body in the road plane with three degrees of freedom, and the impact
as instantaneous: one impulse ``P`` acts through the impact centre ``C``, +P
on vehicle 2 and -P on vehicle 1. Two restitution conditions at ``C`` close
the six equations (seed eqs. 1-2, ``e = -after / before``):

    g_n' = -e_n g_n,    g_t' = -e_t g_t

with ``g`` the velocity of ``C`` on vehicle 2 minus the velocity of ``C`` on
vehicle 1, ``n`` the impact normal (pointing from vehicle 1 to vehicle 2) and
``t`` = ``n`` rotated +90 deg. "Approaching" means ``g_n < 0``.

Closed form (docs: docs/physics.md, "Impact model"). With ``r_i = C - CG_i``
and ``r_perp = (-r_y, r_x)``, an impulse ``P`` changes ``g`` by ``W P``, where

    W = (1/m1 + 1/m2) I + r1_perp r1_perp^T / I1 + r2_perp r2_perp^T / I2

so ``P = W^-1 [-(1 + e_n) g_n n - (1 + e_t) g_t t]`` and

    v1' = v1 - P/m1,  v2' = v2 + P/m2,
    w1' = w1 - (r1_perp . P)/I1,  w2' = w2 + (r2_perp . P)/I2.

The kinetic energy lost is ``1/2 (g^T W^-1 g - g'^T W^-1 g')``: the work of
the impulse is ``P . (g + g') / 2`` and ``P = W^-1 (g' - g)`` with ``W``
symmetric.

Known property, not a bug: with ``e_n != e_t`` an eccentric impact can gain
energy and its normal impulse can turn tensile. :class:`ImpactResult` reports
it in ``physical`` instead of hiding it.

Everything is vectorised over a leading candidate axis: an estimator solves a
whole population in one call. ``W`` is 2x2 symmetric with determinant at least
``(1/m1 + 1/m2)^2 > 0``, so its explicit inverse is always defined.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Relative round-off allowed by the `physical` test, so that an elastic impact
#: (energy loss 0) or a plastic one (g_n' = 0) is not flagged for a 1e-16 residue.
PHYSICAL_RTOL = 1e-9


@dataclass(frozen=True)
class ImpactResult:
    """The outcome of :func:`solve_impact` for N candidates (global frame, SI).

    ``impulse_n``/``impulse_t`` are the components along n and t of the
    impulse on vehicle 2 (positive ``impulse_n`` pushes vehicle 2 away from
    vehicle 1); vehicle 1 receives the opposite impulse.
    """

    v1: np.ndarray  #: (N, 2) post-impact CG velocity of vehicle 1, m/s
    v2: np.ndarray  #: (N, 2) post-impact CG velocity of vehicle 2, m/s
    w1: np.ndarray  #: (N,) post-impact yaw rate of vehicle 1, rad/s
    w2: np.ndarray  #: (N,) post-impact yaw rate of vehicle 2, rad/s
    impulse_n: np.ndarray  #: (N,) impulse on vehicle 2 along n, N s
    impulse_t: np.ndarray  #: (N,) impulse on vehicle 2 along t, N s
    energy_loss: np.ndarray  #: (N,) kinetic energy lost, J (negative = gained)
    g_n: np.ndarray  #: (N,) relative velocity at C before, along n, m/s (< 0 approaching)
    g_t: np.ndarray  #: (N,) relative velocity at C before, along t, m/s
    g_n_after: np.ndarray  #: (N,) relative velocity at C after, along n, m/s
    g_t_after: np.ndarray  #: (N,) relative velocity at C after, along t, m/s
    physical: np.ndarray  #: (N,) bool: energy not gained, P_n compressive, separating at C
    impulse_ratio: np.ndarray  #: (N,) |P_t / P_n|, inf where P_n = 0
    #: an impact model's own outputs (ImpactModel.extras, e.g. crash3's crush energy), name -> (N,)
    extras: dict | None = None


def perp(r: np.ndarray) -> np.ndarray:
    """``r`` rotated +90 deg: ``(-r_y, r_x)``; shape (..., 2) -> (..., 2)."""
    r = np.asarray(r, dtype=float)
    return np.stack((-r[..., 1], r[..., 0]), axis=-1)


def point_velocity(v, w, r) -> np.ndarray:
    """Velocity of the body point at ``r`` from the CG: ``v + w r_perp``.

    ``v`` (..., 2) m/s CG velocity, ``w`` (...) rad/s yaw rate, ``r`` (..., 2) m;
    returns (..., 2) m/s, broadcast.
    """
    return np.asarray(v, dtype=float) + np.asarray(w, dtype=float)[..., None] * perp(r)


def approaching(g_n) -> np.ndarray:
    """True where the vehicles approach each other at C: ``g_n = g . n < 0``.

    ``g_n`` is the normal relative velocity (vehicle 2 minus vehicle 1), as in
    :attr:`ImpactResult.g_n`. Where it is not negative there is no impact to
    solve; :func:`solve_impact` still returns the formulas' answer, and with
    ``e_n > 0`` it fails the ``physical`` test (it would not separate).
    """
    return np.asarray(g_n, dtype=float) < 0.0


def _vector(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != 2:
        raise ValueError(f"{name} must have a last axis of length 2 (x, y), got shape {a.shape}")
    return a


def solve_impact(m1, i1, m2, i2, cg1, cg2, v1, v2, w1, w2, centre, normal, e_n, e_t) -> ImpactResult:
    """Post-impact state of two vehicles, for a whole population of candidates.

    Parameters (each broadcastable to a leading candidate shape N; scalars allowed):

    - ``m1, m2`` (N,) kg masses; ``i1, i2`` (N,) kg m^2 yaw moments of inertia;
    - ``cg1, cg2`` (N, 2) m CG positions at impact, global frame;
    - ``v1, v2`` (N, 2) m/s pre-impact CG velocities; ``w1, w2`` (N,) rad/s yaw rates;
    - ``centre`` (N, 2) m impact centre C; ``normal`` (N,) rad angle of n from
      the global x axis, n pointing from vehicle 1 towards vehicle 2;
    - ``e_n, e_t`` (N,) normal and tangential restitution (seed eqs. 1-2).

    Returns an :class:`ImpactResult` whose arrays have the broadcast candidate
    shape (at least 1-D: all-scalar input gives N = 1). No bounds are put on
    the restitution coefficients: the seed searches [-1, 1]; ``physical`` says
    which results make sense.
    """
    m1, i1, m2, i2, w1, w2, normal, e_n, e_t = (
        np.asarray(x, dtype=float) for x in (m1, i1, m2, i2, w1, w2, normal, e_n, e_t)
    )
    cg1, cg2, v1, v2, centre = (
        _vector(x, name) for x, name in ((cg1, "cg1"), (cg2, "cg2"), (v1, "v1"), (v2, "v2"), (centre, "centre"))
    )
    for x, name in ((m1, "m1"), (m2, "m2"), (i1, "i1"), (i2, "i2")):
        if not np.all((x > 0) & np.isfinite(x)):
            raise ValueError(f"{name} must be positive and finite")

    shape = np.broadcast_shapes(
        m1.shape, i1.shape, m2.shape, i2.shape, w1.shape, w2.shape, normal.shape, e_n.shape, e_t.shape,
        cg1.shape[:-1], cg2.shape[:-1], v1.shape[:-1], v2.shape[:-1], centre.shape[:-1],
    )
    shape = shape if shape else (1,)
    vec = shape + (2,)
    m1, i1, m2, i2, w1, w2, normal, e_n, e_t = (
        np.broadcast_to(x, shape) for x in (m1, i1, m2, i2, w1, w2, normal, e_n, e_t)
    )
    cg1, cg2, v1, v2, centre = (np.broadcast_to(x, vec) for x in (cg1, cg2, v1, v2, centre))

    n = np.stack((np.cos(normal), np.sin(normal)), axis=-1)
    t = perp(n)
    r1p = perp(centre - cg1)
    r2p = perp(centre - cg2)

    g = point_velocity(v2, w2, centre - cg2) - point_velocity(v1, w1, centre - cg1)
    g_n = np.sum(g * n, axis=-1)
    g_t = np.sum(g * t, axis=-1)

    # W (symmetric 2x2) and its explicit inverse, element by element.
    a = 1.0 / m1 + 1.0 / m2
    w_xx = a + r1p[..., 0] ** 2 / i1 + r2p[..., 0] ** 2 / i2
    w_yy = a + r1p[..., 1] ** 2 / i1 + r2p[..., 1] ** 2 / i2
    w_xy = r1p[..., 0] * r1p[..., 1] / i1 + r2p[..., 0] * r2p[..., 1] / i2
    det = w_xx * w_yy - w_xy**2  # >= a^2 > 0: W = a I + positive semidefinite terms

    def inv_w(b: np.ndarray) -> np.ndarray:
        return np.stack(
            ((w_yy * b[..., 0] - w_xy * b[..., 1]) / det, (w_xx * b[..., 1] - w_xy * b[..., 0]) / det), axis=-1
        )

    dg = -((1.0 + e_n) * g_n)[..., None] * n - ((1.0 + e_t) * g_t)[..., None] * t
    p = inv_w(dg)

    v1_after = v1 - p / m1[..., None]
    v2_after = v2 + p / m2[..., None]
    w1_after = w1 - np.sum(r1p * p, axis=-1) / i1
    w2_after = w2 + np.sum(r2p * p, axis=-1) / i2

    # The after-state is measured on the new velocities, not set to -e g, so that
    # g_n_after and g_t_after check the solve rather than restate its target.
    g_after = point_velocity(v2_after, w2_after, centre - cg2) - point_velocity(v1_after, w1_after, centre - cg1)
    g_n_after = np.sum(g_after * n, axis=-1)
    g_t_after = np.sum(g_after * t, axis=-1)

    e_rel_before = 0.5 * np.sum(g * inv_w(g), axis=-1)  # energy of the relative motion at C
    energy_loss = e_rel_before - 0.5 * np.sum(g_after * inv_w(g_after), axis=-1)

    impulse_n = np.sum(p * n, axis=-1)
    impulse_t = np.sum(p * t, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        impulse_ratio = np.where(impulse_n == 0.0, np.inf, np.abs(impulse_t / impulse_n))

    p_size = np.hypot(impulse_n, impulse_t)
    g_size = np.hypot(g_n, g_t)
    physical = (
        (energy_loss >= -PHYSICAL_RTOL * e_rel_before)
        & (impulse_n >= -PHYSICAL_RTOL * p_size)
        & (g_n_after >= -PHYSICAL_RTOL * g_size)
    )

    return ImpactResult(
        v1=v1_after,
        v2=v2_after,
        w1=w1_after,
        w2=w2_after,
        impulse_n=impulse_n,
        impulse_t=impulse_t,
        energy_loss=energy_loss,
        g_n=g_n,
        g_t=g_t,
        g_n_after=g_n_after,
        g_t_after=g_t_after,
        physical=physical,
        impulse_ratio=impulse_ratio,
    )


# ----------------------------------------------------------------------------
# The hot path: the same closed form compiled, one loop over candidates.
# solve_impact above is the readable reference; tests/test_model.py checks that
# the two agree. Estimators evaluate one candidate at a time (Box's complex),
# where numpy's per-call overhead on arrays of length 1 would cost more than
# the whole post-impact simulation.

import numba as _nb  # noqa: E402


@_nb.njit(cache=True, inline="always")
def impact_one(m1, i1, m2, i2, cg, v1x, v1y, w1, v2x, v2y, w2, cx, cy, normal, e_n, e_t):
    """One candidate's impact, scalars in and out (the compiled evaluation calls it directly).

    cg (2, 2) CG positions (vehicle, xy); pre-impact CG velocities and yaw
    rates; impact centre (cx, cy); normal angle (rad); restitutions. Returns
    post-impact (v1x, v1y, w1, v2x, v2y, w2) and (impulse_n, impulse_t,
    energy_loss, g_n, g_t, g_n_after, g_t_after, physical).
    """
    a = 1.0 / m1 + 1.0 / m2
    nx, ny = math.cos(normal), math.sin(normal)
    tx, ty = -ny, nx
    r1x, r1y = cx - cg[0, 0], cy - cg[0, 1]
    r2x, r2y = cx - cg[1, 0], cy - cg[1, 1]
    p1x, p1y = -r1y, r1x
    p2x, p2y = -r2y, r2x
    gx = v2x + w2 * p2x - v1x - w1 * p1x
    gy = v2y + w2 * p2y - v1y - w1 * p1y
    gn = gx * nx + gy * ny
    gt = gx * tx + gy * ty
    wxx = a + p1x * p1x / i1 + p2x * p2x / i2
    wyy = a + p1y * p1y / i1 + p2y * p2y / i2
    wxy = p1x * p1y / i1 + p2x * p2y / i2
    det = wxx * wyy - wxy * wxy
    bx = -(1.0 + e_n) * gn * nx - (1.0 + e_t) * gt * tx
    by = -(1.0 + e_n) * gn * ny - (1.0 + e_t) * gt * ty
    px = (wyy * bx - wxy * by) / det
    py = (wxx * by - wxy * bx) / det
    u1x, u1y = v1x - px / m1, v1y - py / m1
    u2x, u2y = v2x + px / m2, v2y + py / m2
    q1 = w1 - (p1x * px + p1y * py) / i1
    q2 = w2 + (p2x * px + p2y * py) / i2
    hx = u2x + q2 * p2x - u1x - q1 * p1x
    hy = u2y + q2 * p2y - u1y - q1 * p1y
    e_before = 0.5 * (gx * (wyy * gx - wxy * gy) + gy * (wxx * gy - wxy * gx)) / det
    e_after = 0.5 * (hx * (wyy * hx - wxy * hy) + hy * (wxx * hy - wxy * hx)) / det
    loss = e_before - e_after
    pn = px * nx + py * ny
    pt = px * tx + py * ty
    gn_after = hx * nx + hy * ny
    gt_after = hx * tx + hy * ty
    physical = (loss >= -PHYSICAL_RTOL * e_before) and (pn >= -PHYSICAL_RTOL * math.hypot(pn, pt)) \
        and (gn_after >= -PHYSICAL_RTOL * math.hypot(gn, gt))
    return (u1x, u1y, q1, u2x, u2y, q2), (pn, pt, loss, gn, gt, gn_after, gt_after, physical)


@_nb.njit(cache=True)
def impact_kernel(m1, i1, m2, i2, cg, vel, w, centre, normal, e_n, e_t, out_state, out_info):
    """Post-impact states for N candidates.

    cg (2, 2) CG positions (vehicle, xy), constant; vel (N, 2, 2) pre-impact CG
    velocities; w (N, 2) yaw rates; centre (N, 2); normal, e_n, e_t (N,).
    Writes out_state (N, 2, 3): post-impact VX, VY, R per vehicle, and
    out_info (N, 8): impulse_n, impulse_t, energy_loss, g_n, g_t, g_n_after, g_t_after, physical (0/1).
    """
    for k in range(vel.shape[0]):
        post, info = impact_one(m1, i1, m2, i2, cg, vel[k, 0, 0], vel[k, 0, 1], w[k, 0], vel[k, 1, 0],
                                vel[k, 1, 1], w[k, 1], centre[k, 0], centre[k, 1], normal[k], e_n[k], e_t[k])
        out_state[k, 0, 0], out_state[k, 0, 1], out_state[k, 0, 2] = post[0], post[1], post[2]
        out_state[k, 1, 0], out_state[k, 1, 1], out_state[k, 1, 2] = post[3], post[4], post[5]
        out_info[k, 0], out_info[k, 1], out_info[k, 2] = info[0], info[1], info[2]
        out_info[k, 3], out_info[k, 4], out_info[k, 5], out_info[k, 6] = info[3], info[4], info[5], info[6]
        out_info[k, 7] = 1.0 if info[7] else 0.0


@_nb.njit(cache=True)
def impact_kernel_masses(mass, inertia, cg, vel, w, centre, normal, e_n, e_t, out_state, out_info):
    """As :func:`impact_kernel`, with each candidate's own masses and yaw inertias (N, 2): where they
    are parameters (nuisances of the reconstruction, docs/case-format.md)."""
    for k in range(vel.shape[0]):
        impact_kernel(mass[k, 0], inertia[k, 0], mass[k, 1], inertia[k, 1], cg, vel[k:k + 1], w[k:k + 1],
                      centre[k:k + 1], normal[k:k + 1], e_n[k:k + 1], e_t[k:k + 1], out_state[k:k + 1],
                      out_info[k:k + 1])
