"""A time-step collision in the manner of SMAC: two outlines, a crush-force law, rigid-body motion.

Sources and assumptions: ``docs/impact-smac.md``. In short:

* Each vehicle is a rectangle (length, width, CG at ``cg_to_front_axle +
  front_overhang`` behind the front) moving as a rigid body in the plane.
  During the ~0.1 s of contact the tyre forces are neglected against the crush
  force (tens of kN against a few kN of tyre force): the two-wheel model is not
  run inside the contact, and the post-impact simulation starts from the case's
  impact positions with the velocities at separation.
* Contact starts when the outlines overlap along the impact normal n (the
  separating-axis overlap: vehicle 0's farthest point along n minus vehicle
  1's nearest). From then on the crush depth delta grows at the approach speed,
  along n, of the two bodies' points at the contact point q (the centre of the
  overlap region), so the work of the contact force is exactly the work of the
  crush law per unit width (also when the vehicles turn; in total it is not: a
  contact that widens as it unloads returns more than it stored, ENERGY_RTOL). The contact width
  w is the overlap of the outlines' projections on the tangent t. The force per unit contact width is linear in
  the crush, ``f = k delta`` while loading (``stiffness`` k, N/m per m); on
  unloading it falls along a steeper line ``f = k delta_max - k_u (delta_max -
  delta)`` with ``k_u = k / e^2`` (``restitution`` e), so a centred impact
  returns ``e^2`` of the peak elastic energy: separation speed = e x closing
  speed, and a residual crush ``delta_max (1 - e^2)``.
* The force ``f w`` acts along n at the centre of the overlap region, +n on
  vehicle 1, -n on vehicle 0 (no friction between the vehicles).
* Integration: velocity Verlet with step DT; the vehicles start backed off
  along their velocities until the outlines are MARGIN apart, and the contact
  ends when the unloading force reaches zero.

The residual crush is shared between the vehicles by ``stiffness_share`` (the
part vehicle 0 takes, = k / k_0 for two springs in series). Extras: residual
crush of each vehicle, peak crush, contact duration and contact width at peak.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from workbench.params import ParamSpec

from . import INFO, ImpactModel, result_from

#: integration step (s): about 1/300 of the loading time of a car-to-car contact
DT = 1.0e-4
#: longest contact followed (s); a contact still running then is flagged not physical
MAX_CONTACT = 1.0
#: gap between the outlines at the start (m)
MARGIN = 0.01
#: a contact that returns more kinetic energy than this fraction of the energy before is not
#: physical; why not PHYSICAL_RTOL (1e-9, rounding): velocity Verlet at DT errs by about
#: (omega DT)^2 in energy (1.1e-7 of it in an exactly elastic centred impact, whose flag then
#: depended on the masses: session 29's probe), while the gains of a contact whose width grows as
#: it unloads (an energy source of this force law, docs/impact-smac.md) are percent-sized
ENERGY_RTOL = 1.0e-3

PARAMS = (
    ParamSpec("stiffness", "N/m^2", 1.0e6, (1.0e4, 1.0e8),
              "crush force per unit contact width per unit crush depth, both vehicles in series (loading)"),
    ParamSpec("restitution", "-", 0.1, (0.05, 1.0),
              "restitution of the crush law: unloading slope k / e^2, separation speed e x closing speed"),
    ParamSpec("stiffness_share", "-", 0.5, (0.0, 1.0),
              "part of the residual crush taken by vehicles[0] (k / k_0 for two springs in series)",
              reported_only=True),
)
EXTRAS = ("crush_0", "crush_1", "max_crush", "duration", "contact_width")


def pack(vehicles) -> np.ndarray:
    """(8,) per vehicle: CG to front (m), CG to rear (m), half width (m), yaw at impact (rad)."""
    out = []
    for v in vehicles:
        front = v.cg_to_front_axle + v.front_overhang
        out += [front, v.length - front, v.width / 2.0, v.impact_state.yaw]
    return np.array(out)


@nb.njit(cache=True)
def _extent(px, py, psi, front, rear, half, ux, uy):
    """Min and max of the outline's projection on the unit vector u."""
    ex = math.cos(psi) * ux + math.sin(psi) * uy       # body x axis . u
    ey = -math.sin(psi) * ux + math.cos(psi) * uy      # body y axis . u
    c = px * ux + py * uy
    return c + min(front * ex, -rear * ex) - half * abs(ey), c + max(front * ex, -rear * ex) + half * abs(ey)


