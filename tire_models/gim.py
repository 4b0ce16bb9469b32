"""Gim's tyre model (University of Arizona tyre), planar form: camber zero.

Gim's model is a brush model: a parabolic contact pressure, tread elements that
stick to the road from the leading edge of the patch until their elastic
force reaches the local friction limit, and slide from there to the trailing
edge. Its closed forms (seed section 2.2.3, eqs. 12-13 and 18-20; Gim and
Nikravesh Part 2) with the camber angle set to zero (S_gamma = 0, so the seed's
B_2 = 0, the camber terms vanish and mu^(m) = mu):

    S_s = s                     braking slip ratio (u - omega R) / u, in [0, 1]
    S_a = |tan alpha|           lateral slip ratio in braking (not (1 - S_s) tan alpha)
    S   = sqrt(S_s^2 + S_a^2)   comprehensive slip ratio
    mu(S) = mu_m [1 + (r - 1) min(S, 1)]          r = full_slip_friction_ratio
    l_n = max(0, 1 - sqrt((C_s S_s)^2 + (C_a S_a)^2) / (3 mu(S) F_z))
    |F_x| = C_s S_s l_n^2 + mu(S) F_z (S_s / S) (1 - 3 l_n^2 + 2 l_n^3)
    |F_y| = C_a S_a l_n^2 + mu(S) F_z (S_a / S) (1 - 3 l_n^2 + 2 l_n^3)

l_n is the adhesion length over the patch length (the seed's "J_n" in its eqs.
23 and 25 is this l_n; S_n = 1 - l_n). The first term of each force is the
adhesion region's elastic force, the second the sliding region's friction,
which acts along the slip direction: mu_x = mu S_s / S, mu_y = mu S_a / S split
the sliding friction into its components. At l_n = 0 (the whole patch slides,
the seed's case 2, eqs. 19-20) both reduce to mu(S) F_z along the slip
direction, so the force is continuous across the adhesion/sliding boundary.
Pure slip gives the cubic of the brush model with parabolic pressure,
mu F_z [1 - (1 - theta)^3], theta = C S / (3 mu F_z) (Fiala; Pacejka, "Tire and
Vehicle Dynamics", ch. 3). The adhesion force has magnitude
3 mu F_z l_n^2 (1 - l_n) and the sliding force mu F_z (1 - 3 l_n^2 + 2 l_n^3),
so the resultant never exceeds mu(S) F_z (1 - l_n^3) <= mu_m F_z.

Slip definitions. Gim distinguishes braking and traction. In braking the
longitudinal and lateral slip velocities are both divided by the wheel's
forward speed: S_s = (u - omega R)/u and S_a = |tan alpha| = |v/u|; in traction
both are divided by the rolling speed omega R, which makes the lateral slip
(1 - S_s)|tan alpha|. FunctionBay's RecurDyn manual, which implements Gim's
model, states exactly this (RecurDyn Help, Tire, 41.2.2 "Slip Ratio & Friction",
eqs. 41.16-41.19: S_a = |tan alpha| during braking, (1 - S_s)|tan alpha| during
traction). This kernel gets a braking slip ratio s in [0, 1] (the seed's S.F,
S.R; the simulator has no wheel-spin state), so only the braking definition is
used; s outside [0, 1] is clipped. The contact patch slides over the road with
velocity (s u, v), i.e. along (S_s, tan alpha): a locked wheel slides along
(1, tan alpha).

Friction. RecurDyn's UA-tire parameters (Help 41.2.7, tyre property file)
carry two friction coefficients, U0 "at zero slip" and U1 "for the full slip
case". Here U0 is the case's peak friction mu_m and U1 = r mu_m, interpolated
linearly in the comprehensive slip ratio and held at U1 from S = 1 on. That
linear law is this module's reading: the excerpts of the UA-tire documentation
found did not show the interpolation formula. Its corner at S = 1 (45 deg in
pure side slip) leaves the force continuous but not smooth there. MSC's UA-Tire
limits the slip angle to 45 deg "for realistic tire forces"; a car sliding
sideways needs the whole range to 90 deg, so mu is held at U1 beyond S = 1.
With r = 1 it is the single-friction model of the seed. A locked wheel (S >= 1) has mu = r mu_m, the
lock friction mu_L, and the whole patch slides (l_n = 0) whenever
C_s >= 3 r mu_m F_z, which holds with a wide margin for any real tyre
(C_s ~ 20 F_z); with a stiffness overridden below that a locked wheel would
keep an adhesion region, an artefact of the practical-slip normalisation.

Signs follow the physics, not the seed's text: the force opposes the patch's
sliding, fx <= 0 (braking, the kernel turns it against the direction of travel)
and fy opposite to tan_a (RecurDyn Help 41.2.4.2 likewise writes
F_x = -sign(S) F_xi, F_y = -sign(alpha) F_eta). ``v_slip`` is not used: the
friction of this model depends on slip, not on sliding speed.

Not modelled: camber (the C_gamma S_gamma terms and the B_2 case split of eqs.
13 and 18), the self-aligning torque (eqs. 14-17, 21-22: not part of the
kernel's contract), rolling resistance, relaxation lengths, traction slip.

Sources: G. Gim and P. E. Nikravesh, "An analytical model of pneumatic tyres
for vehicle dynamic simulations", Int. J. Vehicle Design, Part 1: Pure slips,
11(6):589-618 (1990); Part 2: Comprehensive slips, 12(1):19-39 (1991); Part 3:
Validation, 12:217-228 (1991); G. Gim, PhD thesis, University of Arizona
(1988), the reference of MSC Adams' "UA-Tire" documentation; FunctionBay,
RecurDyn Help, Tire chapter 41.2 (2024); the seed paper's section 2.2.3;
docs/physics.md for the typical stiffness values.
"""

