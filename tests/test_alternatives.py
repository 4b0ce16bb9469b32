"""Discrete alternatives of a case's assumptions ([[alternatives]], workbench.fit.alternatives).

What is checked: the envelope arithmetic against closed-form parabolic profiles; that a speed
reconstruction over alternatives picks the configuration that made the data and, when the others
are far worse, gives the same interval as the case alone; that the prior enters as -2 ln p; and
that bad [[alternatives]] input is refused with file, key and reason (exit 2).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from workbench.cases.case import load_case
from workbench.cli import main
from workbench.errors import InputError
from workbench.fit.alternatives import combine
from workbench.fit.speed import LEVELS, SpeedProfile, reconstruct_speeds

ROOT = Path(__file__).resolve().parents[1]
FAST = dict(max_evals=400, profile_steps=8, refit_evals=300, starts=2, scan_values=0)


def _parabola(name, centre, chi2_min, s, lo=0.0, hi=100.0, step=0.05):
    v = np.arange(lo, hi + step / 2, step)
    c = chi2_min + ((v - centre) / s) ** 2
    return SpeedProfile(name=name, vehicle="A", estimate=centre, chi2_min=chi2_min, low={}, high={},
                        low_at_bound={}, high_at_bound={}, bounds=(lo, hi), grid=list(zip(v.tolist(), c.tolist())),
                        x_min=np.array([centre]))


def test_envelope_of_parabolic_profiles_matches_the_closed_form():
    """Two members with profiles chi2_k(v) = c_k + ((v - m_k) / s)^2 and priors p_k: member k's
    part of the level-t band is |v - m_k| <= s sqrt(t - (c_k - 2 ln p_k - D)), D the lowest
    penalised minimum (closed form). Tolerance 0.02: linear interpolation on a 0.05 grid."""
    n = "A.speed_kmh"
    mem = [("own", None, 0.6), ("other", None, 0.4)]
    pen = [-2 * math.log(0.6), -2 * math.log(0.4)]
    # the other one is 0.5 worse plus its prior (delta 1.31): it joins the 95 % band, not the 68 %
    for m1, split in ((46.0, False), (50.0, True)):
        profs = [{n: _parabola(n, 40.0, 2.0, 2.0)}, {n: _parabola(n, m1, 2.5, 2.0)}]
        d = min(2.0 + pen[0], 2.5 + pen[1])
        out = combine(n, mem, profs, pen, d, 0)
        for level, t in LEVELS.items():
            lo0 = 40.0 - 2.0 * math.sqrt(t - (2.0 + pen[0] - d))
            g1 = t - (2.5 + pen[1] - d)
            hi = m1 + 2.0 * math.sqrt(g1) if g1 >= 0 else 40.0 + 2.0 * math.sqrt(t)
            assert out.low[level] == pytest.approx(lo0, abs=0.02)
            assert out.high[level] == pytest.approx(hi, abs=0.02)
        # 95 %: [36.1, 43.9] with [42.8, 49.2] joins; with [46.8, 53.2] it does not
        assert out.gaps["95"] is split and out.gaps["68"] is False
    assert out.estimate == 40.0 and [a["alternative"] for a in out.alternatives] == ["own", "other"]
    # a best point below both profiles (found on another speed's profile only): the bands are read from
    # this speed's lowest profile point, so they equal those with D at that point (this raised
    # "min() arg is an empty sequence" when D lay more than 1 below every profile)
    profs = [{n: _parabola(n, 40.0, 2.0, 2.0)}, {n: _parabola(n, 46.0, 2.5, 2.0)}]
    at_point = combine(n, mem, profs, pen, min(2.0 + pen[0], 2.5 + pen[1]), 0)
    below = combine(n, mem, profs, pen, min(2.0 + pen[0], 2.5 + pen[1]) - 5.0, 0)
    assert (below.low, below.high) == (at_point.low, at_point.high)
    # far: the other member is 20 worse and contributes nothing; the envelope is the best member's
    profs = [{n: _parabola(n, 40.0, 2.0, 2.0)}, {n: _parabola(n, 60.0, 22.0, 2.0)}]
    out = combine(n, mem, profs, pen, 2.0 + pen[0], 0)
    assert out.high["95"] == pytest.approx(40.0 + 2.0 * math.sqrt(LEVELS["95"]), abs=0.02)
    assert not out.gaps["95"]


def _write_cases(tmp: Path, alternatives: list[dict], shift_m: float = -0.5) -> Path:
    """The artificial front-to-rear case (rest positions and delta-V made by the Gim model from its
    [truth], dt 0.01 s), five unknowns: e_n, e_t, both frictions and A's impact speed (the other
    inputs held at their true values, so that 10 residuals test 5 parameters); alternative
    "shifted" has the impact centre moved by ``shift_m`` across the cars (y). (A turned normal is
    no test: e_t absorbs it, every tilt up to 40 deg fits these data to chi2 0.)"""
    d = tomllib.loads((ROOT / "experiments" / "cases" / "front-to-rear-dv-prior.toml").read_text(encoding="utf-8"))
    truth = d["truth"]
    for v in d["vehicles"]:
        for k in ("steer_deg", "slip_front", "slip_rear"):
            v["post_impact"][k] = truth[f"{v['id']}.{k}"]
    d["parameters"] = {"e_n": [-1.0, 1.0], "e_t": [-1.0, 1.0], "A.friction": [0.0, 1.0], "B.friction": [0.0, 1.0],
                       "A.speed_kmh": [20.0, 80.0]}
    d["truth"] = {k: truth[k] for k in ("e_n", "e_t", "A.friction", "B.friction")} | {"A.speed_kmh": 50.0}
    plain = dict(d, name="plain")
    (tmp / "plain.toml").write_text(tomli_w.dumps(plain), encoding="utf-8")
    shifted = dict(d, name="shifted", impact=dict(d["impact"], y=d["impact"]["y"] + shift_m))
    (tmp / "shifted.toml").write_text(tomli_w.dumps(shifted), encoding="utf-8")
    (tmp / "case.toml").write_text(tomli_w.dumps(dict(d, name="case", alternatives=alternatives)), encoding="utf-8")
    return tmp / "case.toml"


def test_alternatives_pick_the_configuration_that_made_the_data(tmp_path):
    """Data made with the impact centre at y = 0.2 m: the case is the best member; the shifted
    alternative (y = -0.3 m, prior 0.5; chi2 about 1000) fits far worse (delta above the profile band, not profiled), so
    the speed interval over the alternatives is the case's own: equal to a reconstruction of the
    case without alternatives (same seed and settings: the same computation, to 1e-9)."""
    path = _write_cases(tmp_path, [{"name": "shifted", "case": "shifted.toml", "prior": 0.5}])
    res = reconstruct_speeds(load_case(path), **FAST)
    alone = reconstruct_speeds(load_case(tmp_path / "plain.toml"), **FAST)
    assert res.chosen == "case"
    by = {a["name"]: a for a in res.alternatives}
    assert by["shifted"]["delta"] > 6.0 and not by["shifted"]["profiled"]
    assert by["case"]["prior"] == pytest.approx(0.5) and by["case"]["delta"] == 0.0
    p, q = res.profiles["A.speed_kmh"], alone.profiles["A.speed_kmh"]
    for level in ("68", "95"):
        assert p.low[level] == pytest.approx(q.low[level], abs=1e-9)
        assert p.high[level] == pytest.approx(q.high[level], abs=1e-9)
    assert p.low["95"] < 50.0 < p.high["95"]


def test_a_near_alternative_widens_the_interval_by_its_own_band(tmp_path):
    """A shift of 5 mm fits nearly as well (chi2 about 0.9), so both members are profiled, each delta is its
    penalised minimum above the best (chi2_min - 2 ln p - D), and the envelope's 95 % interval
    holds every grid point of every member's profile whose penalised chi-square is within 3.84 of
    D (read from the members' own grids, not from ``combine``'s hull), reaching at most one grid
    step beyond them (the crossing is interpolated to the next point outside)."""
    path = _write_cases(tmp_path, [{"name": "shifted", "case": "shifted.toml", "prior": 0.5}], shift_m=-0.005)
    res = reconstruct_speeds(load_case(path), **FAST)
    p = res.profiles["A.speed_kmh"]
    assert all(a["profiled"] for a in res.alternatives)
    d_best = min(a["chi2_min"] + a["penalty"] for a in res.alternatives)
    inside = []
    for a in p.alternatives:
        pen = -2 * math.log(a["prior"])
        assert a["delta"] == pytest.approx(a["chi2_min"] + pen - d_best, abs=1e-9)
        v = np.array([g[0] for g in a["grid"]])
        c = np.array([g[1] for g in a["grid"]]) + pen - d_best
        inside += list(v[c <= LEVELS["95"]])
    assert p.low["95"] <= min(inside) + 1e-9 and p.high["95"] >= max(inside) - 1e-9
    assert min(inside) - p.low["95"] < 1.3 and p.high["95"] - max(inside) < 1.3   # 2 % of the range: the walk's step


def test_members_with_other_sigmas_are_compared_by_likelihood_not_chi2(tmp_path):
    """An alternative that differs only in its rest sigmas (doubled): its chi-square is lower
    (every rest residual halves), but -2 ln L adds 2 ln 2 for each of the 6 rest residuals
    (2 cars x, y, yaw): sigma term 12 ln 2 = 8.32 (the Gaussian normalisation, computed here by
    hand). On data the case's own sigmas describe (made by the model; rounding only), the doubled
    one must lose by about that much; by chi-square alone it would win."""
    path = _write_cases(tmp_path, [{"name": "loose", "case": "loose.toml", "prior": 0.5}])
    d = tomllib.loads((tmp_path / "plain.toml").read_text(encoding="utf-8"))
    for r in d["observations"]["rest"]:
        r["sigma_xy"] *= 2
        r["sigma_yaw_deg"] *= 2
    (tmp_path / "loose.toml").write_text(tomli_w.dumps(dict(d, name="loose")), encoding="utf-8")
    res = reconstruct_speeds(load_case(path), **FAST)
    by = {a["name"]: a for a in res.alternatives}
    assert by["loose"]["sigma_term"] == pytest.approx(12 * math.log(2), rel=1e-12)
    assert by["loose"]["chi2_min"] < by["case"]["chi2_min"] + 1e-9
    assert res.chosen == "case"
    assert by["loose"]["delta"] == pytest.approx(by["loose"]["chi2_min"] + 12 * math.log(2) - by["case"]["chi2_min"],
                                                 abs=1e-9)
    assert by["loose"]["delta"] > 7.5


@pytest.mark.parametrize("alts,key,message", [
    ([{"name": "a", "case": "shifted.toml", "prior": 0.7}, {"name": "b", "case": "plain.toml", "prior": 0.4}],
     "alternatives", "sum to 1.1"),
    ([{"name": "a", "case": "nosuch.toml", "prior": 0.5}], "alternatives[0].case", "no such file"),
    ([{"name": "case", "case": "shifted.toml", "prior": 0.5}], "alternatives[0].name", "is taken"),
    ([{"name": "a", "case": "shifted.toml", "prior": 1.5}], "alternatives[0].prior", "must be in (0, 1)"),
    ([{"name": "a", "case": "case.toml", "prior": 0.5}], "alternatives[0].case", "not this one"),
    # session 26: one file listed twice was fitted twice, its reading carrying both priors
    ([{"name": "a", "case": "shifted.toml", "prior": 0.3}, {"name": "b", "case": "shifted.toml", "prior": 0.3}],
     "alternatives[1].case", "shifted.toml is alternatives[0] already"),
])
def test_bad_alternatives_are_refused_with_file_and_key(tmp_path, capsys, alts, key, message):
    path = _write_cases(tmp_path, alts)
    with pytest.raises(InputError) as e:
        load_case(path)
    assert any(p.key == key and message in p.message for p in e.value.problems), e.value.problems
    # one problem each: a prior refused is not again "the priors sum to nan" (probe, session 29)
    assert len(e.value.problems) == 1 and "nan" not in str(e.value), e.value.problems
    assert main(["speed", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and key in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_an_alternative_posing_another_problem_is_refused(tmp_path, capsys):
    """An alternative with other unknowns cannot be compared by chi-square: exit 2, naming it."""
    path = _write_cases(tmp_path, [{"name": "shifted", "case": "shifted.toml", "prior": 0.5}])
    d = tomllib.loads((tmp_path / "shifted.toml").read_text(encoding="utf-8"))
    del d["parameters"]["e_t"], d["truth"]["e_t"]
    (tmp_path / "shifted.toml").write_text(tomli_w.dumps(d), encoding="utf-8")
    assert main(["speed", str(path), "--max-evals", "100", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "alternatives[0].case" in err and "shifted.toml" in err and "not in both: e_t" in err


def test_ricsac_alternatives_are_what_the_script_makes(tmp_path):
    """Round trip: make_alternatives.py writes exactly the committed RICSAC alternative files
    (byte for byte); each committed case loads with its members at equal priors (RICSAC-7: 4
    configurations x 2 frames x 3 rest-sigma scales = 24; RICSAC-3: 2 x 2 x 3 = 12) and every
    member poses the same problem (same speeds, parameters and residual count: checked by
    workbench.fit.alternatives itself)."""
    import sys

    from workbench.fit.alternatives import check_same_problem, members
    from workbench.fit.objective import CaseProblem

    here = ROOT / "experiments" / "cases" / "measured"
    sys.path.insert(0, str(here))
    try:
        import make_alternatives
    finally:
        sys.path.remove(str(here))
    make_alternatives.main(out_dir=tmp_path)
    made = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*.toml"))
    assert len(made) == 2 + 23 + 11
    for name in made:
        assert (tmp_path / name).read_bytes() == (here / name).read_bytes(), (
            f"{name} differs from what make_alternatives.py makes: regenerate with "
            "`.venv/bin/python experiments/cases/measured/make_alternatives.py`")
    for test, n in (("ricsac-7", 24), ("ricsac-3", 12)):
        case = load_case(here / f"{test}-alternatives.toml")
        mem = members(case)
        assert len(mem) == n and all(p == pytest.approx(1 / n) for _, _, p, _ in mem)
        check_same_problem(case, [CaseProblem(c, "gim", "wls") for _, c, _, _ in mem])


def test_validate_runs_a_case_with_alternatives(tmp_path, capsys):
    """`workbench validate` on a case with [[alternatives]] (small settings): the row carries the
    envelope's speed and says why the scaled interval is empty, and the record keeps every
    member's result."""
    import json

    import pandas as pd

    path = _write_cases(tmp_path, [{"name": "shifted", "case": "shifted.toml", "prior": 0.5}], shift_m=-0.005)
    d = tomllib.loads(path.read_text(encoding="utf-8"))
    path.write_text(tomli_w.dumps(dict(d, measured={"A.speed_kmh": 50.0})), encoding="utf-8")
    cfg = tmp_path / "v.toml"
    cfg.write_text(f'name = "v-alt"\ncases = ["{path.as_posix()}"]\ntire_models = ["gim"]\nstarts = 2\n'
                   "speed_scan = 0\nprofile_steps = 8\nrefit_evals = 300\nmax_evals = 400\ndiagnose = false\n")
    out = tmp_path / "out"
    assert main(["validate", str(cfg), "--out", str(out), "--quiet"]) == 0
    row = pd.read_csv(out / "tables" / "validation.csv").iloc[0]
    assert row.speed_low_kmh < 50.0 < row.speed_high_kmh
    assert "discrete alternatives" in row.speed_status_scaled
    text = json.dumps(json.loads((out / "validation.json").read_text()))
    assert '"best_alternative"' in text and '"shifted"' in text