@nb.njit(cache=True)
def _contact(pos, psi, geo, nx, ny):
    """Crush depth along n, contact width on t and the contact point (x, y)."""
    tx, ty = -ny, nx
    lo0, hi0 = _extent(pos[0, 0], pos[0, 1], psi[0], geo[0], geo[1], geo[2], nx, ny)
    lo1, hi1 = _extent(pos[1, 0], pos[1, 1], psi[1], geo[4], geo[5], geo[6], nx, ny)
    a0, b0 = _extent(pos[0, 0], pos[0, 1], psi[0], geo[0], geo[1], geo[2], tx, ty)
    a1, b1 = _extent(pos[1, 0], pos[1, 1], psi[1], geo[4], geo[5], geo[6], tx, ty)
    lo, hi = max(a0, a1), min(b0, b1)
    cn, ct = 0.5 * (hi0 + lo1), 0.5 * (lo + hi)
    return hi0 - lo1, max(hi - lo, 0.0), cn * nx + ct * tx, cn * ny + ct * ty


@nb.njit(cache=True)
def kernel(m, inertia, cg, vel, w, centre, normal, p, data, out_state, out_info):
    pos, psi, v, om = np.empty((2, 2)), np.empty(2), np.empty((2, 2)), np.empty(2)
    acc, alp = np.empty((2, 2)), np.empty(2)
    for k in range(vel.shape[0]):
        stiff, e, share = p[k, 0], p[k, 1], p[k, 2]
        k_un = stiff / (e * e)
        nx, ny = math.cos(normal[k]), math.sin(normal[k])
        for i in range(2):
            pos[i, 0], pos[i, 1], psi[i] = cg[i, 0], cg[i, 1], data[4 * i + 3]
            v[i, 0], v[i, 1], om[i] = vel[k, i, 0], vel[k, i, 1], w[k, i]
        closing = -((v[1, 0] - v[0, 0]) * nx + (v[1, 1] - v[0, 1]) * ny)
        delta, width, qx, qy = _contact(pos, psi, data, nx, ny)
        d_max, peak_width, duration, jx, jy, separated = 0.0, 0.0, 0.0, 0.0, 0.0, False
        if closing > 0.0:
            back = (delta + MARGIN) / closing
            for i in range(2):
                pos[i, 0] -= v[i, 0] * back
                pos[i, 1] -= v[i, 1] * back
                psi[i] -= om[i] * back
            f_old = 0.0
            for i in range(2):
                acc[i, 0], acc[i, 1], alp[i] = 0.0, 0.0, 0.0
            steps = int((back + MAX_CONTACT) / DT) + 1
            touched = False
            depth = 0.0
            for _ in range(steps):
                for i in range(2):
                    v[i, 0] += 0.5 * DT * acc[i, 0]
                    v[i, 1] += 0.5 * DT * acc[i, 1]
                    om[i] += 0.5 * DT * alp[i]
                    pos[i, 0] += DT * v[i, 0]
                    pos[i, 1] += DT * v[i, 1]
                    psi[i] += DT * om[i]
                overlap, width, qx, qy = _contact(pos, psi, data, nx, ny)
                if depth > 0.0 or d_max > 0.0:
                    # crush rate: approach speed of the two bodies' points at the contact point, along n
                    ux = v[1, 0] - om[1] * (qy - pos[1, 1]) - v[0, 0] + om[0] * (qy - pos[0, 1])
                    uy = v[1, 1] + om[1] * (qx - pos[1, 0]) - v[0, 1] - om[0] * (qx - pos[0, 0])
                    depth -= DT * (ux * nx + uy * ny)
                elif overlap > 0.0 and width > 0.0:
                    # contact: the outlines overlap along n and on t (overlapping along n alone, cars
                    # passing side by side, a crush of 8 m grew for the whole MAX_CONTACT with no
                    # force: session 33's probe)
                    depth = overlap
                if depth >= d_max:
                    d_max, peak_width = depth, width
                    fw = stiff * depth
                else:
                    fw = max(stiff * d_max - k_un * (d_max - depth), 0.0)
                f = fw * width
                for i in range(2):
                    sign = 1.0 if i == 1 else -1.0
                    acc[i, 0], acc[i, 1] = sign * f * nx / m[i], sign * f * ny / m[i]
                    rx, ry = qx - pos[i, 0], qy - pos[i, 1]
                    alp[i] = sign * f * (rx * ny - ry * nx) / inertia[i]
                    v[i, 0] += 0.5 * DT * acc[i, 0]
                    v[i, 1] += 0.5 * DT * acc[i, 1]
                    om[i] += 0.5 * DT * alp[i]
                jx += 0.5 * DT * (f_old + f) * nx
                jy += 0.5 * DT * (f_old + f) * ny
                f_old = f
                if f > 0.0:
                    touched = True
                    duration += DT
                elif touched:
                    separated = True
                    break
        # outputs: state, INFO at the case's impact centre, extras
        ke_before, ke_after = 0.0, 0.0
        for i in range(2):
            out_state[k, i, 0], out_state[k, i, 1], out_state[k, i, 2] = v[i, 0], v[i, 1], om[i]
            ke_before += 0.5 * m[i] * (vel[k, i, 0] ** 2 + vel[k, i, 1] ** 2) + 0.5 * inertia[i] * w[k, i] ** 2
            ke_after += 0.5 * m[i] * (v[i, 0] ** 2 + v[i, 1] ** 2) + 0.5 * inertia[i] * om[i] ** 2
        tx, ty = -ny, nx
        r0x, r0y = centre[k, 0] - cg[0, 0], centre[k, 1] - cg[0, 1]
        r1x, r1y = centre[k, 0] - cg[1, 0], centre[k, 1] - cg[1, 1]
        gx = vel[k, 1, 0] - w[k, 1] * r1y - vel[k, 0, 0] + w[k, 0] * r0y
        gy = vel[k, 1, 1] + w[k, 1] * r1x - vel[k, 0, 1] - w[k, 0] * r0x
        hx = v[1, 0] - om[1] * r1y - v[0, 0] + om[0] * r0y
        hy = v[1, 1] + om[1] * r1x - v[0, 1] - om[0] * r0x
        loss = ke_before - ke_after
        out_info[k, 0], out_info[k, 1], out_info[k, 2] = jx * nx + jy * ny, jx * tx + jy * ty, loss
        out_info[k, 3], out_info[k, 4] = gx * nx + gy * ny, gx * tx + gy * ty
        out_info[k, 5], out_info[k, 6] = hx * nx + hy * ny, hx * tx + hy * ty
        # the peak crush within the sum of the CGs' distances from their faces along n (at the impact): no
        # share of it can leave both cars short of their CGs beyond that; not per car by stiffness_share,
        # which is reported only and would make this flag depend on a value nothing estimates (review)
        hi0 = _extent(cg[0, 0], cg[0, 1], data[3], data[0], data[1], data[2], nx, ny)[1]
        lo1 = _extent(cg[1, 0], cg[1, 1], data[7], data[4], data[5], data[6], nx, ny)[0]
        within = d_max < (hi0 - (cg[0, 0] * nx + cg[0, 1] * ny)) + ((cg[1, 0] * nx + cg[1, 1] * ny) - lo1)
        out_info[k, 7] = 1.0 if (separated and within and loss >= -ENERGY_RTOL * ke_before) else 0.0
        residual = d_max * (1.0 - e * e)
        out_info[k, 8], out_info[k, 9] = share * residual, (1.0 - share) * residual
        out_info[k, 10], out_info[k, 11], out_info[k, 12] = d_max, duration, peak_width


