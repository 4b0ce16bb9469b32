"""Ishikawa's impact model (seed section 2.1), behind the impact-model contract.

The physics, its derivation and its sources are in ``workbench/physics/impact.py``
and ``docs/impact-ishikawa.md``. The kernel calls that module's compiled
``impact_kernel`` unchanged, so results are bit for bit those of the workbench
before impact models became plugins (tests/test_impact_models.py checks it).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from workbench.params import ParamSpec
from workbench.physics.impact import impact_kernel, solve_impact

from . import ImpactModel

PARAMS = (
    ParamSpec("e_n", "-", 0.2, (-1.0, 1.0), "normal restitution at the impact centre, g_n' = -e_n g_n (seed eq. 1)",
              quantity="restitution"),
    ParamSpec("e_t", "-", 0.0, (-1.0, 1.0), "tangential restitution, g_t' = -e_t g_t (seed eq. 2)",
              quantity="tangential_restitution"),
)


@nb.njit(cache=True)
def kernel(m, inertia, cg, vel, w, centre, normal, p, data, out_state, out_info):
    impact_kernel(m[0], inertia[0], m[1], inertia[1], cg, vel, w, centre, normal,
                  np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]), out_state, out_info)


def reference(m, inertia, cg, vel, w, centre, normal, p, data=None):
    """The readable numpy solve of workbench.physics.impact."""
    vel, p = np.asarray(vel, dtype=float), np.asarray(p, dtype=float)
    r = solve_impact(m[0], inertia[0], m[1], inertia[1], cg[0], cg[1], vel[:, 0], vel[:, 1],
                     np.asarray(w)[:, 0], np.asarray(w)[:, 1], centre, normal, p[:, 0], p[:, 1])
    return r, {}


MODEL = ImpactModel(
    name="ishikawa",
    description="Ishikawa's instantaneous impulse with normal and tangential restitution at the impact centre "
                "(seed eqs. 1-2); parameters e_n, e_t",
    params=PARAMS,
    kernel=kernel,
    reference=reference,
    references="Ishikawa, SAE 930654 and 940564 (as cited by the seed paper, section 2.1)",
)