def test_impact_model_override_with_alternatives_is_refused(tmp_path, capsys):
    """`speed --impact-model` on a case with alternatives: refused (exit 2, file and key), since
    the members are read as written and would be compared under different impact models."""
    path = _write_cases(tmp_path, [{"name": "shifted", "case": "shifted.toml", "prior": 0.5}])
    assert main(["speed", str(path), "--impact-model", "ishikawa", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "alternatives" in err and "Traceback" not in err


def test_tyre_models_compared_as_alternatives_widen_by_a_near_one(tmp_path):
    """`speed --tire sakai,gim` on rest positions the Gim model made: both tyre models fit them
    (Sakai to a chi-square of about 0.1), so both are profiled, the data's model is the best member,
    each has prior 1/2, and the envelope's 95 % interval holds every grid point of either model's
    profile within 3.84 of the best penalised minimum D (the union of the members' bands,
    workbench.fit.alternatives) and Gim's own interval alone."""
    path = _write_cases(tmp_path, [])
    res = reconstruct_speeds(load_case(tmp_path / "plain.toml"), ["sakai", "gim"], **FAST)
    alone = reconstruct_speeds(load_case(path.parent / "plain.toml"), "gim", **FAST)
    assert res.tire == "gim" and res.chosen == "gim" and res.tires == ["sakai", "gim"]
    assert [a["tire_model"] for a in res.alternatives] == ["sakai", "gim"]
    assert all(a["prior"] == pytest.approx(0.5) and a["profiled"] for a in res.alternatives)
    p, q = res.profiles["A.speed_kmh"], alone.profiles["A.speed_kmh"]
    d_best = min(a["chi2_min"] for a in res.alternatives)   # equal priors: the penalty is common
    for a in p.alternatives:
        inside = [v for v, c in a["grid"] if c - d_best <= LEVELS["95"]]
        assert inside and p.low["95"] <= min(inside) + 1e-9 and max(inside) <= p.high["95"] + 1e-9
    assert p.low["95"] <= q.low["95"] + 1e-9 and q.high["95"] <= p.high["95"] + 1e-9
    assert p.estimate == pytest.approx(q.estimate, abs=1e-9)
    assert p.low["95"] < 50.0 < p.high["95"]


def test_tyre_models_compared_on_data_from_a_second_simulator_choose_by_the_data():
    """The tracked side impact made by experiments/cases/foreign/foreign_sim.py (four wheels, Dugoff
    tyres, RK4 at 1 ms: data our model did not make; true speeds under [measured]): with Gim alone B's
    95 % interval misses the true 28 km/h (the README's table); compared with Sakai, Sakai fits
    better by more than the profile band (about 20 in chi-square for 201 residuals), so Gim is not
    profiled and both true speeds fall inside the chosen model's 95 % intervals."""
    case = load_case(ROOT / "experiments" / "cases" / "foreign" / "side-impact.toml")
    res = reconstruct_speeds(case, ["gim", "sakai"], **FAST)
    by = {a["tire_model"]: a for a in res.alternatives}
    assert res.tire == "sakai" and by["gim"]["delta"] > 6.0 and not by["gim"]["profiled"]
    for name, p in res.profiles.items():
        assert p.low["95"] < case.measured[name] < p.high["95"], (name, p.low["95"], p.high["95"])
    gim = reconstruct_speeds(case, "gim", **FAST).profiles["B.speed_kmh"]
    assert not gim.low["95"] < case.measured["B.speed_kmh"] < gim.high["95"]


@pytest.mark.parametrize("tire,message", [("gim,gim", "'gim' listed twice"), ("gim,", "an empty name"),
                                          ("gim,gimm", "unknown tire model 'gimm'")])
def test_bad_tyre_lists_exit_2(tire, message, tmp_path, capsys):
    """`speed --tire` lists: a repeat (it would count one model twice in the envelope), an empty name and
    an unknown model are exit 2 naming --tire, before any fit, nothing written."""
    out = tmp_path / "out"
    assert main(["speed", str(ROOT / "experiments" / "cases" / "front-to-rear-dv-prior.toml"), "--tire", tire,
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--tire" in err and message in err and "Traceback" not in err
    assert not out.exists()


def test_speed_reports_progress_per_fit_and_profile_and_quiet_silences_it(tmp_path, capsys):
    """`speed` said nothing for the 12.5 minutes RICSAC-7's 24 members take. Now a line on stderr
    as each best fit and each profile ends: one tyre model, a fit line and one profile line per
    speed; two tyre models, a line per member ("member k/2") and per profiled member (both are:
    Sakai fits the Gim-made rest positions too, the test above). `--quiet`: nothing on stderr but
    warnings, the same summary on stdout."""
    _write_cases(tmp_path, [])
    case = load_case(tmp_path / "plain.toml")
    lines = []
    res = reconstruct_speeds(case, "gim", **FAST, progress=lines.append)
    assert lines[0].startswith("gim: best fit (") and "best fit chi2" in lines[1]
    assert [ln.split(" (")[0] for ln in lines[2:]] == [f"gim: profile of {n}" for n in res.profiles]
    lines.clear()
    reconstruct_speeds(case, ["sakai", "gim"], **FAST, progress=lines.append)
    assert sum(ln.startswith("member ") for ln in lines) == 2 and "member 2/2 gim" in "\n".join(lines)
    assert sum(ln.startswith("profiled ") for ln in lines) == 2
    out = tmp_path / "o"
    for quiet in (False, True):
        assert main(["speed", str(tmp_path / "plain.toml"), "--max-evals", "400", "--out", str(out / str(quiet)),
                     *(["--quiet"] if quiet else [])]) == 0
        cap = capsys.readouterr()
        # --quiet leaves the warnings (these data are noise-free: chi2 far below its dof, warned of)
        progress = [ln for ln in cap.err.splitlines() if not ln.startswith("workbench speed: warning:")]
        assert ("best fit chi2" in cap.err) is not quiet and (progress == []) is quiet, cap.err
        assert "A.speed_kmh" in cap.out


def _apart_case(tmp_path):
    """The front-to-rear case with A (behind) held to 10-20 km/h and B (ahead) to 50-60: A never
    closes on B, so every candidate is penalised (not approaching at the impact centre)."""
    d = tomllib.loads((ROOT / "experiments" / "cases" / "front-to-rear.toml").read_text(encoding="utf-8"))
    d.pop("truth")
    d["parameters"] = {"A.speed_kmh": [10.0, 20.0], "B.speed_kmh": [50.0, 60.0], **d["parameters"]}
    path = tmp_path / "apart.toml"
    path.write_text(tomli_w.dumps(d), encoding="utf-8")
    return path


@pytest.mark.parametrize("argv", [["speed", "--tire", "gim"], ["speed", "--tire", "gim,sakai"],
                                  ["posterior", "--steps", "1200"]], ids=["speed", "speed two tyres", "posterior"])
def test_bounds_that_exclude_every_impact_exit_2_before_profiling(argv, tmp_path, capsys):
    """On _apart_case, `speed` walked every profile on the penalty and then failed with a
    RuntimeError (exit 1), and `posterior` failed with "RuntimeError: the best fit is outside the
    posterior's support" (session 26). Now both exit 2 right after the best fit (speed.check_usable),
    naming the file and [parameters], nothing written; with two tyre models too (every member
    penalised)."""
    out = tmp_path / "out"
    assert main([argv[0], str(_apart_case(tmp_path)), *argv[1:], "--quiet", "--max-evals", "300",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "apart.toml: parameters: no candidate within the bounds" in err and "Traceback" not in err, err
    assert not out.exists()


def test_speed_prints_its_warnings_on_stderr(tmp_path, monkeypatch, capsys):
    """docs/interface.md: every command's warnings go to stderr as `workbench CMD: warning: ...`;
    `speed` printed them as plain `warning: ...` lines inside its stdout summary (so a reader of
    stderr missed "the intervals are too narrow"). The routing, with the fit stubbed: the summary's
    warning lines on stderr in the commands' format, the rest on stdout."""
    from workbench.fit import speed

    monkeypatch.setattr(speed, "speed_command", lambda *a, **k: (tmp_path, None))
    monkeypatch.setattr(speed, "summary_lines", lambda res: (["speed x: A.speed_kmh 50.0"], ["too narrow"]))
    assert main(["speed", str(ROOT / "experiments" / "cases" / "front-to-rear-dv-prior.toml"), "--out",
                 str(tmp_path)]) == 0
    cap = capsys.readouterr()
    assert "workbench speed: warning: too narrow" in cap.err and "too narrow" not in cap.out
    assert "A.speed_kmh 50.0" in cap.out


def test_a_profile_that_finds_a_better_fit_has_every_profile_walked_again(tmp_path, monkeypatch):
    """A profile that lowers the best fit's chi2 makes its point the best fit; the profiles are then
    walked again from it, with the Birge scale of the new chi2 (on RICSAC-3 a 95 % interval excluded a
    speed fitting better than its own minimum, and "chi2/dof 36.66" stood beside "scaled x37.6").
    The walk is stubbed: the first round finds a point 5 below the best fit, the second nothing new;
    a walk that always finds a better point stops after REPROFILE_ROUNDS and says so."""
    from workbench.fit import speed

    _write_cases(tmp_path, [])
    case = load_case(tmp_path / "plain.toml")
    calls = []

    def walk(gain):
        def fake(problem, name, fit, **kw):
            calls.append((name, fit.chi2, kw["scale"]))
            lower = fit.chi2 - gain(len(calls))
            levels = ("68", "95", "95s")
            return speed.SpeedProfile(name=name, vehicle=name.split(".")[0], estimate=1.0, chi2_min=lower,
                                      low=dict.fromkeys(levels, 0.5), high=dict.fromkeys(levels, 1.5),
                                      low_at_bound=dict.fromkeys(levels, False),
                                      high_at_bound=dict.fromkeys(levels, False), bounds=(0.0, 2.0),
                                      x_min=fit.x.copy(), scale=kw["scale"])
        return fake

    monkeypatch.setattr(speed, "profile", walk(lambda n: 5.0 if n == 1 else 0.0))
    res = speed.reconstruct_speeds(case, "gim", **FAST)
    dof = res.n_residuals - res.n_parameters
    first, rest = calls[0], calls[1:]
    assert len(rest) == 2 * len(res.profiles) - 1   # round 1 (the other speed), then every speed again
    assert all(c[1] == pytest.approx(first[1] - 5.0) for c in rest[len(res.profiles) - 1:])
    assert rest[-1][2] == pytest.approx(max(1.0, (first[1] - 5.0) / dof))   # the new chi2's scale
    assert not res.unsettled and not any("kept finding better fits" in w for w in speed.fit_warnings(res))
    calls.clear()
    monkeypatch.setattr(speed, "profile", walk(lambda n: 1.0))
    res = speed.reconstruct_speeds(case, "gim", **FAST)
    assert len(calls) == speed.REPROFILE_ROUNDS * len(res.profiles) and res.unsettled
    assert any("kept finding better fits" in w for w in speed.fit_warnings(res))


def test_speed_and_posterior_say_when_the_best_fit_leaves_a_car_moving(monkeypatch):
    """`simulate` and `estimate` warn of a car that never comes to rest before t_max (its "rest
    position" is where it is then); `speed` and `posterior` said nothing of their best fit (RICSAC-3:
    car B still circling at 20 km/h at t = 20 s). adequacy.answer_warnings says it for a point: here
    the dv-prior example with car B's friction set to 0 (nothing slows it), against the truth."""
    from workbench.fit.adequacy import answer_warnings
    from workbench.fit.objective import CaseProblem

    case = load_case(ROOT / "experiments" / "cases" / "front-to-rear-dv-prior.toml")
    problem = CaseProblem(case, "gim", "wls")
    x = np.array([case.truth[n] for n in problem.names])
    assert not any("never comes to rest" in w for w in answer_warnings(problem, x))
    x[problem.names.index("B.friction")] = 0.0
    assert any(w.startswith("B: never comes to rest before t_max") for w in answer_warnings(problem, x))


def test_speed_and_posterior_rerun_their_best_fit_at_half_the_step(tmp_path):
    """`simulate` and `estimate` rerun their answer at dt/2; `speed` and `posterior` did not (session 35's
    validate probe: RICSAC-3's best fit has car B's rest move 1.81 m at dt/2, with no word). Reference:
    test_plausibility's probe, a yaw inertia of 10 kg m^2 (the car spins like a top) moves a rest by
    metres between dt and dt/2, while the written 1900 kg m^2 moves it by about 1e-4 m."""
    from workbench.fit.adequacy import answer_warnings
    from workbench.fit.objective import CaseProblem

    src = ROOT / "experiments" / "cases" / "front-to-rear-dv-prior.toml"
    spun = tmp_path / "spun.toml"
    spun.write_text(src.read_text().replace("yaw_inertia = 1900.0", "yaw_inertia = 10.0", 1))
    for path, flagged in ((src, False), (spun, True)):
        case = load_case(path)
        problem = CaseProblem(case, "gim", "wls")
        x = np.array([case.truth[n] for n in problem.names])
        assert any("A: not converged in the step size" in w for w in answer_warnings(problem, x)) is flagged


def test_an_interval_end_no_approach_reaches_is_said(tmp_path):
    """Session 35's probe 3: speed's intervals could run to speeds the case's own approach rules out (a
    pre_impact start the car cannot get from to that impact speed), with nothing said. Reference: the
    approach is a uniform change of speed over the straight line from the start (physics/approach.py),
    so the highest impact speed it reaches is sqrt(v0^2 + 2 mu g d) with mu the friction's physical
    limit (plausibility, 3.0) and d the line's length, here computed from the case's numbers; an end
    2 % above it is warned of, one 2 % below is not (the 2 %: clear of the boundary, far above rounding)."""
    import math
    import re
    import tomllib

    from workbench.cases.plausibility import QUANTITIES
    from workbench.fit import speed
    from workbench.fit.adequacy import end_approach_warnings
    from workbench.fit.objective import CaseProblem

    text = (ROOT / "experiments" / "cases" / "front-to-rear-dv-prior.toml").read_text()
    assert "\ne_n = [-1.0, 1.0]\n" in text
    path = tmp_path / "speeds.toml"   # (the example estimates no speed: both speeds added, as `speed` wants)
    truths = "".join(f'\n"{v["id"]}.speed_kmh" = {v["impact_state"]["speed_kmh"]}'   # (the written speeds)
                     for v in tomllib.loads(text)["vehicles"])
    text = re.sub(r"(?m)^\[truth\].*$", lambda m: m.group(0) + truths, text, count=1)
    path.write_text(text.replace("\ne_n = [-1.0, 1.0]\n", '\ne_n = [-1.0, 1.0]\n"A.speed_kmh" = [5.0, 200.0]\n'
                                 '"B.speed_kmh" = [5.0, 200.0]\n', 1))
    case = load_case(path)
    problem = CaseProblem(case, "gim", "wls")
    x = problem.model.x0   # (the written values)
    checked = 0
    for v in case.vehicles:
        if v.pre_impact is None or f"{v.id}.speed_kmh" not in problem.names:
            continue
        d = math.hypot(v.impact_state.x - v.pre_impact.x, v.impact_state.y - v.pre_impact.y)
        top = math.sqrt(v.pre_impact.speed ** 2 + 2 * QUANTITIES["friction"].hard[1] * case.gravity * d) * 3.6
        name = f"{v.id}.speed_kmh"
        (w,) = end_approach_warnings(case, problem.names, x, name, {"95 % interval's high": 1.02 * top})
        assert w.startswith(f"{name}: the 95 % interval's high end {1.02 * top:.1f} is a speed no approach reaches")
        assert end_approach_warnings(case, problem.names, x, name, {"95 % interval's high": 0.98 * top, "low": None}) == []
        checked += 1
        # through `speed`: a profile whose plain 95 % high end lies past that speed, the scaled one further
        # out (said once, of the plain end: review)
        prof = speed.SpeedProfile(name=name, vehicle=v.id, estimate=0.5 * top, chi2_min=1.0,
                                  low={"68": None, "95": 0.4 * top, "95s": 0.3 * top},
                                  high={"68": None, "95": 1.02 * top, "95s": 1.05 * top},
                                  low_at_bound={"68": False, "95": False, "95s": False},
                                  high_at_bound={"68": False, "95": False, "95s": False}, bounds=(5.0, 200.0))
        res = speed.SpeedResult(case=case, tire="gim", estimator="test", problem=problem, profiles={name: prof},
                                fit=speed.BestFit(x=x, chi2=1.0, nfev=0, estimator="test", message=""),
                                n_residuals=20, n_parameters=len(x), wall_time_s=0.0)
        assert res.approach_warnings == [w]
        assert speed.summary_lines(res)[1].count(w) == 1
    assert checked >= 1
