"""Tyre models: the plugin contract every tyre model follows.

A tyre model is a :class:`TireModel` registered in the entry-point group
``workbench.tire_models``. Its physics is one scalar function, compiled with
numba, that the post-impact kernel calls at every axle and integration step::

    fx, fy = force(s, tan_a, fz, mu, v_slip, p)

Arguments (SI; forces and stiffnesses are per axle, both tyres together):

``s``
    braking slip ratio of the axle in [0, 1], the seed's S.F / S.R: 0 free
    rolling, 1 locked. Practical definition s = (u - omega R) / u.
``tan_a``
    signed tangent of the slip angle, v / sqrt(u^2 + (0.1 m/s)^2), with (u, v) the
    velocity of the wheel centre in the wheel frame (x along the wheel's heading,
    y to its left). Positive when the wheel slides to its left. It can be huge
    (a wheel sliding sideways at u = 0): the function must stay finite.
``fz``
    normal load of the axle, N (>= 0; zero load gives zero force).
``mu``
    the case's tyre-road friction coefficient, the peak value mu_m. A model
    that needs sliding or locked-wheel friction derives it with ratios that it
    declares as parameters.
``v_slip``
    speed of the contact patch over the road, m/s, sqrt((s u)^2 + v^2), for
    models whose friction depends on sliding speed.
``p``
    float64 array of the model's declared parameters, in declaration order,
    as absolute values for this axle (``per_load`` defaults already resolved).

``force`` must be a module-level ``@numba.njit`` function (``cache=True``
recommended): the kernel is compiled once per tyre model with ``force`` bound
into it as a constant, and reused from numba's cache by the next process
(workbench.physics.specialise). A plugin from any distribution gets the same
treatment; a ``force`` that is a closure cannot be told apart from its source,
so its kernel is compiled in every process instead of cached.

Returns ``(fx, fy)`` in the wheel frame for a wheel travelling forwards:
``fx <= 0`` is the braking force (the kernel turns it against the actual
direction of travel), ``fy`` opposes ``tan_a``. Properties every model must
have are checked by ``tests/test_tire_conformance.py`` over every registered
model: zero force at zero slip, fy odd in the slip angle, resultant never above
mu_m F_z, a locked wheel's force against its sliding direction, continuity
across the adhesion/sliding boundary, finite everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from workbench.errors import InputError, Problem
from workbench.params import ParamSpec
from workbench.registry import suggest

#: regularising speed in the slip-angle denominator sqrt(u^2 + V_REG^2) (docs/physics.md): a wheel moving
#: sideways or standing still keeps a finite slip angle; at |u| = 10 m/s the angle is off by 5e-5 of it
#: (with |u| + V_REG, as before session 38, by 1 %, which bent a locked car's slide by 11 cm at 45 deg)
V_REG = 0.1


@dataclass(frozen=True)
class TireModel:
    name: str
    description: str
    params: tuple[ParamSpec, ...]
    force: object = field(repr=False)  # numba dispatcher, see module docstring
    references: str = ""

    @property
    def param_names(self) -> list[str]:
        return [p.name for p in self.params]

    def defaults(self, static_fz: float) -> np.ndarray:
        """Default parameter vector for an axle of static load ``static_fz`` (N)."""
        return np.array([p.default * (static_fz if p.per_load else 1.0) for p in self.params], dtype=float)

    def check_overrides(self, overrides: dict, *, file: str = "", key: str = "") -> list[Problem]:
        """Problems with a case's override table for this model (names, values)."""
        problems = []
        specs = {p.name: p for p in self.params}
        for name, value in overrides.items():
            where = f"{key}.{name}" if key else name
            if name not in specs:
                problems.append(Problem(file, where, f"unknown parameter of tyre model {self.name!r}"
                                        + suggest(name, list(specs))))
                continue
            values = value if isinstance(value, list) else [value]
            if len(values) not in (1, 2):
                problems.append(Problem(file, where, "give one number (both axles) or [front, rear]"))
                continue
            for v in values:
                msg = specs[name].check(v)
                if msg:
                    problems.append(Problem(file, where, msg))
        return problems

    def resolve(self, overrides: dict, static_fz: tuple[float, float]) -> np.ndarray:
        """Parameter arrays for the front and rear axle, shape (2, n_params).

        ``overrides`` maps declared names to a number (both axles) or a
        ``[front, rear]`` pair; anything else keeps its default.
        """
        problems = self.check_overrides(overrides)
        if problems:
            raise InputError(problems)
        out = np.stack([self.defaults(static_fz[0]), self.defaults(static_fz[1])])
        for j, name in enumerate(self.param_names):
            if name in overrides:
                v = overrides[name]
                out[:, j] = v if not isinstance(v, list) else (v * 2 if len(v) == 1 else v)
        return out

    def evaluate(self, s, tan_a, fz, mu, v_slip=0.0, p=None):
        """Forces for arrays of inputs (broadcast), through the compiled function.

        For plots and tests, not for the hot path. ``p`` defaults to the model's
        defaults at the given ``fz``. Returns arrays ``fx, fy``.
        """
        s, tan_a, fz, mu, v_slip = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (s, tan_a, fz, mu, v_slip)))
        fx = np.empty(s.shape)
        fy = np.empty(s.shape)
        for i in np.ndindex(s.shape):
            pi = self.defaults(float(fz[i])) if p is None else np.asarray(p, dtype=float)
            fx[i], fy[i] = self.force(float(s[i]), float(tan_a[i]), float(fz[i]), float(mu[i]), float(v_slip[i]), pi)
        return fx, fy
