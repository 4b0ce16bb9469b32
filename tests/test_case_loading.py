"""Loading and validating case files (docs/case-format.md, format 1).

The tyre-model and effect registries are replaced by small fakes (fixture
``plugins``), so these tests do not depend on which plugins are installed yet;
``test_example_loads_with_the_installed_tire_models`` uses the real registry.
Malformed cases are made from ``tests/data/example.toml`` by a text edit, so each
case below shows exactly what is wrong with it.
"""

from __future__ import annotations

import hashlib
import math
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tire_models import TireModel
from workbench import registry
from workbench.cases.case import Case, ImpactState, Impact, PostImpact, Vehicle, load_case
from workbench.cases.loader import CASE, closing_speed, load
from workbench.errors import InputError
from workbench.params import ParamSpec

DATA = Path(__file__).parent / "data"
EXAMPLE = DATA / "example.toml"

FAKE_TIRES = {
    "gim": TireModel("gim", "fake GIM", (
        ParamSpec("cornering_stiffness", "N", 17.0, (0.0, 1e7), "per axle", per_load=True),
        ParamSpec("sliding_ratio", "1", 0.8, (0.0, 1.0), "mu_d / mu_m"),
    ), force=None),
    "sakai": TireModel("sakai", "fake Sakai", (), force=None),
}
FAKE_EFFECTS = {
    "road_grade": SimpleNamespace(name="road_grade", description="fake grade", params=(
        ParamSpec("grade_percent", "%", 0.0, (-30.0, 30.0), "rise over run x 100"),
        ParamSpec("direction_deg", "deg", 0.0, (-360.0, 360.0), "uphill direction"),
    )),
    # a parameter without a usable default (NaN) must be given
    "aero_drag": SimpleNamespace(name="aero_drag", description="fake drag", params=(
        ParamSpec("cd_area", "m^2", math.nan, (0.0, 10.0), "drag area"),
        ParamSpec("air_density", "kg/m^3", 1.2, (0.5, 2.0), "air density"),
    )),
}


@pytest.fixture(autouse=True)
def plugins(monkeypatch):
    """Fake registries: tyre models gim and sakai, no effects (tests may add some); the real impact models."""
    found = {"tire_models": dict(FAKE_TIRES), "effects": {},
             "impact_models": {n: registry.load("impact_models", n) for n in registry.names("impact_models")}}

    def names(kind):
        return sorted(found[kind])

    def load_plugin(kind, name):
        if name not in found[kind]:
            raise InputError(f"unknown {kind} {name!r}")
        return found[kind][name]

    monkeypatch.setattr(registry, "names", names)
    monkeypatch.setattr(registry, "load", load_plugin)
    return found


def variant(tmp_path: Path, *edits: tuple[str, str], base: Path = EXAMPLE, append: str = "") -> Path:
    """A copy of ``base`` with each (old, new) edit applied once (old must be present)."""
    text = base.read_text()
    for old, new in edits:
        assert old in text, f"test edit does not apply: {old!r}"
        text = text.replace(old, new, 1)
    path = tmp_path / base.name
    path.write_text(text + append)
    for csv in DATA.glob("*.csv"):
        shutil.copy(csv, tmp_path / csv.name)
    return path


def problems_of(path: Path) -> list:
    with pytest.raises(InputError) as info:
        load(path)
    return info.value.problems


def assert_problem(path: Path, key: str, *fragments: str) -> None:
    """There is a problem at ``key`` whose message contains every fragment."""
    problems = problems_of(path)
    at_key = [p for p in problems if p.key == key]
    assert at_key, f"no problem at {key!r}; got:\n" + "\n".join(map(str, problems))
    assert any(all(f in p.message for f in fragments) for p in at_key), \
        f"no message at {key!r} with {fragments}; got:\n" + "\n".join(map(str, at_key))
    assert all(p.file == str(path) for p in problems)


# --------------------------------------------------------------------------- valid files

def test_example_loads_with_si_values():
    """The complete example of docs/case-format.md loads; numbers are SI inside."""
    case = load_case(EXAMPLE)
    assert isinstance(case, Case)
    assert case.name == "front-to-rear-example"
    assert case.title == "Front-to-rear collision, artificial data"
    a, b = case.vehicles
    assert (a.id, a.label, b.label) == ("A", "striking car", "struck car")
    assert a.mass == 1250.0 and a.yaw_inertia == 1900.0 and a.wheelbase == pytest.approx(2.6)
    assert a.cg_height == 0.55 and a.track_width == 1.5 and b.cg_height is None
    assert a.impact_state.speed == pytest.approx(50 / 3.6)            # 13.888... m/s
    assert b.impact_state.yaw == pytest.approx(math.radians(4.0))
    assert b.impact_state.course == pytest.approx(math.radians(4.0))  # default: yaw_deg
    assert a.pre_impact.x == -30.0 and a.pre_impact.speed == pytest.approx(60 / 3.6)
    assert b.pre_impact is None
    assert a.post_impact == PostImpact(friction=0.6, steer=0.0, slip_front=0.2, slip_rear=0.2)
    assert a.tires == {"gim": {"cornering_stiffness": 60000.0}} and b.tires == {}
    assert case.impact.x == 2.0 and case.impact.model == "ishikawa" and case.impact.params == {"e_n": 0.2, "e_t": 0.1}
    assert case.gravity == 9.81 and case.dt == 0.01 and case.t_max == 20.0
    obs = case.observations
    assert (obs.range_x, obs.range_y, obs.range_yaw) == (10.0, 10.0, pytest.approx(math.pi / 2))
    assert [r.vehicle for r in obs.rest] == ["A", "B"]
    assert obs.rest[0].yaw == pytest.approx(math.radians(9.0))
    assert obs.delta_v[0].delta_v == pytest.approx(17.5 / 3.6)
    assert obs.delta_v[0].sigma == pytest.approx(2.0 / 3.6)
    assert obs.has_sigmas and obs.trajectory is None


