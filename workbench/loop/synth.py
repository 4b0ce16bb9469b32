"""Synthetic observations with an undeclared effect (``workbench synth``).

The test bed of the diagnosis (docs/diagnosis.md): take a case, simulate it
with the values written in it (or its ``[truth]`` where it has one) and with
one or more effects switched on, sample what a drone would track (the CG
position and yaw of both vehicles at ``rate`` Hz, from t = 1/rate until each
vehicle rests), add Gaussian noise, and write a NEW case whose observations are
those samples and the simulated rest positions (plus noise), with the sigmas set
to the noise levels. The effects are NOT declared in the new case: finding them
is the diagnosis' job. What made the data (the effects with their parameters,
the base truth, the noise, the noise-free rest positions) goes to a side file
``<new>.truth.json``.

The new case is the original's content with ``name``, ``title`` and
``[observations]`` replaced, written from the parsed TOML with ``tomli_w``
(the original's comments inside the file are not kept; its header comment is,
quoted, under a header that says where the file came from).

In-memory use (the effects study): :func:`make_synthetic` returns the new
:class:`~workbench.cases.case.Case` without writing anything.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench import io, registry
from workbench.cases.case import Case, EffectDecl, RestObservation, Trajectory, load_case
from workbench.cases.addressing import TIME_OFFSET
from workbench.cases.plausibility import MAX_STEPS
from workbench.cases.schema import SEED_LIMIT
from workbench.errors import InputError, Problem, warn
from workbench.params import span, unit_suffix
from workbench.physics.model import CaseModel
from workbench.physics.simulate import check_finite
from workbench.fit.objective import wrap_angle

#: yaw noise (deg) where ``--noise`` gives only the position noise
DEFAULT_SIGMA_YAW_DEG = 1.0
SLUG_RE = re.compile(r"[^A-Za-z0-9_-]+")


@dataclass(frozen=True)
class EffectSpec:
    """One effect to put into the data: its registered name and parameter values (declared units)."""

    name: str
    params: dict[str, float]
    #: the one vehicle it acts on (None: every vehicle), as an [[effects]] entry's ``vehicle``
    vehicle: str | None = None

    def label(self) -> str:
        inner = ",".join(f"{k}={v:g}" for k, v in self.params.items())
        return f"{self.name}:{inner}" if inner else self.name


def load_effect(name: str, key: str = "--effect"):
    """The registered effect ``name``; InputError for an unknown name or one whose module will not import."""
    known = registry.names("effects")
    if name not in known:
        raise InputError(f"unknown effect {name!r}" + registry.suggest(name, known), key=key)
    try:
        return registry.load("effects", name)
    except ImportError as exc:
        raise InputError(f"effect {name!r} is registered but cannot be loaded ({exc})", key=key) from None


def check_effect_params(name: str, params: dict[str, float], key: str = "--effect") -> EffectSpec:
    """Check parameter names and values against the effect's ParamSpecs; fill nothing (defaults stay implicit)."""
    effect = load_effect(name, key)
    specs = {p.name: p for p in effect.params}
    # a required parameter (no default) left out: as a case file's [[effects]] say it (it was exit 1, a TypeError)
    how = f"give it as {name}:PARAM=VALUE" if key == "--effect" else "give it a value"   # (a study file's key too)
    problems = [Problem("", key, f"missing required parameter {p.name!r} of effect {name!r}: {how.replace('PARAM', p.name)}")
                for p in effect.params if p.default is None and p.name not in params]
    for k, v in params.items():
        if k not in specs:
            problems.append(Problem("", key, f"unknown parameter {k!r} of effect {name!r}"
                                    + registry.suggest(k, list(specs))))
        elif (msg := specs[k].check(v)) is not None:
            problems.append(Problem("", key, f"{name}.{k}: {msg}"))
        else:
            # as a case file's [[effects]] are warned of (session 38's probe: synth, effects-study and
            # mismatch-study made data with a 25 % grade without a word; the diagnosis flags such a fit)
            lo, hi = specs[k].plausible_range()
            if not lo <= v <= hi:
                warn(f"{key}: {name}.{k} = {v:g}{unit_suffix(specs[k].unit)} is outside the plausible range "
                     f"{span(lo, hi)}: a diagnosis flags a fit there and does not keep it")
    if problems:
        raise InputError(problems)
    return EffectSpec(name, dict(params))


