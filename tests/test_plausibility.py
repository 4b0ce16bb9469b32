"""Plausibility: physical limits (exit 2), plausible ranges (warnings), bounded work, answers that know
when they are wrong (issue 10 points 1-2, issue 8 point 4).

Each probe of the issue is reproduced on the front-to-rear example case: a value outside its
physical limit must give exit 2 with the key named and nothing written, wherever it enters (the case
file, --set, [parameters] bounds, effect parameters); a value outside the plausible range, a car that
never stops, an impact that gains energy and an answer that moves when the step is halved must give
a warning in the output's JSON.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from workbench.cases import plausibility
from workbench.cli import main
from workbench.physics import checks

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "experiments" / "cases" / "front-to-rear.toml"
TEXT = CASE.read_text()


def _case(tmp_path, *replacements, name="probe.toml"):
    text = TEXT
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new, 1)
    p = tmp_path / name
    p.write_text(text)
    return p


def _exit_2_nothing_written(tmp_path, capsys, argv, *needles):
    out = tmp_path / "out"
    code = main([*map(str, argv), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    for needle in needles:
        assert needle in err, err
    assert "Traceback" not in err
    assert not out.exists(), "an output was written for bad input"
    return err


SET_PROBES = [  # the probes: each passed with exit 0 before
    ("A.friction=-3", "A.friction"),
    ("A.friction=-0.5", "A.friction"),
    ("A.slip_front=7", "A.slip_front"),
    ("A.slip_front=5", "A.slip_front"),
    ("e_n=-5", "e_n"),
    ("A.steer_deg=1e308", "A.steer_deg"),
    ("B.speed_kmh=5000", "B.speed_kmh"),
]


@pytest.mark.parametrize("item,key", SET_PROBES, ids=[p[0] for p in SET_PROBES])
def test_set_outside_the_physical_limit_exits_2(item, key, tmp_path, capsys):
    """--set takes the same physical limits as the case file (friction >= 0, slip ratio in [0, 1],
    restitution in [-1, 1], steer within 90 deg, speed under 500 km/h): exit 2 naming --set and the key."""
    _exit_2_nothing_written(tmp_path, capsys, ["simulate", CASE, "--set", item], "--set", key,
                            "physical limit")


SET_GEOMETRY_PROBES = [  # session 26's probes: exit 0 with one "unphysical" warning before
    (["A.speed_kmh=0"], "A.speed_kmh: with these values the vehicles are not approaching"),
    (["impact.normal_deg=180"], "impact.normal_deg: with these values the vehicles are not approaching"),
    (["impact.x=50"], "impact.x: the impact centre (50, 0.2) lies 48 m outside vehicle A's outline"),
    # session 33's probe: a centre off in y was reported under impact.x, a key the user had not touched
    (["impact.y=40"], "impact.y: the impact centre (2, 40) lies"),
    (["A.speed_kmh=50", "A.speed_mph=30"], "A.speed_mph: A.speed_kmh is set too: one speed in two units"),
    # probe (session 29): one name set twice, the last silently won
    (["A.friction=0.5", "A.friction=0.7"], "A.friction: given twice (0.5 and 0.7); set it once"),
    # session 35's probe: A at 180 km/h after starting at 60 km/h 30 m back (written: exit 2) was exit 0 silent
    (["A.speed_kmh=180"], "A.speed_kmh: vehicles[0].pre_impact.speed_kmh: 60 km/h at the start and 180 km/h at "
                          "the impact 30 m on need a uniform acceleration of 3.78 g"),
]


@pytest.mark.parametrize("items,needle", SET_GEOMETRY_PROBES, ids=["+".join(p[0]) for p in SET_GEOMETRY_PROBES])
def test_set_that_breaks_the_impact_configuration_exits_2(items, needle, tmp_path, capsys):
    """--set values are checked as the same values written in the case are (loader.closing_speed,
    plausibility.geometry_problems): A at 0 km/h behind B (the closing speed along the normal
    -5.5 m/s), the normal turned round, the centre 48 m from A's outline; and one speed given in
    km/h and in mph, of which the last one won. Exit 2 naming --set and the names."""
    argv = ["simulate", CASE]
    for item in items:
        argv += ["--set", item]
    _exit_2_nothing_written(tmp_path, capsys, argv, "--set: " + needle)
    main(["simulate", str(CASE), "--set", "A.speed_kmh=60", "--out", str(tmp_path / "fine")])  # a faster A: fine
    assert (tmp_path / "fine" / "summary.json").exists()


def test_one_speed_under_two_names_exits_2(tmp_path, capsys):
    """Probe (session 26): A.speed_kmh = [30, 70] and A.speed_mph = [20, 40] both under [parameters]:
    `estimate` gave 65.8 km/h and 27.0 mph for the one speed. Exit 2 naming the second name."""
    p = _case(tmp_path, ("\ne_n = [-1.0, 1.0]", '\n"A.speed_kmh" = [30.0, 70.0]\n"A.speed_mph" = [20.0, 40.0]\ne_n = [-1.0, 1.0]'),
              ("see the header\ne_n = 0.2", 'see the header\n"A.speed_kmh" = 50.0\n"A.speed_mph" = 31.07\ne_n = 0.2'))
    err = _exit_2_nothing_written(tmp_path, capsys, ["estimate", p, "--max-evals", "20"],
                                  'parameters."A.speed_mph": A.speed_kmh is listed too: one speed in two units')
    assert err.count("error:") == 1, err   # that problem alone


FILE_PROBES = {  # probe -> (replacement, key the message must name)
    "gravity 1e308": (("gravity = 9.81", "gravity = 1e308"), "road.gravity"),
    "gravity of the Moon": (("gravity = 9.81", "gravity = 1.62"), "road.gravity"),
    "dt 1e308": (("\ndt = 0.01\n", "\ndt = 1e308\n"), "simulation.dt"),
    "t_max 1e9": (("t_max = 20.0", "t_max = 1e9"), "simulation.t_max"),
    "dt 1e-6 (work budget)": (("\ndt = 0.01\n", "\ndt = 1e-6\n"), "work budget"),
    "t_max 1000 at dt 0.001 (work budget)": (("dt = 0.01\nt_max = 20.0", "dt = 0.001\nt_max = 1000.0"),
                                             "work budget"),
    "mass 0": (("mass = 1250.0", "mass = 0.0"), "vehicles[0].mass"),
    "friction < 0": (("friction = 0.6", "friction = -0.1"), "post_impact.friction"),
    "slip ratio > 1": (("slip_front = 0.2", "slip_front = 1.5"), "post_impact.slip_front"),
    "restitution -5": (("e_n = 0.2", "e_n = -5.0"), "impact.e_n"),
    "mass 1e-9 kg (its yaw inertia of 1900 kg m^2 cannot be)": (("mass = 1250.0", "mass = 1e-9"),
                                                                "length^2 + width^2"),
    "yaw inertia 1e308": (("yaw_inertia = 1900.0", "yaw_inertia = 1e308"), "vehicles[0].yaw_inertia"),
    "an axle 1e6 m from the CG": (("cg_to_front_axle = 1.10", "cg_to_front_axle = 1e6"), "cg_to_front_axle"),
    "rear axle behind the car": (("cg_to_rear_axle = 1.50", "cg_to_rear_axle = 3.0"), "vehicles[0].cg_to_rear_axle"),
    "steer 1e308 deg": (("steer_deg = 0.0", "steer_deg = 1e308"), "post_impact.steer_deg"),
    "approach 1e308 m long": (("x = -30.0", "x = -1e308"), "pre_impact.x"),
    "approach of 90 km (work budget)": (("x = -30.0", "x = -90000.0"), "vehicles[0].pre_impact"),
    # session 26: approaches no car can drive (each was exit 0 with a trajectory and a diagram)
    "approach from ahead of the impact": (("x = -30.0", "x = 30.0"), "it would drive backwards into the impact"),
    "approach from beside the impact": (("x = -30.0\ny = 0.0", "x = 0.0\ny = -30.0"),
                                        "it would drive sideways into the impact"),
    "approach braked from 400 to 50 km/h in 30 m": (("speed_kmh = 60.0", "speed_kmh = 400.0"),
                                                    "vehicles[0].pre_impact.speed_kmh: 400 km/h at the start"),
    "slip bounds [-5, 5]": (('"A.slip_front" = [0.0, 1.0]', '"A.slip_front" = [-5.0, 5.0]'),
                            'parameters."A.slip_front"'),
    "friction bounds below 0": (('"B.friction" = [0.0, 1.0]', '"B.friction" = [-1.0, 1.0]'),
                                'parameters."B.friction"'),
}


DV_PRIOR = ROOT / "experiments" / "cases" / "front-to-rear-dv-prior.toml"
SIGMA_PROBES = {  # session 26's probes: each was exit 0 (1e-300 overflowed every residual to inf)
    "rest sigma 1e-300 m": (("sigma_xy = 0.03 ", "sigma_xy = 1e-300 "), "observations.rest[0].sigma_xy: 1e-300 m "
                                                                      "is finer than any measurement"),
    "rest sigma 1e5 m": (("sigma_xy = 0.03 ", "sigma_xy = 1e5 "), "observations.rest[0].sigma_xy: 100000 m is over"),
    "delta-v sigma 1e-9": (("sigma_kmh = 1.0", "sigma_kmh = 1e-9"), "observations.delta_v[0].sigma_kmh: 1e-09 km/h"),
    "friction prior mean 7.5": (('"A.friction" = [0.75, 0.03]', '"A.friction" = [7.5, 0.03]'),
                                'priors."A.friction": the prior\'s mean'),
    "prior sd 1e-300": (('"A.friction" = [0.75, 0.03]', '"A.friction" = [0.75, 1e-300]'),
                        'priors."A.friction": the prior\'s sd 1e-300 is under 1e-06 of the parameter\'s range'),
    # session 27: 1.2 +- 0.02 against bounds [0, 1] (10 sd above): the fit sat at the bound, and its
    # warnings said "the data push it there" and "the model does not explain the data"
    # session 30's probe: the objective's normalising ranges had no limit (1e-300 m overflowed, exit 0)
    "range x 1e-300 m": (("ranges = { x = 10.0,", "ranges = { x = 1e-300,"),
                         "observations.ranges.x: 1e-300 m is outside [0.0001, 10000] m"),
    "range yaw 1e9 deg": (("yaw_deg = 90.0 }", "yaw_deg = 1e9 }"), "observations.ranges.yaw_deg: 1e+09 deg is outside"),
    "prior 10 sd above the bounds": (('"A.friction" = [0.75, 0.03]', '"A.friction" = [1.2, 0.02]'),
                                     'priors."A.friction": the prior 1.2 +- 0.02 lies 10 sd outside the parameter\'s '
                                     'bounds [0, 1]'),
}


@pytest.mark.parametrize("probe", list(SIGMA_PROBES))
def test_sigmas_and_priors_no_measurement_has_exit_2(probe, tmp_path, capsys):
    """A standard deviation finer than any survey, tracker or test measures (0.1 mm, 0.001 deg,
    0.01 km/h: schema.SIGMA_LIMITS) or so coarse the observation says nothing, a prior mean outside
    the parameter's physical limit, a prior a millionth of its parameter's range (it fixes the
    value): exit 2 naming the key, nothing written."""
    (old, new), needle = SIGMA_PROBES[probe]
    text = DV_PRIOR.read_text()
    assert old in text, old
    case = tmp_path / "probe.toml"
    case.write_text(text.replace(old, new, 1))
    _exit_2_nothing_written(tmp_path, capsys, ["estimate", case, "--max-evals", "20"], "probe.toml: " + needle)


@pytest.mark.parametrize("probe", list(FILE_PROBES))
def test_case_file_outside_the_physical_limit_exits_2(probe, tmp_path, capsys):
    """The case file's values and [parameters] bounds against the physical limits (plausibility.py):
    exit 2 naming the key, for both commands, before any work (t_max/dt over the budget is refused
    before anything is allocated: this test would run out of memory or time otherwise)."""
    replacement, key = FILE_PROBES[probe]
    case = _case(tmp_path, replacement)
    for command in ("simulate", "estimate"):
        _exit_2_nothing_written(tmp_path, capsys, [command, case], "probe.toml", key)


def test_dt_option_over_the_work_budget_exits_2(tmp_path, capsys):
    """--dt 1e-6 with t_max 20 s would be 2e7 steps (the issue: estimate never ended): exit 2."""
    _exit_2_nothing_written(tmp_path, capsys, ["simulate", CASE, "--dt", "1e-6"], "--dt", "work budget")


EFFECT = ('[parameters]', '[[effects]]\nname = "road_grade"\ngrade_percent = 2.0\n\n[parameters]')


def test_effect_parameters_outside_their_declared_bounds_exit_2(tmp_path, capsys):
    """An effect's parameters (ParamSpec bounds: road grade within +-30 %) are checked by --set and by
    [parameters] bounds as the case file checks them."""
    case = _case(tmp_path, EFFECT)
    _exit_2_nothing_written(tmp_path, capsys, ["simulate", case, "--set", "road_grade.grade_percent=80"],
                            "road_grade.grade_percent")
    bounds = _case(tmp_path, EFFECT, ('"A.friction" = [0.0, 1.0]',
                                      '"A.friction" = [0.0, 1.0]\n"road_grade.grade_percent" = [-50.0, 50.0]'),
                   name="bounds.toml")
    _exit_2_nothing_written(tmp_path, capsys, ["simulate", bounds], 'parameters."road_grade.grade_percent"')
    ok = tmp_path / "ok"
    assert main(["simulate", str(case), "--set", "road_grade.grade_percent=5", "--out", str(ok)]) == 0


def _simulate(tmp_path, case, *extra):
    out = tmp_path / "sim"
    assert main(["simulate", str(case), "--out", str(out), *map(str, extra)]) == 0
    return json.loads((out / "summary.json").read_text())


def test_implausible_values_warn_in_json_and_on_the_terminal(tmp_path, capsys):
    """Physical but implausible (friction 1.5 > 1.2, a 250 kg car, a yaw inertia 10 x m a b):
    exit 0 with one warning each under `warnings` in summary.json and on stderr."""
    case = _case(tmp_path, ("mass = 1200.0", "mass = 250.0"), ("yaw_inertia = 1900.0", "yaw_inertia = 19000.0"))
    s = _simulate(tmp_path, case, "--set", "A.friction=1.5")
    err = capsys.readouterr().err
    for key in ("A.friction", "B.mass", "A.yaw_inertia"):
        assert any(w.startswith(key) for w in s["warnings"]), (key, s["warnings"])
        assert f"warning: {key}" in err
    clean = _simulate(tmp_path, CASE)
    assert clean["warnings"] == []  # the example case is plausible


def test_a_car_that_never_stops_is_flagged(tmp_path):
    """t_max = 1 s: the example's cars need 1.6 s and 1.9 s to stop (their t_rest at t_max 20 s),
    so neither is at rest; each gets a warning and at_rest false."""
    full = _simulate(tmp_path, CASE)
    assert all(r["t_rest"] > 1.0 for r in full["rest"].values())
    s = _simulate(tmp_path, _case(tmp_path, ("t_max = 20.0", "t_max = 1.0")))
    for vid in ("A", "B"):
        assert s["rest"][vid]["at_rest"] is False
        assert any(w.startswith(f"{vid}: never comes to rest") for w in s["warnings"]), s["warnings"]


def _kinetic_energy(case_vehicles, speeds_yaw_rates):
    return sum(0.5 * m * v ** 2 + 0.5 * i * w ** 2 for (m, i), (v, w) in zip(case_vehicles, speeds_yaw_rates))


def test_an_impact_that_gains_energy_is_flagged(tmp_path):
    """e_n = -1 lies within the seed's bounds [-1, 1] (so it is not refused) but creates energy.
    Reference: the kinetic energy 1/2 m v^2 + 1/2 I w^2 before (the case's speeds, no yaw rate) and after
    (summary.json's post-impact velocities), computed here independently of the impact kernel; the
    warning must appear exactly when after > before (the gain, ~100 J, is far above the 1 J threshold),
    and not for the case's own e_n = 0.2, e_t = 0.1, which loses energy."""
    masses = [(1250.0, 1900.0), (1200.0, 1750.0)]  # from the case file
    before = _kinetic_energy(masses, [(50 / 3.6, 0.0), (20 / 3.6, 0.0)])
    for sets, gains in ((["--set", "e_n=-1"], True), ([], False)):
        s = _simulate(tmp_path, CASE, *sets)
        post = [s["post_impact_velocity"][v] for v in ("A", "B")]
        after = _kinetic_energy(masses, [(math.hypot(p["vx"], p["vy"]), math.radians(p["yaw_rate_deg_s"]))
                                         for p in post])
        assert (after > before + checks.ENERGY_GAIN_J) is gains, (before, after)
        assert -s["impact"]["energy_loss_J"] == pytest.approx(after - before, abs=1e-6 * before)
        assert any(w.startswith("impact: gains") for w in s["warnings"]) is gains, s["warnings"]


def test_step_size_check_flags_a_yaw_inertia_of_10(tmp_path):
    """The issue's probe: yaw inertia 10 kg m^2 (a car spins like a top) moves the rest position by metres
    between dt and dt/2; the check must say not converged. The example case at the default dt moves less
    than the 0.1 m tolerance (measured: 1e-4 m), so the check is not a warning for everything, unless
    the observed rest's sigma is tighter than that shift."""
    s = _simulate(tmp_path, _case(tmp_path, ("yaw_inertia = 1900.0", "yaw_inertia = 10.0")))
    assert s["step_size_check"]["converged"] is False
    assert s["step_size_check"]["vehicles"]["A"]["rest_shift_m"] > checks.STEP_TOLERANCE_M
    assert any("not converged in the step size" in w for w in s["warnings"])
    clean = _simulate(tmp_path, CASE)
    assert clean["step_size_check"]["converged"] is True
    shift = clean["step_size_check"]["vehicles"]["A"]["rest_shift_m"]
    assert shift < checks.STEP_TOLERANCE_M
    # the tolerance is no looser than twice the observed rest's sigma_xy (session 35's validate probe: 0.1 m
    # let a three-sigma integration error pass at RICSAC-3's 0.03 m): A's rest given a sigma of a third of
    # its measured shift, the same run is not converged for A, B keeps the fixed tolerance. (The check is
    # called directly: a sigma of ~3e-5 m is below the loader's 0.1 mm floor, docs/case-format.md.)
    import dataclasses

    from workbench.cases.case import load_case
    from workbench.physics.model import CaseModel

    case = load_case(CASE)
    rests = tuple(dataclasses.replace(r, sigma_xy=shift / 3) if r.vehicle == "A" else r for r in case.observations.rest)
    assert "B" not in {r.vehicle for r in rests} or next(r for r in rests if r.vehicle == "B").sigma_xy >= 0.05
    tight = dataclasses.replace(case, observations=dataclasses.replace(case.observations, rest=rests))
    model = CaseModel(tight, "gim", param_names=[])   # (the written values, as simulate runs them)
    x = np.zeros(0)
    s, warnings = checks.step_size_check(tight, model, x, model.simulate(np.atleast_2d(x), None), tight.dt)
    assert s["converged"] is False and s["vehicles"]["A"]["tolerance_m"] == pytest.approx(2 * shift / 3)
    assert s["vehicles"]["B"]["tolerance_m"] == checks.STEP_TOLERANCE_M and s["tolerance_m"] < shift
    assert [w[:2] for w in warnings] == ["A:"]


def test_estimate_is_not_a_success_when_every_candidate_is_penalised(tmp_path, capsys):
    """A.speed_kmh bounded to [0, 5] km/h behind B at 20 km/h: the vehicles never approach, every
    candidate gets the penalty (objective.py), and the estimate must say success false with the reason,
    while the objective is still reported (n x the penalty squared)."""
    from workbench.fit.objective import PENALTY_RESIDUAL

    case = _case(tmp_path, ('"A.friction" = [0.0, 1.0]', '"A.friction" = [0.0, 1.0]\n"A.speed_kmh" = [0.0, 5.0]'),
                 ('"A.friction" = 0.75', '"A.friction" = 0.75\n"A.speed_kmh" = 3.0'))
    out = tmp_path / "est"
    assert main(["estimate", str(case), "--estimator", "nlopt.ln_bobyqa", "--max-evals", "60",
                 "--out", str(out)]) == 0
    r = json.loads((out / "result.json").read_text())
    assert r["success"] is False and "penalised" in r["message"]
    assert r["fun"] == pytest.approx(6 * PENALTY_RESIDUAL ** 2)  # 2 rest positions x (x, y, yaw)
    assert "success: NO" in capsys.readouterr().out


@pytest.mark.parametrize("replacement,needle", [
    (("x = -30.0\ny = 0.0", "x = -30.0\ny = 12.0"), "A.pre_impact: the approach line runs 22 deg off the car's course"),
    (("speed_kmh = 60.0", "speed_kmh = 150.0"), "A.pre_impact: the approach needs a uniform braking of 2.62 g"),
    # session 41's probe: a start at the impact position itself was dropped without a word
    (("x = -30.0", "x = 0.0"), "A.pre_impact: starts at the impact position itself: an approach of no length, not "
                               "drawn, its 60 km/h not used"),
])
def test_an_implausible_approach_is_warned_of(replacement, needle, tmp_path):
    """An approach line 22 deg off A's course at the impact (atan(12/30); the approach keeps the
    impact yaw, so A slides sideways all the way in), and 150 km/h braked to 50 in 30 m
    ((41.67^2 - 13.89^2) / (2 * 30) = 25.7 m/s^2 = 2.62 g, under the 3 g physical limit but over
    the plausible friction 1.2): exit 0 with the warning in summary.json; the case itself has none."""
    out = tmp_path / "sim"
    assert main(["simulate", str(_case(tmp_path, replacement)), "--out", str(out)]) == 0
    assert any(needle in w for w in json.loads((out / "summary.json").read_text())["warnings"])
    assert main(["simulate", str(CASE), "--out", str(tmp_path / "plain")]) == 0
    assert not any("pre_impact" in w for w in json.loads((tmp_path / "plain" / "summary.json").read_text())["warnings"])


def test_non_finite_best_objective_is_not_a_success():
    """An estimator that returns a non-finite best objective (the issue: the estimate was lost to a
    formatting error) gives success false and a reason."""
    from estimators import EstimateResult
    from workbench.cases.case import load_case
    from workbench.fit.estimate import Fit
    from workbench.fit.objective import CaseProblem

    problem = CaseProblem(load_case(CASE), "gim")
    result = EstimateResult(x=problem.model.x0, fun=math.nan, nfev=1, success=True, message="converged",
                            history=[], wall_time_s=0.0)
    success, message = Fit(problem, "none", 0, result).verdict()
    assert success is False and "not finite" in message


def test_estimate_result_has_warnings_and_the_step_size_check(tmp_path):
    """result.json carries `warnings` and `step_size_check` of the final answer."""
    out = tmp_path / "est"
    assert main(["estimate", str(CASE), "--estimator", "nlopt.ln_bobyqa", "--max-evals", "200",
                 "--out", str(out)]) == 0
    r = json.loads((out / "result.json").read_text())
    assert isinstance(r["warnings"], list)
    assert set(r["step_size_check"]["vehicles"]) == {"A", "B"}


def test_a_start_outside_its_range_is_warned_of(tmp_path):
    """Probe (session 26): A's written friction 1.3 (the estimators' start) outside its [parameters]
    range [0, 1] was clipped to 1 without a word. Now a warning in result.json says so; the case
    as shipped (start 0.6, inside) has none."""
    case = _case(tmp_path, ("friction = 0.6\nsteer_deg = 0.0", "friction = 1.3\nsteer_deg = 0.0"))
    for path, expected in ((case, True), (CASE, False)):
        out = tmp_path / f"est-{expected}"
        assert main(["estimate", str(path), "--estimator", "nlopt.ln_bobyqa", "--max-evals", "30",
                     "--out", str(out)]) == 0
        warns = json.loads((out / "result.json").read_text())["warnings"]
        assert any("A.friction: the case's value 1.3, the estimators' start, is outside its range [0, 1]" in w
                   for w in warns) is expected, warns


def test_a_sigma_of_metres_is_warned_of(tmp_path):
    """Probe (session 26): a rest sigma of 30 m (centimetres typed as metres) is within the
    measurement limits (schema.SIGMA_LIMITS) and gave no word. Now a warning in summary.json
    (plausibility.sigma_warnings, above 2 m); the shipped case (3 cm) has none."""
    text = DV_PRIOR.read_text()
    case = tmp_path / "m.toml"
    case.write_text(text.replace("sigma_xy = 0.03 ", "sigma_xy = 30.0 ", 1))
    for path, expected in ((case, True), (DV_PRIOR, False)):
        out = tmp_path / f"sim-{expected}"
        assert main(["simulate", str(path), "--out", str(out)]) == 0
        warns = json.loads((out / "summary.json").read_text())["warnings"]
        assert any("observations.rest (A): sigma_xy 30 m is above 2 m" in w for w in warns) is expected, warns


def test_the_paper_objective_on_a_tracked_case_says_what_it_leaves_out(tmp_path):
    """Probe (session 26): `estimate --objective paper` on the one-vehicle slide fitted its 3 rest
    numbers (5 unknowns) and left its 15 tracked samples unread, 0 warnings. Now result.json says so;
    with the default (wls) there is no such warning."""
    case = ROOT / "experiments" / "cases" / "one-vehicle" / "single-car-slide.toml"
    for objective, expected in (("paper", True), ("wls", False)):
        out = tmp_path / objective
        assert main(["estimate", str(case), "--objective", objective, "--max-evals", "100", "--out", str(out)]) == 0
        warns = json.loads((out / "result.json").read_text())["warnings"]
        assert any("the case's tracked trajectory is not used" in w for w in warns) is expected, warns


def test_every_limit_contains_its_plausible_range():
    """Declarations are consistent: the plausible range lies inside the physical limit, so a value
    never warns as implausible after passing as physical while it is outside the limit."""
    for name, q in plausibility.QUANTITIES.items():
        assert q.hard[0] <= q.plausible[0] <= q.plausible[1] <= q.hard[1], name


def test_shipped_cases_pass_the_limits():
    """Every shipped case loads: the limits refuse no case the project relies on."""
    from workbench.cases.case import load_case

    cases = [p for p in (ROOT / "experiments" / "cases").rglob("*.toml") if p.name != "vehicles.toml"]
    assert len(cases) >= 10
    for p in cases:
        case = load_case(p)
        assert np.isfinite(case.t_max / case.dt)


def test_a_point_outside_a_cars_outline_is_measured_from_its_rectangle():
    """plausibility.outside_outline against closed forms on car A of the example (at the origin,
    yaw 0; front = l_f 1.10 + overhang 0.90 = 2.00 m ahead of the CG, rear 2.40 m behind, half width
    0.875 m): the impact centre (2.0, 0.2) is on the bumper (0), (5, 0) is 3 m ahead, (0, 1.875)
    1 m beside, (5, 4.875) sqrt(3^2 + 4^2) = 5 m from the corner, (-3.4, 0) 1 m behind."""
    from workbench.cases.case import load_case

    a = load_case(CASE).vehicles[0]
    for (px, py), d in (((2.0, 0.2), 0.0), ((5.0, 0.0), 3.0), ((0.0, 1.875), 1.0), ((5.0, 4.875), 5.0),
                        ((-3.4, 0.0), 1.0), ((0.0, 0.0), 0.0)):
        assert plausibility.outside_outline(a, px, py) == pytest.approx(d, abs=1e-12), (px, py)


GEOMETRY_PROBES = [  # each gave exit 0 and a confident answer before
    ("centre 198 m away", ("x = 2.0                                     # A", "x = 200.0  # A"),
     ("impact.x", "lies 198 m outside vehicle A's outline")),
    ("the cars on top of each other", ("x = 4.35\ny = 0.3", "x = 0.0\ny = 0.0"),
     ("vehicles[0].impact_state", "lies inside vehicle B's outline")),
]


@pytest.mark.parametrize("what,change,needles", GEOMETRY_PROBES, ids=[p[0] for p in GEOMETRY_PROBES])
def test_an_impact_configuration_no_collision_has_exits_2(what, change, needles, tmp_path, capsys):
    """An impact centre more than CENTRE_OUTSIDE_HARD_M (2 m) outside a car's outline, or a car's CG
    inside the other's outline (an overlap of half a car), describes no collision: exit 2 naming
    the key, nothing written, for simulate and estimate alike."""
    case = _case(tmp_path, change)
    for cmd in ("simulate", "estimate"):
        _exit_2_nothing_written(tmp_path, capsys, [cmd, case], *needles)


def test_a_set_impact_centre_no_collision_has_exits_2(tmp_path, capsys):
    """`simulate --set impact.x=200` puts the centre 198 m from the cars, as the written value would:
    exit 2 naming --set impact.x, nothing written (it ran with exit 0 and no warning)."""
    _exit_2_nothing_written(tmp_path, capsys, ["simulate", CASE, "--set", "impact.x=200"],
                            "--set: impact.x: the impact centre (200, 0.2) lies 198 m outside vehicle A's outline")


def test_an_impact_centre_a_metre_outside_a_car_warns(tmp_path):
    """The centre 1 m ahead of A's front bumper (3.0, 0.2), inside neither car's reach of 2 m but
    beyond the 0.5 m plausible: exit 0 with a warning naming A; the example's own centre, on the
    bumper, gives none."""
    out = tmp_path / "sim"
    case = _case(tmp_path, ("x = 2.0                                     # A", "x = 3.0  # A"),
                 ("x = 4.35\ny = 0.3", "x = 5.35\ny = 0.3"))
    assert main(["simulate", str(case), "--out", str(out)]) == 0
    w = json.loads((out / "summary.json").read_text())["warnings"]
    assert any("lies 1 m outside vehicle A's outline" in m for m in w), w
    from workbench.cases.case import load_case

    assert plausibility.geometry_warnings(load_case(CASE), {}) == []


def test_estimate_warns_where_the_fit_misses_or_a_bound_holds_it(tmp_path, capsys):
    """A's observed rest moved 86 m behind the impact, where no post-impact slide of a forward-moving
    car ends: the fit ends far from it. `estimate` exits 0 (the answer is written) but warns, on
    the terminal and in result.json: A's rest missed by more than 5 sigma (the default 0.05 m),
    and the parameters the fit drove to a bound named. The example itself (its rest positions made
    by the model) gives none of these warnings."""
    case = _case(tmp_path, ("x = 5.938", "x = -80.0"))
    out = tmp_path / "est"
    assert main(["estimate", str(case), "--max-evals", "300", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    w = json.loads((out / "result.json").read_text())["warnings"]
    assert any(m.startswith("A: the fitted rest position is") and "the defaults" in m for m in w), w
    assert any("end of its range" in m for m in w), w
    assert "warning: A: the fitted rest position" in err
    out2 = tmp_path / "est2"
    assert main(["estimate", str(CASE), "--max-evals", "300", "--out", str(out2)]) == 0
    w = json.loads((out2 / "result.json").read_text())["warnings"]
    assert not any("fitted rest position" in m or "end of its range" in m or "inadequate" in m for m in w), w


def test_a_bound_that_is_a_physical_limit_is_named_as_one():
    """adequacy.bound_warnings: a slip at 0 (its physical limit, plausibility.QUANTITIES) is said to be
    at its physical limit; a friction at the bound 1.0 (physical limit 3) is said to be held by
    the bound; a value inside its range is not named."""
    from workbench.cases.case import load_case
    from workbench.fit.adequacy import bound_warnings

    case = load_case(CASE)
    w = bound_warnings(["A.slip_front", "A.friction", "B.friction"], [0.0, 1.0, 0.5],
                       [[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]], case)
    assert len(w) == 2
    assert w[0].startswith("A.slip_front = 0 is at the low end") and "its physical limit" in w[0]
    assert w[1].startswith("A.friction = 1 is at the high end") and "the bound, not the data, holds it" in w[1]


OBSERVATION_PROBES = [  # each loaded and ran with exit 0 before
    ("observed rest 30 km away", ("x = 5.938", "x = 3.0e4"),
     ("observations.rest[0]", "vehicle A rests 3e+04 m from where it starts, more than 2778 m")),
    ("observed rest 300,000 km away", ("x = 5.938", "x = 3.0e8"),
     ("observations.rest[0].x", "3e+08 is outside the physical limit [-100000, 100000] m")),
    ("a rest yaw of 3607 deg (compared as 7 deg)", ("yaw_deg = 7.50", "yaw_deg = 3607.0"),
     ("observations.rest[0].yaw_deg", "3607 is outside the physical limit [-720, 720] deg")),
    ("a delta-V of 1450 km/h", ('[[observations.rest]]\nvehicle = "A"', '[[observations.delta_v]]\nvehicle = "A"\n'
                                'kmh = 1450.0\nsigma_kmh = 2.0\n\n[[observations.rest]]\nvehicle = "A"'),
     ("observations.delta_v[0].kmh", "1450 is outside the physical limit [0, 500] km/h")),
    ("a truth friction of -0.5", ('"A.friction" = 0.75', '"A.friction" = -0.5'),
     ('truth."A.friction"', "must not be negative")),
]


@pytest.mark.parametrize("what,change,needles", OBSERVATION_PROBES, ids=[p[0] for p in OBSERVATION_PROBES])
def test_observations_and_values_no_car_can_have_exit_2(what, change, needles, tmp_path, capsys):
    """A rest position farther from the car's impact position than 500 km/h (the physical limit of
    a speed, plausibility.QUANTITIES) covers in t_max = 20 s (2778 m), or off the scene's coordinate
    limit; a rest yaw beyond the angle's limit (it is compared modulo 360 deg, so 3607 deg, a typo for
    360.7 or 36.07, was silently read as 7 deg), a delta-V over that limit,
    and a [truth] value outside its physical limit: exit 2 naming the key, nothing written (the
    staged-table importer passed a 1e9 ft displacement and a 900 mph delta-V through to a case)."""
    case = _case(tmp_path, change)
    _exit_2_nothing_written(tmp_path, capsys, ["simulate", case], *needles)


def test_speed_warns_where_the_fitted_impact_centre_leaves_the_cars():
    """`speed` fits the impact centre as a nuisance on measured cases; a best fit that puts it 1 m
    ahead of A's front bumper (3.0, 0.2: inside B, whose rear bumper is at x = 2.0) is named among its fit
    warnings, one inside both outlines (2.0, 0.2) is not (stand-in results on the example case, its
    problem a real one with the centre as its two parameters: the warnings simulate the fit)."""
    import dataclasses
    from types import SimpleNamespace

    from workbench.cases.case import load_case
    from workbench.fit.objective import CaseProblem
    from workbench.fit.speed import fit_warnings

    case = load_case(CASE)
    case = dataclasses.replace(case, parameters={"impact.x": (0.0, 5.0), "impact.y": (-1.0, 1.0)}, truth={})
    problem = CaseProblem(case, "gim", "wls")
    assert problem.names == ["impact.x", "impact.y"]

    def res(x):
        return SimpleNamespace(n_residuals=10, n_parameters=2, chi2_min=1.0, case=case, problem=problem,
                               fit=SimpleNamespace(x=np.array(x)))

    assert any("lies 1 m outside vehicle A's outline" in m for m in fit_warnings(res([3.0, 0.2])))
    assert not any("outline" in m for m in fit_warnings(res([2.0, 0.2])))


def test_a_normal_pointing_from_the_second_car_to_the_first_exits_2(tmp_path, capsys):
    """The normal points from vehicles[0] into vehicles[1] (docs/case-format.md): for two convex
    bodies in contact each CG lies on its own side of the contact plane, so n . (CG_B - CG_A) > 0.
    Turned to 180 deg with the speeds swapped (A 20, B 50 km/h: B pulls away), the velocities still
    "approach" along the written normal, and the run gave exit 0, "physical", a 20 kJ loss for cars
    moving apart. Now exit 2 naming impact.normal_deg, in the file and through --set alike."""
    case = _case(tmp_path, ("normal_deg = 0.0", "normal_deg = 180.0"), ("speed_kmh = 50.0", "speed_kmh = 20.0"),
                 ("speed_kmh = 20.0\n\n[vehicles.pre_impact]\nx = -10.0", "speed_kmh = 50.0\n\n[vehicles.pre_impact]\nx = -10.0"))
    for cmd in ("simulate", "estimate"):
        _exit_2_nothing_written(tmp_path, capsys, [cmd, case], "impact.normal_deg: the normal 180 deg points from "
                                "vehicle B towards vehicle A (B's CG lies 4.35 m behind A's along it)")
    _exit_2_nothing_written(tmp_path, capsys, ["simulate", CASE, "--set", "A.speed_kmh=20", "--set", "B.speed_kmh=50",
                                               "--set", "impact.normal_deg=180"], "points from vehicle B towards vehicle A")


def test_the_overlap_of_two_outlines_is_the_separating_axis_depth():
    """plausibility.overlap_depth against closed forms on the example (A at the origin, yaw 0: x from
    -2.40 to 2.00, y +-0.875; B yaw 4 deg at (4.35, 0.3)): B moved to (2.75, 0.0) at yaw 0 reaches back to
    2.75 - 2.35 = 0.40, so the rectangles share 2.00 - 0.40 = 1.60 m along x (the smallest overlap of
    the projections; across it is 0.875 + 0.85 = 1.725 m); 10 m further on, at 12.75, a gap of
    10.40 - 2.00 = 8.40 m (negative depth); turned 90 deg, B (width 1.70) centred 1.5 m ahead of A's bumper at (3.5, 0) covers
    x from 2.65 to 4.35: no overlap, -0.65."""
    import dataclasses

    from workbench.cases.case import load_case

    case = load_case(CASE)
    a, b = case.vehicles

    def at(x, y, yaw_deg):
        return dataclasses.replace(b, impact_state=dataclasses.replace(b.impact_state, x=x, y=y,
                                                                       yaw=math.radians(yaw_deg)))

    assert plausibility.overlap_depth(a, at(2.75, 0.0, 0.0)) == pytest.approx(1.60, abs=1e-12)
    assert plausibility.overlap_depth(a, at(12.75, 0.0, 0.0)) == pytest.approx(-8.40, abs=1e-12)
    assert plausibility.overlap_depth(a, at(3.5, 0.0, 90.0)) == pytest.approx(-0.65, abs=1e-12)
    assert 0.0 < plausibility.overlap_depth(a, b) < 0.1   # the example: bumpers just engaged


def test_outlines_overlapping_by_more_than_two_crushes_warn(tmp_path):
    """B 1.6 m further into A (its CG outside A's outline, so not exit 2): the outlines overlap by
    1.60 m, beyond OVERLAP_PLAUSIBLE_M (1.5 m; the shipped RICSAC-7 case, positions at maximum
    engagement, overlaps by 0.79 m): exit 0 with a warning; the example itself none."""
    out = tmp_path / "sim"
    case = _case(tmp_path, ("x = 4.35\ny = 0.3\nyaw_deg = 4.0", "x = 2.75\ny = 0.0\nyaw_deg = 0.0"))
    assert main(["simulate", str(case), "--out", str(out)]) == 0
    w = json.loads((out / "summary.json").read_text())["warnings"]
    assert any("outlines overlap by 1.60 m" in m for m in w), w
    from workbench.cases.case import load_case

    assert not any("overlap" in m for m in plausibility.geometry_warnings(load_case(CASE), {}))


def test_a_car_reversing_at_road_speed_warns(tmp_path):
    """The one-vehicle slide with course_deg = 180 against its heading 0 (it moves backwards at 70
    km/h, a 36 m slide backwards, exit 0 and no word): a warning above REVERSING_PLAUSIBLE_KMH
    (30 km/h); the shipped slide (course = heading) none."""
    from workbench.cases.case import load_case

    src = ROOT / "experiments" / "cases" / "one-vehicle" / "single-car-slide.toml"
    text = src.read_text()
    assert "speed_kmh = 70.0\n" in text
    case = tmp_path / "rev.toml"
    case.write_text(text.replace("speed_kmh = 70.0\n", "speed_kmh = 70.0\ncourse_deg = 180.0\n", 1))
    import shutil

    shutil.copy(src.parent / "single-car-slide.trajectory.csv", tmp_path)
    w = plausibility.warnings(load_case(case), {})
    assert any("A: moves backwards at 70 km/h (course 180 deg, heading 0 deg)" in m for m in w), w
    assert not any("backwards" in m for m in plausibility.warnings(load_case(src), {}))


def test_a_truth_outside_its_bounds_warns(tmp_path):
    """[truth] A.friction = 0.75 with bounds [0, 0.5]: no estimate can reach the truth, and the answer
    read "A.friction = 0.5 (truth 0.75)" without a word: a warning naming the table and the bounds;
    the example (truth inside) none."""
    from workbench.cases.case import load_case

    case = _case(tmp_path, ('"A.friction" = [0.0, 1.0]', '"A.friction" = [0.0, 0.5]'))
    w = plausibility.warnings(load_case(case), {})
    assert any("truth.A.friction = 0.75 lies outside the [parameters] bounds of A.friction [0, 0.5]" in m for m in w), w
    assert not any("[parameters] bounds" in m for m in plausibility.warnings(load_case(CASE), {}))
    # session 38's probe: a [measured] speed in the other unit was compared with nothing (by name only)
    text = CASE.read_text()
    assert '"A.speed_kmh"' not in text.split("[parameters]", 1)[1].split("\n[", 1)[0]
    mph = tmp_path / "mph.toml"
    mph.write_text(text.replace("[parameters]", '[parameters]\n"A.speed_mph" = [18.0, 50.0]', 1)
                   + '"A.speed_mph" = 31.07\n\n[measured]\n"A.speed_kmh" = 100.0\n')   # ([truth] is the last table)
    w = plausibility.warnings(load_case(mph), {})
    assert any("measured.A.speed_kmh = 100 (62.14 in A.speed_mph's unit) lies outside the [parameters] bounds of "
               "A.speed_mph [18, 50]" in m for m in w), w


def test_a_dimensionless_parameter_prints_no_unit_1():
    """Probe (session 29): "5 is outside the valid range [1.0, 4.0] 1" and "3 1 is outside the
    plausible range": a dimensionless parameter's unit "1" was printed as if it were one."""
    from workbench.params import ParamSpec, unit_suffix

    spec = ParamSpec("wheel", "1", 1.0, (1.0, 4.0), "which wheel")
    assert spec.check(5) == "5 is outside the valid range [1, 4]"
    assert ParamSpec("cd_area", "m^2", 0.7, (0.0, 3.0), "drag area").check(5.0) == \
        "5.0 is outside the valid range [0, 3] m^2"
    assert unit_suffix("1") == "" and unit_suffix("") == "" and unit_suffix("m") == " m"   # the one rule, both users
    # session 33's probe: the other spelling of "dimensionless", "-" (impulse's restitution, smac's share)
    from impact_models import impulse

    assert next(p for p in impulse.PARAMS if p.name == "restitution").check(1.5) == \
        "1.5 is outside the valid range [0, 1]"


def test_at_a_bound_is_relative_to_the_bound_too():
    """Session 30's probe: "A.yaw_inertia = 312.1 is at the low end of its range [1, 1e+09] in the best
    fit, its physical limit": 1e-6 of that range is 1000, so 312 counted as at the bound 1, and 1 as the
    physical limit 0. A value is at a non-zero bound only within 1e-3 of the bound's own size too; at a
    zero bound, and in ordinary ranges, the rule is 1e-6 of the range as before."""
    from workbench.fit.adequacy import bound_warnings

    names = ["A.yaw_inertia", "A.slip_front", "A.friction"]
    bounds = [(1.0, 1e9), (0.0, 1.0), (0.1, 1.0)]
    assert bound_warnings(names, [312.1, 0.5, 0.5], bounds) == []
    w = bound_warnings(names, [1.0 + 1e-4, 3e-7, 1.0 - 5e-7], bounds)
    assert [m.split(" = ")[0] for m in w] == names
    assert all("is at the" in m for m in w)


def test_the_yaw_inertia_limit_holds_for_set_values_and_bounds(tmp_path, capsys):
    """Session 30's probe: I_z <= m (length^2 + width^2) (no mass beyond the body; the reference: the
    second moment of a body inside its outline) was checked on the written vehicle only. --set
    A.yaw_inertia=1e9 gave exit 0 with no word, --set A.mass=1e-3 a 1 g car of 1900 kg m^2, and
    bounds "A.mass" = [0.5, 1] an estimate "success: yes" at 1 kg. Now --set is exit 2 naming the key,
    bounds whose worst corner breaks it are exit 2, and the inertia-ratio warning reads the value set."""
    from workbench.cases.case import load_case

    case = ROOT / "experiments" / "cases" / "front-to-rear.toml"
    for sets, key in ((["A.yaw_inertia=1e9"], "A.yaw_inertia"), (["A.mass=1e-3"], "A.mass")):
        _exit_2_nothing_written(tmp_path, capsys, ["simulate", case, *sum([["--set", x] for x in sets], [])],
                                f"--set: {key}: ", "exceeds the physical limit m (length^2 + width^2)")
    text = case.read_text()
    assert '"A.friction" = [0.0, 1.0]' in text
    bad = tmp_path / "bounds.toml"
    bad.write_text(text.replace('"A.friction" = [0.0, 1.0]', '"A.friction" = [0.0, 1.0]\n"A.mass" = [0.5, 1.0]', 1))
    _exit_2_nothing_written(tmp_path, capsys, ["estimate", bad, "--max-evals", "20"],
                            'parameters."A.mass": the bounds allow a yaw inertia of 1900 kg m^2 with the lowest mass, '
                            'which exceeds the physical limit m (length^2 + width^2) = ', "at a mass of 0.5 kg")
    # the review's cases: a bad mass bound keeps its own message (not an inertia limit of -112 kg m^2),
    # and where the yaw inertia is bounded it is the key named (no mass bound could mend its upper one)
    neg = tmp_path / "neg.toml"
    neg.write_text(text.replace('"A.friction" = [0.0, 1.0]', '"A.friction" = [0.0, 1.0]\n"A.mass" = [-5.0, 2000.0]', 1))
    err = _exit_2_nothing_written(tmp_path, capsys, ["estimate", neg, "--max-evals", "20"], 'parameters."A.mass"')
    assert "the lower bound" in err and "exceeds the physical limit m (length" not in err, err
    wide = tmp_path / "wide.toml"
    wide.write_text(text.replace('"A.friction" = [0.0, 1.0]', '"A.friction" = [0.0, 1.0]\n"A.mass" = [1400.0, 1600.0]'
                                 '\n"A.yaw_inertia" = [1000.0, 1e6]', 1))
    _exit_2_nothing_written(tmp_path, capsys, ["estimate", wide, "--max-evals", "20"],
                            'parameters."A.yaw_inertia": the bounds allow a yaw inertia of 1e+06 kg m^2')
    loaded = load_case(case)
    a = loaded.vehicles[0]
    ok = a.mass * a.cg_to_front_axle * a.cg_to_rear_axle     # ratio 1: plausible
    assert not any("A.yaw_inertia" in w for w in plausibility.warnings(loaded, {"A.yaw_inertia": ok}))
    assert any(w.startswith("A.yaw_inertia: ") and "x the regression" in w
               for w in plausibility.warnings(loaded, {"A.yaw_inertia": 0.2 * ok}))


def test_a_negative_tangential_restitution_is_not_warned_of():
    """Session 30's probe: "e_t: -0.394508 is outside the plausible range [0, 1]" on every measured
    fit, though e_t < 0 is physical (part of the tangential sliding kept, docs/physics.md) and the
    shipped cases' own range: a warning on every sensible answer buries the ones that matter. e_t has
    its own quantity, plausible over [-1, 1]; e_n keeps [0, 1] (a negative normal restitution would
    have the cars pass through each other's contact)."""
    from workbench.cases.case import load_case

    case = load_case(ROOT / "experiments" / "cases" / "measured" / "ricsac-7.toml")
    w = plausibility.warnings(case, {"e_t": -0.39, "e_n": 0.1})
    assert not any(m.startswith("e_t:") for m in w), w
    assert any(m.startswith("e_n:") for m in plausibility.warnings(case, {"e_t": 0.0, "e_n": -0.2}))


def test_a_course_taken_from_the_yaw_says_so():
    """Session 33's probe: `yaw_deg = 720` (no course_deg) was warned of as "A.course_deg: 720 deg is
    outside the plausible range", a key the file does not hold: the course defaults to the heading.
    The warning now says where the value came from."""
    import tempfile

    from workbench.cases import addressing
    from workbench.cases.case import load_case

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "c.toml"
        p.write_text(CASE.read_text().replace("yaw_deg = 0.0", "yaw_deg = 720.0", 1))
        case = load_case(p)
        w = plausibility.warnings(case, addressing.values_used(case, {}))
    assert any(m.startswith("A.course_deg: 720") and "the course is yaw_deg where no course_deg is given" in m
               for m in w), w


def test_a_parked_car_s_approach_from_elsewhere_is_exit_2(tmp_path, capsys):
    """Session 33's probe: B at 0 km/h at its pre_impact start (-10, -0.7) and at the impact (4.35, 0.3),
    14.4 m apart, gave exit 0 and no word, its approach dropped from the trajectory and the diagram:
    a car at rest covers no distance. Exit 2 naming the table, nothing written; the start at the
    impact position itself (a parked car written with a pre_impact) stays valid."""
    text = CASE.read_text().replace("speed_kmh = 20.0", "speed_kmh = 0.0", 1).replace("speed_kmh = 25.0",
                                                                                       "speed_kmh = 0.0", 1)
    # (A must still close on the parked B: it does, at 50 km/h)
    bad = tmp_path / "parked.toml"
    bad.write_text(text)
    assert main(["simulate", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "vehicles[1].pre_impact: starts 14.4 m from the impact position" in err and "Traceback" not in err, err
    assert not (tmp_path / "o").exists()
    here = tmp_path / "here.toml"
    here.write_text(text.replace("x = -10.0\ny = -0.7", "x = 4.35\ny = 0.3", 1))
    assert main(["simulate", str(here), "--out", str(tmp_path / "h")]) == 0


def test_a_track_wider_than_the_body_warns():
    """Session 33's probe: track_width 2.6 m on a body 1.0 m wide gave no word. The wheels' centres lie
    within the body's width (the track is measured between them), so a track above the width is a typo
    or a unit; the example's own 1.50 m on 1.75 m does not warn."""
    import tempfile

    from workbench.cases import addressing
    from workbench.cases.case import load_case

    def warned(text):
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "c.toml"
            p.write_text(text)
            case = load_case(p)
            return plausibility.warnings(case, addressing.values_used(case, {}))

    assert not any("track_width" in m for m in warned(CASE.read_text()))
    w = warned(CASE.read_text().replace("track_width = 1.50", "track_width = 2.60", 1))
    assert any(m.startswith("A.track_width: 2.6 m is more than the body's width 1.75 m") for m in w), w


def test_the_approach_of_a_set_speed_or_course_is_the_set_one(tmp_path, capsys):
    """Session 35's probe: `simulate --set A.speed_kmh=100` wrote and drew A's approach at the case's own
    50 km/h (trajectory_frame used the written impact state) and `--set A.course_deg=60` had no warning,
    though written it does. Reference: the approach physics/approach.py makes of the case with the values
    written in it (a uniform change from 60 km/h over 30 m: to 100 km/h it takes 2 * 30 / (16.67 + 27.78)
    = 1.35 s); so the set run's approach rows equal the written run's."""
    import pandas as pd

    written = tmp_path / "written.toml"
    written.write_text(TEXT.replace("speed_kmh = 50.0", "speed_kmh = 100.0", 1))
    assert "speed_kmh = 100.0" in written.read_text()
    assert main(["simulate", str(CASE), "--set", "A.speed_kmh=100", "--out", str(tmp_path / "set")]) == 0
    assert main(["simulate", str(written), "--out", str(tmp_path / "w")]) == 0
    rows = [pd.read_csv(tmp_path / d / "trajectory.csv") for d in ("set", "w")]
    pre = [r[(r.vehicle == "A") & (r.t < 0)].reset_index(drop=True) for r in rows]
    assert pre[0].t.min() == pytest.approx(-2 * 30 / ((60 + 100) / 3.6), abs=0.01)
    pd.testing.assert_frame_equal(pre[0], pre[1], rtol=1e-12)
    capsys.readouterr()
    assert main(["simulate", str(CASE), "--set", "A.course_deg=60", "--out", str(tmp_path / "c")]) == 0
    assert "A.pre_impact: the approach line runs 60 deg off the car's course" in capsys.readouterr().err


def test_an_estimated_speed_no_approach_reaches_is_warned_of(tmp_path, capsys):
    """Session 35's probe: bounds A.speed_kmh = [170, 200] with the approach starting at 60 km/h 30 m back
    gave 170 km/h (a 3.3 g acceleration: exit 2 were it written) at exit 0 without a word. The answer's
    values go through the approach check (approach_checks.approach_problems on addressing.with_values):
    (170/3.6)^2 - (60/3.6)^2 over 2 * 30 m is 32.5 m/s^2 = 3.32 g, over the 3 g limit: warned."""
    p = tmp_path / "fast.toml"
    p.write_text(TEXT.replace("[parameters]", '[parameters]\n"A.speed_kmh" = [170.0, 200.0]', 1)
                 .replace("\n[truth]", '\n[truth]\n"A.speed_kmh" = 170.0', 1))
    assert main(["estimate", str(p), "--max-evals", "60", "--no-polish", "--out", str(tmp_path / "e")]) == 0
    err = capsys.readouterr().err
    assert "need a uniform acceleration of" in err and "with the values used (an estimate's" in err, err


def test_no_degrees_of_freedom_says_what_the_intervals_rest_on():
    """Session 35's probe: a rest-only one-vehicle slide (3 residuals, 5 parameters, no [priors]) was told
    its intervals "rest on the priors". They rest on the priors only where the case has some; without,
    on the bounds. 3 - 5 < 0 degrees of freedom in both calls, so the warning is given both times."""
    from workbench.fit.adequacy import fit_adequacy_warnings

    none = fit_adequacy_warnings(0.0, 3, 5, "x")[0]
    some = fit_adequacy_warnings(0.0, 5, 5, "x", n_priors=2)[0]
    assert "rest on the [parameters] bounds (the case has no priors)" in none and "priors counted" not in none
    assert "(priors counted)" in some and "rest on the priors and the [parameters] bounds" in some


def test_bounds_that_let_the_impact_centre_leave_the_cars_exit_2(tmp_path, capsys):
    """Session 35's probe: "impact.x" = [-100, 100] let a fit put the centre 46 m off both cars (exit 0,
    warned), where a written centre more than 2 m outside a car is exit 2 and mass bounds beyond a
    physical limit are refused. Reference: the front-to-rear cars' outlines (B's CG at x 4.35, its
    length 4.2 m: its rear bumper at 2.0; A's front bumper at 2.0 too): x = -100 lies 102 m outside B's
    outline, so the bounds are refused naming the key; [1.0, 3.0], within a metre of both bumpers, loads."""
    wide = tmp_path / "wide.toml"
    wide.write_text(TEXT.replace("[parameters]", '[parameters]\n"impact.x" = [-100.0, 100.0]', 1)
                    .replace("\n[truth]", '\n[truth]\n"impact.x" = 2.0', 1))
    _exit_2_nothing_written(tmp_path, capsys, ["estimate", str(wide), "--max-evals", "20"],
                            'parameters."impact.x": the bounds of impact.x let the impact centre reach (-100, 0.2), '
                            "102 m outside vehicle B's outline")
    near = tmp_path / "near.toml"
    near.write_text(wide.read_text().replace("[-100.0, 100.0]", "[1.0, 3.0]"))
    assert main(["simulate", str(near), "--out", str(tmp_path / "ok")]) == 0


@pytest.mark.parametrize("time_s,idle", [(19.99, True), (0.3, False)])
def test_a_declared_effect_that_changes_nothing_is_warned_of(time_s, idle, tmp_path, capsys):
    """Session 35's probe: a steering change at 19.99 s, after both cars had stopped (about 1.5 s), was
    exit 0 without a word, where synth refuses such an effect. Reference: the same run without the
    effect (simulate.idle_effect_warnings, synth's 1e-9 rule); at 0.3 s, while A still slides, the
    steering changes A's rest position, so nothing is said."""
    p = tmp_path / "late.toml"
    p.write_text(TEXT + f'\n[[effects]]\nname = "steering_change"\nvehicle = "A"\ntime_s = {time_s}\nsteer_deg = 10.0\n')
    assert main(["simulate", str(p), "--out", str(tmp_path / "s")]) == 0
    said = "steering_change: the effect changes nothing in this run" in capsys.readouterr().err
    assert said == idle


def test_a_search_that_never_left_its_start_says_so(tmp_path, capsys):
    """Session 35's probe: impact.normal_deg = [-180, 180] freed on the front-to-rear case, 150 evaluations
    of box_complex without the polish: history.csv held one line and x was exactly the written values,
    with no word that no candidate had beaten the start (most turned the normal so that the cars do not
    approach: penalised). Reference: the written start (the case's values) and history.csv's one row."""
    p = tmp_path / "normal.toml"
    p.write_text(TEXT.replace("[parameters]", '[parameters]\n"impact.normal_deg" = [-180.0, 180.0]', 1)
                 .replace("\n[truth]", '\n[truth]\n"impact.normal_deg" = 0.0', 1))
    assert main(["estimate", str(p), "--max-evals", "150", "--no-polish", "--out", str(tmp_path / "e")]) == 0
    err = capsys.readouterr().err
    rows = (tmp_path / "e" / "history.csv").read_text().splitlines()
    assert len(rows) == 2, rows   # the header and the start
    assert "none of the 150 candidates box_complex tried beat its start" in err, err