def test_example_parameters_priors_truth_keep_their_own_units_and_file_order():
    """[parameters], [priors], [truth], [measured] stay in their names' units, in file order."""
    case = load(EXAMPLE)
    assert list(case.parameters)[:4] == ["e_n", "e_t", "A.friction", "A.steer_deg"]
    assert case.parameters["A.steer_deg"] == (-45.0, 45.0)
    assert case.priors == {"A.friction": (0.75, 0.05)}
    assert case.truth["A.steer_deg"] == 3.0 and case.truth["B.steer_deg"] == -2.0
    assert case.measured == {"A.speed_kmh": 50.3}


def test_sha256_is_of_the_file_bytes():
    """Case.sha256 is the hex digest of the file as stored."""
    assert load(EXAMPLE).sha256 == hashlib.sha256(EXAMPLE.read_bytes()).hexdigest()


def test_defaults_are_filled():
    """A file with only the required keys gets every documented default."""
    case = load(DATA / "minimal.toml")
    a, b = case.vehicles
    assert case.title == "minimal"                                    # title: the name
    assert (a.label, b.label) == ("A", "B")                           # label: the id
    assert a.impact_state.course == pytest.approx(math.radians(30))   # course: yaw_deg
    assert a.impact_state.yaw_rate == 0.0
    assert a.impact_state.speed == pytest.approx(30 * 0.44704)        # _mph
    assert a.post_impact.steer == pytest.approx(math.radians(5))
    assert a.pre_impact is None and a.tires == {} and a.cg_height is None
    assert (case.gravity, case.dt, case.t_max) == (9.81, 0.01, 20.0)
    obs = case.observations
    assert (obs.range_x, obs.range_y, obs.range_yaw) == (10.0, 10.0, pytest.approx(math.pi / 2))
    assert obs.rest[0].sigma_xy == 0.05 and obs.rest[0].sigma_yaw == pytest.approx(math.radians(1.0))
    assert not obs.has_sigmas                                         # no sigma written
    assert case.parameters == {} and case.priors == {} and case.truth == {} and case.effects == ()


def test_no_observations_table_gives_none(tmp_path):
    """A case without [observations] (fine for simulate) has observations None."""
    path = tmp_path / "no_obs.toml"
    path.write_text((DATA / "minimal.toml").read_text().split("[observations]")[0])
    assert load(path).observations is None


def test_written_sigma_sets_has_sigmas(tmp_path):
    """A sigma written for a rest position makes has_sigmas true."""
    path = variant(tmp_path, ('yaw_deg = 40.0\n', 'yaw_deg = 40.0\nsigma_yaw_deg = 2.0\n'),
                   base=DATA / "minimal.toml")
    obs = load(path).observations
    assert obs.has_sigmas and obs.rest[0].sigma_yaw == pytest.approx(math.radians(2.0))


def test_simulation_and_road_tables_are_read(tmp_path):
    """[simulation] dt, t_max and [road] gravity are known keys, read as given."""
    path = variant(tmp_path, ("dt = 0.01", "dt = 0.005"), ("t_max = 20.0", "t_max = 8"),
                   ("gravity = 9.81", "gravity = 9.80665"))
    case = load(path)
    assert (case.dt, case.t_max, case.gravity) == (0.005, 8.0, 9.80665)


def test_trajectory_is_read_relative_to_the_case_with_defaults():
    """The trajectory CSV is found beside the case; yaw in rad; missing columns and cells take defaults."""
    case = load(DATA / "trajectory_case.toml")
    tr = case.observations.trajectory
    assert tr.file == DATA / "trajectory.csv" and tr.source == "drone video"
    assert list(tr.vehicle) == ["A", "A", "B", "B"]
    np.testing.assert_allclose(tr.t, [0.0, 0.5, 0.0, 0.5])
    np.testing.assert_allclose(tr.yaw, np.radians([0.0, 2.0, 4.0, 6.0]))
    np.testing.assert_allclose(tr.sigma_xy, [0.2, 0.10, 0.3, 0.3])     # empty cell: 0.10
    np.testing.assert_allclose(tr.sigma_yaw, np.radians([2.0] * 4))    # no column: 2.0 deg
    np.testing.assert_allclose(tr.point_x, [0.0, 1.5, 0.0, 0.0])
    np.testing.assert_allclose(tr.point_y, 0.0)
    assert case.observations.has_sigmas


