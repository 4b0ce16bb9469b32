"""Measured staged collisions (RICSAC-3, RICSAC-7): the cases, the importer, the speed intervals.

What each test checks is in its docstring. The whole file runs in about 30-40 s on 2 cores
(the two regression fits are most of it).
"""

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workbench.cases.case import load_case
from workbench.cli import main
from workbench.physics.model import CaseModel
from workbench.fit.objective import CaseProblem
from workbench.fit.speed import LEVELS, SpeedProfile, best_fit, profile, speed_names

ROOT = Path(__file__).resolve().parents[1]
MEASURED = ROOT / "experiments" / "cases" / "measured"
TABLE = MEASURED / "ricsac-subset.csv"
SPECS = MEASURED / "vehicles.toml"
VEHICLE_TABLE = ROOT / "experiments" / "vehicles.toml"
CASES = {"RICSAC-3": MEASURED / "ricsac-3.toml", "RICSAC-7": MEASURED / "ricsac-7.toml"}
MPH = 1.609344

#: The speed errors of the base model with the Gim tyre model that docs/measured-data.md
#: reports, km/h, as [low, high]: the best fit of this test's procedure and the minimum of the
#: validation's profile walk. Both cases are multi-modal: RICSAC-3 has a basin at 25 km/h (chi2 340)
#: which every least-squares start but the speed scan's falls into, and its best valley (chi2
#: 179-188 over 64-68 km/h) is long and flat, so the fits stop anywhere along it. The tolerance is
#: 3 km/h: the fits are deterministic for a seed, but where along a flat valley least squares stops
#: moves with the kernel's floating-point order and SciPy's version.
REPORTED_GIM_ERROR_KMH = {"RICSAC-3": {"A": (29.9, 33.5)}, "RICSAC-7": {"A": (-18.9, -18.7), "B": (-30.9, -30.4)}}
TOLERANCE_KMH = 3.0


@pytest.mark.parametrize("test", sorted(CASES))
def test_measured_cases_load_and_simulate(test):
    """The committed cases load, state the table's measurements, and simulate to rest."""
    case = load_case(CASES[test])
    assert case.name == test.lower()
    row = pd.read_csv(TABLE).set_index("test").loc[test]
    assert case.measured["A.speed_kmh"] == pytest.approx(row.v1_impact_mph * MPH, abs=1e-3)
    assert case.measured["B.speed_kmh"] == pytest.approx(row.v2_impact_mph * MPH, abs=1e-3)
    dv = {d.vehicle: d.delta_v * 3.6 for d in case.observations.delta_v}
    assert dv["A"] == pytest.approx(row.v1_delta_v_mph * MPH, abs=1e-3)
    assert dv["B"] == pytest.approx(row.v2_delta_v_mph * MPH, abs=1e-3)
    # the displacement in A's pre-impact axes (A heads 0 deg at the origin) is the table's
    ra = next(r for r in case.observations.rest if r.vehicle == "A")
    assert ra.x == pytest.approx(row.v1_dx_ft * 0.3048, abs=1e-3)
    assert ra.y == pytest.approx(row.v1_dy_ft * 0.3048, abs=1e-3)
    assert math.degrees(ra.yaw) == pytest.approx(row.v1_dyaw_deg, abs=1e-6)
    # the unknowns: the moving cars' speeds and the seed's ten; the parked car's speed is fixed
    assert speed_names(case) == (["A.speed_kmh"] if test == "RICSAC-3" else ["A.speed_kmh", "B.speed_kmh"])
    assert {"A.friction", "B.friction"} <= set(case.priors)
    model = CaseModel(case, "gim")
    out = model.simulate(model.x0[None, :])             # the written starting guess
    assert np.isfinite(out.rest).all()
    assert out.impact.g_n[0] < 0                       # the vehicles approach at the impact centre
    assert CaseProblem(case, "gim").objective_name == "wls"


@pytest.mark.parametrize("test", sorted(CASES))
def test_import_table_reproduces_the_committed_cases(test, tmp_path):
    """Round trip: `workbench import-table` on the shipped table and specification writes exactly
    the committed case file (byte for byte), and that file loads."""
    out = tmp_path / CASES[test].name
    assert main(["import-table", str(TABLE), "--test", test, "--vehicles", str(SPECS), "--out", str(out)]) == 0
    assert out.read_bytes() == CASES[test].read_bytes(), (
        f"{CASES[test].name} differs from what import-table makes: regenerate it with\n"
        f"workbench import-table {TABLE} --test {test} --vehicles {SPECS} --out {CASES[test]}")
    load_case(out)


def _bad(tmp_path, capsys, args):
    code = main(["import-table", *map(str, args)])
    err = capsys.readouterr().err
    return code, err


def test_import_table_bad_table_exit_2_names_file_and_key(tmp_path, capsys):
    """A table with a missing column, or a cell that is not a number, or an unknown test: exit 2,
    one message naming the file and the line/column (or option), nothing written."""
    out = tmp_path / "case.toml"
    text = TABLE.read_text()
    t1 = tmp_path / "no-column.csv"
    t1.write_text(text.replace(",v2_delta_v_mph", "", 1))
    code, err = _bad(tmp_path, capsys, [t1, "--test", "RICSAC-3", "--vehicles", SPECS, "--out", out])
    assert code == 2 and "no-column.csv" in err and "v2_delta_v_mph" in err and "Traceback" not in err
    t2 = tmp_path / "bad-number.csv"
    t2.write_text(text.replace("111.4", "11l.4"))
    code, err = _bad(tmp_path, capsys, [t2, "--test", "RICSAC-3", "--vehicles", SPECS, "--out", out])
    assert code == 2 and "bad-number.csv" in err and "column v1_dx_ft" in err and "11l.4" in err
    code, err = _bad(tmp_path, capsys, [TABLE, "--test", "RICSAC-99", "--vehicles", SPECS, "--out", out])
    assert code == 2 and "--test" in err and "RICSAC-3" in err
    # a speed over the physical limit (500 km/h = 310.7 mph) is named at its line and column; it
    # was written into a case (impact speed) or refused only as "the generated case does not load"
    t3 = tmp_path / "fast.csv"
    t3.write_text(text.replace("21.23,0,10", "2123,0,10", 1))
    code, err = _bad(tmp_path, capsys, [t3, "--test", "RICSAC-3", "--vehicles", SPECS, "--out", out])
    assert code == 2 and "fast.csv: line 2, column v1_impact_mph: 2123 is outside the physical limit" in err, err
    # probe (session 29): a rest displacement past the scene's limit (1e5 m = 328,084 ft) was blamed
    # on the specification file and a key of the case not yet written; a column pasted twice was
    # read from its last copy (99 mph written into [measured], exit 0)
    lines = text.splitlines()
    t4 = tmp_path / "far.csv"
    t4.write_text(text.replace(lines[1], lines[1].replace(",111.4,", ",1e6,", 1), 1))
    assert ",111.4," in lines[1]
    code, err = _bad(tmp_path, capsys, [t4, "--test", "RICSAC-3", "--vehicles", SPECS, "--out", out])
    assert code == 2 and "far.csv: line 2, column v1_dx_ft: 1e+06 is outside the physical limit" in err, err
    t5 = tmp_path / "twice.csv"
    t5.write_text("\n".join([lines[0] + ",v1_impact_mph"] + [l + ",99" for l in lines[1:] if l]) + "\n")
    code, err = _bad(tmp_path, capsys, [t5, "--test", "RICSAC-3", "--vehicles", SPECS, "--out", out])
    assert code == 2 and "twice.csv: line 1: column(s) v1_impact_mph appear more than once" in err, err
    # session 30's probe: 80 mph (128.7 km/h) against the estimated speed's bounds [5, 100] km/h was
    # written with exit 0 (no interval could reach it); 0 mph without (parked) blamed the specification
    t6 = tmp_path / "above.csv"
    t6.write_text(text.replace("21.23,0,10", "80,0,10", 1))
    code, err = _bad(tmp_path, capsys, [t6, "--test", "RICSAC-3", "--vehicles", SPECS, "--out", out])
    assert code == 2 and "above.csv: line 2, column v1_impact_mph: the measured 128.7 km/h lies outside the " \
                         "bounds [5, 100] km/h" in err, err
    t7 = tmp_path / "zero.csv"
    t7.write_text(text.replace("21.23,0,10", "0,0,10", 1))
    code, err = _bad(tmp_path, capsys, [t7, "--test", "RICSAC-3", "--vehicles", SPECS, "--out", out])
    assert code == 2 and "zero.csv: line 2, column v1_impact_mph" in err and "(parked)" in err, err
    assert not out.exists()


