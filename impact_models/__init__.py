"""Impact models: the plugin contract every car-to-car impact model follows.

An impact model is an :class:`ImpactModel` registered in the entry-point group
``workbench.impact_models``. It turns the pre-impact state of two vehicles into
their post-impact state, for a whole batch of candidates at once. Every model
reads the same input and writes the same output, so a case, an estimator or a
study can swap one for another by name.

Input (SI, global frame; vehicle 0 = ``vehicles[0]`` of the case):

``m`` (2,) kg masses; ``inertia`` (2,) kg m^2 yaw moments of inertia;
``cg`` (2, 2) m CG positions at impact (vehicle, xy);
``vel`` (N, 2, 2) m/s pre-impact CG velocities; ``w`` (N, 2) rad/s yaw rates;
``centre`` (N, 2) m impact centre C; ``normal`` (N,) rad angle of the impact
normal n from the x axis, n pointing from vehicle 0 towards vehicle 1;
``p`` (N, P) the model's declared parameters, in declaration order, in SI
(a ``_deg`` parameter in radians: :func:`si_factor` of the name);
``data`` (D,) float64 per-case constants the model packs from the case's
vehicles with :attr:`ImpactModel.pack` (crush energies, outlines); empty for
models that need none.

Output, written by the kernel into arrays the caller allocates:

``out_state`` (N, 2, 3): post-impact VX, VY (m/s) and yaw rate (rad/s) per vehicle;
``out_info`` (N, 8 + len(extras)): :data:`INFO` (impulse on vehicle 1 along n
and t, N s; kinetic energy lost, J; relative velocity of C along n and t before
and after, m/s; physical 0/1), then the model's own :attr:`ImpactModel.extras`.

:meth:`ImpactModel.solve` wraps this in the :class:`ImpactResult` of
``workbench.physics.impact``. The kernel is a numba ``njit(cache=True)``
function of arrays and numbers only (no function objects at run time), so a
process reuses the compiled code from numba's cache. ``reference`` is a plain
readable solve of the same physics with the same signature minus the output
arrays, returning ``(ImpactResult, extras dict)``; tests/test_impact_models.py
checks the kernel against it for every registered model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from workbench.cases.addressing import si_factor
from workbench.errors import InputError, Problem, have_none
from workbench.params import ParamSpec
from workbench.physics.impact import ImpactResult
from workbench.registry import suggest

#: the registered models in the order tables and figures show them (others follow alphabetically)
ORDER = ("ishikawa", "impulse", "crash3", "smac")
#: the first columns of out_info, in order
INFO = ("impulse_n", "impulse_t", "energy_loss", "g_n", "g_t", "g_n_after", "g_t_after", "physical")


def _no_data(vehicles) -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True)
class ImpactModel:
    name: str
    description: str
    params: tuple[ParamSpec, ...]
    kernel: object = field(repr=False)      # numba dispatcher, see the module docstring
    reference: object = field(repr=False)   # plain Python/numpy solve, same physics
    references: str = ""
    extras: tuple[str, ...] = ()            # names of out_info columns after INFO
    requires: tuple[str, ...] = ()          # Vehicle attributes pack needs (e.g. "crush")
    pack: object = field(default=_no_data, repr=False)  # vehicles -> data (D,)

    @property
    def param_names(self) -> list[str]:
        return [p.name for p in self.params]

    @property
    def defaults(self) -> dict[str, float]:
        """Every declared parameter at its declared default, in its name's unit."""
        return {p.name: float(p.default) for p in self.params}

    def si_row(self, values: dict | None = None) -> np.ndarray:
        """(P,) the parameters in SI, kernel order: ``values`` (names' units) over the declared defaults."""
        vals = {**self.defaults, **(values or {})}
        return np.array([vals[n] * si_factor(n) for n in self.param_names], dtype=float)

    def compiled(self):
        """The kernel as the residual kernel compiles it (workbench.physics.simulation._plugin_copy):
        cached under a fingerprint of its file and of every compiled helper it calls, so an edit of
        a helper in another file (impact_models/_rigid.py) compiles it anew. Calling ``kernel``
        itself would use numba's own cache, which checks the kernel's file alone and kept the old
        helper's code (session 29's probe)."""
        from workbench.physics.simulation import _plugin_copy

        return _plugin_copy(self.kernel, self.name)

    def solve(self, m, inertia, cg, vel, w, centre, normal, p, data=None) -> tuple[ImpactResult, dict]:
        """Run the compiled kernel on a batch; returns the ImpactResult and the extras as (N,) arrays."""
        vel = np.ascontiguousarray(vel, dtype=float)
        n = vel.shape[0]
        p = np.ascontiguousarray(np.broadcast_to(np.asarray(p, dtype=float), (n, len(self.params))))
        data = np.zeros(0) if data is None else np.ascontiguousarray(data, dtype=float)
        out_state = np.empty((n, 2, 3))
        out_info = np.empty((n, len(INFO) + len(self.extras)))
        self.compiled()(np.asarray(m, dtype=float), np.asarray(inertia, dtype=float),
                    np.ascontiguousarray(cg, dtype=float), vel, np.ascontiguousarray(w, dtype=float),
                    np.ascontiguousarray(centre, dtype=float), np.ascontiguousarray(normal, dtype=float),
                    p, data, out_state, out_info)
        return result_from(out_state, out_info), {k: out_info[:, len(INFO) + j] for j, k in enumerate(self.extras)}


