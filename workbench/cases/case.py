"""Case files (``docs/case-format.md``, format 1) as typed objects.

Everything inside a :class:`Case` is SI (m, kg, s, rad, m/s); degrees and km/h
exist only in the file and in parameter names (``A.steer_deg``), converted at
the edge by :mod:`workbench.physics.model`. ``load_case`` validates the whole file
before anything runs and raises :class:`~workbench.errors.InputError` with one
:class:`~workbench.errors.Problem` per fault (file, key, reason).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np



@dataclass(frozen=True)
class ImpactState:
    """A vehicle's state at t = 0, just before the impulse (global frame); in a one-vehicle case,
    which has no impact, the car's initial state ([vehicles.initial_state])."""

    x: float
    y: float
    yaw: float          # rad
    speed: float        # m/s, CG speed
    course: float       # rad, direction of the CG velocity
    yaw_rate: float     # rad/s


@dataclass(frozen=True)
class PreImpact:
    """Where the approach started; it brakes straight into the impact state."""

    x: float
    y: float
    speed: float        # m/s


@dataclass(frozen=True)
class PostImpact:
    """Constant driving inputs from t = 0 (the seed's u, H, S.F, S.R): after the impact, or in a
    one-vehicle case from the initial state ([vehicles.inputs])."""

    friction: float
    steer: float        # rad, positive turns the front wheels left
    slip_front: float
    slip_rear: float


@dataclass(frozen=True)
class Vehicle:
    id: str
    label: str
    mass: float
    yaw_inertia: float
    cg_to_front_axle: float
    cg_to_rear_axle: float
    length: float
    width: float
    front_overhang: float
    impact_state: ImpactState
    post_impact: PostImpact
    cg_height: float | None = None
    track_width: float | None = None
    pre_impact: PreImpact | None = None
    #: tyre-model name -> {declared parameter: number or [front, rear]}
    tires: dict[str, dict] = field(default_factory=dict)
    #: [vehicles.crush]: width (m), depths (m), stiffness_a (N/m), stiffness_b (N/m^2), stiffness_g (N, optional)
    crush: dict | None = None

    @property
    def wheelbase(self) -> float:
        return self.cg_to_front_axle + self.cg_to_rear_axle

    @property
    def front_extent(self) -> float:
        """How far the front bumper lies ahead of the CG (m): l_f + front overhang; the body's
        rectangle runs from there back by ``length``, ``width`` wide (the outline every plan,
        contact model and geometry check uses)."""
        return self.cg_to_front_axle + self.front_overhang

    def static_axle_loads(self, gravity: float) -> tuple[float, float]:
        """Static normal loads (front, rear), N: F_zf = m g l_r / L, F_zr = m g l_f / L."""
        w = self.mass * gravity
        return w * self.cg_to_rear_axle / self.wheelbase, w * self.cg_to_front_axle / self.wheelbase


@dataclass(frozen=True)
class Impact:
    x: float
    y: float
    normal: float       # rad, from vehicles[0] towards vehicles[1]
    model: str = "ishikawa"                             # impact-model plugin (impact_models/)
    #: every declared parameter of the model (ishikawa: e_n, e_t), in its name's unit
    params: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class RestObservation:
    vehicle: str
    x: float
    y: float
    yaw: float          # rad
    sigma_xy: float = 0.05
    sigma_yaw: float = float(np.radians(1.0))


@dataclass(frozen=True)
class DeltaVObservation:
    vehicle: str
    delta_v: float      # m/s
    sigma: float        # m/s


@dataclass(frozen=True)
class Trajectory:
    """Tracked positions after impact, one row per sample (arrays of equal length)."""

    file: Path
    source: str
    vehicle: np.ndarray     # str ids
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray         # rad
    sigma_xy: np.ndarray
    sigma_yaw: np.ndarray   # rad
    point_x: np.ndarray     # tracked point in the vehicle frame, m
    point_y: np.ndarray


@dataclass(frozen=True)
class Observations:
    #: x_n, y_n (m) and theta_n (rad) of the seed's eq. (30)
    range_x: float = 10.0
    range_y: float = 10.0
    range_yaw: float = float(np.radians(90.0))
    rest: tuple[RestObservation, ...] = ()
    delta_v: tuple[DeltaVObservation, ...] = ()
    trajectory: Trajectory | None = None
    #: True where any sigma was written in the file (the `wls` default rule)
    has_sigmas: bool = False