def test_import_table_reads_past_another_tests_gap_and_names_separators_and_typos(tmp_path, capsys):
    """Session 34's probe: (1) one empty cell in RICSAC-7's row blocked importing RICSAC-3 (exit 2 on
    line 3): only the imported test's row must be complete; RICSAC-3 then gives the committed case
    (every line but the comments, which name the table), and RICSAC-7 itself is still exit 2 naming
    line 3 and the column. (2) A table separated by semicolons said "missing column(s) ... (all 15)";
    now it says semicolons, as import-trajectory does. (3) A header typo gets "did you mean"."""
    text = TABLE.read_text()
    lines = text.splitlines()
    gap = tmp_path / "gap.csv"
    assert lines[2].startswith("RICSAC-7,") and ",11,9.4," in lines[2]
    gap.write_text("\n".join([lines[0], lines[1], lines[2].replace(",11,9.4,", ",,9.4,", 1)]) + "\n")
    out = tmp_path / "ricsac-3.toml"
    assert main(["import-table", str(gap), "--test", "RICSAC-3", "--vehicles", str(SPECS), "--out", str(out)]) == 0
    body = [l for l in out.read_text().splitlines() if not l.startswith("#")]
    assert body == [l for l in CASES["RICSAC-3"].read_text().splitlines() if not l.startswith("#")]
    code, err = _bad(tmp_path, capsys, [gap, "--test", "RICSAC-7", "--vehicles", SPECS, "--out", tmp_path / "r7.toml"])
    assert code == 2 and "gap.csv: line 3, column v1_dx_ft: '' " in err, err
    short = tmp_path / "short.csv"                      # RICSAC-7's row one value short (its last cell lost)
    short.write_text("\n".join([lines[0], lines[1], lines[2].rsplit(",", 1)[0]]) + "\n")
    assert main(["import-table", str(short), "--test", "RICSAC-3", "--vehicles", str(SPECS),
                 "--out", str(tmp_path / "r3b.toml")]) == 0
    code, err = _bad(tmp_path, capsys, [short, "--test", "RICSAC-7", "--vehicles", SPECS, "--out", tmp_path / "r7.toml"])
    assert code == 2 and "short.csv: line 3: 14 values, but the header has 15" in err, err
    semi = tmp_path / "semi.csv"
    semi.write_text(text.replace(",", ";"))
    code, err = _bad(tmp_path, capsys, [semi, "--test", "RICSAC-3", "--vehicles", SPECS, "--out", tmp_path / "s.toml"])
    assert code == 2 and "separated by semicolons" in err and "missing column" not in err, err
    typo = tmp_path / "typo.csv"
    typo.write_text(text.replace("v1_dx_ft", "v1_dx_fr", 1))
    code, err = _bad(tmp_path, capsys, [typo, "--test", "RICSAC-3", "--vehicles", SPECS, "--out", tmp_path / "t.toml"])
    assert code == 2 and "unknown column(s) v1_dx_fr (did you mean 'v1_dx_ft'?)" in err, err


def test_import_table_bad_specification_exit_2_names_file_and_key(tmp_path, capsys):
    """A specification with a missing key, a typo, a bad value or no entry for a table vehicle:
    exit 2 naming the specification file and the key; an existing output is left as it was.
    The broken vehicle entries are the shipped table's, copied into the specification file
    (whose own entries replace the table's)."""
    out = tmp_path / "case.toml"
    out.write_text("keep me")
    text = SPECS.read_text() + VEHICLE_TABLE.read_text().split("format = 1\n", 1)[1]
    s1 = tmp_path / "missing.toml"
    s1.write_text(text.replace("wheelbase_in = 118.0\n", "", 1))
    code, err = _bad(tmp_path, capsys, [TABLE, "--test", "RICSAC-3", "--vehicles", s1, "--out", out])
    assert code == 2 and "missing.toml" in err and 'vehicles."1974 Ford Torino".wheelbase_m' in err
    s2 = tmp_path / "typo.toml"
    s2.write_text(text.replace("width_in = 79.3", "widht_in = 79.3", 1))
    code, err = _bad(tmp_path, capsys, [TABLE, "--test", "RICSAC-3", "--vehicles", s2, "--out", out])
    assert code == 2 and "typo.toml" in err and "widht_in" in err and "width_in" in err
    s3 = tmp_path / "negative.toml"
    s3.write_text(text.replace("curb_weight_lb = 2400.0", "curb_weight_lb = -2400.0", 1))
    code, err = _bad(tmp_path, capsys, [TABLE, "--test", "RICSAC-7", "--vehicles", s3, "--out", out])
    assert code == 2 and 'vehicles."1974 Ford Pinto".curb_weight_lb' in err
    table4 = tmp_path / "malibu.csv"        # a car that neither the table nor the specification has
    table4.write_text(TABLE.read_text().replace("1974 Chevrolet Chevelle", "1974 Chevrolet Malibu"))
    code, err = _bad(tmp_path, capsys, [table4, "--test", "RICSAC-7", "--vehicles", SPECS, "--out", out])
    assert code == 2 and "vehicles.toml" in err and "1974 Chevrolet Malibu" in err
    s5 = tmp_path / "heading.toml"
    s5.write_text(text.replace("heading_2_deg = -120.0", "heading_2_deg = -100.0", 1))
    code, err = _bad(tmp_path, capsys, [TABLE, "--test", "RICSAC-7", "--vehicles", s5, "--out", out])
    assert code == 2 and 'tests."RICSAC-7".heading_2_deg' in err and "relative_heading_deg" in err
    # session 26: a start outside its bounds and a negative delta-V sigma were written into the case
    s6 = tmp_path / "defaults.toml"
    s6.write_text(text.replace("speed_start_kmh = 50.0", "speed_start_kmh = 500.0", 1)
                  .replace("delta_v_sigma_percent = 10.0", "delta_v_sigma_percent = -10.0", 1))
    code, err = _bad(tmp_path, capsys, [TABLE, "--test", "RICSAC-3", "--vehicles", s6, "--out", out])
    assert code == 2 and "defaults.speed_start_kmh: 500 is outside speed_bounds_kmh [5, 100]" in err, err
    assert "defaults.delta_v_sigma_percent: must be positive, not -10.0" in err, err
    assert out.read_text() == "keep me"


def test_import_table_starts_and_defaults_are_checked_at_the_key_written(tmp_path, capsys):
    """Session 38's probe. (1) A collinear front-into-rear test whose struck car moves could not be
    imported: both cars started at speed_start_kmh, equal speeds on one heading do not approach, and
    the case was refused as "not approaching" under tests."T-1"; the struck car now starts at half the
    striker's speed (so the written case approaches), and a test's start."B.speed_kmh" is honoured.
    (2) start keys that name nothing were dropped without a word (a typo "A.fricton"), a start outside
    its bounds was written; both exit 2 at tests."X".start."KEY". (3) A start, priors or parameters
    that is not a table was exit 1 (AttributeError). (4) An invalid id, dt or t_max in [defaults] was
    blamed on the test (even as "a prior for a name that is not a parameter"). (5) A head-on collinear
    row got the front-into-rear default and was refused as "not approaching"."""
    table = tmp_path / "table.csv"
    table.write_text(TABLE.read_text() + "T-1,collinear,1974 Ford Torino,1974 Ford Pinto,30,10,0,40,0,0,60,0,0,8,10\n"
                     "T-2,collinear,1974 Ford Torino,1974 Ford Pinto,30,10,180,40,0,0,60,0,0,8,10\n")
    text = SPECS.read_text()
    out = tmp_path / "t1.toml"
    assert main(["import-table", str(table), "--test", "T-1", "--vehicles", str(SPECS), "--out", str(out)]) == 0
    case = load_case(out)
    assert [v.impact_state.speed for v in case.vehicles] == pytest.approx([50.0 / 3.6, 25.0 / 3.6])
    assert CaseModel(case, "gim").simulate(CaseModel(case, "gim").x0[None, :]).impact.g_n[0] < 0   # approaching
    capsys.readouterr()

    def spec(name, extra, base=text):
        f = tmp_path / name
        f.write_text(base + extra)
        return f

    s = spec("start.toml", '\n[tests."T-1"]\nstart = { "B.speed_kmh" = 15.0, "A.slip_rear" = 0.5 }\n')
    out2 = tmp_path / "t1b.toml"
    assert main(["import-table", str(table), "--test", "T-1", "--vehicles", str(s), "--out", str(out2)]) == 0
    case = load_case(out2)
    assert case.vehicles[1].impact_state.speed == pytest.approx(15.0 / 3.6) and case.vehicles[0].post_impact.slip_rear == 0.5
    # half the striker's start, whichever way it was set (the session's review: half the default made B
    # faster than a striker started at 20), at least the bound (5 km/h)
    for extra, want in (('start = { "A.speed_kmh" = 20.0 }', 10.0), ('start = { "A.speed_kmh" = 8.0 }', 5.0)):
        s = spec("a20.toml", f'\n[tests."T-1"]\n{extra}\n')
        out3 = tmp_path / f"t1-{want:g}.toml"
        assert main(["import-table", str(table), "--test", "T-1", "--vehicles", str(s), "--out", str(out3)]) == 0
        assert load_case(out3).vehicles[1].impact_state.speed == pytest.approx(want / 3.6)
    capsys.readouterr()
    cases = [
        ("typo.toml", 'start = { "A.fricton" = 0.3 }',
         'tests."RICSAC-7".start."A.fricton": names no quantity the case starts from'),
        ("outside.toml", 'start = { "A.friction" = 1.7 }',
         'tests."RICSAC-7".start."A.friction": the start 1.7 of A.friction (tests."RICSAC-7".start."A.friction") '
         'is outside its bounds [0, 1]'),
        # said at the key holding the value, here the default, with the test's bounds named
        ("bounds.toml", 'parameters = { "A.speed_kmh" = [50.5, 100.0] }',   # (the measured 50.74 inside)
         'defaults.speed_start_kmh: the start 50 of A.speed_kmh (defaults.speed_start_kmh) is outside its bounds '
         '[50.5, 100] (tests."RICSAC-7".parameters)'),
        ("list.toml", "start = [1, 2]", 'tests."RICSAC-7".start: must be a table'),
        ("number.toml", "parameters = 5", 'tests."RICSAC-7".parameters: must be a table'),
    ]
    for name, line, want in cases:
        f = spec(name, "", base=text.replace('[tests."RICSAC-7"]\n', f'[tests."RICSAC-7"]\n{line}\n', 1))
        code, err = _bad(tmp_path, capsys, [TABLE, "--test", "RICSAC-7", "--vehicles", f, "--out", tmp_path / "x.toml"])
        assert code == 2 and want in err and "Traceback" not in err, (name, err)
    for old, new, want in (('ids = ["A", "B"]', 'ids = ["A.1", "B"]', "defaults.ids: 'A.1' is not a valid vehicle id"),
                           ("t_max = 20.0", "t_max = 1e5", "defaults.t_max: 100000 is outside the physical limit"),
                           ("dt = 0.01", "dt = 0.2", "defaults.dt: 0.2 is outside the physical limit")):
        assert old in text, old
        f = spec("defaults.toml", "", base=text.replace(old, new, 1))
        code, err = _bad(tmp_path, capsys, [TABLE, "--test", "RICSAC-7", "--vehicles", f, "--out", tmp_path / "x.toml"])
        assert code == 2 and want in err and 'tests."RICSAC-7"' not in err, (want, err)
    code, err = _bad(tmp_path, capsys, [table, "--test", "T-2", "--vehicles", SPECS, "--out", tmp_path / "x.toml"])
    assert code == 2 and "heading 180 deg apart (head-on) needs its contact faces" in err, err
    assert not (tmp_path / "x.toml").exists()