def test_trajectory_time_offset_is_a_parameter_only_with_a_trajectory(tmp_path):
    """trajectory.time_offset may be under [parameters] where the case has a trajectory, not otherwise."""
    edits = (("[parameters]                                # the unknowns",
              '[parameters]\n"trajectory.time_offset" = [-1.0, 1.0]\n#'),
             ("e_t = 0.1\n", 'e_t = 0.1\n"trajectory.time_offset" = 0.0\n'))
    assert "trajectory.time_offset" in load(variant(tmp_path, *edits, base=DATA / "trajectory_case.toml")).parameters
    assert_problem(variant(tmp_path, *edits), 'parameters."trajectory.time_offset"', "offers no parameter")


def test_impact_speed_is_addressable(tmp_path):
    """<id>.speed_kmh, impact.normal_deg are parameter names the case offers."""
    path = variant(tmp_path, ('e_n = [-1.0, 1.0]', 'e_n = [-1.0, 1.0]\n"A.speed_kmh" = [30, 80]\n'
                                                   '"impact.normal_deg" = [-10, 10]'),
                   ("e_t = 0.1\n", 'e_t = 0.1\n"A.speed_kmh" = 50.0\n"impact.normal_deg" = 0.0\n'))
    assert load(path).parameters["A.speed_kmh"] == (30.0, 80.0)


def test_example_loads_with_the_installed_tire_models(monkeypatch):
    """With the real registry, the example's [vehicles.tires] gim override is valid."""
    monkeypatch.undo()
    assert load(EXAMPLE).vehicles[0].tires["gim"]["cornering_stiffness"] == 60000.0


# --------------------------------------------------------------------------- whole-file refusals

@pytest.mark.parametrize("name, fragment", [
    ("syntax_error.toml", "TOML syntax error"),
    ("empty.toml", "empty"),
    ("no_such_case.toml", "not found"),
])
def test_unreadable_files_are_refused(name, fragment):
    """A TOML syntax error (with line and column), an empty file, a missing file: one clear problem."""
    problems = problems_of(DATA / name)
    assert len(problems) == 1 and fragment in problems[0].message
    assert problems[0].file == str(DATA / name)
    if name == "syntax_error.toml":
        assert "line 3" in problems[0].message and "column" in problems[0].message


def test_a_directory_is_refused():
    """A directory given as the case is refused, not a traceback."""
    assert "directory" in problems_of(DATA)[0].message


def test_comment_only_file_is_empty(tmp_path):
    """A file with only comments has no keys: refused as empty."""
    path = tmp_path / "c.toml"
    path.write_text("# nothing here\n")
    assert "empty" in problems_of(path)[0].message


def test_unsupported_format_stops_at_the_format(tmp_path):
    """format = 2 is one problem (the rest of the file is not interpreted as format 1)."""
    problems = problems_of(variant(tmp_path, ("format = 1", "format = 2")))
    assert len(problems) == 1 and problems[0].key == "format" and "unsupported format 2" in problems[0].message


# --------------------------------------------------------------------------- one malformed kind each

THIRD_VEHICLE = """
[[vehicles]]
id = "C"
mass = 1000.0
yaw_inertia = 1500.0
cg_to_front_axle = 1.0
cg_to_rear_axle = 1.4
length = 4.0
width = 1.6
front_overhang = 0.8
[vehicles.impact_state]
x = 10.0
y = 0.0
yaw_deg = 0.0
speed_kmh = 0.0
[vehicles.post_impact]
friction = 0.6
steer_deg = 0.0
slip_front = 0.0
slip_rear = 0.0
"""
EFFECT = '[[effects]]\nname = "road_grade"\ngrade_percent = 4.0\n'
B_STATE = "x = 4.35\ny = 0.3\nyaw_deg = 4.0\n"