def result_from(out_state: np.ndarray, out_info: np.ndarray) -> ImpactResult:
    """The ImpactResult of a kernel's output arrays (views, no copies)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(out_info[:, 0] == 0.0, np.inf, np.abs(out_info[:, 1] / out_info[:, 0]))
    return ImpactResult(v1=out_state[:, 0, :2], v2=out_state[:, 1, :2], w1=out_state[:, 0, 2],
                        w2=out_state[:, 1, 2], impulse_n=out_info[:, 0], impulse_t=out_info[:, 1],
                        energy_loss=out_info[:, 2], g_n=out_info[:, 3], g_t=out_info[:, 4],
                        g_n_after=out_info[:, 5], g_t_after=out_info[:, 6], physical=out_info[:, 7] > 0.5,
                        impulse_ratio=ratio)


@dataclass(frozen=True)
class BoundImpact:
    """An impact model bound to one case: where its parameters sit in a value matrix, and its data."""

    model: ImpactModel
    columns: np.ndarray   # (P,) value-matrix columns of the declared parameters (SI values)
    data: np.ndarray      # (D,) packed per-case constants


def bind(case, column: dict[str, int]) -> BoundImpact:
    """Bind ``case.impact.model`` to a value-matrix column map (``CaseModel.column``)."""
    from workbench import registry

    model = registry.load("impact_models", case.impact.model)
    cols = np.array([column[n] for n in model.param_names], dtype=int)
    return BoundImpact(model, cols, np.ascontiguousarray(model.pack(case.vehicles), dtype=float))


def use(case, name: str | None, values: dict | None = None, bounds: dict | None = None, truth: dict | None = None):
    """The case with impact model ``name`` and its parameters (``--impact-model``, the experiment runner).

    ``name`` None, or the case's own model with nothing else given, returns the
    case unchanged. Otherwise the case's impact parameters become the model's
    declared ones at ``values`` (default: the declared defaults). Estimated
    parameters follow the model: the names of the old model's parameters leave
    [parameters], [priors] and [truth]; the new model's parameters are
    estimated over ``bounds`` (name -> (low, high); a name not in it is held at
    its value) or, where ``bounds`` is None, over their declared bounds, when
    the case estimated any of the old model's. ``truth`` (name -> value) gives
    the new parameters' [truth] (an artificial study), else they have none.

    An unknown name or a model whose required vehicle data (crush profiles) the
    case lacks is an InputError naming ``--impact-model``.
    """
    import dataclasses

    from workbench import registry

    if name is None:
        return case
    if case.impact is None:
        raise InputError(f"a one-vehicle case has no impact: --impact-model {name} does not apply",
                         file=str(case.path), key="--impact-model")
    if name == case.impact.model and values is None and bounds is None and truth is None:
        return case
    known = registry.names("impact_models")
    if name not in known:
        raise InputError(f"unknown impact model {name!r}" + suggest(name, known), key="--impact-model")
    model = registry.load("impact_models", name)
    missing = [v.id for v in case.vehicles for attr in model.requires if getattr(v, attr) is None]
    if missing:
        raise InputError(f"impact model {name!r} needs every vehicle's [vehicles.{model.requires[0]}] table; "
                         f"{have_none(missing)}", file=str(case.path), key="--impact-model")
    old = set(case.impact.params)
    specs = {p.name: p for p in model.params}
    problems = [Problem(str(case.path), f"--impact-model {name}: {k}", "not a parameter of impact model "
                        f"{name!r}" + suggest(k, list(specs))) for k in {**(values or {}), **(bounds or {})}
                if k not in specs]
    problems += [Problem(str(case.path), f"--impact-model {name}: {k}", msg) for k, v in (values or {}).items()
                 if k in specs and (msg := specs[k].check(v))]
    if problems:
        raise InputError(problems)
    params = {**model.defaults, **{k: float(v) for k, v in (values or {}).items()}}
    if bounds is None:
        # the declared ones, but a parameter that moves nothing (smac's crush share) is held: it was
        # estimated and reported at an arbitrary value (session 33's probe)
        bounds = {p.name: p.bounds for p in model.params if not p.reported_only} if old & set(case.parameters) else {}
    parameters = {k: v for k, v in case.parameters.items() if k not in old}
    parameters = {**{k: tuple(map(float, bounds[k])) for k in specs if k in bounds}, **parameters}
    priors = {k: v for k, v in case.priors.items() if k not in old}
    kept = {k: v for k, v in case.truth.items() if k not in old}
    given = {k: float(truth[k]) for k in specs if k in bounds and k in (truth or {})}  # estimated names only
    truth = {**given, **kept} if case.truth else {}
    impact = dataclasses.replace(case.impact, model=name, params=params)
    return dataclasses.replace(case, impact=impact, parameters=parameters, priors=priors, truth=truth)
