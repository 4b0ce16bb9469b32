"""From a case and candidate parameter vectors to simulated outcomes.

:class:`CaseModel` binds a case to a tyre model and a list of parameter names
(by default the case's ``[parameters]``). :meth:`CaseModel.simulate` takes a
population ``X`` of shape (N, P), values in each name's own unit, and runs the
impact model and the post-impact simulation for all N candidates at once::

    model = CaseModel(case, "gim")
    out = model.simulate(X)            # out.rest: (N, V, 3) x, y (m), yaw (rad)

V is the number of vehicles: 2, or 1 in a one-vehicle case, which has no
impact (its state at t = 0 is the initial state the case gives, or a candidate's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench import registry
from workbench.cases import addressing
from workbench.cases.case import Case
from workbench.errors import InputError, have_none
from workbench.physics.impact import ImpactResult, impact_kernel, impact_kernel_masses
from workbench.physics.numba_cache import compiled_call
from workbench.physics.simulation import effect_offsets, run_batch


@dataclass
class BatchResult:
    """Outcomes of N candidates; vehicle axis (V: 2, or 1 without impact) in case order.

    rest (N, V, 3): CG x, y (m) and yaw (rad) at rest, or at t_max where still moving
    t_rest (N, V): s, NaN where not at rest;  at_rest (N, V) bool
    post_impact (N, V, 6): state at t = 0 after the impulse (global frame); the initial state
    of a one-vehicle case
    impact: ImpactResult with (N,) arrays; None in a one-vehicle case
    samples (N, V, K, 6) at the requested sample times (K = 0 when none)
    """

    rest: np.ndarray
    t_rest: np.ndarray
    at_rest: np.ndarray
    post_impact: np.ndarray
    impact: ImpactResult | None
    samples: np.ndarray

    def post_impact_body_velocity(self) -> np.ndarray:
        """(N, V, 3): vx, vy in each vehicle's frame (m/s) and yaw rate (rad/s) at t = 0."""
        s = self.post_impact
        c, sn = np.cos(s[..., 2]), np.sin(s[..., 2])
        return np.stack([c * s[..., 3] + sn * s[..., 4], -sn * s[..., 3] + c * s[..., 4], s[..., 5]], axis=-1)