MALFORMED = [
    # (id, what is wrong, edits, text appended, key, message fragments)
    ("format-missing", "no format key", [("format = 1\n", "")], "",
     "format", ["missing required key 'format'"]),
    ("format-string", "format as a string", [("format = 1", 'format = "1"')], "",
     "format", ["unsupported format '1'"]),
    ("unknown-key", "typo in a vehicle key", [("mass = 1250.0", "mas = 1250.0")], "",
     "vehicles[0].mas", ["unknown key 'mas'", "did you mean 'mass'?"]),
    ("unknown-nested-key", "unit suffix typo", [("yaw_rate_deg_s = 0.0", "yaw_rate_deg = 0.0")], "",
     "vehicles[0].impact_state.yaw_rate_deg", ["unknown key", "did you mean 'yaw_rate_deg_s'?"]),
    ("unknown-table", "typo in a table name", [("[measured]", "[measurd]")], "",
     "measurd", ["unknown key 'measurd'", "did you mean 'measured'?"]),
    ("unknown-key-no-match", "a key like no known one", [("[road]", '[road]\nzzzz = 1')], "",
     "road.zzzz", ["unknown key 'zzzz'", "gravity"]),
    ("missing-key", "no width", [("width = 1.75 ", "#")], "",
     "vehicles[0].width", ["missing required key 'width'"]),
    ("missing-speed", "no impact speed", [("speed_kmh = 20.0\n", "")], "",
     "vehicles[1].impact_state.speed_kmh", ["missing required key 'speed_kmh' (or 'speed_mph')"]),
    ("missing-table", "no post_impact for B", [("[vehicles.post_impact]\nfriction = 0.6\nsteer_deg = 0.0\n"
                                                 "slip_front = 0.2\nslip_rear = 0.2\n", "")], "",
     "vehicles[1].post_impact", ["missing required table 'post_impact'"]),
    ("table-typo", "impact table misspelt", [("[impact]", "[impact_notes]")], "",
     "impact_notes", ["unknown key", "did you mean 'impact'?"]),
    ("missing-impact", "no impact table", [("[impact]", "[zz]")], "",
     "impact", ["missing required table 'impact'"]),
    ("string-for-number", "mass quoted", [("mass = 1250.0", 'mass = "1250"')], "",
     "vehicles[0].mass", ["must be a number", "string '1250'"]),
    ("bool-for-number", "width true", [("width = 1.75", "width = true")], "",
     "vehicles[0].width", ["must be a number", "boolean true"]),
    ("string-for-string", "id a number", [('id = "B"', "id = 2")], "",
     "vehicles[1].id", ["must be a string"]),
    ("nan", "length nan", [("length = 4.40", "length = nan")], "",
     "vehicles[0].length", ["finite", "nan"]),
    ("inf", "x infinite", [("x = 2.0  ", "x = inf  ")], "",
     "impact.x", ["finite", "inf"]),
    ("negative-mass", "mass < 0", [("mass = 1200.0", "mass = -1200.0")], "",
     "vehicles[1].mass", ["must be positive", "-1200.0"]),
    ("zero-yaw-inertia", "yaw_inertia = 0", [("yaw_inertia = 1900.0", "yaw_inertia = 0")], "",
     "vehicles[0].yaw_inertia", ["must be positive"]),
    ("negative-length", "l_f < 0", [("cg_to_front_axle = 1.10", "cg_to_front_axle = -1.10")], "",
     "vehicles[0].cg_to_front_axle", ["must be positive"]),
    ("zero-overhang", "front_overhang 0", [("front_overhang = 0.85", "front_overhang = 0.0")], "",
     "vehicles[1].front_overhang", ["must be positive"]),
    ("negative-cg-height", "cg_height < 0", [("cg_height = 0.55", "cg_height = -0.55")], "",
     "vehicles[0].cg_height", ["must be positive"]),
    ("zero-dt", "dt = 0", [("dt = 0.01", "dt = 0.0")], "",
     "simulation.dt", ["must be positive"]),
    ("negative-t-max", "t_max < 0", [("t_max = 20.0", "t_max = -1.0")], "",
     "simulation.t_max", ["must be positive"]),
    ("zero-gravity", "gravity = 0", [("gravity = 9.81", "gravity = 0")], "",
     "road.gravity", ["must be positive"]),
    ("negative-rest-sigma", "sigma_xy < 0", [("sigma_xy = 0.05", "sigma_xy = -0.05")], "",
     "observations.rest[0].sigma_xy", ["must be positive"]),
    ("zero-yaw-sigma", "sigma_yaw_deg = 0", [("sigma_yaw_deg = 1.0", "sigma_yaw_deg = 0.0")], "",
     "observations.rest[0].sigma_yaw_deg", ["must be positive"]),
    ("zero-delta-v-sigma", "sigma_kmh = 0", [("sigma_kmh = 2.0", "sigma_kmh = 0")], "",
     "observations.delta_v[0].sigma_kmh", ["must be positive"]),
    ("negative-range", "ranges x < 0", [("ranges = { x = 10.0", "ranges = { x = -10.0")], "",
     "observations.ranges.x", ["must be positive"]),
    ("three-vehicles", "a third vehicle", [], THIRD_VEHICLE,
     "vehicles", ["exactly two vehicles", "found 3"]),
    ("duplicate-id", "B renamed A", [('id = "B"', 'id = "A"')], "",
     "vehicles[1].id", ["duplicate vehicle id 'A'"]),
    ("malformed-id", "id starts with a digit", [('id = "B"', 'id = "2B"')], "",
     "vehicles[1].id", ["'2B' is not a valid vehicle id"]),
    ("id-with-dot", "id with a dot", [('id = "A"', 'id = "A.1"')], "",
     "vehicles[0].id", ["'A.1' is not a valid vehicle id"]),
    ("malformed-name", "name with spaces", [('name = "front-to-rear-example"', 'name = "front to rear"')], "",
     "name", ["not a valid case name"]),
    ("kmh-and-mph", "both speed units", [("speed_kmh = 50.0", "speed_kmh = 50.0\nspeed_mph = 31.0")], "",
     "vehicles[0].impact_state.speed_mph", ["give only one of 'speed_kmh' and 'speed_mph'"]),
    ("negative-speed", "speed < 0", [("speed_kmh = 20.0", "speed_kmh = -20.0")], "",
     "vehicles[1].impact_state.speed_kmh", ["must not be negative"]),
    # probe (session 29): 1e300 km/h at the approach's start was exit 1, an OverflowError squaring it
    ("pre-impact-speed-huge", "pre_impact 1e300 km/h", [("speed_kmh = 60.0", "speed_kmh = 1e300")], "",
     "vehicles[0].pre_impact.speed_kmh", ["1e+300 is outside the physical limit [0, 500] km/h"]),
    ("impact-speed-huge", "impact 1e300 km/h beside an approach", [("speed_kmh = 50.0", "speed_kmh = 1e300")], "",
     "vehicles[0].impact_state.speed_kmh", ["1e+300 is outside the physical limit [0, 500] km/h"]),
    ("pre-impact-unknown", "typo in pre_impact", [("speed_kmh = 60.0", "speed_kph = 60.0")], "",
     "vehicles[0].pre_impact.speed_kph", ["unknown key 'speed_kph'", "did you mean"]),
    ("slip-above-one", "slip 1.5", [("slip_front = 0.2", "slip_front = 1.5")], "",
     "vehicles[0].post_impact.slip_front", ["must be in [0, 1]", "1.5"]),
    ("slip-negative", "slip < 0", [("slip_rear = 0.2\n\n[impact]", "slip_rear = -0.1\n\n[impact]")], "",
     "vehicles[1].post_impact.slip_rear", ["must be in [0, 1]"]),
    ("friction-negative", "friction < 0", [("friction = 0.6 ", "friction = -0.6 ")], "",
     "vehicles[0].post_impact.friction", ["must not be negative"]),
    ("bounds-order", "low > high", [("e_n = [-1.0, 1.0]", "e_n = [1.0, -1.0]")], "",
     "parameters.e_n", ["low < high", "[1.0, -1.0]"]),
    ("bounds-equal", "low == high", [("e_n = [-1.0, 1.0]", "e_n = [0.5, 0.5]")], "",
     "parameters.e_n", ["low < high"]),
    ("bounds-infinite", "high inf", [('"A.friction" = [0.0, 1.0]', '"A.friction" = [0.0, inf]')], "",
     'parameters."A.friction"', ["finite"]),
    ("bounds-three", "a 3-list", [("e_t = [-1.0, 1.0]", "e_t = [-1.0, 0.0, 1.0]")], "",
     "parameters.e_t", ["list of two numbers", "length 3"]),
    ("bounds-number", "a number", [("e_t = [-1.0, 1.0]", "e_t = 1.0")], "",
     "parameters.e_t", ["list of two numbers"]),
    ("bounds-strings", "strings", [("e_t = [-1.0, 1.0]", 'e_t = ["a", "b"]')], "",
     "parameters.e_t", ["must be a number"]),
    ("parameter-unquoted", "a dotted name without quotes", [('"A.friction" = [0.0, 1.0]', 'A.friction = [0.0, 1.0]')],
     "", "parameters.A", ["not a table", '"A.friction" = ...']),
    ("parameter-not-offered", "typo in a name", [('"B.slip_rear" = [0.0, 1.0]', '"B.slip_rer" = [0.0, 1.0]')], "",
     'parameters."B.slip_rer"', ["offers no parameter named 'B.slip_rer'", "did you mean 'B.slip_rear'?"]),
    ("parameter-unknown-vehicle", "vehicle C", [('e_n = [-1.0, 1.0]', 'e_n = [-1.0, 1.0]\n"C.friction" = [0, 1]')],
     "", 'parameters."C.friction"', ["offers no parameter named 'C.friction'"]),
    ("prior-not-parameter", "prior on a non-parameter", [('"A.friction" = [0.75, 0.05]', '"A.speed_kmh" = [50, 5]')],
     "", 'priors."A.speed_kmh"', ["prior for 'A.speed_kmh'", "not under [parameters]"]),
    ("prior-sd-zero", "sd 0", [('"A.friction" = [0.75, 0.05]', '"A.friction" = [0.75, 0.0]')], "",
     'priors."A.friction"', ["sd must be positive"]),
    ("prior-sd-negative", "sd < 0", [('"A.friction" = [0.75, 0.05]', '"A.friction" = [0.75, -0.05]')], "",
     'priors."A.friction"', ["sd must be positive"]),
    # probe (session 29): sd 1e300 said nothing yet counted as an observed number (and chose wls)
    ("prior-sd-huge", "sd 1e300", [('"A.friction" = [0.75, 0.05]', '"A.friction" = [0.75, 1e300]')], "",
     'priors."A.friction"', ["sd 1e+300 is over 10 times the parameter's range"]),
    ("truth-not-parameter", "truth on a non-parameter", [("e_t = 0.1\n", 'e_t = 0.1\n"impact.x" = 2.0\n')], "",
     'truth."impact.x"', ["truth value for 'impact.x'", "not under [parameters]"]),
    ("truth-incomplete", "a parameter without truth", [('"B.slip_rear" = 0.4\n', "")], "",
     'truth."B.slip_rear"', ["no truth value for 'B.slip_rear'"]),
    ("truth-string", "truth a string", [('"A.slip_rear" = 0.2', '"A.slip_rear" = "0.2"')], "",
     'truth."A.slip_rear"', ["must be a number"]),
    ("measured-not-offered", "measured typo", [('"A.speed_kmh" = 50.3', '"A.sped_kmh" = 50.3')], "",
     'measured."A.sped_kmh"', ["offers no quantity", "did you mean 'A.speed_kmh'?"]),
    ("rest-unknown-vehicle", "rest for C", [('vehicle = "B"', 'vehicle = "C"')], "",
     "observations.rest[1].vehicle", ["no vehicle has id 'C'", "vehicles: A, B"]),
    ("delta-v-unknown-vehicle", "delta_v for Z", [('vehicle = "A"                               # (from',
                                                    'vehicle = "Z"  # (from')], "",
     "observations.delta_v[0].vehicle", ["no vehicle has id 'Z'"]),
    ("rest-twice", "two rests for A", [('vehicle = "B"', 'vehicle = "A"')], "",
     "observations.rest[1].vehicle", ["second rest position for vehicle 'A'"]),
    # probe (session 29): one car's delta-v listed twice counted twice, exit 0 (as a rest position would)
    ("delta-v-twice", "two delta-v for A", [("sigma_kmh = 2.0\n", 'sigma_kmh = 2.0\n[[observations.delta_v]]\n'
                                               'vehicle = "A"\nkmh = 40.0\nsigma_kmh = 2.0\n')], "",
     "observations.delta_v[1].vehicle", ["second delta-v for vehicle 'A'", "first at observations.delta_v[0]"]),
    ("delta-v-negative", "kmh < 0", [("kmh = 17.5", "kmh = -17.5")], "",
     "observations.delta_v[0].kmh", ["must not be negative"]),
    ("delta-v-both-units", "kmh and mph", [("kmh = 17.5", "kmh = 17.5\nmph = 10.0")], "",
     "observations.delta_v[0].mph", ["give only one of 'kmh' and 'mph'"]),
    ("trajectory-missing-file", "no such CSV", [('ranges =', '[observations.trajectory]\nfile = "gone.csv"\n'
                                                 '[observations.x]\nranges =')], "",
     "observations.trajectory.file", ["'gone.csv' not found"]),
    ("effect-unknown", "road_grade not registered", [], EFFECT,
     "effects[0].name", ["unknown effect 'road_grade'"]),
    ("effect-duplicate-id", "two road_grade without ids", [], EFFECT + EFFECT,
     "effects[1].id", ["duplicate effect id 'road_grade'"]),
    ("effect-bad-id", "effect id with a dot", [], EFFECT + 'id = "g.1"\n',
     "effects[0].id", ["not a valid effect id"]),
    ("effect-id-is-vehicle", "effect id A", [], EFFECT + 'id = "A"\n',
     "effects[0].id", ["taken by a vehicle"]),
    ("effect-without-name", "no name", [], '[[effects]]\nid = "g"\n',
     "effects[0].name", ["missing required key 'name'"]),
    ("tire-model-unknown", "gimm", [("gim = {", "gimm = {")], "",
     "vehicles[0].tires.gimm", ["unknown tyre model 'gimm'", "did you mean 'gim'?"]),
    ("tire-param-unknown", "typo in a tyre parameter", [("cornering_stiffness = 60000.0", "cornering_stifness = 1.0")],
     "", "vehicles[0].tires.gim.cornering_stifness", ["unknown parameter", "cornering_stiffness"]),
    ("tire-param-invalid", "negative stiffness", [("cornering_stiffness = 60000.0", "cornering_stiffness = -5.0")],
     "", "vehicles[0].tires.gim.cornering_stiffness", ["outside the valid range"]),
    ("tire-param-three", "three axles", [("cornering_stiffness = 60000.0", "cornering_stiffness = [1.0, 2.0, 3.0]")],
     "", "vehicles[0].tires.gim.cornering_stiffness", ["[front, rear]"]),
    ("tires-not-table", "gim = 3", [("gim = { cornering_stiffness = 60000.0 }", "gim = 3")], "",
     "vehicles[0].tires.gim", ["must be a table"]),
    ("not-approaching", "A slower than B", [("speed_kmh = 50.0", "speed_kmh = 10.0")], "",
     "impact", ["not approaching", "closing speed", "-2.764 m/s"]),
    ("not-approaching-normal", "normal reversed", [("normal_deg = 0.0", "normal_deg = 180.0")], "",
     "impact", ["not approaching", "-8.347 m/s"]),
]