def parse_effect_option(text: str) -> EffectSpec:
    """``NAME`` or ``NAME:PARAM=VALUE,PARAM=VALUE`` (declared units; ``vehicle=ID`` puts it on one
    vehicle, as an [[effects]] entry's ``vehicle``) -> EffectSpec, checked.

    >>> parse_effect_option("road_grade:grade_percent=5,direction_deg=90")  # doctest: +SKIP
    EffectSpec(name='road_grade', params={'grade_percent': 5.0, 'direction_deg': 90.0})
    """
    key = "--effect"
    name, colon, rest = str(text).partition(":")
    name = name.strip()
    vehicle = None
    if not name:
        raise InputError(f"{text!r}: expected NAME:PARAM=VALUE,... (e.g. road_grade:grade_percent=5,"
                         "direction_deg=90)", key=key)
    params: dict[str, float] = {}
    problems = []
    for item in filter(None, (s.strip() for s in rest.split(","))):
        pname, sep, value = item.partition("=")
        pname = pname.strip()
        if not sep or not pname:
            problems.append(Problem("", key, f"{text!r}: {item!r} is not PARAM=VALUE"))
            continue
        if pname == "vehicle":   # the one vehicle it acts on, as an [[effects]] entry's (was "not a number")
            vehicle = value.strip() or None
            if vehicle is None:   # (it put the effect on every car, exit 0, where a case's "" is exit 2: session 41)
                problems.append(Problem("", key, f"{text!r}: vehicle= names no vehicle (leave it out for every car)"))
            continue
        try:
            v = float(value)
        except ValueError:
            problems.append(Problem("", key, f"{text!r}: value {value.strip()!r} of {pname!r} is not a number"))
            continue
        if not math.isfinite(v):
            problems.append(Problem("", key, f"{text!r}: value of {pname!r} is not finite"))
            continue
        if pname in params:
            problems.append(Problem("", key, f"{text!r}: {pname!r} is given twice"))
            continue
        params[pname] = v
    if colon and not params and vehicle is None and not problems:   # (``road_grade:`` was taken at its defaults)
        problems.append(Problem("", key, f"{text!r}: nothing after ':' (give PARAM=VALUE,... or just the name)"))
    if problems:
        raise InputError(problems)
    spec = check_effect_params(name, params, key)
    return EffectSpec(spec.name, spec.params, vehicle)