class CaseModel:
    """A case, a tyre model and the names of the varied parameters."""

    def __init__(self, case: Case, tire_model: str = "gim", param_names: list[str] | None = None):
        self.case = case
        self.tire = registry.load("tire_models", tire_model)
        self.base = addressing.addressable(case)
        self.param_names = list(case.parameters) if param_names is None else list(param_names)
        unknown = [n for n in self.param_names if n not in self.base]
        if unknown:
            raise InputError([f"unknown parameter {n!r}" + registry.suggest(n, list(self.base)) for n in unknown][0],
                             file=str(case.path))
        # every addressable number as one SI row; a candidate overwrites its own columns
        self.all_names = list(self.base)
        self.column = {n: j for j, n in enumerate(self.all_names)}
        for n in self.all_names:  # one speed, two spellings of its unit: both read the same column
            if n.endswith(".speed_mph"):
                self.column[n] = self.column[n[:-4] + "_kmh"]
        self.base_si = np.array([self.base[n] * addressing.si_factor(n) for n in self.all_names])
        for n in self.all_names:
            if n.endswith(".speed_mph"):
                self.base_si[self.all_names.index(n)] = self.base_si[self.column[n]]
        self.param_columns = np.array([self.column[n] for n in self.param_names], dtype=int)
        self.si = np.array([addressing.si_factor(n) for n in self.param_names])
        vs = case.vehicles
        ids = [v.id for v in vs]
        self.n_vehicles = len(vs)
        col = self.column
        self._cols = {
            "speed": [col[f"{i}.speed_kmh"] for i in ids], "course": [col[f"{i}.course_deg"] for i in ids],
            "yaw_rate": [col[f"{i}.yaw_rate_deg_s"] for i in ids],
            # no impact in a one-vehicle case: its centre and normal columns are never read
            "centre": [col["impact.x"], col["impact.y"]] if case.impact else [], "normal": col.get("impact.normal_deg"),
            "inputs": [[col[f"{i}.{k}"] for k in ("friction", "steer_deg", "slip_front", "slip_rear")] for i in ids],
            "mass": [col[f"{i}.mass"] for i in ids], "inertia": [col[f"{i}.yaw_inertia"] for i in ids],
        }
        self.cg = np.array([[v.impact_state.x, v.impact_state.y] for v in vs])
        self.yaw0 = np.array([v.impact_state.yaw for v in vs])
        self.veh = np.array([[v.mass, v.yaw_inertia, v.cg_to_front_axle, v.cg_to_rear_axle] for v in vs])
        self.fz = np.array([v.static_axle_loads(case.gravity) for v in vs])
        self.tire_p = np.stack([self.tire.resolve(v.tires.get(self.tire.name, {}), tuple(f))
                                for v, f in zip(vs, self.fz)])
        # masses and yaw inertias may be parameters: the static axle loads scale with the mass, and
        # so do the tyre parameters a model declares per newton of load (ParamSpec.per_load; a value
        # the case writes is absolute). resolve() is affine in the load, so the part that scales is
        # its value at twice the load minus its value at the load.
        self.varies_vehicle = bool(set(self.param_columns.tolist()) & set(self._cols["mass"] + self._cols["inertia"]))
        self.tire_dp = np.stack([self.tire.resolve(v.tires.get(self.tire.name, {}), tuple(2 * f))
                                 for v, f in zip(vs, self.fz)]) - self.tire_p
        # declared effects: plugin, and the value-matrix column of each of its parameters
        self.effects = []
        for k, decl in enumerate(case.effects):
            effect = registry.load("effects", decl.name)
            for attr in effect.requires:   # of the vehicles it acts on (a locked wheel of B alone needed
                # A's track width too: session 33's probe; its pack never runs for A)
                missing = [v.id for v in vs if decl.vehicle in (None, v.id) and getattr(v, attr) is None]
                if missing:
                    raise InputError(f"effect {decl.name!r} needs the {attr!r} of every vehicle it acts on; "
                                     f"{have_none(missing)}", file=str(case.path), key=f"effects[{k}]")
            self.effects.append((effect, [col[f"{decl.id}.{n}"] for n in effect.param_names]))
        # which declared effect acts on which vehicle (rows: vehicles, in case order)
        self.effect_on = np.array([[1.0 if d.vehicle in (None, v.id) else 0.0 for d in case.effects] for v in vs])
        # a run's packed effect parameters: their width and where each effect's block starts (eff_off)
        self.packed_width = sum(e.n_packed for e, _ in self.effects)
        self.packed_offsets = effect_offsets([e for e, _ in self.effects], self.packed_width)

    @property
    def x0(self) -> np.ndarray:
        """The values written in the case for the varied parameters (name units)."""
        return np.array([self.base[n] for n in self.param_names], dtype=float)

    def bounds(self) -> np.ndarray:
        """(P, 2) bounds from the case's [parameters]."""
        return np.array([self.case.parameters[n] for n in self.param_names], dtype=float)

    def value_matrix(self, X: np.ndarray) -> np.ndarray:
        """(N, A) every addressable number in SI: the case's value or a column of X."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        v = np.tile(self.base_si, (X.shape[0], 1))
        v[:, self.param_columns] = X * self.si
        return v

    def values(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Every addressable name as an (N,) array in SI (for reports; the hot path uses value_matrix)."""
        v = self.value_matrix(X)
        return {n: v[:, self.column[n]] for n in self.all_names}

    def impact(self, v: np.ndarray) -> tuple[ImpactResult | None, np.ndarray]:
        """Impact model for every candidate of a value matrix; returns the result and post-impact states
        (N, V, 6). A one-vehicle case has no impact: (None, the initial states)."""
        c = self._cols
        n = v.shape[0]
        speed, course = v[:, c["speed"]], v[:, c["course"]]                  # (N, V)
        vel = np.stack([speed * np.cos(course), speed * np.sin(course)], -1)   # (N, V, 2)
        w = np.ascontiguousarray(v[:, c["yaw_rate"]])
        if self.case.impact is None:
            post = np.empty((n, self.n_vehicles, 6))
            post[:, :, 0:2], post[:, :, 2] = self.cg, self.yaw0
            post[:, :, 3:5], post[:, :, 5] = vel, w
            return None, post
        centre = np.ascontiguousarray(v[:, c["centre"]])
        out_state = np.empty((n, 2, 3))
        mass, inertia = v[:, c["mass"]], v[:, c["inertia"]]                   # (N, 2) each
        # the case's impact model (impact_models/), bound on first use: its parameter columns and packed data
        bound = self.__dict__.get("_impact_bound")
        if bound is None:
            import impact_models

            bound = self._impact_bound = impact_models.bind(self.case, self.column)
        if bound.model.name == "ishikawa" and self.varies_vehicle:
            info = np.empty((n, 8))
            e_n, e_t = bound.columns
            impact_kernel_masses(np.ascontiguousarray(mass), np.ascontiguousarray(inertia), self.cg, vel, w, centre,
                                 np.ascontiguousarray(v[:, c["normal"]]), np.ascontiguousarray(v[:, e_n]),
                                 np.ascontiguousarray(v[:, e_t]), out_state, info)
        elif bound.model.name == "ishikawa":  # the original call, bit for bit
            info = np.empty((n, 8))
            (m1, i1), (m2, i2) = self.veh[0, :2], self.veh[1, :2]
            e_n, e_t = bound.columns
            impact_kernel(m1, i1, m2, i2, self.cg, vel, w, centre, np.ascontiguousarray(v[:, c["normal"]]),
                          np.ascontiguousarray(v[:, e_n]), np.ascontiguousarray(v[:, e_t]), out_state, info)
        else:
            info = np.empty((n, 8 + len(bound.model.extras)))
            args = (self.cg, vel, w, centre, np.ascontiguousarray(v[:, c["normal"]]),
                    np.ascontiguousarray(v[:, bound.columns]), bound.data, out_state, info)
            kernel = bound.model.compiled()   # cached under a key that covers the helpers it calls
            if not self.varies_vehicle:
                kernel(np.ascontiguousarray(self.veh[:, 0]), np.ascontiguousarray(self.veh[:, 1]), *args)
            else:  # a plugin's kernel takes one pair of masses: candidate by candidate
                for k in range(n):
                    kernel(np.ascontiguousarray(mass[k]), np.ascontiguousarray(inertia[k]),
                           *(a[k:k + 1] if a is not self.cg and a is not bound.data else a for a in args))
            check_momentum(bound.model.name, mass, vel, out_state)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(info[:, 0] == 0.0, np.inf, np.abs(info[:, 1] / info[:, 0]))
        res = ImpactResult(v1=out_state[:, 0, :2], v2=out_state[:, 1, :2], w1=out_state[:, 0, 2],
                           w2=out_state[:, 1, 2], impulse_n=info[:, 0], impulse_t=info[:, 1],
                           energy_loss=info[:, 2], g_n=info[:, 3], g_t=info[:, 4], g_n_after=info[:, 5],
                           g_t_after=info[:, 6], physical=info[:, 7] > 0.5, impulse_ratio=ratio,
                           extras={name: info[:, 8 + j] for j, name in enumerate(bound.model.extras)} or None)
        post = np.empty((n, 2, 6))
        post[:, :, 0:2] = self.cg
        post[:, :, 2] = self.yaw0
        post[:, :, 3:6] = out_state
        return res, post

    def vehicle_constants(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-run (V N rows, candidate by candidate) vehicle constants [m, I_z, l_f, l_r], static axle
        loads and tyre parameters where masses or inertias are parameters; else the case's (V rows)."""
        if not self.varies_vehicle:
            return self.veh, self.fz, self.tire_p
        n = v.shape[0]
        m = self.n_vehicles * n
        c = self._cols
        veh = np.repeat(self.veh[None], n, axis=0)
        veh[..., 0], veh[..., 1] = v[:, c["mass"]], v[:, c["inertia"]]
        ratio = veh[..., 0] / self.veh[:, 0]                                  # (N, V)
        fz = self.fz * ratio[..., None]
        tire_p = self.tire_p + (ratio - 1.0)[..., None, None] * self.tire_dp
        return veh.reshape(m, 4), fz.reshape(m, 2), tire_p.reshape((m,) + self.tire_p.shape[1:])

    def effect_params(self, v: np.ndarray) -> np.ndarray | None:
        """Packed effect parameters per run, (V N, K), runs ordered candidate by candidate.

        A vehicle an effect does not act on (``effect_on`` 0) gets zeros in that effect's block: its
        hook never runs there, so the values are never read, and skipping the pack halves the
        Python work of a one-vehicle variant (this runs at every evaluation of a diagnosis:
        14 of 127 s profiled in one, benchmarks/bench_mismatch_task.py)."""
        if not self.effects:
            return None
        n = v.shape[0]
        out = np.zeros((n, self.n_vehicles, self.packed_width))
        for k, vehicle in enumerate(self.case.vehicles):
            for e, (effect, cols) in enumerate(self.effects):
                if self.effect_on[k, e] == 0.0:
                    continue
                a = self.packed_offsets[e]
                try:
                    block = np.asarray(effect.pack({name: v[:, c] for name, c in zip(effect.param_names, cols)},
                                                   vehicle, self.case.gravity), dtype=float)
                except (InputError, MemoryError):
                    raise
                except Exception as exc:   # (a misspelt key gave `failed: KeyError: 'Force'`: session 39's probe)
                    raise RuntimeError(f"effect plugin {effect.name!r}: its pack raised {type(exc).__name__}: {exc} "
                                       f"(vehicle {vehicle.id}); repair that plugin") from exc
                if block.size != n * effect.n_packed or not np.isfinite(block).all():
                    # a third party's pack that breaks its own n_packed (a ValueError from reshape, exit 1,
                    # before) or gives NaN from values inside their declared ranges: the plugin is wrong
                    raise InputError(f"effect plugin {effect.name!r}: its pack returned "
                                     + (f"{block.size} values for {n} candidates, not n_packed = {effect.n_packed} "
                                        "per candidate" if block.size != n * effect.n_packed else
                                        "non-finite values for parameters inside their declared ranges")
                                     + f" (vehicle {vehicle.id}); repair that plugin", key="effects")
                out[:, k, a:a + effect.n_packed] = block.reshape(n, effect.n_packed)
        return out.reshape(self.n_vehicles * n, -1)

    def plugins_text(self) -> str:
        """The plugins compiled into this model's runs, for messages: "tyre model 'gim', effects
        'road_grade', impact model 'ishikawa'"."""
        impact = getattr(self.case.impact, "model", None)
        return ", ".join([f"tyre model {self.tire.name!r}"]
                         + ([f"effects {', '.join(repr(eff.name) for eff, _ in self.effects)}"] if self.effects else [])
                         + ([f"impact model {impact!r}"] if impact else []))

    def plugin_fault(self, e: Exception) -> RuntimeError:
        """An exception raised inside the compiled simulation, as a fault naming the plugins compiled into
        it (a tyre force that raised gave `failed: ValueError: tyre blew up`, no name: session 32's
        plugin probe). Exit 1."""
        return RuntimeError(f"{type(e).__name__} raised inside the compiled simulation, which runs "
                            f"{self.plugins_text()}: {e} (this workbench's own compiled code raises no exception, "
                            "so a plugin's is the likely source)")

    def simulate(self, X: np.ndarray, sample_times: np.ndarray | None = None, *, dt: float | None = None,
                 t_max: float | None = None) -> BatchResult:
        """Impact and post-impact simulation of every row of X (N, P); ``dt`` and ``t_max`` default to the
        case's (a run ends at the first step at or past t_max: simulation.n_steps_for)."""
        v = self.value_matrix(X)
        # the compiled calls only (the impact model's kernel, the run): a plugin raising there is named, a fault
        # of numba's cache told apart (and a damaged cache file mended: workbench.physics.numba_cache)
        res, post = compiled_call(lambda: self.impact(v), self.plugin_fault)
        n = post.shape[0]
        inp = v[:, self._cols["inputs"]]                                       # (N, V, 4)
        nv = self.n_vehicles
        m = nv * n
        veh, fz, tire_p = self.vehicle_constants(v)
        packed = self.effect_params(v)   # (the effects' pack: Python, its own exit-2 checks)
        final, t_rest, samples = compiled_call(   # (run_batch's own code raises nothing)
            lambda: run_batch(self.tire, post.reshape(m, 6), veh, inp.reshape(m, 4), fz, tire_p,
                              self.case.dt if dt is None else dt, self.case.t_max if t_max is None else t_max,
                              sample_times, self.case.gravity,
                              [e for e, _ in self.effects], packed, self.effect_on if self.effects else None),
            self.plugin_fault)
        final = final.reshape(n, nv, 6)
        t_rest = t_rest.reshape(n, nv)
        return BatchResult(rest=final[..., :3].copy(), t_rest=t_rest, at_rest=~np.isnan(t_rest), post_impact=post,
                           impact=res, samples=samples.reshape((n, nv) + samples.shape[1:]))


#: relative size of a linear momentum change an impact model's post-impact states may show (rounding: the
#: built-in models keep it to 3e-15, session 34's review)
MOMENTUM_RTOL = 1e-6


def check_momentum(name: str, mass, vel, out_state) -> None:
    """InputError naming a plugin impact model whose post-impact states (N, 2, 3) change the two cars'
    linear momentum sum m v (by more than MOMENTUM_RTOL of sum m (|v| + |v'|); candidates with non-finite states
    aside): the contact forces of an impact are internal, so such a model is broken. A model that gave
    one car 1.5 x its velocity ran as "energy loss 20.8 kJ, physical" (its own figures) while its
    states gained 56.6 kJ (session 34's probe). Where: the Python path (``CaseModel.impact``: simulate,
    the reports, the posterior's derived quantities), not the compiled residual kernel of the fits.
    Energy is left to the model's own ``physical`` (smac allows its integrator 1e-3 of it)."""
    p0, p1 = np.einsum("nv,nvk->nk", mass, vel), np.einsum("nv,nvk->nk", mass, out_state[:, :, :2])
    # both sides' speeds: two cars barely moving and turning keep rounding-level momentum, not 1e280 of it
    scale = np.einsum("nv,nv->n", mass, np.linalg.norm(vel, axis=-1) + np.linalg.norm(out_state[:, :, :2], axis=-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.linalg.norm(p1 - p0, axis=-1) / scale
    bad = np.flatnonzero(np.isfinite(err) & (err > MOMENTUM_RTOL))
    if bad.size:
        k = int(bad[0])
        raise InputError(f"impact model {name!r}: its post-impact states do not keep the cars' linear momentum "
                         f"(it changed by {np.linalg.norm(p1[k] - p0[k]):.4g} N s, {100 * err[k]:.3g} % of "
                         f"sum m (|v| + |v'|), in {bad.size} of {len(err)} candidates): the contact forces of an impact are "
                         "internal; a broken plugin")