@pytest.mark.parametrize("test", sorted(CASES))
def test_reconstruction_error_stays_within_the_reported_bound(test):
    """The best fit (Gim tyres; box_complex, least squares from its result, the written start and
    the speed scan) is the best fit: its chi-square is not above that of an independent multi-start
    search (least squares from 3 Latin-hypercube starts of another seed, which on RICSAC-3 end in
    the 25 km/h basin or worse). Regression: its speed errors stay inside the band
    docs/measured-data.md reports, widened by TOLERANCE_KMH on each side; a change of the physics
    that moves them must update the documentation."""
    from workbench.fit.search import local, lhs_starts

    case = load_case(CASES[test])
    problem = CaseProblem(case, "gim", "wls")
    fit = best_fit(problem, "box_complex", seed=0, max_evals=3000, n_starts=0)
    bp = problem.bounded_problem()
    independent = []
    for x0 in lhs_starts(problem, 3, seed=1):
        bp.x0 = np.clip(x0, bp.lower, bp.upper)
        independent.append(float(local(bp, 1500).fun))
    assert fit.chi2 <= min(independent), (test, fit.chi2, independent)
    assert fit.chi2 == pytest.approx(float(problem.objective(fit.x[None, :])[0]), rel=1e-9)
    x = dict(zip(problem.names, fit.x))
    for vid, (low, high) in REPORTED_GIM_ERROR_KMH[test].items():
        err = x[f"{vid}.speed_kmh"] - case.measured[f"{vid}.speed_kmh"]
        assert low - TOLERANCE_KMH <= err <= high + TOLERANCE_KMH, (test, vid, err, (low, high))


def _toy_problem():
    """The artificial front-to-rear case with delta-v, a friction prior and A's speed unknown:
    the machinery on data it can explain (observations made from its [truth])."""
    import dataclasses

    from workbench.studies.experiment import synthesize

    case = load_case(ROOT / "experiments" / "cases" / "front-to-rear-dv-prior.toml")
    case = synthesize(case, "gim")
    params = dict(case.parameters)
    params["A.speed_kmh"] = (20.0, 80.0)
    truth = dict(case.truth)
    truth["A.speed_kmh"] = 50.0
    case = dataclasses.replace(case, parameters=params, truth=truth)
    return case, CaseProblem(case, "gim", "wls")


def test_profile_interval_contains_the_truth_on_artificial_data():
    """On data the model explains, the profile's 95 % interval of the speed is finite, inside the
    bounds, and contains the speed that made the data (50 km/h); the threshold levels are the
    chi-square quantiles 1 and 3.84."""
    assert LEVELS["68"] == 1.0 and LEVELS["95"] == pytest.approx(3.841, abs=1e-3)
    case, problem = _toy_problem()
    x = np.array([case.truth[n] for n in problem.names])
    from workbench.fit.speed import BestFit
    fit = BestFit(x=x, chi2=float(problem.objective(x[None, :])[0]), nfev=0, estimator="truth", message="")
    p = profile(problem, "A.speed_kmh", fit, step=1.0, max_steps=8, refit_evals=300)
    assert isinstance(p, SpeedProfile)
    assert p.determined("95")
    assert p.low["95"] < 50.0 < p.high["95"]
    assert p.low["68"] >= p.low["95"] and p.high["68"] <= p.high["95"]


def test_a_walk_cut_short_by_max_steps_still_reaches_the_band_edge():
    """Session 30's probe: with profile_steps = 2, validate walked RICSAC-7's car B over 14.5-24 km/h
    only, reported [bound, bound] against bounds [5, 100] and counted the measured 50.7 km/h as inside
    the 95 % interval. max_steps caps the walk's own steps; a side still inside the band then goes on
    at the largest step until it leaves the band or meets the bound. Checked on the toy problem with a
    1 km/h step: one step (which ends inside the band) gives the same determined 95 % interval as eight,
    within the bisection's tolerance (0.25 % of the range, twice), and neither end is called a bound."""
    case, problem = _toy_problem()
    x = np.array([case.truth[n] for n in problem.names])
    from workbench.fit.speed import BestFit
    fit = BestFit(x=x, chi2=float(problem.objective(x[None, :])[0]), nfev=0, estimator="truth", message="")
    full = profile(problem, "A.speed_kmh", fit, step=1.0, max_steps=8, refit_evals=300)
    cut = profile(problem, "A.speed_kmh", fit, step=1.0, max_steps=1, refit_evals=300)
    lo_b, hi_b = cut.bounds
    tol = 2 * 0.0025 * (hi_b - lo_b)
    assert full.low["95"] < 49.0 and full.high["95"] > 51.0    # so one 1 km/h step ends inside the band
    assert cut.determined("95") and not cut.low_at_bound["95"] and not cut.high_at_bound["95"]
    assert cut.low["95"] == pytest.approx(full.low["95"], abs=tol)
    assert cut.high["95"] == pytest.approx(full.high["95"], abs=tol)


def test_profile_crossings_are_bisected_on_data_made_with_other_tyres():
    """Data the fitted model did not make: the toy case's observations simulated with Gim tyres of
    about half the stiffness the fit assumes (cornering 60 kN, longitudinal 80 kN per axle against
    17 and 20 x F_z, about 120-140 kN). On the 1 km/h grid the profile is walked on, the reported
    95 % bounds are where the profile crosses chi2_min + 3.84: an independent refit at each bound
    (least squares from the profile's minimum, 1500 evaluations) gives delta chi2 = 3.84 within
    0.5 (the bisection brackets the crossing to 0.15 km/h; linear interpolation across a 1 km/h
    step of a curved profile is off by more), and the profile is not flagged jagged."""
    import dataclasses

    from workbench.fit.search import Fixed, local
    from workbench.fit.speed import BestFit
    from workbench.studies.experiment import synthesize

    case, _ = _toy_problem()
    soft = {"gim": {"cornering_stiffness": 60000.0, "longitudinal_stiffness": 80000.0}}
    made = synthesize(dataclasses.replace(case, vehicles=tuple(dataclasses.replace(v, tires=soft)
                                                                for v in case.vehicles)), "gim")
    case = dataclasses.replace(case, observations=made.observations)
    problem = CaseProblem(case, "gim", "wls")
    bp = problem.bounded_problem()
    bp.x0 = np.array([case.truth[n] for n in problem.names])
    r = local(bp, 1500)
    fit = BestFit(x=r.x, chi2=float(r.fun), nfev=r.nfev, estimator="least squares", message="")
    p = profile(problem, "A.speed_kmh", fit, step=1.0, max_steps=6, refit_evals=300)
    assert p.determined("95") and not p.jagged
    j = problem.names.index("A.speed_kmh")
    for v in (p.low["95"], p.high["95"]):
        sub = Fixed(problem, {j: v})
        c = float(local(sub.bounded(np.delete(p.x_min, j)), 1500).fun)
        assert abs(c - p.chi2_min - LEVELS["95"]) < 0.5, (v, c - p.chi2_min)


