"""What the registry checks of a plugin beyond its shape (session 41's third-party plugin probe).

Each test builds a plugin from a built-in one with one field broken (dataclasses.replace) and checks
the rule docs/interface.md ("Plugins") and docs/effects.md state for it: refused at load with the
field named, or, where a rule is a warning, warned. The reference for "what should happen" is the
contract text; the broken plugins are the probe's own cases.
"""

from __future__ import annotations

import dataclasses
import json
from importlib.metadata import EntryPoint

import numba
import pytest

from workbench import registry
from workbench.errors import InputError


def _grade():
    return registry.load("effects", "road_grade")


def test_an_effect_name_that_is_no_case_id_and_diagnosis_fields_that_miss_its_parameters_are_refused():
    """A dotted name (`acme.wind`: every diagnosis then failed with KeyError 'wind.force_n'), a misspelt
    parameter in `null` / `fit_starts` / `fit_fixed` (dropped without a word: the refit started elsewhere),
    a start outside the bounds, a reversed plausible range (every fit flagged: never kept) and a
    fractional default of a whole parameter: each is a contract problem naming the field. The built-in
    effects have none (the rule does not refuse what the library ships)."""
    g = _grade()
    assert all(registry.contract_problems("effects", registry.load("effects", n)) == []
               for n in registry.names("effects"))
    cases = {
        "its name 'acme.wind' is no valid effect id": dataclasses.replace(g, name="acme.wind"),
        "its null names 'grade_percnt'": dataclasses.replace(g, null={"grade_percnt": 0.0}),
        "its fit_starts[0] names 'directon_deg'": dataclasses.replace(g, fit_starts=({"directon_deg": 30.0},)),
        "its fit_starts[0] gives 'grade_percent'": dataclasses.replace(g, fit_starts=({"grade_percent": 1e6},)),
        "its fit_fixed names 'density'": dataclasses.replace(g, fit_fixed=("density",)),
    }
    for said, effect in cases.items():
        problems = registry.contract_problems("effects", effect)
        assert any(p.startswith(said) for p in problems), (said, problems)
    p0 = g.params[0]
    reversed_range = dataclasses.replace(g, params=(dataclasses.replace(p0, plausible=(p0.bounds[1], p0.bounds[0])),)
                                         + g.params[1:])
    assert any("plausible range" in p for p in registry.contract_problems("effects", reversed_range))
    fractional = dataclasses.replace(g, params=(dataclasses.replace(p0, whole=True, default=0.5),) + g.params[1:])
    assert any("is whole" in p for p in registry.contract_problems("effects", fractional))


def test_a_parameter_whose_name_and_unit_disagree_about_its_conversion_is_warned():
    """pack gets values in SI by the name's suffix, not by the unit (docs/effects.md): a `heading` in deg
    reaches it in degrees, an `x_deg` in m multiplied by pi/180. Each is one warning naming the parameter;
    the built-in effects give none."""
    g = _grade()
    assert all(registry._unit_warnings(registry.load("effects", n)) == [] for n in registry.names("effects"))
    p0, p1 = g.params[0], g.params[1]
    odd = dataclasses.replace(g, params=(dataclasses.replace(p0, name="x_deg", unit="m"),
                                         dataclasses.replace(p1, name="heading", unit="deg")) + g.params[2:])
    w = registry._unit_warnings(odd)
    assert len(w) == 2 and "'x_deg' is declared in 'm' but reaches pack multiplied by 0.0174533" in w[0], w
    assert "'heading' is declared in 'deg' but reaches pack unconverted" in w[1], w


def test_an_impact_models_unknown_quantity_is_refused():
    """A misspelt `quantity` passed the load check and a case using the model was exit 1 (KeyError)."""
    ish = registry.load("impact_models", "ishikawa")
    p = next(q for q in ish.params if q.quantity)
    bad = dataclasses.replace(ish, params=tuple(dataclasses.replace(q, quantity=q.quantity + "_typo") if q is p else q
                                                for q in ish.params))
    problems = registry.contract_problems("impact_models", bad)
    assert any(f"declares the quantity '{p.quantity}_typo'" in q for q in problems), problems