def parse_noise_option(text: str) -> tuple[float, float]:
    """``SIGMA_XY[,SIGMA_YAW_DEG]`` -> (m, deg); both must be positive (they become the case's sigmas)."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"{text!r}: expected SIGMA_XY[,SIGMA_YAW_DEG], numbers in m and deg", key="--noise")
    if not 1 <= len(values) <= 2:
        raise InputError(f"{text!r}: expected one or two numbers, SIGMA_XY[,SIGMA_YAW_DEG]", key="--noise")
    if len(values) == 1:
        values.append(DEFAULT_SIGMA_YAW_DEG)
    if not all(math.isfinite(v) and v > 0 for v in values):
        raise InputError(f"{text!r}: noise levels must be positive and finite (they become the observations' "
                         "sigmas)", key="--noise")
    from workbench.cases.schema import sigma_problem

    bad = [m for v, u in zip(values, ("m", "deg")) if (m := sigma_problem(v, u))]
    if bad:   # they become the new case's sigmas, which its loader holds to these limits (was exit 1 on 1e-5)
        raise InputError(f"{text!r}: " + "; ".join(bad) + " (the noise becomes the observations' sigmas)",
                         key="--noise")
    return values[0], values[1]


def declare_effects(case: Case, effects: list[EffectSpec], key: str = "--effect") -> tuple[Case, list[EffectDecl]]:
    """The case with ``effects`` declared after its own (ids made unique), and the new declarations."""
    taken = {e.id for e in case.effects} | set(case.vehicle_ids) | {"impact", "trajectory"}
    decls = []
    for spec in effects:
        effect = load_effect(spec.name, key)
        if spec.vehicle is not None and spec.vehicle not in case.vehicle_ids:
            raise InputError(f"{spec.name}: no vehicle has id {spec.vehicle!r} (vehicles: "
                             f"{', '.join(case.vehicle_ids)})", key=key)
        if spec.vehicle is not None and effect.road:   # as the case loader says it (session 30's probe: B drove
            raise InputError(f"{spec.name!r} is a property of the road: it acts on every vehicle, so no "   # level
                             "'vehicle'", key=key)                                                          # beside A)
        for attr in effect.requires:   # of the vehicles it acts on (as the model checks it)
            missing = [v.id for v in case.vehicles if spec.vehicle in (None, v.id) and getattr(v, attr) is None]
            if missing:
                raise InputError(f"effect {spec.name!r} needs the {attr!r} of every vehicle it acts on; the case "
                                 f"gives none for {', '.join(missing)}", file=str(case.path), key=f"vehicles.{attr}")
        eid, k = spec.name, 2
        while eid in taken:
            eid, k = f"{spec.name}_{k}", k + 1
        taken.add(eid)
        params = {p.name: float(spec.params.get(p.name, p.default)) for p in effect.params}
        decls.append(EffectDecl(name=spec.name, id=eid, params=params, vehicle=spec.vehicle))
    return dataclasses.replace(case, effects=tuple(case.effects) + tuple(decls)), decls


def base_values(case: Case) -> dict[str, float]:
    """The values the data is made from: [truth] where the case has one, else the values written in it."""
    from workbench.cases.addressing import addressable

    written = addressable(case)
    return {n: float(case.truth.get(n, written[n])) for n in case.parameters}


@dataclass
class Synthetic:
    """A case with synthetic observations, and what made them."""

    case: Case              # observations replaced; the added effects NOT declared
    truth: dict             # the side file's content (JSON-ready)
    rows: list[dict]        # trajectory rows: vehicle, t, x, y, yaw_deg, sigma_xy, sigma_yaw_deg


def zone_across_a(case: Case, friction: float = 0.45) -> tuple[dict[str, float], float]:
    """A friction-zone line that car A's clean path drives into (both cars start outside it, A goes
    >= 1.5 m beyond): lines through A's path at
    20-70 % of its time to rest, normals every 15 deg, the one A goes furthest beyond compared with
    B (the paths run side by side from a common impact point, so no line separates them fully).
    From the model's own clean simulation (Gim tyres), independent of the diagnosis: the friction
    zone scenario of tests/test_diagnosis.py and benchmarks/bench_diagnosis.py, one place for both.
    Returns the zone (its line and ``friction``) and how far A comes beyond the line."""
    values = base_values(case)
    names = list(values)
    model = CaseModel(case, "gim", names)
    x = np.array([[values[n] for n in names]])
    t_rest = model.simulate(x).t_rest[0]
    times = np.round(np.arange(1, int(t_rest.max() / case.dt)) * case.dt, 9)
    s = model.simulate(x, times).samples[0]                      # (2, K, 6)
    a_path = s[0, times <= t_rest[0], :2]
    b_path = s[1, times <= t_rest[1], :2]
    best = None
    for f in (0.2, 0.3, 0.4, 0.5, 0.6, 0.7):
        p = a_path[int(f * (len(a_path) - 1))]
        for deg in range(0, 360, 15):
            u = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
            d_a, d_b = (a_path - p) @ u, (b_path - p) @ u
            gain = d_a.max() - max(d_b.max(), 0.0)
            entered = d_a[0] < -0.5 and d_b[0] < -0.5          # both start outside: A drives into it
            if entered and d_a.max() >= 1.5 and (best is None or gain > best[0]):
                best = (float(gain), p, deg, float(d_a.max()))
    if best is None:
        raise ValueError(f"{case.name}: no line that car A drives >= 1.5 m into with both cars starting outside it")
    _, p, deg, a_reach = best
    return {"x": float(p[0]), "y": float(p[1]), "normal_deg": float(deg), "friction": friction}, a_reach


def changes_nothing(case: Case, effects: list[EffectSpec], tire: str, dt: float | None,
                    beside: list[EffectSpec] = ()) -> bool:
    """Whether ``effects`` added to ``case`` (with the effects ``beside`` in both runs) leave every rest
    position and rest time as without them (checks.same_outcome)."""
    with_effects, _ = declare_effects(case, list(beside) + list(effects))
    without = declare_effects(case, list(beside))[0] if beside else case
    values = base_values(case)
    names = list(values)
    x = np.array([[values[n] for n in names]])
    from workbench.physics.checks import same_outcome

    return same_outcome(*(CaseModel(c, tire, names).simulate(x, dt=dt) for c in (with_effects, without)))


def make_synthetic(case: Case, effects: list[EffectSpec], sigma_xy: float, sigma_yaw_deg: float, rate: float,
                   seed: int, tire: str = "gim", dt: float | None = None) -> Synthetic:
    """Simulate ``case`` with ``effects`` added and sample noisy observations (see the module docstring).

    ``dt``: the integration step of the data (default the case's): a step the fit of the new case,
    which keeps the case's own, does not share, so that the data are not the fit's own numbers.

    Trajectory: CG x, y and yaw of each vehicle at t = k / rate, k = 1, 2, ... while
    t <= that vehicle's rest time (t_max where it does not rest), rows in time order; where the case
    estimates ``trajectory.time_offset`` the rows carry video times t - offset, those outside [0, t_max] left out.
    Rest: the simulated rest of each vehicle that comes to rest before t_max (one still
    moving then has no rest position to observe). Delta-v observations the case has are remade with their own
    sigmas. Noise: one ``numpy.random.default_rng(seed)`` stream, trajectory first.
    """
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"must be a positive number of samples per second, not {rate!r}", key="--rate")
    if not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT:   # (the seeds every other command takes: session 41)
        raise InputError(f"must be a whole number from 0 to 2**63 - 1, not {seed!r}", key="--seed")
    with_effects, decls = declare_effects(case, effects)
    values = base_values(case)
    names = list(values)
    model = CaseModel(with_effects, tire, names)
    x = np.array([[values[n] for n in names]])
    first = model.simulate(x, dt=dt)
    # a run that diverged is exit 2 naming the plugins, as simulate says it (session 39's probe: NaN samples were
    # written, then refused on reading them back, exit 1, naming a staging file)
    check_finite(with_effects, first, model)
    t_end = np.where(first.at_rest[0], first.t_rest[0], case.t_max)
    n_samples = int(math.floor(float(t_end.max()) * rate + 1e-9))
    if n_samples > MAX_STEPS:  # the work budget a case's steps have (--rate 1e9 asked for 127 GiB)
        raise InputError(f"{rate:g} samples per second over the {float(t_end.max()):.3g} s the vehicles move is "
                         f"{n_samples:,} tracked samples per vehicle, over the work budget of {MAX_STEPS:,}; "
                         f"lower the rate", key="--rate")
    if n_samples == 0:   # (a case with a header and no rows was written, and then refused: exit 1)
        span = float(t_end.max())
        raise InputError(f"{rate:g} samples per second make no sample in the {span:.3g} s the vehicles move"
                         + (f"; at least {1.0 / span:.3g} are needed" if span > 0 else ""), key="--rate")
    times = np.round(np.arange(1, n_samples + 1) / rate, 9)
    out = model.simulate(x, times, dt=dt)
    check_finite(with_effects, out, model)
    rng = np.random.default_rng(seed)
    syaw = math.radians(sigma_yaw_deg)

    vehicles, ts, xs, ys, yaws = [], [], [], [], []
    for i, v in enumerate(case.vehicles):
        keep = times <= t_end[i] + 1e-9
        s = out.samples[0, i, keep]
        vehicles += [v.id] * int(keep.sum())
        ts.append(times[keep])
        xs.append(s[:, 0])
        ys.append(s[:, 1])
        yaws.append(s[:, 2])
    # a clock offset between video and impact, where the case estimates one: t_video = t_sim - offset
    offset = values.get(TIME_OFFSET, 0.0)
    t = np.round(np.concatenate(ts) - offset, 9)
    # the video clock's span is the case's [0, t_max] too: with a positive offset the first samples
    # fall before the camera's zero, and are not taken (the loader refuses them: exit 1, session 30)
    seen = (t >= 0.0) & (t <= case.t_max)
    t, vehicles = t[seen], [v for v, k in zip(vehicles, seen) if k]
    n = len(t)
    tx = np.concatenate(xs)[seen] + sigma_xy * rng.standard_normal(n)
    ty = np.concatenate(ys)[seen] + sigma_xy * rng.standard_normal(n)
    tyaw = np.concatenate(yaws)[seen] + syaw * rng.standard_normal(n)

    rest = []
    for i, v in enumerate(case.vehicles):
        if not out.at_rest[0, i]:
            continue  # still moving at t_max: no rest position to observe
        rx, ry, ryaw = out.rest[0, i]
        rest.append(RestObservation(vehicle=v.id, x=float(rx + sigma_xy * rng.standard_normal()),
                                    y=float(ry + sigma_xy * rng.standard_normal()),
                                    yaw=float(wrap_angle(ryaw + syaw * rng.standard_normal())),
                                    sigma_xy=float(sigma_xy), sigma_yaw=float(syaw)))
    obs = case.observations
    dvs = []
    if obs is not None:
        ids = case.vehicle_ids
        for dv in obs.delta_v:
            i = ids.index(dv.vehicle)
            vals = model.values(x)
            speed, course = vals[f"{dv.vehicle}.speed_kmh"][0], vals[f"{dv.vehicle}.course_deg"][0]
            v0 = np.array([speed * math.cos(course), speed * math.sin(course)])
            change = float(np.hypot(*(out.post_impact[0, i, 3:5] - v0)))
            dvs.append(dataclasses.replace(dv, delta_v=max(0.0, change + dv.sigma * rng.standard_normal())))

    # rows in time order (vehicles interleaved): CaseProblem samples the simulation at the
    # rows' times in row order and needs them non-decreasing (docs/diagnosis.md, "Known issue")
    order = np.argsort(t, kind="stable")
    vehicles = [vehicles[k] for k in order]
    t, tx, ty, tyaw = t[order], tx[order], ty[order], tyaw[order]
    traj = Trajectory(file=Path(case.path).with_suffix(".synthetic.trajectory.csv"),
                      source=f"workbench synth (seed {seed})", vehicle=np.array(vehicles, dtype=object), t=t,
                      x=tx, y=ty, yaw=tyaw, sigma_xy=np.full(n, float(sigma_xy)), sigma_yaw=np.full(n, syaw),
                      point_x=np.zeros(n), point_y=np.zeros(n))
    from workbench.cases.case import Observations

    base_obs = obs if obs is not None else Observations()
    new_obs = dataclasses.replace(base_obs, rest=tuple(rest), delta_v=tuple(dvs), trajectory=traj, has_sigmas=True)
    new_case = dataclasses.replace(case, observations=new_obs)

    truth = {
        "source_case": str(case.path),
        "source_case_sha256": case.sha256,
        "tire_model": tire,
        "dt": float(case.dt if dt is None else dt),
        "effects": [{"name": d.name, "id": d.id, "params": dict(d.params),
                     **({"vehicle": d.vehicle} if d.vehicle is not None else {})} for d in decls],
        "base_truth": values,
        "noise": {"sigma_xy": float(sigma_xy), "sigma_yaw_deg": float(sigma_yaw_deg)},
        "rate_hz": float(rate),
        "seed": int(seed),
        "rest": {v.id: {"x": float(out.rest[0, i, 0]), "y": float(out.rest[0, i, 1]),
                        # as the new case writes a rest heading, and the time on its step (204.96 deg and
                        # 2.5100000000000002 s beside the case's -155.13: session 41's probe)
                        "yaw_deg": float(np.degrees(wrap_angle(out.rest[0, i, 2]))),
                        "t_rest": round(float(out.t_rest[0, i]), 9) if out.at_rest[0, i] else None,
                        "at_rest": bool(out.at_rest[0, i])} for i, v in enumerate(case.vehicles)},
    }
    rows = [{"vehicle": vehicles[k], "t": float(t[k]), "x": float(tx[k]), "y": float(ty[k]),
             "yaw_deg": float(np.degrees(tyaw[k])), "sigma_xy": float(sigma_xy),
             "sigma_yaw_deg": float(sigma_yaw_deg)} for k in range(n)]
    return Synthetic(case=new_case, truth=truth, rows=rows)


# --------------------------------------------------------------------------- writing the new case

def _header_comment(text: str) -> list[str]:
    """The original file's leading comment block."""
    lines = []
    for line in text.splitlines():
        if line.startswith("#"):
            lines.append(line)
        elif line.strip():
            break
    return lines


def case_toml(original_text: str, syn: Synthetic, name: str, trajectory_file: str, truth_file: str,
              source: Path) -> str:
    """The new case file's text: the original's parsed content, observations replaced, with a header."""
    import tomli_w

    from workbench.cases.vehicle_table import absolute_vehicle_table

    d = tomllib.loads(original_text)
    absolute_vehicle_table(d, source)
    c = syn.case
    d["name"] = name
    title = d.get("title", d.get("name", ""))
    mark = " (synthetic observations, workbench synth)"
    d["title"] = title if title.endswith(mark) else title + mark   # (a synth of a synth said it twice)
    obs = dict(d.get("observations", {}))
    obs["rest"] = [{"vehicle": r.vehicle, "x": round(r.x, 6), "y": round(r.y, 6),
                    "yaw_deg": round(math.degrees(r.yaw), 5), "sigma_xy": r.sigma_xy,
                    "sigma_yaw_deg": round(math.degrees(r.sigma_yaw), 9)} for r in c.observations.rest]
    if c.observations.delta_v:
        obs["delta_v"] = [{"vehicle": dv.vehicle, "kmh": round(dv.delta_v * 3.6, 4),
                           "sigma_kmh": round(dv.sigma * 3.6, 9)} for dv in c.observations.delta_v]
    obs["trajectory"] = {"file": trajectory_file,
                         "source": f"workbench synth: simulated, {syn.truth['rate_hz']:g} Hz, noise "
                                   f"{syn.truth['noise']['sigma_xy']:g} m / {syn.truth['noise']['sigma_yaw_deg']:g}"
                                   f" deg, seed {syn.truth['seed']}"}
    d["observations"] = obs
    head = [
        f"# Made by `workbench synth` from {source.name}: observations simulated with the",
        f"# {syn.truth['tire_model']} tyre model from the values below ([truth] where given), possibly with",
        f"# effects that this file does not declare, sampled at {syn.truth['rate_hz']:g} Hz with Gaussian noise,",
        f"# seed {syn.truth['seed']}. What made the data (the effects, if any, and their parameters) is in",
        f"# {truth_file}, kept apart so that a diagnosis can be run blind.",
        *([f"# The data were integrated at dt = {syn.truth['dt']:g} s; this case's fit uses its own "
           f"[simulation] dt = {c.dt:g} s."] if syn.truth["dt"] != c.dt else []),
        "# Comments of the original file are not kept, except its header:",
        "#",
    ] + ["# | " + line.lstrip("#").lstrip() if line.strip("#").strip() else "# |" for line in
         _header_comment(original_text)]
    return "\n".join(head) + "\n\n" + tomli_w.dumps(d)


def trajectory_csv(rows: list[dict]) -> str:
    """The case format's trajectory file; with point_x, point_y where a row tracks a point off the CG."""
    points = any(r.get("point_x", 0.0) or r.get("point_y", 0.0) for r in rows)
    lines = ["vehicle,t,x,y,yaw_deg,sigma_xy,sigma_yaw_deg" + (",point_x,point_y" if points else "")]
    for r in rows:
        lines.append(f"{r['vehicle']},{r['t']!r},{r['x']:.6f},{r['y']:.6f},{r['yaw_deg']:.5f},"
                     f"{r['sigma_xy']!r},{r['sigma_yaw_deg']!r}"
                     + (f",{r.get('point_x', 0.0)!r},{r.get('point_y', 0.0)!r}" if points else ""))
    return "\n".join(lines) + "\n"


def synth(case_path: str, effects: list[str], noise: str, rate: float, seed: int, out: str,
          tire: str = "gim", force: bool = False, data_root: str | None = None, dt: float | None = None) -> Path:
    """``workbench synth``: check everything, make the data, write the three files; ``dt``: --dt."""
    if not out:
        raise InputError("give the new case file to write", key="--out")
    out_path = Path(out)
    if out_path.suffix != ".toml":
        raise InputError(f"{out!r}: the new case file must end in .toml", key="--out")
    case = load_case(case_path, data_root=data_root)
    if out_path.resolve() == Path(case_path).resolve():
        raise InputError(f"{out!r} is the input case; write the new case to another file", key="--out")
    stem = out_path.name[: -len(".toml")]
    traj_name, truth_name = f"{stem}.trajectory.csv", f"{stem}.truth.json"
    inputs = [case_path] + ([case.observations.trajectory.file] if case.observations is not None
                            and case.observations.trajectory is not None else [])
    outs = io.case_outputs([out_path, out_path.with_name(traj_name), out_path.with_name(truth_name)],
                           force=force, command="synth", inputs=inputs)
    registry.load("tire_models", tire)
    if dt is not None:
        from workbench.cases import plausibility

        msg = plausibility.QUANTITIES["dt"].hard_problem(dt) or "; ".join(
            f"{key}: {m}" for key, m in plausibility.budget_problems(case, dt))
        if msg:
            raise InputError(msg, key="--dt")
    specs = [parse_effect_option(e) for e in effects]
    sigma_xy, sigma_yaw = parse_noise_option(noise)
    if not case.parameters:
        raise InputError("the case has no [parameters] (a synthetic case is made to be estimated)",
                         file=str(case.path), key="parameters")
    if case.alternatives:   # their own files keep their measured observations beside the synthetic ones
        raise InputError(f"the case lists {len(case.alternatives)} [[alternatives]], whose case files keep their "
                         "own observations: synth makes data for one configuration; give that case file "
                         "(without [[alternatives]])", file=str(case.path), key="alternatives")
    syn = make_synthetic(case, specs, sigma_xy, sigma_yaw, float(rate), seed, tire, dt)
    step = case.dt if dt is None else dt
    if float(rate) * step > 1.0 + 1e-9:
        from workbench.errors import warn

        warn(f"--rate {float(rate):g} Hz samples more often than the integration step (dt = {step:g} s, "
             f"{1.0 / step:g} Hz): the samples between steps are linear interpolations of it, each with "
             "independent noise, which no tracker gives that fast; intervals from such data come out narrower "
             "than real data would give")
    # each effect against the data with the others (a steering change at 15 s, after the car had stopped
    # at 3.9 s, was listed as in the data; given beside a grade it still was: session 32's probe)
    idle = [e for k, e in enumerate(specs) if changes_nothing(case, [e], tire, dt, specs[:k] + specs[k + 1:])]
    if idle:
        raise InputError(f"{', '.join(e.name for e in idle)}: the effect changes nothing in these data (every rest "
                         "position and time as without it, within 1 nm: it acts after the vehicles stop, or where "
                         "they do not go); the data would be clean data listed as holding it", key="--effect")
    name = SLUG_RE.sub("-", stem).strip("-") or "synthetic"
    text = case_toml(Path(case_path).read_text(encoding="utf-8-sig"), syn, name, traj_name, truth_name, Path(case_path))
    truth = {"case": name, **syn.truth, "provenance": io.provenance(case.sha256)}
    with outs:
        outs.write_text(traj_name, trajectory_csv(syn.rows))
        outs.write_json(truth_name, truth)
        outs.write_text(out_path.name, text)
        try:
            made = load_case(outs.staged(out_path.name))
        except InputError as exc:  # what we wrote must load: a failure here is a bug (exit 1), not bad input
            raise RuntimeError(f"the case made for {out_path} does not load: {exc}") from None
    from workbench.cases.plausibility import sigma_warnings
    from workbench.errors import warn

    for w in sigma_warnings(made):   # said now, not first when the case is used (session 35's probe: 50 m, 90 deg)
        warn(f"--noise: {w}")
    return out_path