@dataclass(frozen=True)
class EffectDecl:
    name: str
    id: str
    params: dict[str, float]
    #: the one vehicle the effect acts on; None: every vehicle
    vehicle: str | None = None


@dataclass(frozen=True)
class Alternative:
    """One discrete alternative of what a case assumes ([[alternatives]], docs/case-format.md):
    another complete case file (another impact configuration, another reading of the data) with
    its prior probability. ``workbench speed`` profiles out the choice among the case and its
    alternatives (workbench.fit.alternatives)."""

    name: str
    path: Path
    prior: float


@dataclass(frozen=True)
class Case:
    path: Path
    sha256: str
    name: str
    title: str
    #: two vehicles and an impact, or one vehicle and no impact (impact None)
    vehicles: tuple[Vehicle, ...]
    impact: Impact | None
    gravity: float = 9.81
    dt: float = 0.01
    t_max: float = 20.0
    observations: Observations | None = None
    #: parameter name -> (low, high), in the parameter's own unit, file order
    parameters: dict[str, tuple[float, float]] = field(default_factory=dict)
    priors: dict[str, tuple[float, float]] = field(default_factory=dict)
    truth: dict[str, float] = field(default_factory=dict)
    measured: dict[str, float] = field(default_factory=dict)
    effects: tuple[EffectDecl, ...] = ()
    #: discrete alternatives of the case's assumptions; the case itself has the prior left over
    alternatives: tuple[Alternative, ...] = ()

    @property
    def own_prior(self) -> float:
        """The prior probability of the case's own configuration: 1 - the alternatives' priors."""
        return 1.0 - sum(a.prior for a in self.alternatives)

    def vehicle(self, vid: str) -> Vehicle:
        for v in self.vehicles:
            if v.id == vid:
                return v
        raise KeyError(vid)

    @property
    def vehicle_ids(self) -> list[str]:
        return [v.id for v in self.vehicles]

    @property
    def one_vehicle(self) -> bool:
        """A single car and no impact (docs/case-format.md, "One-vehicle cases")."""
        return self.impact is None

    def measured_value(self, name: str) -> float | None:
        """The ``[measured]`` value of parameter ``name`` in its own unit; a speed given in the other unit
        (km/h or mph) converted (session 30's probe: a measured "A.speed_mph" was ignored by `speed`
        and `posterior`, while `validate`'s table converted it)."""
        return in_unit(self.measured, name)

    def truth_value(self, name: str) -> float | None:
        """The ``[truth]`` value of ``name`` in its own unit, as :meth:`measured_value` (a truth of
        "A.speed_mph" was not shown by `posterior` for A.speed_kmh: session 32's probe)."""
        return in_unit(self.truth, name)

    @property
    def speed_is(self) -> str:
        """Which speed the estimated `<id>.speed_kmh` is, as `speed`, `posterior` and `coverage` say it."""
        return ("initial speed at t = 0 (a one-vehicle case has no impact, so no delta-V)" if self.one_vehicle
                else "impact speed, just before the impulse")

    @property
    def state_table(self) -> str:
        """The file table of a vehicle's state at t = 0: ``impact_state``, or ``initial_state`` of one car."""
        return "initial_state" if self.one_vehicle else "impact_state"


def load_case(path: str | Path, data_root: str | Path | None = None) -> Case:
    """Read and validate a case file; InputError lists every problem found.

    Files the case names (its trajectory) must lie inside the case's folder, or
    inside ``data_root`` where given (``--data-root``).
    """
    from workbench.cases.loader import load  # the loader and its schema live apart from the types

    return load(Path(path), data_root=data_root)


def in_unit(table: dict, name: str) -> float | None:
    """``table[name]``, or a speed's twin in the other unit (km/h or mph) converted to ``name``'s."""
    if name in table:
        return float(table[name])
    twin = unit_twin(name)
    return float(table[twin[0]]) * twin[1] if twin is not None and twin[0] in table else None


def unit_twin(name: str) -> tuple[str, float] | None:
    """A speed parameter's name in the other unit and the factor from it to ``name``'s ("A.speed_mph" for
    "A.speed_kmh", 1.609344); None for any other name."""
    from workbench.cases.addressing import KMH, MPH

    for mine, other, f in (("_kmh", "_mph", MPH / KMH), ("_mph", "_kmh", KMH / MPH)):
        if name.endswith(".speed" + mine):
            return name[: -len(mine)] + other, f
    return None