@pytest.mark.parametrize("what, edits, append, key, fragments",
                         [m[1:] for m in MALFORMED], ids=[m[0] for m in MALFORMED])
def test_malformed_case_names_key_and_problem(tmp_path, what, edits, append, key, fragments):
    """Each malformed kind is refused with a problem at its key whose message says what is wrong."""
    assert_problem(variant(tmp_path, *edits, append=append), key, *fragments)


@pytest.mark.parametrize("csv, fragments", [
    ("trajectory_bad_rows.csv", [
        "line 3: 4 values, but the header has 6 columns",
        "line 4: column 'x': 'abc' is not a number",
        "line 5: no vehicle has id 'C'",
        "line 6: column 'y': 'nan' is not a finite number",
        "line 7: column 'sigma_xy': a standard deviation must be positive",
    ]),
    ("trajectory_missing_column.csv", ["line 1: missing required column(s) yaw_deg"]),
    ("trajectory_unknown_column.csv", ["line 1: unknown column 'sigma_x'; did you mean 'sigma_xy'?"]),
])
def test_bad_trajectory_files_report_the_line(tmp_path, csv, fragments):
    """Bad trajectory rows and headers are each reported with the CSV line number."""
    path = variant(tmp_path, ('file = "trajectory.csv"', f'file = "{csv}"'), base=DATA / "trajectory_case.toml")
    messages = [p.message for p in problems_of(path) if p.key == "observations.trajectory.file"]
    for f in fragments:
        assert any(f in m for m in messages), f"{f!r} not in {messages}"
    assert len(messages) == len(fragments)


