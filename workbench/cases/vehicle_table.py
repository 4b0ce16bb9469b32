"""The shipped vehicle table: published vehicle data that a case names with ``spec = "..."``.

A vehicle table is a TOML file of ``[vehicles."NAME"]`` tables (``experiments/vehicles.toml``
is the one shipped with the workbench). Each entry gives the published mass, dimensions and
axle split of one vehicle model, with a unit in every key's suffix (``_lb``, ``_in``, ``_m``,
``_kg``), its notes and its sources. The yaw inertia is either measured (``yaw_inertia``) or
comes from the dynamic index ``yaw_dynamic_index`` = I_zz / (m a b) (Milliken & Milliken,
*Race Car Vehicle Dynamics*, 1995), whose mean over the cars of NHTSA's inertial database is
1.09 (Heydinger et al., SAE 1999-01-1336): the regression used when no inertia is measured.

Two readers use it: a case's ``[[vehicles]]`` table may say ``spec = "NAME"`` and override any
value (:func:`expand_specs`, called by the case loader before the schema check), and
``workbench import-table`` takes the vehicles of its tests from here (its specification
file may add or override entries). One place for each vehicle's data.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..errors import InputError
from .schema import read_toml

INCH = 0.0254
LB = 0.45359237

#: the table shipped with the workbench, found from the repository root (a clone or an editable install)
DEFAULT_TABLE = Path(__file__).resolve().parents[2] / "experiments" / "vehicles.toml"

#: key of a vehicle entry: name -> (required?, unit alternatives {key: factor to SI})
VEHICLE_KEYS: dict[str, tuple[bool, dict[str, float]]] = {
    "mass": (True, {"mass_kg": 1.0, "curb_weight_lb": LB, "curb_weight_kg": 1.0}),
    "added_mass": (False, {"added_mass_kg": 1.0, "added_weight_lb": LB}),
    "wheelbase": (True, {"wheelbase_m": 1.0, "wheelbase_in": INCH}),
    "length": (True, {"length_m": 1.0, "length_in": INCH}),
    "width": (True, {"width_m": 1.0, "width_in": INCH}),
    "front_overhang": (True, {"front_overhang_m": 1.0, "front_overhang_in": INCH}),
    "front_weight_fraction": (True, {"front_weight_fraction": 1.0}),
    "yaw_inertia": (True, {"yaw_inertia": 1.0, "yaw_dynamic_index": math.nan}),
    "cg_height": (False, {"cg_height_m": 1.0, "cg_height_in": INCH}),
    "track_width": (False, {"track_width_m": 1.0, "track_width_in": INCH}),
}
VEHICLE_TEXT = ("body", "mass_note", "dimensions_note", "weight_distribution_note", "yaw_inertia_note", "cg_note")
VEHICLE_LISTS = ("sources", "notes")


@dataclass
class VehicleSpec:
    """One vehicle model's published data, in SI units."""

    name: str
    mass: float
    added_mass: float
    wheelbase: float
    length: float
    width: float
    front_overhang: float
    front_weight_fraction: float
    yaw_inertia: float | None
    yaw_dynamic_index: float | None
    cg_height: float | None
    track_width: float | None
    text: dict[str, str]
    sources: list[str]
    notes: list[str]

    @property
    def total_mass(self) -> float:
        return self.mass + self.added_mass

    @property
    def cg_to_rear_axle(self) -> float:      # F_zf = m g l_r / L: the front share of the weight is l_r / L
        return self.front_weight_fraction * self.wheelbase

    @property
    def cg_to_front_axle(self) -> float:
        return self.wheelbase - self.cg_to_rear_axle

    @property
    def inertia(self) -> float:
        if self.yaw_inertia is not None:
            return self.yaw_inertia
        return self.yaw_dynamic_index * self.total_mass * self.cg_to_front_axle * self.cg_to_rear_axle

    def face_point(self, face: str, offset: float) -> tuple[float, float]:
        """A point on the body outline, vehicle frame (x forward, y left), from the CG."""
        x_front = self.cg_to_front_axle + self.front_overhang
        if face == "front":
            return x_front, offset
        if face == "rear":
            return x_front - self.length, offset
        return offset, (self.width / 2 if face == "left" else -self.width / 2)

    def case_values(self) -> dict[str, float]:
        """The case's ``[[vehicles]]`` keys this entry fills (SI units, as docs/case-format.md)."""
        out = {"mass": self.total_mass, "cg_to_front_axle": self.cg_to_front_axle,
               "cg_to_rear_axle": self.cg_to_rear_axle, "length": self.length, "width": self.width,
               "front_overhang": self.front_overhang}
        for key in ("cg_height", "track_width"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return out


def _num(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


def parse_vehicles(vdata: Any, bad: Callable[[str, str], None], prefix: str = "vehicles") -> dict[str, VehicleSpec]:
    """``[vehicles."NAME"]`` tables -> VehicleSpec by name; problems go to ``bad(key, message)``."""
    vehicles: dict[str, VehicleSpec] = {}
    said, report = [], bad

    def bad(key: str, msg: str) -> None:   # counted: an entry with a problem is not built (its derived
        said.append(key)                   # values were refused too: an axle distance of -144 m)
        report(key, msg)

    if not isinstance(vdata, dict):
        bad(prefix, "must be a table of vehicle models")
        return vehicles
    known = {alt for _, alts in VEHICLE_KEYS.values() for alt in alts} | set(VEHICLE_TEXT) | set(VEHICLE_LISTS)
    for name, spec in vdata.items():
        where = f'{prefix}."{name}"'
        if not isinstance(spec, dict):
            bad(where, "must be a table")
            continue
        vals: dict[str, Any] = {"yaw_dynamic_index": None}
        before = len(said)
        for k in spec:
            if k not in known:
                close = difflib.get_close_matches(k, known, n=1)
                bad(f"{where}.{k}", "unknown key" + (f"; did you mean {close[0]!r}?" if close else ""))
        for out, (required, alts) in VEHICLE_KEYS.items():
            present = [a for a in alts if a in spec]
            vals[out] = None
            if len(present) > 1:
                bad(f"{where}.{present[1]}", "give only one of " + ", ".join(present))
                continue
            if not present:
                if required:
                    bad(f"{where}.{next(iter(alts))}", "missing (give one of " + ", ".join(alts) + ")")
                continue
            key = present[0]
            v = spec[key]
            if not _num(v) or v < 0 or (v == 0 and out != "added_mass"):
                bad(f"{where}.{key}", f"must be a positive number, not {v!r}")
            elif key == "yaw_dynamic_index":
                vals["yaw_dynamic_index"] = float(v)
            else:
                vals[out] = float(v) * alts[key]
        f = vals["front_weight_fraction"]
        if f is not None and not 0 < f < 1:
            bad(f"{where}.front_weight_fraction", f"must be between 0 and 1, not {f!r}")
        text = {}
        for k in VEHICLE_TEXT:
            if k in spec:
                if isinstance(spec[k], str):
                    text[k] = spec[k]
                else:
                    bad(f"{where}.{k}", "must be a string")
        lists = {}
        for k in VEHICLE_LISTS:
            v = spec.get(k, [])
            if not (isinstance(v, list) and all(isinstance(x, str) for x in v)):
                bad(f"{where}.{k}", "must be a list of strings")
                v = []
            lists[k] = v
        if len(said) > before or any(vals[k] is None for k, (req, _) in VEHICLE_KEYS.items() if req and k != "yaw_inertia") or \
                (vals["yaw_inertia"] is None and vals["yaw_dynamic_index"] is None):
            continue
        vs = VehicleSpec(name=name, mass=vals["mass"], added_mass=vals["added_mass"] or 0.0,
                         wheelbase=vals["wheelbase"], length=vals["length"], width=vals["width"],
                         front_overhang=vals["front_overhang"], front_weight_fraction=vals["front_weight_fraction"],
                         yaw_inertia=vals["yaw_inertia"], yaw_dynamic_index=vals["yaw_dynamic_index"],
                         cg_height=vals["cg_height"], track_width=vals["track_width"], text=text,
                         sources=lists["sources"], notes=lists["notes"])
        if vs.front_overhang + vs.wheelbase >= vs.length:
            bad(f"{where}.front_overhang", "front overhang + wheelbase must be shorter than the length")
            continue
        vehicles[name] = vs
    return vehicles


def read_vehicle_table(path: Path, bad: Callable[[str, str], None]) -> dict[str, VehicleSpec]:
    """A vehicle-table file (``format`` and ``[vehicles."NAME"]``); problems are keyed ``file: key``."""
    _, data = read_toml(path, "vehicle-table")
    for k in data:
        if k not in ("format", "vehicles"):
            bad(k, "unknown key (a vehicle table has: format, vehicles)")
    return parse_vehicles(data.get("vehicles", {}), bad)


def expand_specs(data: dict, case_path: Path, add: Callable[[str, str], None]) -> None:
    """Fill every ``[[vehicles]]`` table that says ``spec = "NAME"`` from the vehicle table, in place.

    The case's own keys win (any value can be overridden). A yaw inertia the table derives
    from the dynamic index is recomputed with the case's final mass and axle distances, so an
    overridden mass moves it as the regression says. The table is the case's
    ``vehicle_table`` (a path relative to the case file) or the shipped one. Problems go to
    ``add(key, message)`` (the case walker's), keyed as in the case file.
    """
    given = data.pop("vehicle_table", None)
    if given is not None and not isinstance(given, str):
        add("vehicle_table", f"must be a path (a string), not {given!r}")
        return
    vehicles = data.get("vehicles")
    table_path = (case_path.parent / given) if given else DEFAULT_TABLE
    uses = isinstance(vehicles, list) and any(isinstance(v, dict) and "spec" in v for v in vehicles)
    if not table_path.is_file() and (given or uses):  # a table named but absent is a typo, used or not
        add("vehicle_table" if given else "vehicles", f"vehicle table {str(table_path)!r} not found"
            + ("" if given else "; give vehicle_table = \"path\" in the case (the shipped table is a clone's "
                                "experiments/vehicles.toml: a non-editable install carries no experiments/)"))
        _not_looked_up(vehicles if uses else (), add, "missing")
        return
    if not uses and not given:   # (a table the case names is read, used or not: /etc/passwd passed unread)
        return
    problems: list[str] = []
    try:
        table = read_vehicle_table(table_path, lambda k, m: problems.append(f"{k}: {m}"))
    except InputError as exc:   # not TOML at all: said at the case's key that named it, and its specs
        add("vehicle_table" if given else "vehicles", "not a vehicle table: " + "; ".join(q.message for q in exc.problems)
            + f" ({table_path})")
        _not_looked_up(vehicles if uses else (), add, "unreadable")
        return
    for msg in problems:
        add("vehicle_table" if given else "vehicles", f"in {table_path}: {msg}")
    for i, v in enumerate(vehicles if uses else ()):
        if not isinstance(v, dict) or "spec" not in v:
            continue
        name = v.pop("spec")
        if isinstance(name, str) and name not in table and any(m.startswith(f'vehicles."{name}"') for m in problems):
            # the entry is there but refused (its problems are said above): not "no vehicle ... (it has: none)"
            add(f"vehicles[{i}].spec", f"{name!r}: its entry in {table_path} is refused (see its problems)")
            continue
        if not isinstance(name, str):   # (a number was "no vehicle 5": every other key says its type, session 41)
            add(f"vehicles[{i}].spec", f"must be a string (a vehicle of {table_path}), not {name!r}")
            continue
        if name not in table:
            hint = difflib.get_close_matches(str(name), table, n=1)
            add(f"vehicles[{i}].spec", f"no vehicle {name!r} in {table_path}"
                + (f"; did you mean {hint[0]!r}?" if hint else f" (it has: {', '.join(table) or 'none'})"))
            continue
        spec = table[name]
        values = spec.case_values()
        lf, lr = "cg_to_front_axle", "cg_to_rear_axle"
        for one, other in ((lf, lr), (lr, lf)):
            # one axle distance given (the CG moved: a loaded car): the table's wheelbase is kept and the
            # other distance follows from it; the table's own other distance changed the wheelbase, silently
            if not (one in v and other not in v and _num(v[one])):
                continue
            if 0 < v[one] < spec.wheelbase:
                values[other] = spec.wheelbase - v[one]
            elif v[one] >= spec.wheelbase:
                # (session 38's probe: 3.0 m against a 2.388 m wheelbase kept the table's other distance,
                # the wheelbase became 4.31 m, and the error named the key the user had not written)
                add(f"vehicles[{i}].{one}", f"{v[one]:g} m is not shorter than {name!r}'s wheelbase "
                    f"{spec.wheelbase:.4g} m ({table_path}), which a single axle distance keeps; give both "
                    f"{lf} and {lr} for another wheelbase")
                v[one] = values[one]   # (the table's, so that the geometry checks do not say it again)
        for key, value in values.items():
            v.setdefault(key, value)
        if "yaw_inertia" not in v:
            if spec.yaw_inertia is not None:
                v["yaw_inertia"] = spec.yaw_inertia
            elif all(_num(v.get(k)) and v[k] > 0 for k in ("mass", "cg_to_front_axle", "cg_to_rear_axle")):
                v["yaw_inertia"] = spec.yaw_dynamic_index * v["mass"] * v["cg_to_front_axle"] * v["cg_to_rear_axle"]
            else:   # a refused mass or axle distance (its own problem): not "missing required key yaw_inertia"
                v["yaw_inertia"] = spec.yaw_dynamic_index * spec.total_mass * spec.cg_to_front_axle * spec.cg_to_rear_axle
        v.setdefault("label", name)


def _not_looked_up(vehicles, add, why: str) -> None:
    """Each ``spec`` said once, "not looked up": not again as an unknown key 'spec', nor as each key the
    spec would have given (the table is missing or unreadable)."""
    for i, v in enumerate(vehicles):
        if isinstance(v, dict) and "spec" in v:
            add(f"vehicles[{i}].spec", f"{v.pop('spec')!r} not looked up: the vehicle table is {why}")


def drop_what_a_bad_spec_left_missing(w) -> None:
    """A vehicle whose ``spec`` names no table entry got none of its values, so the schema then said
    "missing required key" for each (7 lines after the one that matters): those are dropped."""
    bad = [p.key[: -len(".spec")] for p in w.problems if p.key.endswith(".spec")]
    if bad:
        w.problems[:] = [p for p in w.problems if not (p.message.startswith("missing required key")
                                                       and any(p.key.startswith(b + ".") for b in bad))]


def absolute_vehicle_table(data: dict, case_path: Path) -> None:
    """In a case's parsed TOML ``data`` written anew elsewhere (synth, import-trajectory), a relative
    ``vehicle_table`` (relative to ``case_path``'s folder) made absolute: the new case is checked
    from a staging folder and may live in another folder (both failed with exit 1 in session 30)."""
    given = data.get("vehicle_table")
    if isinstance(given, str) and not Path(given).is_absolute():
        data["vehicle_table"] = str((Path(case_path).parent / given).resolve())