def _outline(pos, psi, front, rear, half):
    """The four corners (4, 2) of a vehicle's rectangle, global frame."""
    ex, ey = np.array([np.cos(psi), np.sin(psi)]), np.array([-np.sin(psi), np.cos(psi)])
    return np.array([pos + a * ex + b * ey for a in (front, -rear) for b in (half, -half)])


def reference(m, inertia, cg, vel, w, centre, normal, p, data):
    """Readable time stepping (numpy vectors, corners enumerated), one candidate at a time."""
    m, inertia, cg, vel, w, centre, normal, p, data = (np.asarray(x, dtype=float)
                                                       for x in (m, inertia, cg, vel, w, centre, normal, p, data))
    geo = data.reshape(2, 4)
    states, infos = np.empty((len(vel), 2, 3)), np.empty((len(vel), len(INFO) + len(EXTRAS)))
    cross = lambda a, b: a[0] * b[1] - a[1] * b[0]  # noqa: E731
    for k in range(len(vel)):
        stiff, e, share = p[k]
        n = np.array([np.cos(normal[k]), np.sin(normal[k])])
        t = np.array([-n[1], n[0]])
        pos, psi, v, om = cg.copy(), geo[:, 3].copy(), vel[k].copy(), w[k].copy()

        def contact():
            c0 = _outline(pos[0], psi[0], *geo[0, :3])
            c1 = _outline(pos[1], psi[1], *geo[1, :3])
            lo, hi = max((c0 @ t).min(), (c1 @ t).min()), min((c0 @ t).max(), (c1 @ t).max())
            cn = 0.5 * ((c0 @ n).max() + (c1 @ n).min())
            return (c0 @ n).max() - (c1 @ n).min(), max(hi - lo, 0.0), cn * n + 0.5 * (lo + hi) * t

        closing = -(v[1] - v[0]) @ n
        d_max = peak_width = duration = 0.0
        impulse, separated = np.zeros(2), False
        if closing > 0:
            back = (contact()[0] + MARGIN) / closing
            pos -= v * back
            psi -= om * back
            acc, alp, f_old, touched = np.zeros((2, 2)), np.zeros(2), 0.0, False
            depth = 0.0
            for _ in range(int((back + MAX_CONTACT) / DT) + 1):
                v += 0.5 * DT * acc
                om += 0.5 * DT * alp
                pos += DT * v
                psi += DT * om
                overlap, width, q = contact()
                if depth > 0 or d_max > 0:   # crush rate: approach of the bodies' points at q, along n
                    rq = q - pos
                    u = (v[1] + om[1] * np.array([-rq[1, 1], rq[1, 0]])) - (v[0] + om[0] * np.array([-rq[0, 1], rq[0, 0]]))
                    depth -= DT * (u @ n)
                elif overlap > 0 and width > 0:   # the outlines touch: along n and on t
                    depth = overlap
                if depth >= d_max:
                    d_max, peak_width, fw = depth, width, stiff * depth
                else:
                    fw = max(stiff * d_max - stiff / e**2 * (d_max - depth), 0.0)
                f = fw * width
                acc = np.array([-f * n / m[0], f * n / m[1]])
                alp = np.array([cross(q - pos[0], -f * n) / inertia[0], cross(q - pos[1], f * n) / inertia[1]])
                v += 0.5 * DT * acc
                om += 0.5 * DT * alp
                impulse += 0.5 * DT * (f_old + f) * n
                f_old = f
                if f > 0:
                    touched, duration = True, duration + DT
                elif touched:
                    separated = True
                    break
        r = centre[k] - cg
        rp = np.column_stack([-r[:, 1], r[:, 0]])
        g = vel[k, 1] + w[k, 1] * rp[1] - vel[k, 0] - w[k, 0] * rp[0]
        h = v[1] + om[1] * rp[1] - v[0] - om[0] * rp[0]
        ke = lambda vv, ww: 0.5 * np.sum(m * np.sum(vv**2, axis=1)) + 0.5 * np.sum(inertia * ww**2)  # noqa: E731
        loss = ke(vel[k], w[k]) - ke(v, om)
        reach = ((_outline(cg[0], geo[0, 3], *geo[0, :3]) @ n).max() - cg[0] @ n,
                 cg[1] @ n - (_outline(cg[1], geo[1, 3], *geo[1, :3]) @ n).min())   # CG to its face along n
        within = d_max < reach[0] + reach[1]
        physical = separated and within and loss >= -ENERGY_RTOL * ke(vel[k], w[k])
        states[k] = np.column_stack([v, om])
        residual = d_max * (1 - e**2)
        infos[k] = [impulse @ n, impulse @ t, loss, g @ n, g @ t, h @ n, h @ t, float(physical),
                    share * residual, (1 - share) * residual, d_max, duration, peak_width]
    return result_from(states, infos), {x: infos[:, len(INFO) + j] for j, x in enumerate(EXTRAS)}


MODEL = ImpactModel(
    name="smac",
    description="time-step collision in the manner of SMAC: rectangular outlines, linear crush force per unit "
                "contact width with an unloading slope, rigid bodies until separation; parameters stiffness, "
                "restitution, stiffness_share",
    params=PARAMS,
    kernel=kernel,
    reference=reference,
    references="McHenry, SMAC (Simulation Model of Automobile Collisions), Calspan reports for NHTSA, 1970s, "
               "as described by McHenry & McHenry, 'Crash damage analysis' (NAPARS 2004) and the Virtual CRASH "
               "blog 'On the depth of penetration' (2017)",
    extras=EXTRAS,
    pack=pack,
)