def test_trajectory_with_only_a_header_is_refused(tmp_path):
    """A trajectory file with a header and no rows is refused."""
    path = variant(tmp_path, ('file = "trajectory.csv"', 'file = "head.csv"'), base=DATA / "trajectory_case.toml")
    (tmp_path / "head.csv").write_text("vehicle,t,x,y,yaw_deg\n")
    assert_problem(path, "observations.trajectory.file", "no rows")


def test_many_bad_rows_are_capped(tmp_path):
    """A trajectory with thousands of bad rows lists a few and counts the rest."""
    path = variant(tmp_path, ('file = "trajectory.csv"', 'file = "many.csv"'), base=DATA / "trajectory_case.toml")
    (tmp_path / "many.csv").write_text("vehicle,t,x,y,yaw_deg\n" + "A,0,x,0,0\n" * 1000)
    messages = [p.message for p in problems_of(path)]
    assert len(messages) == 21 and "980 more bad rows" in messages[-1]


# --------------------------------------------------------------------------- all problems at once

def test_a_misspelt_impact_model_is_one_problem_not_its_parameters_again(tmp_path):
    """Probe (session 29): `model = "ishikwa"` gave the right "did you mean 'ishikawa'" and then "the
    case offers no parameter named 'e_n'" (and e_t, under [parameters], [priors], [truth]): the
    same mistake said again. Now the model's typo alone."""
    path = variant(tmp_path, ("[impact]", '[impact]\nmodel = "ishikwa"'))
    problems = problems_of(path)
    assert [p.key for p in problems] == ["impact.model"], problems
    assert "did you mean 'ishikawa'" in problems[0].message