def test_jagged_flag_marks_a_profile_that_falls_again():
    """The jagged test on profiles with known shape: a parabola is not jagged; one that falls by
    2 (more than the 0.5 tolerance) walking away from its minimum is, on either side; a dip of 0.3
    (a refit's imprecision) is not."""
    from workbench.fit.speed import _jagged

    v = np.linspace(-5, 5, 11)
    c = v ** 2
    assert not _jagged(v, c, 5, 0.5)
    for k, dip in ((8, 2.0), (2, 2.0)):
        d = c.copy()
        d[k] = c[k - 1 if k > 5 else k + 1] - dip     # lower than its inner neighbour by `dip`
        assert _jagged(v, d, 5, 0.5)
    d = c.copy()
    d[8] = c[7] - 0.3
    assert not _jagged(v, d, 5, 0.5)


@pytest.mark.parametrize("offset", [0.0, 1.5])
def test_the_hull_of_a_quadratic_profile_is_exact_on_a_coarse_grid(offset):
    """hull interpolates in sqrt(delta - its lowest point): a profile delta = offset + ((v - 30) / 0.05)^2
    crosses thr at 30 +- 0.05 sqrt(thr - offset), whatever the grid (here 0.2 km/h apart, four times
    the interval's half-width, and off-centre). offset > 0: a worse tyre model's profile in an
    envelope (validate.union_of_bands). Reference: that closed form, to rounding."""
    from workbench.fit.speed import hull

    v = np.array([29.63, 29.83, 30.0, 30.23, 30.43])
    delta = offset + ((v - 30.0) / 0.05) ** 2
    for thr in (LEVELS["68"] + offset, LEVELS["95"] + offset):
        lo, hi, lo_b, hi_b = hull(v, delta, thr)
        half = 0.05 * math.sqrt(thr - offset)
        assert lo == pytest.approx(30.0 - half, abs=1e-9) and hi == pytest.approx(30.0 + half, abs=1e-9)
        assert not lo_b and not hi_b


def test_the_validation_tables_status_says_a_profile_is_jagged_or_unsettled():
    """Session 31's probe: the validation CSV said "determined" for a jagged profile of fits that did
    not settle, while speed.json's reliable_95 was false and the terminal warned: the status text,
    all the table has, now says both (and nothing more for a clean profile)."""
    from types import SimpleNamespace

    from workbench.measured.validate import _status

    clean = SimpleNamespace(low_at_bound={"95": False}, high_at_bound={"95": False}, jagged=False, held={})
    assert _status(clean, "95") == "determined"
    rough = SimpleNamespace(low_at_bound={"95": False}, high_at_bound={"95": True}, jagged=True, held={})
    text = _status(rough, "95", unsettled=True)
    assert text.startswith("not determined: runs to the high bound") and "jagged profile" in text
    assert "did not settle" in text
    # session 33: an end other parameters' bounds hold (speed.json's held_by_bounds_95) is said too
    held = SimpleNamespace(low_at_bound={"95": False}, high_at_bound={"95": False}, jagged=False,
                           held={"low": ["A.friction"], "high": []})
    assert _status(held, "95") == ("determined; low end held by A.friction at a bound "
                                   "(the [parameters] ranges, not the data)")


def test_a_fit_far_better_than_its_sigmas_is_warned_of():
    """Session 31's probe: noise-free tracked data fitted to chi2 0.0047 for 93 residuals, 15 parameters,
    were reported as an ordinary fit. Reference: the chi-square distribution with 78 degrees of
    freedom, whose 1 % point is 51.9 (scipy): 0.0047 and 50 lie below it (warned), 52.0 and 78 (its
    mean) do not; an inadequate fit still gets its own warning alone."""
    from scipy.stats import chi2 as chi2_dist

    from workbench.fit.adequacy import fit_adequacy_warnings

    assert chi2_dist.ppf(0.01, 78) == pytest.approx(51.9, abs=0.05)
    for chi2, warned in ((0.0047, True), (50.0, True), (52.0, False), (78.0, False)):
        w = fit_adequacy_warnings(chi2, 93, 15, "x")
        assert any("below the 1 % point" in m for m in w) == warned, (chi2, w)
    w = fit_adequacy_warnings(500.0, 93, 15, "the intervals are too narrow")
    assert len(w) == 1 and w[0].startswith("model inadequate")
    # session 34's probe: with 2 degrees of freedom the 1 % point, 0.0201, was printed "(0.0)", below the
    # chi2 said to lie below it
    w = fit_adequacy_warnings(4.5e-28, 4, 2, "x")
    assert any("below the 1 % point (0.0201)" in m for m in w), w


def test_profile_flags_an_interval_that_runs_to_a_bound():
    """Where the objective cannot tell speeds apart (no observation depends on the speed: the
    speed's bounds are 49.9-50.1 km/h, inside the flat part), the interval runs to the bounds and
    the profile says the speed is not determined."""
    import dataclasses

    case, _ = _toy_problem()
    params = dict(case.parameters)
    params["A.speed_kmh"] = (49.95, 50.05)
    case = dataclasses.replace(case, parameters=params)
    problem = CaseProblem(case, "gim", "wls")
    x = np.array([case.truth[n] for n in problem.names])
    from workbench.fit.speed import BestFit
    fit = BestFit(x=x, chi2=float(problem.objective(x[None, :])[0]), nfev=0, estimator="truth", message="")
    p = profile(problem, "A.speed_kmh", fit, max_steps=4, refit_evals=100)
    assert not p.determined("95") and p.low_at_bound["95"] and p.high_at_bound["95"]
    assert p.low["95"] is None and p.high["95"] is None