def test_a_tyre_force_compiled_for_another_signature_only_is_refused():
    """A force compiled by its plugin for a float32 parameter array only passed (the plain-Python grid ran
    fine) and `tire-curves` was then exit 1 in numba's words. One compiled call as the plots make it is the
    check; the built-in Gim force (compiled for the kernel's types) passes it."""
    from tire_models import gim

    @numba.njit("UniTuple(float64, 2)(float64, float64, float64, float64, float64, float32[:])")
    def f32(s, tan_a, fz, mu, v_slip, p):   # mu F_z m / (1 + m) against the slip vector (s, tan_a) of size m
        m = (s * s + tan_a * tan_a) ** 0.5
        return (0.0, 0.0) if m == 0.0 else (-mu * fz * s / (1.0 + m), -mu * fz * tan_a / (1.0 + m))

    model = dataclasses.replace(gim.MODEL, name="f32", force=f32)
    problems = registry.contract_problems("tire_models", model)
    assert any("is compiled for" in q and "not for (s, tan_a, fz, mu, v_slip: float64" in q for q in problems), problems
    from numba import types

    gim.MODEL.force.compile((types.float64,) * 5 + (types.float64[::1],))   # so the check takes the new branch
    assert gim.MODEL.force.signatures and registry.contract_problems("tire_models", gim.MODEL) == []


def test_a_broken_effect_is_left_out_of_the_diagnosis_with_a_note(fake_group, monkeypatch):
    """One broken third-party effect (here bounds None: refused by the registry with InputError) ended
    every `workbench diagnose` after the base fit, exit 2, whatever the case. Now it is a note and every
    other effect is still a candidate."""
    import sys
    import types

    from workbench.cases.case import load_case
    from workbench.loop.candidates import candidate_effects
    from workbench.params import ParamSpec

    g = _grade()
    mod = types.ModuleType("probe_broken_effect")
    mod.EFFECT = dataclasses.replace(g, name="nob", params=(ParamSpec("force_n", "N", 0.0, None, "a force"),))
    monkeypatch.setitem(sys.modules, "probe_broken_effect", mod)
    real = [e for kind in registry.KINDS.values() for e in registry.entry_points(group=kind)]
    fake_group(real + [EntryPoint("nob", "probe_broken_effect:EFFECT", "workbench.effects")])
    from pathlib import Path

    case = load_case(Path(__file__).resolve().parents[1] / "experiments" / "cases" / "front-to-rear.toml")
    effects, notes = candidate_effects(case, set())
    assert "nob" not in [e.name for e in effects] and "road_grade" in [e.name for e in effects]
    assert any(n.startswith("`nob` is registered but does not load") for n in notes), notes


def test_a_check_options_that_raises_is_the_estimators_fault_named():
    """An estimator's `check_options` raising a KeyError was exit 1 naming neither the estimator nor its
    options; now an EstimatorFault (exit 1) naming both. InputError stays the user's problem (exit 2)."""
    from estimators import EstimatorFault, option_problems

    class Est:
        name, description, options = "bad_check", "", ()

        @staticmethod
        def check_options(options, dim):
            return options["nonexistent"]

    with pytest.raises(EstimatorFault, match=r"estimator 'bad_check' raised KeyError checking its options \{'a': 1\}"):
        option_problems("bad_check", Est(), {"a": 1}, [10])

    class Strict(Est):
        @staticmethod
        def check_options(options, dim):
            raise InputError("a: must be 2", key="estimator_options.strict.a")

    assert option_problems("strict", Strict(), {"a": 1}, [10])


def test_other_distributions_plugins_are_recorded_and_a_resume_under_another_version_is_warned(
        tmp_path, monkeypatch, capsys):
    """Rows of two versions of a third-party plugin were pooled on --resume without a word: settings.json
    recorded only the workbench's own version and commit. A distribution 'wbextra' (a dist-info on sys.path
    registering a tyre model) is recorded by name and version in settings.json and in provenance; a resume
    once it is at another version is the warning that names both versions (not a refusal: as for another
    workbench commit)."""
    from workbench.provenance import provenance
    from workbench.studies.settings import check_and_record

    def install(version):
        info = tmp_path / "site" / "wbextra.dist-info"
        info.mkdir(parents=True, exist_ok=True)
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: wbextra\nVersion: {version}\n")
        (info / "entry_points.txt").write_text("[workbench.tire_models]\nextra_tyre = tire_models.gim:MODEL\n")
        registry._registered.cache_clear()

    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    try:
        install("0.1")
        assert registry.plugin_distributions()["wbextra"] == "0.1"   # (beside any other installed plugin)
        assert provenance(None)["plugins"]["wbextra"] == "0.1"
        out = tmp_path / "out"
        out.mkdir()
        check_and_record(out, "run", {"a": 1}, {}, tmp_path, rows=False)
        assert json.loads((out / "settings.json").read_text())["code"]["plugins"]["wbextra"] == "0.1"
        capsys.readouterr()
        install("0.2")
        check_and_record(out, "run", {"a": 1}, {}, tmp_path, rows=True)
        err = capsys.readouterr().err
        assert "third-party plugins: " in err and "wbextra 0.1" in err and "wbextra 0.2 here" in err, err
    finally:
        registry._registered.cache_clear()
        registry.load.cache_clear()