def test_an_unknown_parameter_is_not_asked_for_in_truth_as_well(tmp_path):
    """Session 33's probe: a parameter name the case does not offer ("parameters.e_nn: the case
    offers no parameter named 'e_nn'") was followed by "truth.e_nn: no truth value for 'e_nn'",
    asking for a value of what the line before said does not exist. Now the one problem."""
    path = variant(tmp_path, ("[parameters]", "[parameters]\ne_nn = [0.0, 1.0]"))
    problems = problems_of(path)
    assert [p.key for p in problems] == ["parameters.e_nn"], problems
    assert "did you mean" in problems[0].message or "parameter names" in problems[0].message


def test_an_impact_state_misnamed_is_not_followed_by_a_nan_closing_speed(tmp_path):
    """Session 33's probe: A's [vehicles.impact_state] written as initial_state (a one-vehicle case's
    table) gave the right "unknown key 'initial_state'; did you mean 'impact_state'" and then "the
    vehicles are not approaching ... closing speed +nan m/s", computed from the missing state."""
    base = Path(__file__).resolve().parents[1] / "experiments" / "cases" / "front-to-rear.toml"
    path = tmp_path / "c.toml"
    path.write_text(base.read_text().replace("[vehicles.impact_state]", "[vehicles.initial_state]", 1))
    problems = problems_of(path)
    assert problems and not any("nan" in p.message for p in problems), problems
    assert any("initial_state" in p.key for p in problems), problems


def test_a_crush_that_is_no_table_is_one_problem_not_its_keys_again(tmp_path):
    """Session 33's probe: `crush = 5` gave "must be a table, not 5" and then a "missing required key"
    for each of its four keys. Now the one problem."""
    base = Path(__file__).resolve().parents[1] / "experiments" / "cases" / "impact-study" / "front-to-rear.toml"
    text = base.read_text()
    head, tail = text.split("[vehicles.crush]                            # front of A\n", 1)
    body_end = tail.index("\n\n")
    path = tmp_path / "c.toml"
    path.write_text(head.replace('id = "A"\n', 'id = "A"\ncrush = 5\n', 1) + tail[body_end + 2:])
    problems = problems_of(path)
    assert [p.key for p in problems] == ["vehicles[0].crush"], problems


@pytest.mark.parametrize("value", ['"x"', "nan"])
def test_a_refused_truth_value_is_one_problem_not_its_placeholder_again(tmp_path, value):
    """Probe (session 29): `"A.friction" = "x"` under [truth] was followed by "must be a finite
    number, not nan" (the walk's placeholder reported as a value), and a nan was said twice."""
    path = variant(tmp_path, ('"A.friction" = 0.75\n', f'"A.friction" = {value}\n'))
    problems = [p for p in problems_of(path) if p.key == 'truth."A.friction"']
    assert len(problems) == 1, problems
    assert value == "nan" or "nan" not in problems[0].message, problems


def test_multiple_problems_are_reported_together(tmp_path):
    """One pass reports every problem of the file, each at its own key."""
    path = variant(tmp_path,
                   ("mass = 1250.0", "mas = 1250.0"),
                   ("width = 1.70", "width = -1.70"),
                   ("slip_front = 0.2", "slip_front = 2"),
                   ('e_n = [-1.0, 1.0]', 'e_n = [1.0, -1.0]'),
                   ('vehicle = "B"', 'vehicle = "C"'),
                   ('"A.friction" = [0.75, 0.05]', '"A.friction" = [0.75, 0]'))
    keys = {p.key for p in problems_of(path)}
    assert {"vehicles[0].mas", "vehicles[1].width", "vehicles[0].post_impact.slip_front", "parameters.e_n",
            "observations.rest[1].vehicle", 'priors."A.friction"'} <= keys
    assert "vehicles[0].mass" not in keys   # the typo is reported once, as the unknown key
    with pytest.raises(InputError) as info:
        load(path)
    assert str(path) in str(info.value) and "vehicles[1].width" in str(info.value)