def test_validate_writes_the_table(tmp_path, capsys):
    """`workbench validate` on a small configuration (one case, Gim, short profiles, no diagnosis)
    writes tables/validation.csv with the contract's columns, one row per vehicle, and
    validation.json, and prints the summary table (a line per speed) with its warnings (this fit is
    far above its noise: "model inadequate"); `--resume` reuses the finished task (the table comes
    out byte for byte the same, nothing is run), and a task file from other settings, or from the
    case before an edit (session 26: it printed the old speeds), is run again; a bad configuration
    exits 2 naming the file and key."""
    case = tmp_path / "ricsac-7.toml"
    case.write_bytes(CASES["RICSAC-7"].read_bytes())
    cfg = tmp_path / "v.toml"
    cfg.write_text(f"""name = "v-small"
cases = ["{case.as_posix()}"]
tire_models = ["gim"]
starts = 0
speed_scan = 0
profile_steps = 2
refit_evals = 200
max_evals = 500
diagnose = false
""")
    out = tmp_path / "out"
    assert main(["validate", str(cfg), "--out", str(out), "--quiet"]) == 0
    table = pd.read_csv(out / "tables" / "validation.csv")
    for col in ("case", "tire_model", "vehicle", "speed_measured_kmh", "speed_estimated_kmh", "speed_low_kmh",
                "speed_high_kmh", "speed_error_kmh", "speed_error_pct", "rest_error_before_m", "rest_error_after_m",
                "diagnosis_effects", "delta_v_estimated_kmh", "delta_v_measured_kmh"):
        assert col in table.columns, col
    assert list(table.vehicle) == ["A", "B"]
    row = table.iloc[0]
    assert row.speed_error_kmh == pytest.approx(row.speed_estimated_kmh - row.speed_measured_kmh)
    data = json.loads((out / "validation.json").read_text())
    assert {"provenance", "runs", "interval"} <= set(data)
    # what made the rows, beside them (session 35's probe: the config file's name alone): the settings as
    # the file gives them, and the sha256 of the config and of the case (an independent hashlib call)
    assert data["settings"]["refit_evals"] == 200 and data["settings"]["tire_models"] == ["gim"]
    assert hashlib.sha256(cfg.read_bytes()).hexdigest() in data["files"].values()
    assert hashlib.sha256(case.read_bytes()).hexdigest() in data["files"].values()
    printed = capsys.readouterr().out
    assert sum(line.startswith("ricsac-7") for line in printed.splitlines()) == 2
    assert "warning: ricsac-7 gim: model inadequate" in printed
    # the scaled interval beside the plain one (the one to quote where the model does not fit: session
    # 31's probe found the table showed the plain one alone), or n/a where there is no scale
    assert "95 % scaled" in printed
    for r in table.itertuples():
        line = next(x for x in printed.splitlines() if x.startswith("ricsac-7") and f" {r.vehicle} " in x)
        if pd.notna(r.speed_scale) and pd.notna(r.speed_low_scaled_kmh) and pd.notna(r.speed_high_scaled_kmh):
            assert f"[{r.speed_low_scaled_kmh:.1f}, {r.speed_high_scaled_kmh:.1f}]" in line, line
        else:
            assert " n/a " in line or "bound" in line, line
    csv_before = (out / "tables" / "validation.csv").read_bytes()
    # neither --resume nor --force into a folder with finished tasks: refused, the table as it was
    # (a smaller config's run replaced a fuller table without a word)
    assert main(["validate", str(cfg), "--out", str(out)]) == 2
    assert "finished task(s) of an earlier run: --resume goes on" in capsys.readouterr().err
    assert (out / "tables" / "validation.csv").read_bytes() == csv_before
    assert main(["validate", str(cfg), "--out", str(out), "--resume"]) == 0
    assert "resuming: 1 of 1 tasks already done" in capsys.readouterr().err
    assert (out / "tables" / "validation.csv").read_bytes() == csv_before
    cfg.write_text(cfg.read_text().replace("refit_evals = 200", "refit_evals = 201"))
    assert main(["validate", str(cfg), "--out", str(out), "--resume"]) == 0
    err = capsys.readouterr().err   # (and why: it said only "0 of 1", session 35's probe)
    assert "resuming: 0 of 1 tasks already done" in err
    assert "run again: ricsac-7 gim: its settings differ from the earlier run's (refit_evals)" in err
    case.write_text(case.read_text() + "\n# an edit of the case\n")
    assert main(["validate", str(cfg), "--out", str(out), "--resume"]) == 0
    err = capsys.readouterr().err
    assert "resuming: 0 of 1 tasks already done" in err and "(the case file's contents)" in err
    # session 41's probe: a --resume by a validation of another name replaced the table, and finished tasks the
    # file does not ask for were left out of it, exit 0 without a word; a config warning went to stderr alone
    tasks = sorted((out / "tasks").glob("*.json"))
    (out / "tasks" / "ricsac-3__gim.json").write_bytes(tasks[0].read_bytes())
    other = tmp_path / "other.toml"
    other.write_text(cfg.read_text().replace('name = "v-small"', 'name = "v-other"') + "diagnosis_max_evals = 100\n")
    assert main(["validate", str(other), "--out", str(out), "--resume", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "holds the table of the validation 'v-small'; it is replaced by 'v-other'" in captured.err
    assert "1 finished task(s)" in captured.err and "left out of its table: ricsac-3__gim" in captured.err
    said = json.loads((out / "validation.json").read_text())["warnings"]
    assert len(said) == 3 and "diagnosis_max_evals: is the diagnosis's budget" in said[0], said
    assert all(w in captured.err for w in said), captured.err
    bad = tmp_path / "bad.toml"
    bad.write_text(cfg.read_text().replace('tire_models = ["gim"]', 'tire_models = ["gym"]'))
    assert main(["validate", str(bad), "--out", str(tmp_path / "o2")]) == 2
    assert not (tmp_path / "o2").exists()


def test_speed_summary_prints_intervals_and_warnings():
    """The terminal summary of `workbench speed` on profiles of known state: each speed with its
    68 % and 95 % intervals and the measured value; a warning for a model far above its noise
    (chi2 205 for 16 residuals: above the 99 % point of chi-square(16), 32.0), one for an interval
    that runs to a bound, one for a jagged profile; and none of these for a clean, adequate fit."""
    from workbench.fit.speed import BestFit, SpeedResult, summary_lines

    case = load_case(CASES["RICSAC-7"])

    def prof(name, low, high, jagged):
        return SpeedProfile(name=name, vehicle=name[0], estimate=40.0, chi2_min=205.0,
                            low={"68": 39.0, "95": low, "95s": None}, high={"68": 41.0, "95": high, "95s": None},
                            low_at_bound={"68": False, "95": low is None, "95s": None},
                            high_at_bound={"68": False, "95": high is None, "95s": None},
                            bounds=(5.0, 100.0), jagged=jagged)

    def result(chi2, profiles):
        fit = BestFit(x=np.zeros(1), chi2=chi2, nfev=0, estimator="test", message="")
        return SpeedResult(case=case, tire="gim", estimator="test", fit=fit, profiles=profiles, n_residuals=16,
                           n_parameters=12, wall_time_s=0.0, problem=None)

    lines, warns = summary_lines(result(205.0, {"A.speed_kmh": prof("A.speed_kmh", 38.0, None, False),
                                                "B.speed_kmh": prof("B.speed_kmh", 37.5, 42.5, True)}))
    text = "\n".join(lines + [f"warning: {w}" for w in warns])
    assert "A.speed_kmh: 40.0   68 % [39.0, 41.0]   95 % [38.0, bound]" in text and "measured 50.7" in text
    assert "95 % [37.5, 42.5]" in text
    # the jagged one's line says so itself (session 40's probe: RICSAC-3's 68 % [51.9902, 52.0475], 50 times too
    # narrow, printed to four decimals on a line of its own, the warnings far above it); the other's does not
    assert "95 % [37.5, 42.5]   NOT RELIABLE: the profile is jagged" in text
    assert "NOT RELIABLE" not in next(x for x in lines if x.startswith("  A.speed_kmh"))
    assert "warning: model inadequate: chi2 205.0 for 16 residuals, chi2/dof 51.2" in text
    assert "warning: A.speed_kmh: the 95 % interval runs to the high bound" in text
    assert "warning: B.speed_kmh: the profile is jagged" in text
    clean, clean_warns = summary_lines(result(10.0, {"B.speed_kmh": prof("B.speed_kmh", 37.5, 42.5, False)}))
    assert clean_warns == [] and not any("warning" in line for line in clean)
    # one tyre model: the summary says the intervals are conditional on it
    assert ("(the intervals hold for the gim tyre model; `--tire all` profiles the choice of tyre model too)"
            in clean[-1])


def test_speed_warns_of_no_degrees_of_freedom_and_of_parameters_held_by_a_bound():
    """The RICSAC-7 nuisance fit had 19 parameters for 19 residuals and e_n = 1.0 on its bound;
    `speed` printed neither. The rule, checked on a stand-in result: dof = residuals - parameters
    <= 0 gives the no-freedom warning; a best-fit value within 1e-6 of its range from a bound is
    named with that bound, and a value inside the range is not."""
    from types import SimpleNamespace

    from workbench.fit.speed import fit_warnings

    bounds = np.array([[0.0, 1.0], [-1.0, 1.0], [5.0, 100.0]])
    res = SimpleNamespace(n_residuals=3, n_parameters=3, chi2_min=2.0, model_adequate=True, case=None,
                          problem=SimpleNamespace(names=["e_n", "e_t", "A.speed_kmh"],
                                                  model=SimpleNamespace(bounds=lambda: bounds)),
                          fit=SimpleNamespace(x=np.array([1.0, -0.66, 5.0 + 1e-7])))
    w = fit_warnings(res)
    assert any("no degrees of freedom" in m for m in w)
    assert any(m.startswith("e_n = 1 is at the high end") for m in w)
    assert any(m.startswith("A.speed_kmh = 5 is at the low end") for m in w)
    assert not any(m.startswith("e_t") for m in w)
    res.n_residuals = 10
    assert not any("degrees of freedom" in m for m in fit_warnings(res))


def _fake_result(case: str, tire: str, centre: float, chi2_min: float, s: float = 2.0, measured: float = 50.7):
    """A validate task's result for one speed whose profile is chi2(v) = chi2_min + ((v - centre) / s)^2
    on a 0.05 km/h grid (the closed form the envelope is checked against)."""
    from workbench.measured.validate import COLUMNS

    v = np.arange(20.0, 80.0 + 1e-9, 0.05)
    c = chi2_min + ((v - centre) / s) ** 2
    speed = {"chi2_min": chi2_min, "n_residuals": 19, "model_adequate": True,
             "speeds": {"A.speed_kmh": {"profile": [{"value": a, "chi2": b} for a, b in zip(v, c)], "jagged": False}}}
    row = {k: None for k in COLUMNS}
    row.update(case=case, tire_model=tire, vehicle="A", speed_parameter="A.speed_kmh", speed_measured_kmh=measured,
               speed_estimated_kmh=centre, chi2_min=chi2_min, n_residuals=19, n_parameters=12, speed_jagged=False,
               model_adequate=True)
    return {"rows": [row], "record": {"case": case, "tire_model": tire, "speed": speed}}


def test_validate_profiles_the_tyre_model_out_of_its_rows(tmp_path, monkeypatch, capsys):
    """Two tyre models with parabolic profiles chi2_T(v) = c_T + ((v - m_T) / 2)^2 (c = 1.0 and 2.5, m = 40
    and 46): the envelope's band at level t is the union of |v - m_T| <= 2 sqrt(t - (c_T - 1.0)) (closed
    form: 95 % [36.08, 49.06], 68 % [38, 42], the worse model contributing at 95 % only); the row names the
    model of the lowest profile point, takes that point as its estimate and recomputes the error and
    whether the measured speed is inside. Checked on the
    function and through `workbench validate` (run_task replaced by the two results: no fits).
    Tolerance 0.02: linear interpolation on the 0.05 grid."""
    from workbench.measured import validate

    results = [_fake_result("c", "gim", 40.0, 1.0, measured=48.0), _fake_result("c", "sakai", 46.0, 2.5, measured=48.0)]
    (env,) = validate.tyre_envelope_rows(results)
    hi95 = 46.0 + 2.0 * math.sqrt(LEVELS["95"] - 1.5)
    assert env["speed_low_kmh"] == pytest.approx(40.0 - 2.0 * math.sqrt(LEVELS["95"]), abs=0.02)
    assert env["speed_high_kmh"] == pytest.approx(hi95, abs=0.02)
    assert env["speed_low68_kmh"] == pytest.approx(38.0, abs=0.02)
    assert env["speed_high68_kmh"] == pytest.approx(42.0, abs=0.02)
    assert env["tire_model"] == "profiled: gim" and env["speed_estimated_kmh"] == pytest.approx(40.0, abs=1e-9)
    assert env["measured_in_95"] is True and "sakai +1.5" in env["note"] and env["speed_status"] == "determined"
    assert env["speed_error_kmh"] == pytest.approx(-8.0)
    assert validate.tyre_envelope_rows(results[:1]) == []      # one tyre model: nothing to profile out
    # a tyre row's caveat carries over (session 35's validate probe: the envelope row dropped them): an end
    # held by a parameter at a bound in one model's profile, no degrees of freedom in one model's row
    results[1]["record"]["speed"]["speeds"]["A.speed_kmh"]["held_by_bounds_95"] = {"high": ["e_n"]}
    keep = results[1]["rows"][0]["n_parameters"]
    results[1]["rows"][0]["n_parameters"] = results[1]["rows"][0]["n_residuals"]
    results[0]["rows"][0]["note"] = "A is still moving at t_max"   # (gim's row: the envelope's model)
    (caveats,) = validate.tyre_envelope_rows(results)
    assert caveats["note"].endswith("; its model's row: A is still moving at t_max")
    results[0]["rows"][0]["note"] = None
    assert caveats["speed_status"] == ("determined; an end is held by a parameter at a bound for sakai (the "
                                       "[parameters] ranges, not the data); no degrees of freedom (as many "
                                       "unknowns as numbers)")
    results[1]["record"]["speed"]["approach_warnings"] = ["A.speed_kmh: the 95 % interval's high end 90.0 is a speed "
                                                          "no approach reaches"]   # (speed.json's, printed too)
    lines = validate.summary_lines([r["rows"][0] for r in results], [r["record"] for r in results])
    assert [x for x in lines if "held" in x] == ["warning: c sakai A.speed_kmh: the 95 % interval's high end is held "
                                                 "by e_n at a bound, not by the data"]
    assert "warning: c sakai A.speed_kmh: the 95 % interval's high end 90.0 is a speed no approach reaches" in lines
    del results[1]["record"]["speed"]["approach_warnings"]
    # ... but not from a model whose profile lies wholly above the 95 % band, which shapes no interval (session
    # 40's probe: Gim +165.6 above Sakai had its held end and "still moving" listed in the envelope's status)
    far = _fake_result("c", "modified_sakai", 46.0, 1.0 + LEVELS["95"] + 0.5, measured=48.0)
    far["record"]["speed"]["speeds"]["A.speed_kmh"].update(held_by_bounds_95={"low": ["e_t"]}, jagged=True)
    far["record"]["speed"]["still_moving_at_t_max"] = ["B"]
    (three,) = validate.tyre_envelope_rows(results + [far])
    assert "modified_sakai +4.3" in three["note"] and "modified_sakai:" not in three["speed_status"], three
    assert "for sakai (the" in three["speed_status"] and not three["speed_jagged"], three["speed_status"]
    far["record"]["speed"]["chi2_min"] = 1.0 + LEVELS["95"] - 0.5       # now inside: its caveats count
    far["record"]["speed"]["speeds"]["A.speed_kmh"]["profile"] = [
        {"value": q["value"], "chi2": q["chi2"] - 1.0} for q in far["record"]["speed"]["speeds"]["A.speed_kmh"]["profile"]]
    (inside,) = validate.tyre_envelope_rows(results + [far])
    assert "modified_sakai: B still moving at t_max" in inside["speed_status"] and inside["speed_jagged"], inside
    del results[1]["record"]["speed"]["speeds"]["A.speed_kmh"]["held_by_bounds_95"]
    results[1]["rows"][0]["n_parameters"] = keep
    # a fit's chi2_min below this speed's profile (another speed's profile found a lower point; the
    # nuisance validation of RICSAC failed with "min() arg is an empty sequence"): the bands are read
    # relative to this speed's own lowest profile point, as a single profile's are
    results[0]["record"]["speed"]["chi2_min"] = -5.0
    (again,) = validate.tyre_envelope_rows(results)
    assert (again["speed_low_kmh"], again["speed_high_kmh"]) == (env["speed_low_kmh"], env["speed_high_kmh"])
    results[0]["record"]["speed"]["chi2_min"] = 1.0

    by_tire = {r["record"]["tire_model"]: r for r in results}
    monkeypatch.setattr(validate, "run_task", lambda task: by_tire[task["tire"]])
    cfg = tmp_path / "v.toml"
    cfg.write_text(f'name = "v-env"\ncases = ["{CASES["RICSAC-7"].as_posix()}"]\ntire_models = ["gim", "sakai"]\n'
                   "diagnose = false\n")
    out, lines = validate.run_validation(cfg, tmp_path / "out")
    table = pd.read_csv(out / "tables" / "validation.csv")
    assert list(table.tire_model) == ["gim", "sakai", "profiled: gim"]
    assert table.iloc[2].speed_high_kmh == pytest.approx(hi95, abs=0.02)
    assert any(line.startswith("c ") and "profiled: gim" in line for line in lines)


def test_an_unsettled_profiles_scale_says_which_fit_it_is_of():
    """Session 28's determinism probe: when the last round's profile found a better fit, `speed`
    printed "chi2/dof 33.53" beside "scaled x35.0" (the scale of the fit the profile had been walked
    from, chi2 175.2 for 5 dof), contradicting the documented scale = chi2_min / dof without a word.
    The line now names the chi2 its scale is of; a settled profile's line is unchanged."""
    from workbench.fit.speed import BestFit, SpeedResult, summary_lines

    case = load_case(CASES["RICSAC-7"])

    def prof(scale):
        return SpeedProfile(name="A.speed_kmh", vehicle="A", estimate=40.0, chi2_min=167.63,
                            low={"68": 39.0, "95": 38.0, "95s": 30.0}, high={"68": 41.0, "95": 42.0, "95s": 50.0},
                            low_at_bound={"68": False, "95": False, "95s": False},
                            high_at_bound={"68": False, "95": False, "95s": False},
                            bounds=(5.0, 100.0), jagged=False, scale=scale)

    fit = BestFit(x=np.zeros(1), chi2=167.63, nfev=0, estimator="test", message="")
    res = SpeedResult(case=case, tire="gim", estimator="test", fit=fit, profiles={"A.speed_kmh": prof(175.2 / 5)},
                      n_residuals=16, n_parameters=11, wall_time_s=0.0, problem=None, unsettled=True)
    line = next(x for x in summary_lines(res)[0] if x.startswith("  A.speed_kmh"))
    assert "scaled x35.0 [30.0, 50.0] (the scale of chi2 175.20, the fit this profile was walked from)" in line
    res.profiles = {"A.speed_kmh": prof(167.63 / 5)}
    line = next(x for x in summary_lines(res)[0] if x.startswith("  A.speed_kmh"))
    assert "scaled x33.5 [30.0, 50.0]" in line and "walked from" not in line


def test_speed_json_says_whether_an_interval_can_be_relied_on(monkeypatch):
    """Session 28's posterior probe: RICSAC-3's 95 % interval [66.0, 66.5] was `determined_95: true`
    though its low end sat on a jump of chi2 from 752 to 0 (a jagged, unsettled profile, the model far
    from fitting): determined only says both ends are inside the bounds. speed.json now has
    `reliable_95` (determined, smooth, settled and an adequate model), `settled`, and each profile's
    `scale_of_chi2` (the chi2 its Birge scale is of). Stubbed profiles of known state: each condition
    alone makes it false."""
    import types

    from workbench.fit import speed
    from workbench.fit.speed import BestFit, SpeedResult

    monkeypatch.setattr(speed, "fit_warnings", lambda res: [])
    monkeypatch.setattr(speed, "profile_warnings", lambda p, priors=None: [])
    case = load_case(CASES["RICSAC-7"])

    def prof(jagged, chi2):
        return SpeedProfile(name="A.speed_kmh", vehicle="A", estimate=40.0, chi2_min=chi2,
                            low={"68": 39.0, "95": 38.0, "95s": None}, high={"68": 41.0, "95": 42.0, "95s": None},
                            low_at_bound={"68": False, "95": False, "95s": None},
                            high_at_bound={"68": False, "95": False, "95s": None},
                            bounds=(5.0, 100.0), jagged=jagged, scale=max(1.0, chi2 / 5), scale_chi2=chi2)

    def out(chi2, jagged=False, unsettled=False):
        fit = BestFit(x=np.array([40.0]), chi2=chi2, nfev=0, estimator="test", message="")
        res = SpeedResult(case=case, tire="gim", estimator="test", fit=fit, profiles={"A.speed_kmh": prof(jagged, chi2)},
                          n_residuals=16, n_parameters=11, wall_time_s=0.0,
                          problem=types.SimpleNamespace(names=["A.speed_kmh"]), unsettled=unsettled)
        return res.as_dict()
    good = out(4.0)
    assert good["settled"] and good["speeds"]["A.speed_kmh"]["reliable_95"]
    # the fit's own chi2, 4 for 5 dof (review, session 29: `scale * dof` gave 5, the dof, where the
    # scale is clamped at 1)
    assert good["speeds"]["A.speed_kmh"]["scale_of_chi2"] == pytest.approx(4.0)
    assert not out(4.0, jagged=True)["speeds"]["A.speed_kmh"]["reliable_95"]
    unsettled = out(4.0, unsettled=True)
    assert not unsettled["settled"] and not unsettled["speeds"]["A.speed_kmh"]["reliable_95"]
    assert not out(205.0)["speeds"]["A.speed_kmh"]["reliable_95"]        # chi2 205 for 16 residuals
    assert out(205.0)["speeds"]["A.speed_kmh"]["determined_95"]          # while still "determined"
    # session 38's probe: a nuisance held at a bound of its range at the minimum (B.friction at 0.5 of
    # [0.5, 1]) left the interval "reliable"; a bound that is the parameter's physical limit does not count
    from workbench.fit.adequacy import held_by_range

    names = ["B.friction", "B.slip_rear", "A.friction", "e_n"]   # (e_n 0 of [0, 0.5]: the plausible end, plastic)
    bounds = np.array([[0.5, 1.0], [0.0, 1.0], [0.0, 1.0], [0.0, 0.5]])
    assert held_by_range(names, np.array([0.5, 0.0, 0.7, 0.0]), bounds, case) == ["B.friction"]
    monkeypatch.setattr(speed, "_held_by_range", lambda *a: ["B.friction"])
    fit = BestFit(x=np.array([40.0]), chi2=4.0, nfev=0, estimator="test", message="")
    res = SpeedResult(case=case, tire="gim", estimator="test", fit=fit, profiles={"A.speed_kmh": prof(False, 4.0)},
                      n_residuals=16, n_parameters=11, wall_time_s=0.0,
                      problem=types.SimpleNamespace(names=["A.speed_kmh"],
                                                    model=types.SimpleNamespace(bounds=lambda: np.array([[5.0, 100.0]]))))
    assert not res.as_dict()["speeds"]["A.speed_kmh"]["reliable_95"]


def test_an_interval_of_a_car_still_moving_at_t_max_is_not_reliable(tmp_path):
    """Session 38's probe: with t_max 1 s (the cars need seconds to stop) the rest residuals compare
    where the cars are at 1 s with where they rest; `speed` warned, yet marked both 95 % intervals
    `reliable_95`, A's [52.1, 56.3] excluding the true 50. The best fit's cars still moving where a rest is
    observed (physics.checks.moving_where_rest_observed, as `estimate`'s verdict) now make every
    interval unreliable and are listed under `still_moving_at_t_max`; at t_max 20 s none is."""
    from workbench.fit.speed import reconstruct_speeds

    text = (ROOT / "experiments" / "cases" / "front-to-rear-rest.toml").read_text()
    head = text.split("[parameters]", 1)[0]   # (its [truth], of the parameters left out, goes too)
    # the post-impact inputs written at the [truth] that made the data, so that the model fits (the probe's case)
    old_a = "friction = 0.6\nsteer_deg = 0.0\nslip_front = 0.2\nslip_rear = 0.2"
    assert head.count(old_a) == 2
    head = head.replace(old_a, "friction = 0.75\nsteer_deg = 3.0\nslip_front = 0.3\nslip_rear = 0.2", 1)
    head = head.replace(old_a, "friction = 0.75\nsteer_deg = -2.0\nslip_front = 0.1\nslip_rear = 0.4", 1)
    body = head + '[parameters]\n"A.speed_kmh" = [30.0, 80.0]\n"B.speed_kmh" = [5.0, 40.0]\ne_n = [0.0, 0.5]\n'
    out = {}
    for t_max in (1.0, 20.0):
        case = tmp_path / f"t{t_max:g}.toml"
        case.write_text(body.replace("t_max = 20.0", f"t_max = {t_max}", 1))
        out[t_max] = reconstruct_speeds(load_case(case), "gim", max_evals=300).as_dict()
    assert out[1.0]["still_moving_at_t_max"] == ["A", "B"] and out[20.0]["still_moving_at_t_max"] == []
    # every other condition of reliable_95 holds at t_max 1 s (the fit is adequate, smooth, settled, nothing
    # held): the cars still moving are what makes it false; at 20 s the same intervals are reliable
    one = out[1.0]
    assert one["model_adequate"] and one["settled"]
    assert all(s["determined_95"] and not s["jagged"] and not any(s["held_by_bounds_95"].values())
               for s in one["speeds"].values())
    assert not any(s["reliable_95"] for s in one["speeds"].values())
    assert all(s["reliable_95"] for s in out[20.0]["speeds"].values())
    # validate's speed_status says it too (session 39: the CSV's status lacked it while reliable_95 was false)
    from workbench.measured.validate_report import fit_caveats

    assert fit_caveats(one) == ["A, B still moving at t_max where a rest is observed"]
    assert fit_caveats(out[20.0]) == [] and out[20.0]["held_by_range"] == []
    assert fit_caveats({"held_by_range": ["B.friction"]}) == [
        "the best fit's B.friction held by the [parameters] range, not the data"]


def test_a_narrow_interval_is_printed_with_the_digits_its_width_needs():
    """Session 38's probe: [49.987, 50.020] printed as [50.0, 50.0], read as an interval of no width. Below a
    width of 1 the ends get the decimals of a hundredth of the width; from 1 on, one decimal as before."""
    from workbench.fit.profile_bands import format_interval

    def prof(lo, hi):
        return SpeedProfile(name="A.speed_kmh", vehicle="A", estimate=50.0, chi2_min=0.0,
                            low={"95": lo}, high={"95": hi}, low_at_bound={"95": False}, high_at_bound={"95": False},
                            bounds=(5.0, 100.0), jagged=False, scale=1.0, scale_chi2=0.0)
    assert format_interval(prof(49.987, 50.020)) == "[49.9870, 50.0200]"
    assert format_interval(prof(48.04, 52.23)) == "[48.0, 52.2]"


def test_a_second_valley_within_the_band_widens_the_profile_interval():
    """Probe (session 29): data with a 4 % grade the fit lacks (our simulator, front-to-rear tracked
    case with its nuisances, 2 cm / 0.5 deg at 10 Hz: `workbench synth ... --effect
    road_grade:grade_percent=4,direction_deg=90`) have two valleys (e_t near +1 and near -1) within
    the profile's band; the profile walked only the best one, so its 95 % interval for A excluded the
    true 50 km/h there (seed 7), which the second valley's refits reach. Here both valleys come from
    least squares from two starts (the written values with e_t 0.8, B.friction 0.85, B.slip_rear 1, and
    with e_t = -1, B.friction = 1), the deeper one the fit, the other its basin; the profile that also
    refits from the basin reaches speeds the plain one does not (its upper end higher by more than
    1 km/h), never a narrower interval, and its lowest point is no higher. The seed: since session 38's
    slip-angle regularisation (sqrt(u^2 + V_REG^2)) the probe's seed 7 has its two valleys 0.3 apart and
    one profile covers both; of seeds 1-29, 20 is the first whose plain profile ends short of what the
    basin reaches (56.9 against 58.4 km/h), chosen for that, as a scenario in which the mechanism acts."""
    import dataclasses

    from workbench.fit.search import BestFit, basins, local
    from workbench.loop.synth import EffectSpec, make_synthetic

    case = load_case(ROOT / "experiments" / "cases" / "front-to-rear-tracked-nuisance.toml")
    syn = make_synthetic(case, [EffectSpec("road_grade", {"grade_percent": 4.0, "direction_deg": 90.0})],
                         0.02, 0.5, 10.0, seed=20)
    problem = CaseProblem(syn.case, "gim", "wls")
    bp = problem.bounded_problem()
    fits = []
    for other in ({"e_t": 0.8, "B.friction": 0.85, "B.slip_rear": 1.0}, {"e_t": -1.0, "B.friction": 1.0}):
        x0 = np.array(problem.model.x0, dtype=float)
        for n, v in other.items():
            x0[problem.names.index(n)] = v
        bp.x0 = np.clip(x0, bp.lower, bp.upper)
        r = local(bp, 1500)
        fits.append((float(r.fun), np.asarray(r.x)))
    fits.sort(key=lambda t: t[0])
    (c0, x0), (c1, x1) = fits
    assert 0.5 < c1 - c0 < 3.84                              # a second valley, within the profile's band
    found = basins(problem, fits, x0)
    assert len(found) == 1 and found[0][0] == c1
    plain = BestFit(x=x0, chi2=c0, nfev=0, estimator="least squares", message="")
    with_basin = dataclasses.replace(plain, basins=found)
    kw = dict(max_steps=12, refit_evals=600)
    p0 = profile(problem, "A.speed_kmh", plain, **kw)
    p1 = profile(problem, "A.speed_kmh", with_basin, **kw)
    assert p1.high["95"] > p0.high["95"] + 1.0, (p0.high, p1.high)      # the basin's refits reach further
    assert p1.low["95"] <= p0.low["95"] + 1e-9 and p1.low["95"] <= 50.0 <= p1.high["95"], (p1.low, p1.high)
    assert p1.chi2_min <= p0.chi2_min + 1e-9


def test_a_measured_speed_in_mph_is_read_in_the_parameters_unit():
    """Session 30's probe: `[measured] "A.speed_mph" = 31.53` was ignored by `speed` and `posterior`
    (no measured, error or measured_in_95) while `validate`'s table converted it. One lookup now
    serves all three (Case.measured_value), converting by 1 mph = 0.44704 m/s = 1.609344 km/h exactly."""
    import dataclasses

    from workbench.cases.case import load_case

    case = load_case(ROOT / "experiments" / "cases" / "measured" / "ricsac-7.toml")
    kmh = case.measured_value("A.speed_kmh")
    assert kmh == case.measured["A.speed_kmh"]
    mph = dataclasses.replace(case, measured={"A.speed_mph": 31.53})
    assert mph.measured_value("A.speed_kmh") == pytest.approx(31.53 * 1.609344, rel=1e-12)
    assert mph.measured_value("A.speed_mph") == 31.53
    assert dataclasses.replace(case, measured={"A.speed_kmh": 50.7}).measured_value("A.speed_mph") == \
        pytest.approx(50.7 / 1.609344, rel=1e-12)
    assert mph.measured_value("B.speed_kmh") is None


def test_the_profile_figure_names_its_levels_and_the_parameters_unit():
    """Session 31's probe: the 1 and 3.84 lines of speed_profiles.png were not in the legend, and the axis
    said km/h for a speed estimated in mph. A record of each (its profile a parabola)."""
    from workbench.measured.validate import profile_figure

    def record(name):
        v = np.linspace(20.0, 40.0, 21)
        return {"case": "c", "tire_model": "gim", "speed": {"speeds": {name: {
            "profile": [{"value": float(a), "chi2": float((a - 30.0) ** 2 / 4)} for a in v], "measured": 31.0}}}}

    fig = profile_figure([record("A.speed_mph"), record("B.speed_kmh")], "RICSAC validation")
    assert fig._suptitle.get_text().startswith("RICSAC validation: profile chi-square")   # (none: session 34)
    a, b = fig.axes
    assert a.get_xlabel() == "A.speed_mph (mph)" and b.get_xlabel() == "B.speed_kmh (km/h)"
    labels = [t.get_text() for t in a.get_legend().get_texts()]
    assert {"gim", "68 % level (1)", "95 % level (3.84)", "measured"} <= set(labels), labels


def test_import_table_warns_of_the_case_it_wrote_and_wants_a_toml_name(tmp_path, capsys):
    """Session 32's probe: a specification replacing the Pinto's entry with a curb weight of 24,000 lb
    (a typo for 2,400) wrote a 10,886 kg Pinto, exit 0, no word; `simulate` on it then warned that
    the momenta m dv disagree 8 x. import-table now prints the written case's warnings. And an
    --out not ending in .toml (r7.csv got a TOML case) is exit 2, as in import-trajectory."""
    specs = tmp_path / "specs.toml"
    specs.write_text(SPECS.read_text() + '\n[vehicles."1974 Ford Pinto"]\ncurb_weight_lb = 24000.0\n'
                     'wheelbase_in = 94.0\nlength_in = 169.0\nwidth_in = 69.4\nfront_overhang_in = 31.0\n'
                     'front_weight_fraction = 0.55\nyaw_dynamic_index = 1.09\n')
    assert main(["import-table", str(TABLE), "--test", "RICSAC-7", "--vehicles", str(specs),
                 "--out", str(tmp_path / "r7.toml")]) == 0
    err = capsys.readouterr().err
    assert "workbench import-table: warning: observations.delta_v: m dv of A" in err, err
    assert main(["import-table", str(TABLE), "--test", "RICSAC-7", "--vehicles", str(SPECS),
                 "--out", str(tmp_path / "r7.csv")]) == 2
    assert "must end in .toml" in capsys.readouterr().err and not (tmp_path / "r7.csv").exists()


def test_a_car_still_moving_at_t_max_has_no_rest_error(tmp_path):
    """Session 35's validate probe: the table gave a rest_error for a car that never stops, the distance
    from its observed rest to wherever it was at t_max, a number that means nothing. Reference: the
    single-car slide's truth (90 km/h, truth.json) lasts 3.9 s, so at t_max = 3 s the car still moves at
    the truth's own parameters; at the file's t_max = 10 s it rests, and its rest error is the distance
    the equation gives (checked against the simulated rest directly, to 1e-12)."""
    from workbench.measured.validate import _rest_errors

    example = Path(__file__).resolve().parents[1] / "experiments" / "cases" / "one-vehicle" / "single-car-slide.toml"
    short = tmp_path / "short.toml"
    text = example.read_text().replace("t_max = 10.0", "t_max = 3.0", 1)
    start = text.index("[observations.trajectory]")   # (its samples run past 3 s: the rest position only)
    end = text.find("\n\n", start)
    short.write_text(text[:start] + (text[end:] if end >= 0 else ""))
    for path, moves in ((short, True), (example, False)):   # (the example keeps its trajectory: no matter here)
        problem = CaseProblem(load_case(path), "gim", "wls")
        x = np.array([problem.case.truth_value(n) for n in problem.names])
        errors, moving = _rest_errors(problem, x)
        assert (moving == ["A"]) is moves and ("A" in errors) is not moves
        if not moves:
            (rest,) = problem.case.observations.rest
            xr, yr, _ = problem.model.simulate(np.atleast_2d(x)).rest[0, 0]
            assert errors["A"][0] == pytest.approx(math.hypot(xr - rest.x, yr - rest.y), abs=1e-12)


def test_a_prior_that_sets_an_interval_is_named_and_a_gaussian_one_that_does_not_is_not():
    """The rule (adequacy.prior_share_warning) against the Gaussian closed form: a prior of sd s_p and
    data of sd s_d give a 95 % half-width 1.96 / sqrt(1/s_p^2 + 1/s_d^2), of which the prior's share of
    the information is s_d^2 / (s_p^2 + s_d^2). Data as sharp as the prior (s_d = s_p) are the line at
    PRIOR_SHARE 0.5: s_d = 1.2 s_p (share 0.59) is named, s_d = 0.8 s_p (0.39) is not; no prior, none."""
    from workbench.fit.adequacy import PRIOR_SHARE, prior_share_warning

    assert PRIOR_SHARE == 0.5
    s_p = 2.0
    for s_d, named in ((1.2 * s_p, True), (0.8 * s_p, False)):
        h = 1.959964 / math.sqrt(1 / s_p**2 + 1 / s_d**2)
        w = prior_share_warning("A.speed_kmh", (50.0, s_p), 50.0 - h, 50.0 + h)
        assert (w is not None) == named
        if named:
            assert f"{100 * s_d**2 / (s_p**2 + s_d**2):.0f} % of its information" in w
    assert prior_share_warning("A.speed_kmh", None, 49.0, 51.0) is None


def test_speed_names_a_prior_that_restates_the_speed_and_where_an_inadequate_chi2_lies(tmp_path):
    """Session 38's probe: a prior of sd 0.01 km/h on the impact speed gave a 'reliable' [50.0, 50.0] with no
    word, and a prior the data contradict read as "model inadequate" alone. The front-to-rear case's rest
    data (our simulator at its [truth], e_n 0.2) with a prior e_n = 0.45 +- 0.01 (25 sd from the truth the
    data hold): the prior must carry most of the chi2 and be named there; A's speed with a prior of sd
    0.05 km/h (its data allow about +-2) is named as restating it, B's speed (no prior) is not."""
    from workbench.fit.speed import reconstruct_speeds

    text = (ROOT / "experiments" / "cases" / "front-to-rear-rest.toml").read_text()
    head = text.split("[parameters]", 1)[0]
    old_a = "friction = 0.6\nsteer_deg = 0.0\nslip_front = 0.2\nslip_rear = 0.2"
    head = head.replace(old_a, "friction = 0.75\nsteer_deg = 3.0\nslip_front = 0.3\nslip_rear = 0.2", 1)
    head = head.replace(old_a, "friction = 0.75\nsteer_deg = -2.0\nslip_front = 0.1\nslip_rear = 0.4", 1)
    case = tmp_path / "priors.toml"
    case.write_text(head + '[parameters]\n"A.speed_kmh" = [30.0, 80.0]\n"B.speed_kmh" = [5.0, 40.0]\n'
                    'e_n = [0.0, 0.5]\n\n[priors]\n"A.speed_kmh" = [50.0, 0.05]\ne_n = [0.45, 0.01]\n')
    w = reconstruct_speeds(load_case(case), "gim", max_evals=300).as_dict()["warnings"]
    bad = [m for m in w if m.startswith("model inadequate")]
    assert len(bad) == 1 and "the chi2 lies in: prior on e_n (" in bad[0]
    assert any(m.startswith("A.speed_kmh: its 95 % interval") and "restates the assumption" in m for m in w)
    assert not any(m.startswith("B.speed_kmh: its 95 % interval") for m in w)
