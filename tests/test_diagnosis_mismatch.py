"""The closed loop held honest (issue 11): verdicts, per-vehicle variants, the global scan, flags.

Data are made with ``make_synthetic`` from experiments/cases/diagnosis/intersection-spin.toml
(both cars spin for 2-3 s; tracked CG and yaw at 10 Hz, 3 cm and 0.5 deg noise, rest
positions), one seed per test, fixed beforehand. Each diagnosis tries only the candidates the
test is about (the full set is the effects study's job), to keep this file near a minute on a
loaded machine. What is checked, and why it can fail:

- a base fit within the noise ends the diagnosis: verdict ``none``, nothing kept, no candidate
  refitted, nothing suggested (data made by the same model, no effect in it);
- per-vehicle variants are really tried: a curb strike on car A alone in the data; the curb
  strike is tried on A only, on B only and on both, and the one kept is the one on A;
- a friction zone crossed by one car, found from the default starts: in tests/test_diagnosis.py
  (its scenario there, so that one diagnosis serves both);
- a fitted effect parameter at its bound is never kept: a 6 % grade in the data and the grade's
  bounds narrowed to +-3 % for the test: the fit ends at 3 %, is flagged, nothing is kept;
- clean data made with another tyre model (Sakai) and fitted with Gim: no effect is kept;
- masses and yaw inertias of the data 5 % off (A up, B down) and a steering change on B: the
  steering change is found with the masses freed beside it, by the provisional round (it ranks
  below a grade and a curb strike on the written masses; without that round it was missed);
- a base-model change that alone reaches the noise is weighed against the effects refitted on
  the written base model: a 6 % grade at 10 cm noise, which the masses freed as nuisances
  absorbed (verdict ``none`` at f88fe2a), is found; the rule itself on stubbed candidates;
- effects are kept only when the final residual passes as the noise by the correlation-corrected
  AND the plain chi-square test (the two tests on constructed residuals; the verdict's wiring);
- the building blocks: each effect's declared null values switch it off exactly (the start
  that makes a refit never worse than the base), the effective sample size and noise test
  (against the AR(1) formula), and where a residual is (a residual put on B's yaw).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from workbench import registry
from workbench.cases.case import load_case
from workbench.loop.diagnosis import diagnose_case
from workbench.loop.mismatch_study import data_case
from workbench.loop.synth import EffectSpec, base_values, make_synthetic
from workbench.physics.model import CaseModel

ROOT = Path(__file__).resolve().parents[1]
SPIN = ROOT / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml"
NOISE = (0.03, 0.5)


def run(job: dict) -> dict:
    import time

    cpu = time.process_time()
    case = load_case(SPIN)
    effects = [EffectSpec(**e) for e in job.get("effects", [])]
    world = case
    if "mass_scale" in job:              # the data's world: masses and yaw inertias scaled per vehicle
        world, _ = data_case(case, {"mass_scale": job["mass_scale"]})
    syn = make_synthetic(world, effects, *job.get("noise", NOISE), 10.0, seed=job["seed"],
                         tire=job.get("data_tire", "gim"))
    if "mass_scale" in job:              # the fit has the case's written masses
        syn = dataclasses.replace(syn, case=dataclasses.replace(case, observations=syn.case.observations))
    original = registry.load
    try:
        if job.get("narrow_grade"):      # after the data are made: only the diagnosis sees the narrow bounds
            narrow(job["narrow_grade"])
        from workbench.loop.diagnosis_report import report_markdown

        d = diagnose_case(syn.case, candidates=job["candidates"])
        data = d.to_json()
        data["_report"] = report_markdown(d, data)
        data["_cpu_s"] = time.process_time() - cpu
        return data
    finally:
        registry.load = original


def narrow(limit: float):
    """road_grade with bounds +-limit (the registry's object replaced in this process; run() restores it)."""
    grade = registry.load("effects", "road_grade")
    params = tuple(dataclasses.replace(p, bounds=(-limit, limit), plausible=None) if p.name == "grade_percent"
                   else p for p in grade.params)
    patched = dataclasses.replace(grade, params=params)
    original = registry.load

    def load(kind, name):
        return patched if (kind, name) == ("effects", "road_grade") else original(kind, name)

    registry.load = load


@pytest.fixture(scope="module")
def results():
    from concurrent.futures import ProcessPoolExecutor

    jobs = {
        "curb_on_a": {"seed": 32, "effects": [{"name": "curb_strike", "vehicle": "A",
                                               "params": {"time_s": 1.0, "delta_v_kmh": 6.0,
                                                          "direction_deg": 200.0}}],
                      "candidates": ["curb_strike"]},
        "sakai_clean": {"seed": 33, "data_tire": "sakai", "candidates": ["curb_strike", "road_grade",
                                                                         "steering_change"]},
        "at_bound": {"seed": 34, "narrow_grade": 3.0, "candidates": ["road_grade"],
                     "effects": [{"name": "road_grade", "params": {"grade_percent": 6.0, "direction_deg": 30.0}}]},
        "clean": {"seed": 35, "candidates": ["curb_strike", "road_grade", "friction_zone"]},
        "mass_steer": {"seed": 7000, "mass_scale": {"A": 1.05, "B": 0.95},
                       "effects": [{"name": "steering_change", "vehicle": "B",
                                    "params": {"time_s": 1.0, "steer_deg": 15.0}}],
                       "candidates": ["steering_change", "road_grade", "curb_strike"]},
        # the effects study's 6 % grade at 10 cm, seed 1: the masses freed alone reach the noise
        "grade_under_masses": {"seed": 1, "noise": (0.10, 1.0), "candidates": ["road_grade"],
                               "effects": [{"name": "road_grade",
                                            "params": {"grade_percent": 6.0, "direction_deg": 30.0}}]},
    }
    # each job in its own process (the bound test replaces a registry entry in its process only)
    with ProcessPoolExecutor(max_workers=2) as pool:
        futures = {k: pool.submit(run, j) for k, j in jobs.items()}
        out = {k: f.result() for k, f in futures.items()}
    print("CPU seconds per diagnosis:", {k: round(v["_cpu_s"], 1) for k, v in out.items()})
    return out


def test_base_fit_within_the_noise_gives_none(results):
    """Same model, no effect: the base fit passes the noise test, so the diagnosis ends there.

    Reference: the data are the fit's own model plus white noise, so the base fit's chi2 follows
    chi2(dof) (about 150 +- 17) and passes the 99 % test with probability 0.99 (seed fixed
    beforehand); then verdict ``none``, nothing kept, nothing suggested and no candidate refitted
    (every delta-BIC None): exact outcomes, no tolerance."""
    data = results["clean"]
    assert data["before"]["consistent_with_noise"] is True
    assert data["residual_verdict"] == "none"
    assert data["selected"] == [] and data["suggestions"] == []
    assert all(c["delta_bic"] is None for c in data["candidates"])      # nothing was refitted


def test_per_vehicle_variants_are_tried(results):
    """A curb strike on A alone: tried on A, on B and on both; the kept one acts on A.

    Reference: the data's own declaration (6 km/h on car A only, 1.0 s). Exact outcomes: the three
    variants listed (the best and its ``other_variants``), the one kept acts on A, verdict
    ``explained`` (the residual then passes the 99 % noise test)."""
    data = results["curb_on_a"]
    first = data["rounds"][0]
    curb = next(c for c in first if c["effect"] == "curb_strike")
    tried = {curb["vehicle"]} | {v["vehicle"] for v in curb["other_variants"]}
    assert tried == {None, "A", "B"}
    assert [s["effect"] for s in data["selected"]] == ["curb_strike"]
    assert data["selected"][0]["vehicle"] == "A"
    assert data["residual_verdict"] == "explained"


def test_parameter_at_its_bound_is_never_kept(results):
    """A 6 % grade in the data, the grade's bounds narrowed to +-3 % for the diagnosis only: the
    refit can only end at the bound (3 %), which is flagged, and nothing is kept.

    Reference: the data's grade is twice the bound, so the least-squares optimum in the narrowed
    box is on its edge (within 1 % of the range, flags.BOUND_FRACTION). Exact outcomes: the
    flag names the bound, nothing selected, verdict ``unexplained``, the grade listed under
    suggestions with its flag."""
    data = results["at_bound"]
    grade = next(c for c in data["rounds"][0] if c["effect"] == "road_grade")
    assert any("at its bound" in f for f in grade["flags"]), grade
    assert data["selected"] == []
    assert data["residual_verdict"] == "unexplained"
    assert any(s["effect"] == "road_grade" and s["flags"] for s in data["suggestions"])


def test_clean_data_from_another_tyre_model_gets_no_effect(results):
    """Clean data made with the Sakai tyre model, fitted with Gim (a setting the fit does not
    share): no effect kept; either the base fit passes the noise test or the Sakai model was tried
    in the base-model step. Exact outcomes (issue 11: on such data the first version kept a
    1-3 km/h curb strike)."""
    data = results["sakai_clean"]
    assert data["selected"] == [], data["suggestions"]
    assert data["residual_verdict"] in ("none", "unexplained")
    tried = {t["tire_model"] for t in data["base_model"].get("tried", [])}
    assert data["before"]["consistent_with_noise"] or "sakai" in tried


def test_an_effect_under_a_large_base_change_is_searched_on_the_changed_base(results):
    """Masses and yaw inertias of the data A x1.05, B x0.95 (the mismatch study's), a steering
    change of 15 deg on car B at 1 s: freeing the masses takes chi2 from thousands to a few
    hundred, not to the noise, so the base step does not adopt it; on the written masses the
    steering change ranks below a road grade and a curb strike (the mass mismatch's own
    signature), and the joint step, which asks the base change for the best two, never tried it
    (the mismatch study at seed 7000: missed). The provisional round (rounds.provisional_round)
    scores and refits the effects on the freed masses.

    Reference: the data's own declaration (steering change on B). Exact outcomes: the steering
    change kept alone, on B, with the masses as nuisances as its base change (``provisional``),
    verdict ``explained``; the position error after within 1.5x the noise (the study's criterion
    for found)."""
    data = results["mass_steer"]
    assert [s["effect"] for s in data["selected"]] == ["steering_change"], data["suggestions"]
    sel = data["selected"][0]
    assert sel["vehicle"] == "B"
    assert data["base_model"]["chosen"] is None
    assert sel["base_model_change"]["mass_nuisances"] is True and sel["base_model_change"]["provisional"] is True
    assert data["residual_verdict"] == "explained"
    assert data["after"]["rms_position_m"] <= 1.5 * data["after"]["noise_rms_position_m"]


def _fit_with_residual(fill):
    """A ModelFit of the spin scenario's clean data whose residual vector is set by ``fill``
    (no fitting: the evidence functions only read the residual and where each entry is)."""
    from workbench.fit.objective import CaseProblem
    from workbench.loop.refit import ModelFit, time_ordered

    case = time_ordered(make_synthetic(load_case(SPIN), [], *NOISE, 10.0, seed=40).case)
    problem = CaseProblem(case, "gim", "wls")
    r = np.zeros(problem.n_residuals)
    fill(problem, r)
    return ModelFit(case, problem, problem.model.x0, r, 0)


def test_effective_sample_size_and_noise_test():
    """White residuals keep their weight (n_eff ~ n), a smooth drift loses almost all of it.

    Reference: n_eff / n = (1 - rho) / (1 + rho) for an AR(1) series (Geyer's AR(1) notes,
    docs/diagnosis.md), rho computed here independently as the uncentred lag-1 autocorrelation.
    White noise of about 26 points per channel gives |rho| < 0.4 with probability > 0.99 (sd
    1/sqrt(26) = 0.2), hence weight > 0.43; a sine of period 4 s sampled at 10 Hz has rho =
    cos(2 pi 0.1 / 4) = 0.988 -> clipped to 0.98, weight 0.0101.
    """
    from workbench.loop.evidence import ess_weights, noise_test, residual_blocks

    rng = np.random.default_rng(7)
    white = _fit_with_residual(lambda p, r: r.__setitem__(slice(None), rng.standard_normal(r.size)))
    w, rho = ess_weights(white)
    assert all(abs(v) < 0.4 for v in rho.values()) and w.min() > 0.43
    assert noise_test(white)["consistent"] is True

    def drift(p, r):
        for vid, ch, idx in residual_blocks(p):
            if ch in ("x", "y", "yaw"):
                r[idx] = 3.0 * np.sin(2 * np.pi * p.traj.t[(idx - 3 * len(p.case.observations.rest) - len(p.dv)) % len(p.traj.t)] / 4.0 + 1.0)
    smooth = _fit_with_residual(drift)
    w, rho = ess_weights(smooth)
    blocks = {}
    for vid, ch, idx in residual_blocks(smooth.problem):
        if ch in ("x", "y", "yaw"):      # a vehicle's x and y are one channel, the 2-vector position
            blocks.setdefault((vid, "yaw" if ch == "yaw" else "position"), []).append(smooth.r[idx])
    for (vid, ch), vs in blocks.items():
        expect = min(max(sum(float(v[1:] @ v[:-1]) for v in vs) / sum(float(v @ v) for v in vs), 0.0), 0.98)
        assert rho[f"{vid}.{ch}"] == pytest.approx(expect, rel=1e-12)
        assert (1 - expect) / (1 + expect) < 0.05
    for vid, ch, idx in residual_blocks(smooth.problem):
        if ch in ("x", "y", "yaw"):
            r = rho[f"{vid}.{'yaw' if ch == 'yaw' else 'position'}"]
            assert w[idx] == pytest.approx(np.full(idx.size, (1 - r) / (1 + r)), rel=1e-12)
    test = noise_test(smooth)
    assert test["n_eff"] < 0.1 * smooth.n + 10


def test_the_effective_sample_size_does_not_depend_on_how_the_axes_are_laid():
    """Session 28's invariance probe: the lag-1 autocorrelation was estimated for the global x and
    y residuals apart, so a scene turned by 45 deg had n_eff 40 instead of 16 with chi2 unchanged,
    and a candidate's delta-BIC crossed its threshold. The residual of a turned scene is the same
    residual turned (the physics is rotation invariant to rounding, measured by the probe), so here
    each vehicle's (x, y) residuals, a correlated random walk unlike in x and y, are turned by
    30, 45 and 117 deg: the weights, rho and n_eff must stay the same to rounding (1e-12)."""
    from workbench.loop.evidence import ess_weights, noise_test, residual_blocks

    rng = np.random.default_rng(11)

    def walk(p, r):
        for vid, ch, idx in residual_blocks(p):
            if ch in ("x", "y"):
                r[idx] = np.cumsum(rng.standard_normal(idx.size)) * (0.3 if ch == "x" else 1.0) \
                         + rng.standard_normal(idx.size) * (2.0 if ch == "x" else 0.2)
    base = _fit_with_residual(walk)
    w0, rho0 = ess_weights(base)
    n0 = noise_test(base)["n_eff"]
    xy = {}
    for vid, ch, idx in residual_blocks(base.problem):
        if ch in ("x", "y"):
            xy.setdefault(vid, {})[ch] = idx
    for deg in (30.0, 45.0, 117.0):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        r = base.r.copy()
        for vid, d in xy.items():
            rx, ry = base.r[d["x"]], base.r[d["y"]]
            r[d["x"]], r[d["y"]] = c * rx - s * ry, s * rx + c * ry
        turned = dataclasses.replace(base, r=r)
        w, rho = ess_weights(turned)
        np.testing.assert_allclose(w, w0, rtol=1e-12, atol=0)
        assert rho == pytest.approx(rho0, rel=1e-12)
        assert noise_test(turned)["n_eff"] == pytest.approx(n0, rel=1e-12)
    assert all(0.0 < v < 0.98 for k, v in rho0.items() if k.endswith(".position"))   # correlated: weights not 1


def test_the_noise_is_asked_by_the_corrected_and_the_plain_test():
    """evidence.is_the_noise: a residual passes as the noise only by BOTH the correlation-corrected
    test and the plain chi-square test. Two residual vectors of the spin scenario's layout:

    - white: standard normal values scaled to unit RMS (chi2 = n exactly = 167, below the plain
      99 % critical value of chi2(157), 201.1; every channel's lag-1 autocorrelation below the
      3 / sqrt(n) threshold, so the corrected test is the plain one): the noise;
    - the same with car A's yaw replaced by a cosine of 7.06 rad/s (lag-1 autocorrelation near
      cos(0.706) = 0.76 at 10 Hz, a deflated tyre's yaw residual in the mismatch study) sized so
      that the plain chi2 is 1.3 x its critical value: the corrected test discounts that channel
      to n (1 - rho) / (1 + rho) points and passes, the plain one fails: not the noise.

    Reference values computed here independently (uncentred lag-1 autocorrelation, AR(1) weight,
    scipy's chi-square quantile at the 99 % level of docs/diagnosis.md)."""
    from scipy import stats

    from workbench.loop.evidence import is_the_noise, noise_test, plain_test, residual_blocks

    rng = np.random.default_rng(7)

    def unit_white(p, r):
        z = rng.standard_normal(r.size)
        r[:] = z / np.sqrt(np.mean(z * z))

    white = _fit_with_residual(unit_white)
    crit = float(stats.chi2.ppf(0.99, white.n - white.k))
    assert white.chi2 == pytest.approx(white.n, rel=1e-12) and white.chi2 < crit
    assert noise_test(white)["consistent"] and plain_test(white) and is_the_noise(white)

    def yaw_cosine(p, r):
        r[:] = white.r
        (idx,) = [i for vid, ch, i in residual_blocks(p) if (vid, ch) == ("A", "yaw")]
        t = np.arange(idx.size) * 0.1
        r[idx] = 0.0
        c = np.cos(7.06 * t)
        r[idx] = math.sqrt((1.3 * crit - float(r @ r)) / float(c @ c)) * c

    smooth = _fit_with_residual(yaw_cosine)
    (idx,) = [i for vid, ch, i in residual_blocks(smooth.problem) if (vid, ch) == ("A", "yaw")]
    v = smooth.r[idx]
    rho = float(v[1:] @ v[:-1] / (v @ v))
    assert rho > 3.0 / math.sqrt(idx.size)                     # counted as correlated
    w = np.ones(smooth.n)
    w[idx] = (1.0 - rho) / (1.0 + rho)
    chi2_eff, n_eff = float(w @ smooth.r ** 2), float(w.sum())
    crit_eff = float(stats.chi2.ppf(0.99, n_eff - smooth.k))
    test = noise_test(smooth)
    assert test["chi2_eff"] == pytest.approx(chi2_eff, rel=1e-9)
    assert test["chi2_eff_critical"] == pytest.approx(crit_eff, rel=1e-9)
    assert smooth.chi2 == pytest.approx(1.3 * crit, rel=1e-9)
    assert chi2_eff < crit_eff and test["consistent"]            # the corrected test passes ...
    assert not plain_test(smooth) and not is_the_noise(smooth)   # ... the plain one does not


def test_an_effect_leaving_a_residual_the_plain_test_rejects_is_not_kept(monkeypatch):
    """The final verdict asks evidence.is_the_noise (both tests), not the corrected test alone.
    Data: a 6 km/h curb strike on car A (the per-vehicle job's data, made by the fit's own model),
    where the curb strike on A is found and kept at the noise; with the plain test made to reject
    every final residual (patched: the wiring is what is checked, the test itself is checked
    above), nothing is kept, the verdict is `unexplained`, the curb strike is a suggestion and the
    notes say which test failed."""
    from workbench.loop import diagnosis

    case = load_case(SPIN)
    syn = make_synthetic(case, [EffectSpec("curb_strike", {"time_s": 1.0, "delta_v_kmh": 6.0,
                                                           "direction_deg": 200.0}, "A")], *NOISE, 10.0, seed=32)
    kept = diagnose_case(syn.case, candidates=["curb_strike"]).to_json()
    assert kept["residual_verdict"] == "explained" and [s["effect"] for s in kept["selected"]] == ["curb_strike"]
    monkeypatch.setattr(diagnosis, "is_the_noise", lambda fit: False)
    d = diagnose_case(syn.case, candidates=["curb_strike"]).to_json()
    assert d["residual_verdict"] == "unexplained" and d["selected"] == []
    assert [s["effect"] for s in d["suggestions"]][:1] == ["curb_strike"]
    assert any("not the plain chi-square test" in n for n in d["notes"])


def test_residual_location_names_vehicle_channel_and_window():
    """All of the residual put on car B's yaw between 1.0 and 1.4 s: the location says B, yaw,
    share 1, a window inside [1.0, 1.4] s and the largest at 1.2 s (where it was put largest)."""
    from workbench.loop.evidence import residual_blocks, residual_location

    def put(p, r):
        for vid, ch, idx in residual_blocks(p):
            if (vid, ch) == ("B", "yaw"):
                t = p.traj.t[(idx - 3 * len(p.case.observations.rest) - len(p.dv)) % len(p.traj.t)]
                r[idx] = np.where((t >= 0.99) & (t <= 1.41), 5.0 - 10 * np.abs(t - 1.2), 0.0)
    loc = residual_location(_fit_with_residual(put))
    dom = loc["dominant"]
    assert (dom["vehicle"], dom["channel"]) == ("B", "yaw") and dom["share"] == pytest.approx(1.0)
    assert 0.99 <= dom["window_s"][0] <= dom["window_s"][1] <= 1.41
    assert dom["peak_t_s"] == pytest.approx(1.2)
    assert loc["text"].startswith("B yaw 100 %")
    # the window as the samples' own times (session 33's probe: 0.25 s printed "0.2", 3.75 s "3.8")
    from workbench.loop.evidence import _time

    assert [_time(t) for t in (0.25, 3.75, 1.0, 2.5, 1.2000000001)] == ["0.25", "3.75", "1.0", "2.5", "1.2"]
    assert f"({_time(dom['window_s'][0])}-{_time(dom['window_s'][1])} s, largest at 1.2 s)" in loc["text"]


@pytest.mark.parametrize("name", registry.names("effects"))
def test_effect_at_its_null_values_changes_nothing(name):
    """Every registered effect declares ``null`` values that switch it off (Effect.null), and there
    the model is the one without it: the diagnosis starts each refit also from the base fit with
    the effect there, so that a refit can never end worse than the base (it nests it).

    Reference: the spin case without the effect, simulated with the same base values (both cars,
    rest state and the state every 0.1 s). Tolerance 1e-9 (m, m/s, rad): switched off, a hook adds
    exact zeros or does not act, so only rounding could differ."""
    from workbench.loop.synth import declare_effects

    effect = registry.load("effects", name)
    assert effect.null, f"effect {name!r} declares no null values"
    case = load_case(SPIN)
    with_null, _ = declare_effects(case, [EffectSpec(name, dict(effect.null))])
    values = base_values(case)
    names = list(values)
    x = np.array([[values[n] for n in names]])
    times = np.round(np.arange(1, 40) * 0.1, 9)
    plain = CaseModel(case, "gim", names).simulate(x, times)
    off = CaseModel(with_null, "gim", names).simulate(x, times)
    assert np.allclose(off.rest, plain.rest, rtol=0, atol=1e-9)
    assert np.allclose(off.samples, plain.samples, rtol=0, atol=1e-9)
    assert np.isfinite(plain.t_rest).all() and plain.t_rest.max() < 20.0    # a change at 20 s comes after rest


def test_global_refit_finds_a_zone_the_bent_base_fit_hides():
    """The global refit (workbench/loop/global_refit.py) finds a friction zone that a local refit
    from the base fit cannot: data made at dt = 0.001 s (the fit's is 0.01 s: a mismatch) with a
    zone of friction 0.45 beyond y = 6 m (normal 90 deg) that both cars cross, fixed seed 7000.

    The base fit lacks the zone and bends to mimic it (car A's steering near -28 deg, truth 4).
    Checked: (1) the bend is real: least squares from the base fit with the zone at its TRUE values
    stays above 5x the plain chi-square critical value (measured 6010 against 294: a different
    basin, not a missing step); (2) the global refit, started from the zone switched off
    (``Effect.null``, the base fit), brings chi2 below the 99 % chi-square critical value of its
    dof (the data's own noise: the truth refits to 250) and puts the line within 0.3 m of y = 6 m
    (the 3 cm / 10 Hz data: the effects study's line errors were 0.01-0.18 m) and the friction
    within 0.03 of 0.45 (about 3 sd: the study's errors were below 0.001 on the model's own data,
    the dt mismatch adds a bias). Without the global refit the diagnosis kept nothing here."""
    from scipy import stats

    from workbench.fit.objective import CaseProblem
    from workbench.loop.candidates import Candidate
    from workbench.loop.global_refit import global_refit
    from workbench.loop.refit import ModelFit, effect_start, fit_base, least_squares, time_ordered, with_effect

    case = load_case(SPIN)
    zone = {"x": 4.0, "y": 6.0, "normal_deg": 90.0, "friction": 0.45}
    world = dataclasses.replace(case, dt=0.001)
    syn = make_synthetic(world, [EffectSpec("friction_zone", zone)], *NOISE, 10.0, seed=7000)
    data = time_ordered(dataclasses.replace(case, observations=syn.case.observations))
    base, _ = fit_base(data, "gim", "box_complex", 7000, 3000)
    effect = registry.load("effects", "friction_zone")
    case_e, added = with_effect(data, effect)
    problem = CaseProblem(case_e, "gim", "wls")
    c = Candidate(effect, case=case_e, added=added, problem=problem)
    crit = float(stats.chi2.ppf(0.99, base.n - base.k - len(added.free)))
    _, r, _ = least_squares(problem, [np.concatenate([base.x, effect_start(effect, added, zone)])], 7000)
    assert float(r @ r) > 5 * crit, "the base fit is not bent: the test no longer tests the global refit"
    x_null = np.concatenate([base.x, effect_start(effect, added, effect.null)])
    c.fit = ModelFit(case_e, problem, x_null, problem.residuals(x_null[None, :])[0], 0, [added])
    assert global_refit(base, c, "box_complex", 7000, 3000)
    fitted = dict(zip(added.free, c.fit.x[base.k:]))
    assert c.fit.chi2 < crit, (c.fit.chi2, crit, fitted)
    eid = added.decl.id
    normal = math.radians(fitted[f"{eid}.normal_deg"])
    # the line's distance from the true one, measured at the true line's point (4, 6) along its normal
    offset = (4.0 - fitted[f"{eid}.x"]) * math.cos(normal) + (6.0 - fitted[f"{eid}.y"]) * math.sin(normal)
    assert abs(offset) < 0.3 and abs(math.degrees(normal) - 90.0) < 5.0, fitted
    assert abs(fitted[f"{eid}.friction"] - 0.45) < 0.03, fitted


def test_base_change_is_adopted_only_when_it_also_passes_the_plain_chi2_test(monkeypatch):
    """The base-model step (base_model.adequate_base) adopts a change (another tyre model, a
    stiffness scale, mass nuisances) only when it alone brings the fit to the noise by BOTH
    tests: the correlation-corrected one and the plain chi-square test. A change adopted there
    ends the diagnosis with `none`; on data holding a steering change (dt 0.001, issue 11) the
    mass nuisances passed the corrected test alone (chi2 424 for 154 dof, plain critical 198)
    and no effect was tried. Checked on the rule itself, with the fits' summaries given (the
    alternatives' fitting is not what is tested): two alternatives with the same large
    delta-BIC, both consistent by the corrected test, one of them above the plain critical
    value: only the other is adopted; with only the first, nothing is."""
    from types import SimpleNamespace

    from workbench.loop import base_model

    tire = SimpleNamespace(name="gim")
    base = SimpleNamespace(problem=SimpleNamespace(model=SimpleNamespace(tire=tire)), chi2=900.0)

    def fake(chi2, what):
        return SimpleNamespace(chi2=chi2, k_extra=0, what=what), what

    correlated = fake(424.0, {"tire_model": "gim", "stiffness_scale": 1.0, "mass_nuisances": True,
                              "parameters_freed": ["A.mass"]})
    white = fake(190.0, {"tire_model": "sakai", "stiffness_scale": 1.0, "parameters_freed": []})
    monkeypatch.setattr(base_model, "ess_weights", lambda fit: (np.ones(160), {}))
    monkeypatch.setattr(base_model, "delta_bic", lambda a, b: 50.0)
    monkeypatch.setattr(base_model, "fit_summary", lambda fit: {"chi2_per_dof": fit.chi2 / 154,
                                                                 "consistent_with_noise": True,
                                                                 "chi2_critical": 198.0})
    # both consistent by the corrected test; the plain test at its critical value 198 (the two
    # tests themselves: test_the_noise_is_asked_by_the_corrected_and_the_plain_test)
    monkeypatch.setattr(base_model, "is_the_noise", lambda fit: fit.chi2 <= 198.0)
    monkeypatch.setattr(base_model, "alternatives", lambda b, seed: [correlated, white])
    fit, record = base_model.adequate_base(base, 0, 2.0)
    assert fit is white[0] and record["chosen"]["tire_model"] == "sakai"
    monkeypatch.setattr(base_model, "alternatives", lambda b, seed: [correlated])
    fit, record = base_model.adequate_base(base, 0, 2.0)
    assert fit is base and record["chosen"] is None


def test_global_refit_searches_an_event_time_and_a_zone_normal_window_by_window():
    """global_refit.search_windows: an effect with an event time is searched in TIME_WINDOWS equal
    windows of the box's time range, a zone's line normal in DIRECTION_WINDOWS windows of the
    turn; the windows together cover the range exactly, each with the effect's written value
    (the estimator's start) in the window's middle and every other bound and declaration
    unchanged; an effect with neither is searched in the box as it is. Why windows: a steering
    change at 1 s on a car that rolls for 8 s (dt 0.001 data, issue 11) was missed by one global
    fit over 0-8 s (chi2 21785, base 22715) and found window by window (314 for 320 residuals);
    a zone both rolling cars cross ended on a wrong line with the normal over the whole turn
    (2195; from the truth 367 for 365 residuals; docs/diagnosis.md)."""
    from types import SimpleNamespace

    from workbench import registry
    from workbench.cases.case import EffectDecl
    from workbench.loop.global_refit import DIRECTION_WINDOWS, TIME_WINDOWS, search_windows

    steer = EffectDecl(name="steering_change", id="steering_change_B", params={"time_s": 1.0, "steer_deg": 0.0},
                       vehicle="B")
    other = EffectDecl(name="road_grade", id="road_grade", params={"grade_percent": 0.0, "direction_deg": 0.0})
    zone = EffectDecl(name="friction_zone", id="friction_zone",
                      params={"x": 1.0, "y": 2.0, "normal_deg": 0.0, "friction": 0.4})

    def check(c, box, row, n, param, lo, hi):
        windows = search_windows(c, box)
        assert len(windows) == n >= 2
        edges = [w[row] for w, _ in windows]
        assert edges[0][0] == lo and edges[-1][1] == hi
        assert all(math.isclose(a[1], b[0]) for a, b in zip(edges[:-1], edges[1:]))
        for w, decls in windows:
            np.testing.assert_array_equal(np.delete(w, row, axis=0), np.delete(box, row, axis=0))
            mine = decls[0]
            assert math.isclose(mine.params[param], 0.5 * (w[row, 0] + w[row, 1]))
            assert {k: v for k, v in mine.params.items() if k != param} == \
                {k: v for k, v in c.added.decl.params.items() if k != param}
            assert decls[1] is other

    names = ["e_n", "steering_change_B.time_s", "steering_change_B.steer_deg"]
    box = np.array([[-1.0, 1.0], [0.0, 8.1], [-30.0, 30.0]])
    c = SimpleNamespace(problem=SimpleNamespace(names=names), case=SimpleNamespace(effects=(steer, other)),
                        effect=registry.load("effects", "steering_change"),
                        added=SimpleNamespace(free=names[1:], decl=steer))
    check(c, box, 1, TIME_WINDOWS, "time_s", 0.0, 8.1)

    # a zone's normal: windows of 360 / n deg tiling the turn, centred on the candidate's fitted
    # normal (here 100 deg) and its turns, the written normal at each centre
    names = ["e_n", "friction_zone.x", "friction_zone.y", "friction_zone.normal_deg", "friction_zone.friction"]
    box = np.array([[-1.0, 1.0], [-5.0, 9.0], [-3.0, 12.0], [-180.0, 180.0], [0.1, 1.1]])
    c = SimpleNamespace(problem=SimpleNamespace(names=names), case=SimpleNamespace(effects=(zone, other)),
                        effect=registry.load("effects", "friction_zone"),
                        added=SimpleNamespace(free=names[1:], decl=zone),
                        fit=SimpleNamespace(x=np.array([0.0, 1.0, 2.0, 100.0, 0.4])))
    windows = search_windows(c, box)
    assert len(windows) == DIRECTION_WINDOWS >= 2
    half = 180.0 / DIRECTION_WINDOWS
    centres = sorted(d[0].params["normal_deg"] for _, d in windows)
    np.testing.assert_allclose(np.diff(centres), 2 * half)      # the turn tiled without gap or overlap
    assert any(math.isclose(ck, 100.0) for ck in centres) and all(-180.0 <= ck < 180.0 for ck in centres)
    for w, decls in windows:
        np.testing.assert_array_equal(np.delete(w, 3, axis=0), np.delete(box, 3, axis=0))
        ck = decls[0].params["normal_deg"]
        np.testing.assert_allclose(w[3], [ck - half, ck + half])
        assert {k: v for k, v in decls[0].params.items() if k != "normal_deg"} == \
            {k: v for k, v in zone.params.items() if k != "normal_deg"}
        assert decls[1] is other

    c = SimpleNamespace(problem=SimpleNamespace(names=["e_n", "road_grade.grade_percent"]),
                        case=SimpleNamespace(effects=(steer, other)), effect=registry.load("effects", "road_grade"),
                        added=SimpleNamespace(free=["road_grade.grade_percent"], decl=other))
    [(w, decls)] = search_windows(c, box[:2])
    np.testing.assert_array_equal(w, box[:2])
    assert decls == (steer, other)

def test_a_full_turn_direction_at_its_bound_is_wrapped_not_flagged():
    """A grade's direction fitted at +360 deg (its bound) is 0 deg: the model takes it through cos
    and sin, so the fit is wrapped into [-180, 180) with the same residual and is not flagged as
    "at its bound" (in a mass-mismatched case such a flag threw away a grade that brought chi2 to
    146.6 for 158 residuals, the noise; docs/diagnosis.md). Reference: the residual at 0 deg,
    computed independently by the problem; tolerance 1e-6 of chi2 (the two angles differ in cos
    and sin by rounding only). A non-periodic parameter at its bound is still flagged."""
    from workbench.fit.objective import CaseProblem
    from workbench.loop.candidates import Candidate, fit_flags
    from workbench.loop.refit import ModelFit, with_effect

    case = load_case(SPIN)
    syn = make_synthetic(case, [EffectSpec("road_grade", {"grade_percent": 3.0, "direction_deg": 0.0})],
                         *NOISE, 10.0, seed=3)
    base = CaseProblem(syn.case, "gim", "wls")
    xb = np.array([syn.case.truth[n] for n in base.names])
    current = ModelFit(syn.case, base, xb, base.residuals(xb[None, :])[0], 0)
    grade = registry.load("effects", "road_grade")
    c2, added = with_effect(syn.case, grade)
    problem = CaseProblem(c2, "gim", "wls")
    c = Candidate(grade, case=c2, added=added, problem=problem)
    j = problem.names.index(f"{added.decl.id}.direction_deg")
    assert problem.model.bounds()[j, 1] == 360.0
    x = np.concatenate([xb, [3.0, 360.0]])
    c.fit = ModelFit(c2, problem, x, problem.residuals(x[None, :])[0], 0, [added])
    chi2_at_360 = c.fit.chi2
    flags = fit_flags(current, c)
    assert not any("at its bound" in f for f in flags), flags
    assert c.fit.x[j] == 0.0
    ref = problem.residuals(np.concatenate([xb, [3.0, 0.0]])[None, :])[0]
    assert c.fit.chi2 == pytest.approx(float(ref @ ref), rel=1e-6)
    assert c.fit.chi2 == pytest.approx(chi2_at_360, rel=1e-6)
    # the grade itself at its bound (30 %) is still flagged
    k = problem.names.index(f"{added.decl.id}.grade_percent")
    x = c.fit.x.copy()
    x[k] = problem.model.bounds()[k, 1]
    c.fit = ModelFit(c2, problem, x, problem.residuals(x[None, :])[0], 0, [added])
    assert any(f.startswith("grade_percent") and "at its bound" in f for f in fit_flags(current, c))


def test_joint_step_lets_another_variant_stand_for_the_effect(monkeypatch):
    """The joint step's bookkeeping (rounds.joint_round), with the joint fit stubbed: where only
    the candidate's "on B" variant passes with a base change, that variant replaces the candidate
    in the tested list and the round, lists the candidate among its other variants, and a variant
    with flags or without a fit is never asked; where ``changes`` are given (a candidate flagged
    for its size) only the candidate itself is asked."""
    from workbench.loop import rounds
    from workbench.loop.candidates import Candidate

    effect = registry.load("effects", "steering_change")
    fit = object()
    both, on_a, on_b = (Candidate(effect, vehicle=v) for v in (None, "A", "B"))
    for c, db in ((both, 900.0), (on_a, 10.0), (on_b, 500.0)):
        c.fit, c.delta_bic = fit, db
    flagged = Candidate(effect, vehicle="A")
    flagged.fit, flagged.flags = fit, ["at its bound"]
    both.variant_cands = [on_a, on_b, flagged]
    both.other_variants = [{"variant": "on A"}, {"variant": "on B"}, {"variant": "on A (flagged)"}]
    asked = []

    def joint(current, c, seed, threshold, only):
        asked.append((c.vehicle, only))
        if c is on_b:
            c.delta_bic = 2500.0
            c.base_change = {"change": "modified_sakai tyre model", "chi2_before": 900.0, "chi2_after": 310.0}
            return c.base_change
        return None

    monkeypatch.setattr(rounds, "with_effect_and_base_change", joint)
    tested, cands = [both], [both]
    rounds.joint_round(None, [(both, None)], tested, cands, 0, 2.0, lambda *_: None)
    assert asked == [(None, None), ("A", None), ("B", None)]
    assert tested == [on_b] and cands == [on_b]
    assert [o["variant"] for o in on_b.other_variants] == ["on A", "on A (flagged)", "on both"]
    assert both in on_b.variant_cands and on_b not in on_b.variant_cands
    asked.clear()
    rounds.joint_round(None, [(on_a, [{"change": "x"}])], [on_a], [on_a], 0, 2.0, lambda *_: None)
    assert asked == [("A", [{"change": "x"}])]


def test_a_base_change_at_the_noise_is_weighed_against_the_effects(results):
    """Own-simulator data (Gim, written masses, dt 0.01: the effects study's 6 % grade towards
    30 deg on the spinning cars, 10 cm and 1 deg noise, seed 1). The masses and yaw inertias freed
    as nuisances bring the fit to the noise alone; before the contest that ended the diagnosis
    with `none` (f88fe2a: chi2 341.5 -> 137.3 for 145 dof). The grade on the written masses fits
    the data with two parameters instead of four, and the data hold it: it must beat the change
    by the ambiguity gap, the change be set aside and the grade kept. Exact outcomes (the truth
    is known), no tolerance."""
    data = results["grade_under_masses"]
    bm = data["base_model"]
    assert bm["contest"]["effect"] == "road_grade" and bm["contest"]["winner"] == "effect"
    assert bm["contest"]["effect_delta_bic"] - bm["contest"]["change_delta_bic"] >= 6.0
    assert bm["chosen"] is None and bm["set_aside"]["mass_nuisances"] is True
    assert [s["effect"] for s in data["selected"]] == ["road_grade"]
    assert data["residual_verdict"] == "explained"


def test_the_contest_of_a_base_change_and_an_effect(monkeypatch):
    """diagnosis.effect_against_change on stubbed candidates (their fits and delta-BICs
    constructed, the noise test stubbed): an effect takes the place of a change already at the
    noise only when it too is at the noise and its delta-BIC is at least AMBIGUITY_GAP above the
    change's; within the gap, or above the noise, the change stays, and the note says why."""
    from types import SimpleNamespace

    from workbench.loop import diagnosis
    from workbench.loop.verdict import AMBIGUITY_GAP

    def fit(chi2):
        return SimpleNamespace(chi2=chi2)

    def record():
        return {"chosen": {"change": "masses and yaw inertias as nuisances", "delta_bic": 100.0, "chi2": 150.0,
                           "mass_nuisances": True},
                "tire_model_before": "gim", "tire_model": "gim", "parameters_freed": ["A.mass"], "chi2_after": 150.0}

    def contest(effect_db, at_noise, flags=()):
        c = SimpleNamespace(name="road_grade", variant=None, vehicle=None, fit=fit(140.0), flags=list(flags),
                            delta_bic=effect_db)
        rival = SimpleNamespace(name="curb_strike", variant="on both", vehicle=None, fit=fit(160.0), flags=[],
                                delta_bic=effect_db - 50.0)
        monkeypatch.setattr(diagnosis, "candidate_round", lambda *a, **k: [rival, c])
        monkeypatch.setattr(diagnosis, "is_the_noise", lambda f: at_noise if f is c.fit else False)
        monkeypatch.setattr(diagnosis, "rank_key", lambda o: (bool(o.flags), -o.delta_bic))
        bm = record()
        cands, note = diagnosis.effect_against_change(fit(341.0), bm, [], ("A", "B"), 0, 2.0, "box_complex",
                                                      100, lambda *_: None)
        assert cands == [rival, c]
        return bm, note

    bm, note = contest(100.0 + AMBIGUITY_GAP, True)                 # at the gap, at the noise: the effect
    assert bm["chosen"] is None and bm["set_aside"]["change"].startswith("masses")
    assert bm["contest"]["winner"] == "effect" and bm["chi2_after"] == 341.0 and bm["parameters_freed"] == []
    assert "set aside" in note
    bm, note = contest(100.0 + AMBIGUITY_GAP - 0.1, True)           # within the gap: the change stays
    assert bm["chosen"]["change"].startswith("masses") and bm["contest"]["winner"] == "change"
    assert "cannot be told apart" in note
    bm, note = contest(500.0, False)                                 # far better, but above the noise
    assert bm["chosen"] is not None and bm["contest"]["effect_consistent_with_noise"] is False
    assert "above the noise" in note
    bm, note = contest(500.0, True, flags=["at its bound"])          # flagged: the next, above the noise
    assert bm["chosen"] is not None and bm["contest"]["effect"] == "curb_strike"


def test_the_joint_steps_change_is_asked_of_every_rival(monkeypatch):
    """rounds.rivals_on_the_change on stubbed candidates (the joint refit stubbed): once the joint
    step has brought one candidate to the noise with a base-model change, that change, and only
    that one, is asked of every other refitted, unflagged candidate above the threshold, so the
    ambiguity rule compares the effects on one base; flagged candidates, candidates below the
    threshold and those without a fit are not asked. Checks the wiring, not accuracy on any data
    (the mismatch study measures that: a road grade with the masses freed had been kept for
    rolling resistance and for drag)."""
    from types import SimpleNamespace

    from workbench.loop import rounds

    change = {"tire_model": "gim", "stiffness_scale": 1.0, "mass_nuisances": True,
              "change": "masses and yaw inertias as nuisances", "chi2_before": 4347.5, "chi2_after": 342.5}

    def cand(name, db, flags=(), fit=True, base_change=None):
        return SimpleNamespace(name=name, variant=None, fit=SimpleNamespace(chi2=1.0) if fit else None,
                               flags=list(flags), delta_bic=db, base_change=base_change)

    top = cand("road_grade", 39233.0, base_change=change)
    other_joint = cand("curb_strike", 500.0, base_change={**change, "change": "x"})
    rival = cand("rolling_resistance", 708.0)
    low = cand("locked_wheel", 1.0)
    flagged = cand("aero_drag", 440.0, flags=["at its bound"])
    unfitted = cand("friction_zone", 900.0, fit=False)
    asked = []

    def joint(current, c, seed, threshold, only):
        asked.append((c.name, only))
        c.base_change = {**only[0], "chi2_before": 9577.3, "chi2_after": 317.9}
        return c.base_change

    monkeypatch.setattr(rounds, "with_effect_and_base_change", joint)
    rounds.rivals_on_the_change(None, [top, other_joint, rival, low, flagged, unfitted], 2.0, 0, lambda *_: None)
    assert asked == [("rolling_resistance", [change])]
    assert rival.base_change["chi2_after"] == 317.9
    asked.clear()
    rounds.rivals_on_the_change(None, [cand("road_grade", 900.0), cand("curb_strike", 800.0)], 2.0, 0,
                                   lambda *_: None)
    assert asked == []        # no candidate at the noise with a change: nothing asked


def test_the_tyre_round_asks_the_best_effects_on_each_other_tyre_models_own_base(monkeypatch):
    """tyre_round.on_other_tyres with the fits stubbed: the best TYRE_TOP unflagged effects above the
    threshold (and only those) are asked on each other registered tyre model's own base fit; a
    candidate there replaces the same effect's one only when it passes the joint judgement AND the
    effect earns its place against that tyre model's base (its delta-BIC there above the
    threshold); otherwise the round is returned unchanged; run again with one memo (a guard
    restart), nothing on the other tyre models is fitted again. Checks the wiring, not accuracy (the
    mismatch study measures that: a friction zone in Sakai- and modified-Sakai-made data)."""
    from types import SimpleNamespace

    from workbench import registry
    from workbench.loop import base_model, tyre_round

    def cand(name, db, flags=(), chi2=100.0):
        return SimpleNamespace(name=name, variant=None, fit=SimpleNamespace(chi2=chi2, x=np.zeros(3)),
                               flags=list(flags), delta_bic=db, base_change=None)

    current = SimpleNamespace(problem=SimpleNamespace(model=SimpleNamespace(tire=SimpleNamespace(name="gim"))),
                              case=None, chi2=5000.0)
    zone, grade, curb, drag = cand("friction_zone", 900.0), cand("road_grade", 800.0), cand("curb_strike", 700.0), \
        cand("aero_drag", 950.0, flags=["at its bound"])
    tested = [drag, zone, grade, curb]
    effects = [SimpleNamespace(name=n) for n in ("friction_zone", "road_grade", "curb_strike", "aero_drag")]
    bases, asked = [], []

    def fake_fit_base(case, tire, estimator, seed, max_evals):
        bases.append(tire)
        return SimpleNamespace(chi2=4000.0, k=2, problem=None, case=None, nfev=1, added=[], tire=tire), {}

    def fake_round(base, chosen, *args, **kw):
        asked.append((base.tire, sorted(e.name for e in chosen)))
        # the zone reaches the noise on sakai tyres only; the grade is good there but does not earn its place
        at_noise = base.tire == "sakai"
        return [SimpleNamespace(name="friction_zone", variant="on both", fit=SimpleNamespace(
                    chi2=300.0 if at_noise else 2000.0, x=np.zeros(3)), flags=[], delta_bic=3000.0, base_change=None),
                SimpleNamespace(name="road_grade", variant=None, fit=SimpleNamespace(chi2=310.0, x=np.zeros(3)),
                                flags=[], delta_bic=1.0, base_change=None)]

    monkeypatch.setattr(tyre_round, "fit_base", fake_fit_base)
    monkeypatch.setattr(tyre_round, "rank_key", lambda c: (bool(c.flags), -c.delta_bic))   # no noise test on stubs
    monkeypatch.setattr(tyre_round, "candidate_round", fake_round)
    monkeypatch.setattr(tyre_round, "least_squares", lambda problem, starts, seed: (None, np.full(1, 100.0), 1))
    monkeypatch.setattr(base_model, "judge_joint",
                        lambda cur, alone, joint, k, thr: (4700.0, 500.0, joint.chi2 < 400.0))
    cands, out, record = tyre_round.on_other_tyres(current, effects, ("A", "B"), list(tested), list(tested), 0, 2.0,
                                                   "box_complex", 100, lambda *_: None)
    assert [r["tire_model"] for r in record] == [t for t in registry.names("tire_models") if t != "gim"]
    sakai = record[[r["tire_model"] for r in record].index("sakai")]
    assert [(c["effect"], c["compared"]) for c in sakai["candidates"]] == [("friction_zone", True), ("road_grade", False)]
    others = [t for t in registry.names("tire_models") if t != "gim"]
    assert bases == others and "sakai" in others
    assert all(names == ["friction_zone", "road_grade"] for _, names in asked)   # the flagged drag is not asked
    new_zone = [c for c in out if c.name == "friction_zone"]
    assert len(new_zone) == 1 and new_zone[0] is not zone
    assert new_zone[0].base_change["tire_model"] == "sakai" and new_zone[0].delta_bic == 4700.0
    assert [c for c in out if c.name == "road_grade"] == [grade]        # at the noise, but earns nothing over sakai's base
    assert zone not in cands and new_zone[0] in cands
    monkeypatch.setattr(base_model, "judge_joint", lambda cur, alone, joint, k, thr: (10.0, 1.0, False))
    cands, out, _ = tyre_round.on_other_tyres(current, effects, ("A", "B"), list(tested), list(tested), 0, 2.0,
                                              "box_complex", 100, lambda *_: None)
    assert out == tested and cands == tested      # nothing passes: the round unchanged
    # run again (after a guard restart) with one memo: the other tyre models' fits are not made again,
    # and each candidate is judged from the round's own delta-BIC, not the one the pass before set
    monkeypatch.setattr(base_model, "judge_joint",
                        lambda cur, alone, joint, k, thr: (4700.0, 500.0, joint.chi2 < 400.0))
    bases.clear()
    asked.clear()
    memo = {}
    for _ in range(2):
        cands, out, record = tyre_round.on_other_tyres(current, effects, ("A", "B"), list(tested), list(tested), 0,
                                                       2.0, "box_complex", 100, lambda *_: None, memo)
        sakai = record[[r["tire_model"] for r in record].index("sakai")]
        assert sakai["candidates"][0]["delta_bic_effect_given_tyre_model"] == 3000.0
        assert [c.delta_bic for c in out if c.name == "friction_zone"] == [4700.0]
    assert bases == others and len(asked) == len(others)


def test_a_better_base_from_the_guard_rejudges_a_round_whose_best_is_at_the_noise(monkeypatch):
    """diagnosis.held_by_the_better_base on stubbed fits (delta_bic stubbed as the chi2 difference,
    the noise test as chi2 <= 350): where the guard's base refit improves chi2 by 7.3 and the round's
    best, unflagged, is at the noise and still beats the better base by more than the threshold, every
    fitted candidate's delta-BIC is lowered by what the better base changes in it (here the 7.3
    itself: the stub's evidence is the plain chi2 difference) and the round stands; where the best is
    flagged, above the noise, or no longer beats the better base, nothing changes and the round is
    run again (the behaviour before)."""
    from types import SimpleNamespace

    from workbench.loop import diagnosis

    monkeypatch.setattr(diagnosis, "delta_bic", lambda a, b: a.chi2 - b.chi2)
    monkeypatch.setattr(diagnosis, "is_the_noise", lambda fit: fit.chi2 <= 350.0)
    current, refitted = SimpleNamespace(chi2=45801.0), SimpleNamespace(chi2=45793.7)

    def round_(first_chi2=347.8, first_db=45453.2, flags=()):
        first = SimpleNamespace(fit=SimpleNamespace(chi2=first_chi2), delta_bic=first_db, flags=list(flags))
        rival = SimpleNamespace(fit=SimpleNamespace(chi2=3498.0), delta_bic=42303.0, flags=[])
        unfitted = SimpleNamespace(fit=None, delta_bic=float("-inf"), flags=[])
        return first, [first, rival, unfitted]

    first, tested = round_()
    assert diagnosis.held_by_the_better_base(first, tested, current, refitted, 2.0)
    assert [c.delta_bic for c in tested[:2]] == pytest.approx([45453.2 - 7.3, 42303.0 - 7.3], abs=1e-6)
    assert tested[2].delta_bic == float("-inf")
    for kw in ({"flags": ["at its bound"]}, {"first_chi2": 400.0}, {"first_db": 9.0}):
        first, tested = round_(**kw)
        before = [c.delta_bic for c in tested]
        assert not diagnosis.held_by_the_better_base(first, tested, current, refitted, 2.0)
        assert [c.delta_bic for c in tested] == before


def test_the_joint_step_prefers_an_unflagged_joint_variant(monkeypatch):
    """rounds.joint_round with the joint refit stubbed: where two variants of one effect pass
    the joint judgement and the one with the larger delta-BIC comes out flagged (the joint refit
    judges the flags again: at a bound), the unflagged one stands for the effect, so the effect can
    be kept. The numbers are the mismatch study's (spinning cars, Sakai-made data, car A's wheel 2
    locked: wheel 4 with the Sakai tyres 508.2 at the friction-ratio bound, wheel 2 507.4 within
    it). Checks the choice, not accuracy (the study measures that)."""
    from types import SimpleNamespace

    from workbench.loop import rounds

    def variant(name, chi2):
        return SimpleNamespace(name="locked_wheel", variant=name, vehicle="A", fit=SimpleNamespace(chi2=chi2),
                               flags=[], delta_bic=0.0, note=None, base_change=None, variant_cands=[],
                               other_variants=[])

    wheel4, wheel2 = variant("on A, wheel=4", 259.6), variant("on A, wheel=2", 261.2)
    wheel4.variant_cands = [wheel2]
    after = {"on A, wheel=4": (508.2, ["friction_ratio = 1.5 is at its bound [0, 1.5]"], 114.6),
             "on A, wheel=2": (507.4, [], 115.5)}

    def joint(current, v, seed, threshold, only):
        v.delta_bic, v.flags, chi2 = after[v.variant]
        v.base_change = {"change": "sakai tyre model", "chi2_before": v.fit.chi2, "chi2_after": chi2}
        return v.base_change

    monkeypatch.setattr(rounds, "with_effect_and_base_change", joint)
    monkeypatch.setattr(rounds, "rivals_on_the_change", lambda *a: None)
    tested, cands = [wheel4], [wheel4]
    rounds.joint_round(None, [(wheel4, None)], tested, cands, 0, 2.0, lambda *_: None)
    assert tested == [wheel2] and cands == [wheel2]
    assert wheel4 in wheel2.variant_cands and not wheel2.flags


def test_the_reports_words_follow_their_numbers(results):
    """Probe (session 29): report.md said "No candidate reached the threshold" for an `unexplained`
    verdict whose best candidate had delta-BIC 2981.8 (threshold 2); "the case's own model fits the
    observations to their stated noise" for a `none` reached by a tyre-model change (chi2/dof 1.96
    before); "no candidate was refitted" above a table of refits; "Round 2, against the model with :"
    when nothing was kept. Checked on every diagnosis of this file: each sentence against the numbers
    of its own diagnosis.json."""
    misfits = 0   # diagnoses whose base fit is not at the noise: the "could hide" branch is exercised
    for name, data in results.items():
        text, thr = data["_report"], data["delta_bic_threshold"]
        misfits += data["before"]["consistent_with_noise"] is False
        first = data["rounds"][0] if data["rounds"] else []
        best = first[0]["delta_bic"] if first else None
        if "No candidate reached the threshold" in text:
            assert best is None or best <= thr, (name, best)
        if best is not None and best > thr and not data["selected"] and data["residual_verdict"] == "unexplained" \
                and not data["ambiguous"]:
            assert "Candidates pass the threshold" in text, name
        assert "against the model with :" not in text, name
        refitted = any(c.get("chi2") is not None for rd in data["rounds"] for c in rd)
        assert ("no candidate was refitted" not in text) or not refitted, name
        if data["residual_verdict"] == "none" and data["before"]["consistent_with_noise"] is False:
            change = data["base_model"]["chosen"]["change"]
            assert "the case's own model does not fit" in text and change in text, name
        elif data["residual_verdict"] == "none":
            assert "the case's own model fits the observations to their stated noise" in text, name
        # session 35's probe: "the 44.1 of chi2 the noise test leaves room for" beside a base chi2 of 395 for a
        # limit of 201 (room a fit at the noise has), and "BIC = chi2 + k ln n" above effective-size numbers
        if "leaves room for" in text:
            assert data["before"]["consistent_with_noise"], name
        if refitted:
            assert "BIC = chi2_eff + k ln n_eff" in text and "BIC = chi2 + k ln n;" not in text, name
    assert misfits >= 1, "no diagnosis here has a base fit above its noise: the room check tests nothing"


def test_a_share_absorbed_below_one_never_reads_100_percent():
    """Session 33's probe: 99.95 % absorbed printed "100.0 %" in report.md, which says the base model
    mimics all of the signature. Shares are rounded down to 0.1 (exactly 1 is 100.0; 0.999, whose
    binary value lies just below, still 99.9)."""
    from workbench.loop.diagnosis_report import _share

    assert [_share(x) for x in (0.99951, 0.999, 1.0, 0.5, 0.9499)] == ["99.9", "99.9", "100.0", "50.0", "94.9"]


def test_an_event_soon_after_the_impact_is_not_at_its_bound():
    """Session 41's probe: a curb strike at 0.15 s (data made with it on B; refitted at 0.146 s, delta-BIC
    1340, the best of its round) was flagged "at its bound [0, 20]", since 1 % of the range is 0.2 s, and a
    wrong effect was kept. An event time is resolved to one integration step (the case's dt, 0.01 s here):
    a strike at 0.15 s is not flagged; one at 0.005 s, within a step of the impact, still is."""
    from workbench.fit.objective import CaseProblem
    from workbench.loop.candidates import Candidate, fit_flags
    from workbench.loop.refit import ModelFit, with_effect

    case = load_case(SPIN)
    base = CaseProblem(case, "gim", "wls")
    xb = np.array([case.truth[n] for n in base.names])
    current = ModelFit(case, base, xb, base.residuals(xb[None, :])[0], 0)
    strike = registry.load("effects", "curb_strike")
    c2, added = with_effect(case, strike, vehicle="B")
    problem = CaseProblem(c2, "gim", "wls")
    c = Candidate(strike, case=c2, added=added, problem=problem, vehicle="B")
    free = [n.split(".", 1)[1] for n in added.free]

    def flags_at(t):
        x = np.concatenate([xb, [{"time_s": t, "delta_v_kmh": 6.0, "direction_deg": 180.0}.get(n, 0.02) for n in free]])
        c.fit = ModelFit(c2, problem, x, problem.residuals(x[None, :])[0], 0, [added])
        return [f for f in fit_flags(current, c) if "at its bound" in f]

    assert case.dt == 0.01
    assert flags_at(0.15) == []
    assert any(f.startswith("time_s") for f in flags_at(0.005))


def test_an_event_before_the_first_tracked_sample_is_not_kept():
    """The review of session 41's change: with the early-event bound at one step, a curb strike that ends
    before a car's first tracked sample (no observation between the impact and it) is what a wrong impact
    outcome looks like, and nothing else kept it out. Flagged where it ends (time_s + duration_s) before the
    first sample of every car it acts on; not where the pulse reaches past it. The reference: the case's own
    first sample times (synth at 10 Hz: 0.1 s)."""
    from workbench.fit.objective import CaseProblem
    from workbench.loop.candidates import Candidate
    from workbench.loop.flags import unseen_event
    from workbench.loop.refit import ModelFit, with_effect

    syn = make_synthetic(load_case(SPIN), [], *NOISE, 10.0, seed=3)
    tr = syn.case.observations.trajectory
    first = float(np.min(tr.t[tr.vehicle == "B"]))
    assert first == pytest.approx(0.1)
    base = CaseProblem(syn.case, "gim", "wls")
    xb = np.array([syn.case.truth[n] for n in base.names])
    current = ModelFit(syn.case, base, xb, base.residuals(xb[None, :])[0], 0)
    strike = registry.load("effects", "curb_strike")
    c2, added = with_effect(syn.case, strike, vehicle="B")
    problem = CaseProblem(c2, "gim", "wls")
    c = Candidate(strike, case=c2, added=added, problem=problem, vehicle="B")
    free = [n.split(".", 1)[1] for n in added.free]
    duration = added.decl.params["duration_s"] if "duration_s" not in free else 0.05

    def at(t):
        c.fit = ModelFit(c2, problem, np.concatenate([xb, [{"time_s": t, "delta_v_kmh": 6.0}.get(n, duration if n ==
                         "duration_s" else 180.0) for n in free]]), np.zeros(1), 0, [added])
        return unseen_event(current, c)

    assert at(first - duration - 0.01) and "before the first tracked sample of B" in at(first - duration - 0.01)[0]
    assert at(first - duration + 0.01) == [] and at(0.15) == []