def test_observation_list_must_be_an_array_of_tables(tmp_path):
    """delta_v written as a number, not [[observations.delta_v]] tables, is refused."""
    path = variant(tmp_path, ("[observations]\n", "[observations]\ndelta_v = 5\n"), base=DATA / "minimal.toml")
    assert_problem(path, "observations.delta_v", "must be an array of tables")


def test_unknown_vehicle_id_does_not_cascade(tmp_path):
    """A vehicle without a usable id does not produce a wave of 'no parameter' follow-on messages."""
    path = variant(tmp_path, ('id = "B"', "id = 7"))
    keys = [p.key for p in problems_of(path)]
    assert "vehicles[1].id" in keys and not any(k.startswith("parameters.") for k in keys)


# --------------------------------------------------------------------------- effects with a registered plugin

def test_registered_effect_params_are_validated_and_defaults_filled(tmp_path, plugins):
    """A registered effect's parameters are read in their own units, defaults filled, names addressable."""
    plugins["effects"].update(FAKE_EFFECTS)
    path = variant(tmp_path, ('e_n = [-1.0, 1.0]', 'e_n = [-1.0, 1.0]\n"grade.grade_percent" = [-10, 10]'),
                   ("e_t = 0.1\n", 'e_t = 0.1\n"grade.grade_percent" = 4.0\n'),
                   append='[[effects]]\nname = "road_grade"\nid = "grade"\ngrade_percent = 4.0\n'
                          '[[effects]]\nname = "aero_drag"\ncd_area = 0.7\n')
    case = load(path)
    grade, drag = case.effects
    assert (grade.name, grade.id, grade.params) == ("road_grade", "grade", {"grade_percent": 4.0, "direction_deg": 0.0})
    assert (drag.id, drag.params) == ("aero_drag", {"cd_area": 0.7, "air_density": 1.2})
    assert case.parameters["grade.grade_percent"] == (-10.0, 10.0)


@pytest.mark.parametrize("effect, key, fragment", [
    ('name = "road_grade"\ngrade_pct = 4.0\n', "effects[0].grade_pct", "did you mean 'grade_percent'?"),
    ('name = "road_grade"\ngrade_percent = 45.0\n', "effects[0].grade_percent", "outside the valid range"),
    ('name = "road_grade"\ngrade_percent = "4"\n', "effects[0].grade_percent", "must be a number"),
    ('name = "aero_drag"\n', "effects[0].cd_area", "missing required parameter 'cd_area'"),
    ('name = "road_grad"\n', "effects[0].name", "did you mean 'road_grade'"),
])
def test_registered_effect_bad_params(tmp_path, plugins, effect, key, fragment):
    """A registered effect's parameters are checked by name and range against its ParamSpecs."""
    plugins["effects"].update(FAKE_EFFECTS)
    assert_problem(variant(tmp_path, append="[[effects]]\n" + effect), key, fragment)


def test_effect_parameter_not_declared_is_not_offered(tmp_path, plugins):
    """A parameter name for an effect parameter the effect does not have is refused."""
    plugins["effects"].update(FAKE_EFFECTS)
    path = variant(tmp_path, ('e_n = [-1.0, 1.0]', 'e_n = [-1.0, 1.0]\n"road_grade.slope" = [0, 1]'), append=EFFECT)
    assert_problem(path, 'parameters."road_grade.slope"', "offers no parameter")


# --------------------------------------------------------------------------- the approach check

def _vehicle(vid, x, y, speed, course, yaw_rate):
    state = ImpactState(x=x, y=y, yaw=course, speed=speed, course=course, yaw_rate=yaw_rate)
    return Vehicle(vid, vid, 1000.0, 1500.0, 1.0, 1.5, 4.0, 1.7, 0.8, state, PostImpact(0.7, 0.0, 0.0, 0.0))


def test_closing_speed_counts_the_yaw_rate():
    """The impact centre's velocity includes yaw_rate x r: a spinning car can approach a parked one."""
    spinning = _vehicle("A", 0.0, 0.0, 0.0, 0.0, 1.0)       # centre at r = (2, 0): v = (0, 2) m/s
    parked = _vehicle("B", 2.0, 3.0, 0.0, 0.0, 0.0)
    impact = Impact(x=2.0, y=0.0, normal=math.pi / 2, params={"e_n": 0.1, "e_t": 0.0})
    assert closing_speed(spinning, parked, impact) == pytest.approx(2.0)
    assert closing_speed(parked, spinning, impact) == pytest.approx(-2.0)


# --------------------------------------------------------------------------- the schema

def test_schema_knows_the_project_tables():
    """[road] and [simulation] are known tables of the one schema (later keys are one line there)."""
    assert {"road", "simulation", "effects", "measured"} <= set(CASE)
    assert set(CASE["simulation"].schema) == {"dt", "t_max"}