from __future__ import annotations

import math

import numba

from tire_models import TireModel
from workbench.params import ParamSpec

#: |tan alpha| is capped here (90 deg minus 1e-12 rad) so that an infinite
#: input still gives a finite slip direction; no finite input is affected
TAN_ALPHA_MAX = 1e12

PARAMS = (
    ParamSpec(
        name="longitudinal_stiffness",
        unit="N per unit slip",
        default=20.0,
        bounds=(5.0e3, 5.0e6),
        meaning="C_s: braking force per unit slip ratio at zero slip, per axle "
                "(docs/physics.md: 19-22 x F_z for passenger cars)",
        per_load=True,
    ),
    ParamSpec(
        name="cornering_stiffness",
        unit="N per unit slip",
        default=17.0,
        bounds=(5.0e3, 5.0e6),
        meaning="C_alpha: side force per unit tan(slip angle) at zero slip, per axle "
                "(docs/physics.md: 15-22 x F_z per rad)",
        per_load=True,
    ),
    ParamSpec(
        name="full_slip_friction_ratio",
        unit="-",
        default=0.8,
        bounds=(0.3, 1.0),
        meaning="friction at full slip (locked or sliding sideways) over the peak mu; "
                "RecurDyn's UA-tire U1/U0 (its sample tyre: 0.8/1.0)",
    ),
)


@numba.njit(cache=True)
def force(s, tan_a, fz, mu, v_slip, p):
    """Axle force ``(fx, fy)`` in the wheel frame; see the module docstring.

    Written without early returns: both regimes (adhesion and full sliding) and
    the no-force case are computed and the one that applies is selected, and the
    parameters are read before any condition, so that the compiler can turn the
    conditions into selects and vectorise the kernel's lanes
    (workbench/physics/lanes.py). The numbers are those of the branching form.
    """
    c_s, c_a, ratio = p[0], p[1], p[2]
    ss = min(max(s, 0.0), 1.0)
    sa = min(abs(tan_a), TAN_ALPHA_MAX)
    slip = math.sqrt(ss * ss + sa * sa)
    # no load, no friction or no slip: no force (also where fz or mu is NaN); the divisors are then
    # replaced by 1 so that the plain-Python function (the reference path's) does not divide by zero
    acting = fz > 0.0 and mu > 0.0 and slip != 0.0
    f_max = mu * (1.0 + (ratio - 1.0) * min(slip, 1.0)) * fz
    limit = 3.0 * f_max if acting else 1.0
    slip_d = slip if acting else 1.0
    elastic_x = c_s * ss
    elastic_y = c_a * sa
    l_n = 1.0 - math.sqrt(elastic_x * elastic_x + elastic_y * elastic_y) / limit
    l2 = l_n * l_n
    sliding = f_max * (1.0 - 3.0 * l2 + 2.0 * l2 * l_n) / slip_d
    adhesion = l_n > 0.0  # else the whole patch slides
    fx = elastic_x * l2 + sliding * ss if adhesion else f_max * ss / slip_d
    fy = elastic_y * l2 + sliding * sa if adhesion else f_max * sa / slip_d
    fx = -fx if acting else 0.0
    fy = (-fy if tan_a >= 0.0 else fy) if acting else 0.0
    return fx, fy


MODEL = TireModel(
    name="gim",
    description="Gim's brush model (UA-Tire): adhesion and sliding regions, parabolic pressure, "
                "combined slip, camber zero",
    params=PARAMS,
    force=force,
    references="Gim & Nikravesh, Int. J. Vehicle Design 11(6):589-618 (1990), 12(1):19-39 and "
               "12:217-228 (1991); FunctionBay RecurDyn Help 41.2 (UA tire); seed section 2.2.3",
)
