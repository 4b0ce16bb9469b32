"""The plugin registry: entry points, duplicate refusal, helpful unknown-name errors."""

from importlib.metadata import EntryPoint

import pytest

from workbench import registry
from workbench.errors import InputError


def test_the_three_seed_tyre_models_are_registered():
    """docs/interface.md: registered names others rely on."""
    assert {"sakai", "modified_sakai", "gim"} <= set(registry.names("tire_models"))


def test_duplicate_name_is_refused(fake_group):
    """Two distributions registering one name in one group: refused when that name is asked for,
    naming both targets (exit 2); the other plugins of the kind still load (session 27: the clash
    made every command of the kind exit 1, `--tire sakai` too)."""
    g = "workbench.tire_models"
    fake_group([EntryPoint("gim", "pkg_a:MODEL", g), EntryPoint("gim", "pkg_b:MODEL", g),
                EntryPoint("sakai", "tire_models.sakai:MODEL", g)])
    assert registry.names("tire_models") == ["gim", "sakai"]
    with pytest.raises(InputError, match=r"two installed distributions register the tire model 'gim' "
                                         r"\(pkg_a:MODEL and pkg_b:MODEL\)"):
        registry.load("tire_models", "gim")
    assert registry.load("tire_models", "sakai").name == "sakai"


def test_unknown_name_lists_near_matches():
    """A typo gets the nearest registered names and the full list, as an InputError (exit 2)."""
    with pytest.raises(InputError, match=r"unknown tire model 'gimm'; did you mean 'gim'\?"):
        registry.load("tire_models", "gimm")


def test_plugin_name_must_match_entry_point(fake_group):
    """An entry point whose object carries another name is a packaging error, said plainly."""
    g = "workbench.tire_models"
    fake_group([EntryPoint("other", "tire_models.gim:MODEL", g)])
    with pytest.raises(InputError, match="it is named 'gim', and the entry-point name and the plugin's name must agree"):
        registry.load("tire_models", "other")


def test_a_plugin_that_cannot_be_imported_is_named_and_hides_no_other(fake_group, capsys):
    """Probe (session 26): one installed plugin whose module fails to import made `workbench plugins`
    (and every command) exit 1 with a bare ModuleNotFoundError, listing nothing. Now loading it is
    exit 2 naming the plugin, its entry point and the import error; `workbench plugins` lists every
    other plugin and names the broken one on stderr, exit 2."""
    from workbench.cli import main

    g = "workbench.tire_models"
    fake_group([EntryPoint("gim", "tire_models.gim:MODEL", g), EntryPoint("broken", "no_such_module_xyz:MODEL", g)])
    with pytest.raises(InputError, match=r"tire model plugin 'broken' \(no_such_module_xyz:MODEL\) cannot be loaded: "
                                         r"ModuleNotFoundError: No module named 'no_such_module_xyz'"):
        registry.load("tire_models", "broken")
    assert registry.load("tire_models", "gim").name == "gim"
    assert main(["plugins"]) == 2
    cap = capsys.readouterr()
    assert "tire_model gim " in cap.out and "tire_model broken  (cannot be loaded)" in cap.out
    assert "workbench plugins: error: tire model plugin 'broken'" in cap.err



def test_plugins_of_the_wrong_shape_are_named_with_the_rule_they_break(fake_group, monkeypatch, capsys):
    """Session 27's plugin probe: a tyre model whose force is plain Python, or whose params are not
    ParamSpecs, failed deep in a command (AttributeError, or 20 lines of numba, exit 1); an impact
    model's parameter named 'A.friction' took car A's tyre friction without a word; an empty
    description made `workbench plugins` exit 1 (IndexError), and `plugins --json` said 0 with a
    plugin that cannot be loaded. Now each is exit 2 naming the plugin and the rule (CONTRACT)."""
    import dataclasses
    import sys
    import types

    from tire_models import gim
    from workbench.cli import main
    from workbench.params import ParamSpec

    mod = types.ModuleType("probe_plugins_xyz")
    mod.PLAIN = dataclasses.replace(gim.MODEL, name="plain", force=gim.force.py_func)
    mod.NOSPEC = dataclasses.replace(gim.MODEL, name="nospec", params=({"name": "c_s"},))
    mod.QUIET = dataclasses.replace(gim.MODEL, name="quiet", description="")
    ishikawa = registry.load("impact_models", "ishikawa")
    mod.DOTTED = dataclasses.replace(ishikawa, name="dotted", params=(ParamSpec("A.friction", "-", 0.2, (0.0, 1.0),
                                                                                "a clash"),))
    # session 29's probe: parameters named as the case table's own keys could never be written
    mod.CENTRED = dataclasses.replace(ishikawa, name="centred", params=(ParamSpec("x", "m", 0.0, (-1.0, 1.0), "a clash"),))
    grade = registry.load("effects", "road_grade")
    mod.OWNED = dataclasses.replace(grade, name="owned", params=grade.params + (ParamSpec("vehicle", "-", 1.0,
                                                                                           (0.0, 2.0), "a clash"),))
    import numba

    @numba.njit
    def five(phase, t, state, ctx, p):   # one argument short of HOOK_SIG: the shared kernel failed to compile
        pass

    mod.FIVE = dataclasses.replace(grade, name="five", hook=five)
    monkeypatch.setitem(sys.modules, "probe_plugins_xyz", mod)
    g, gi = "workbench.tire_models", "workbench.impact_models"
    fake_group([EntryPoint(n, f"probe_plugins_xyz:{n.upper()}", g) for n in ("plain", "nospec", "quiet")]
               + [EntryPoint(n, f"probe_plugins_xyz:{n.upper()}", gi) for n in ("dotted", "centred")]
               + [EntryPoint(n, f"probe_plugins_xyz:{n.upper()}", "workbench.effects") for n in ("owned", "five")])
    for kind, name, rule in (("tire_models", "plain", "its force is not a @numba.njit function"),
                             ("tire_models", "nospec", "its params is not a tuple of workbench.params.ParamSpec"),
                             ("impact_models", "dotted", "its parameter 'A.friction' has a dot in its name"),
                             ("impact_models", "centred", "its parameter 'x' has the name of a key of the case's "
                                                          "[impact] table itself"),
                             ("effects", "owned", "its parameter 'vehicle' has the name of a key of the case's "
                                                  "[[effects]] table itself"),
                             ("effects", "five", "its hook takes 5 arguments, not the 6 of workbench.effects.HOOK_SIG")):
        with pytest.raises(InputError, match="breaks the plugin contract") as exc:
            registry.load(kind, name)
        assert rule in str(exc.value), exc.value
    assert registry.load("tire_models", "quiet").description == ""
    assert main(["plugins"]) == 2
    cap = capsys.readouterr()
    assert "tire_model quiet  \n" in cap.out and "tire_model plain  (cannot be loaded)" in cap.out
    assert main(["plugins", "--json"]) == 2
    assert "workbench plugins: error: tire model plugin 'plain'" in capsys.readouterr().err


def test_unreadable_entry_points_are_an_input_error(monkeypatch):
    """A malformed entry_points.txt of any installed distribution made every command exit 1 with
    importlib's TypeError. Now exit 2 saying so."""
    registry._registered.cache_clear()
    registry.load.cache_clear()

    def broken(group):
        raise TypeError("Pair.__new__() missing 1 required positional argument: 'value'")

    monkeypatch.setattr(registry, "entry_points", broken)
    try:
        with pytest.raises(InputError, match="an entry_points.txt is malformed"):
            registry.names("tire_models")
    finally:
        registry._registered.cache_clear()
        registry.load.cache_clear()


def test_a_tyre_force_that_is_not_finite_or_does_not_oppose_the_slip_is_refused(fake_group, monkeypatch):
    """Session 27's plugin probe: a tyre model whose force returned inf stopped both cars after
    0.08 s (the kernel's low-speed cap clipped it) and one whose force pushed forwards ran, both
    with exit 0. On loading, the force's plain-Python function is called on a small grid (nothing
    compiled) against the conformance rules (tests/test_tire_conformance.py): finite, within
    mu F_z, fx <= 0, fy tan_a <= 0; the built-in models pass them."""
    import dataclasses
    import math
    import sys
    import types

    import numba

    from tire_models import gim

    def infinite(s, tan_a, fz, mu, v_slip, p):
        return math.inf, 0.0

    def forwards(s, tan_a, fz, mu, v_slip, p):
        fx, fy = gim.force.py_func(s, tan_a, fz, mu, v_slip, p)
        return -fx, fy

    mod = types.ModuleType("probe_forces_xyz")
    mod.INF = dataclasses.replace(gim.MODEL, name="inf", force=numba.njit(infinite))
    mod.FWD = dataclasses.replace(gim.MODEL, name="fwd", force=numba.njit(forwards))
    monkeypatch.setitem(sys.modules, "probe_forces_xyz", mod)
    g = "workbench.tire_models"
    fake_group([EntryPoint("inf", "probe_forces_xyz:INF", g), EntryPoint("fwd", "probe_forces_xyz:FWD", g),
                EntryPoint("gim", "tire_models.gim:MODEL", g)])
    with pytest.raises(InputError, match=r"its force is not finite at s = 0, tan_a = -1"):
        registry.load("tire_models", "inf")
    with pytest.raises(InputError, match=r"does not oppose the slip at s = 0.05, tan_a = -1, F_z = 2000 N"):
        registry.load("tire_models", "fwd")
    assert registry.load("tire_models", "gim").name == "gim"


def test_an_effects_pack_and_requires_are_checked(fake_group, monkeypatch, tmp_path):
    """Session 30: an effect's ``pack``, ``n_packed`` and ``requires`` were not checked at load. A
    misspelt ``requires`` met an AttributeError inside a command, and a pack that returns another
    number of values than its ``n_packed`` a reshape ValueError (exit 1) at the first evaluation.
    Now the first three are refused at load with the rule they break, and a pack's wrong output is an
    InputError naming the plugin (checked on the real road_grade with its pack replaced)."""
    import dataclasses
    import sys
    import types

    import numpy as np

    from workbench.cases.case import load_case
    from workbench.physics.model import CaseModel

    grade = registry.load("effects", "road_grade")
    mod = types.ModuleType("probe_packs_xyz")
    mod.NOPACK = dataclasses.replace(grade, name="nopack", pack=None)
    mod.NEGATIVE = dataclasses.replace(grade, name="negative", n_packed=-1)
    mod.MISSPELT = dataclasses.replace(grade, name="misspelt", requires=("cg_hieght",))
    mod.CRUSHED = dataclasses.replace(registry.load("impact_models", "crash3"), name="crushed", requires=("crash",))
    monkeypatch.setitem(sys.modules, "probe_packs_xyz", mod)
    g = "workbench.effects"
    fake_group([EntryPoint(n, f"probe_packs_xyz:{n.upper()}", g) for n in ("nopack", "negative", "misspelt")]
               + [EntryPoint("crushed", "probe_packs_xyz:CRUSHED", "workbench.impact_models")])
    with pytest.raises(InputError, match="its requires names 'crash', which is no vehicle attribute; did you mean 'crush'"):
        registry.load("impact_models", "crushed")
    for name, rule in (("nopack", "its pack is not a function pack(values, vehicle, gravity)"),
                       ("negative", "its n_packed is not a whole number >= 0"),
                       ("misspelt", "its requires names 'cg_hieght', which is no vehicle attribute; did you "
                                    "mean 'cg_height'?")):
        with pytest.raises(InputError, match="breaks the plugin contract") as exc:
            registry.load("effects", name)
        assert rule in str(exc.value), exc.value
    monkeypatch.undo()
    registry._registered.cache_clear()
    registry.load.cache_clear()

    from pathlib import Path

    case_file = Path(__file__).resolve().parents[1] / "experiments" / "cases" / "diagnosis" / "intersection-spin.toml"
    (tmp_path / "case.toml").write_text(case_file.read_text() + '\n[[effects]]\nname = "road_grade"\ngrade_percent = 4.0\n')
    model = CaseModel(load_case(tmp_path / "case.toml"))   # the spin case names no other file
    effect, cols = model.effects[0]
    v = model.value_matrix(model.x0[None].repeat(3, axis=0))
    assert model.effect_params(v).shape == (2 * 3, model.packed_width)      # the real pack: accepted
    short = dataclasses.replace(effect, pack=lambda values, vehicle, gravity: np.zeros((3, effect.n_packed - 1)))
    model.effects[0] = (short, cols)
    with pytest.raises(InputError, match=r"effect plugin 'road_grade': its pack returned \d+ values for 3 "
                                         r"candidates, not n_packed = \d+ per candidate \(vehicle A\)"):
        model.effect_params(v)
    nan = dataclasses.replace(effect, pack=lambda values, vehicle, gravity: np.full((3, effect.n_packed), np.nan))
    model.effects[0] = (nan, cols)
    with pytest.raises(InputError, match="non-finite values for parameters inside their declared ranges"):
        model.effect_params(v)

    def misspelt(values, vehicle, gravity):   # session 39's probe: `failed: KeyError: 'Force'`, no plugin named
        return values["Force"]

    model.effects[0] = (dataclasses.replace(effect, pack=misspelt), cols)
    with pytest.raises(RuntimeError, match=r"effect plugin 'road_grade': its pack raised KeyError: 'Force' \(vehicle A\)"):
        model.effect_params(v)


def test_a_duck_typed_plugin_or_a_hook_that_does_not_compile_is_refused_at_load(fake_group, monkeypatch):
    """Session 32's plugin probe: (1) an object with every attribute CONTRACT listed, but not an Effect
    (or a TireModel), loaded and then failed with AttributeError (`requires`, `defaults`), exit 1
    unnamed: a tyre model, effect or impact model must be of its kind's type. (2) An effect whose hook
    body does not compile (an undefined name, @njit without a signature) loaded, joined the kernel
    every registered effect shares and broke every case with any effect, built-in ones too: the hook
    is now compiled for HOOK_SIG at load, and the failure names the cause (numba's own line)."""
    import dataclasses
    import sys
    import types

    import numba

    mod = types.ModuleType("probe_plugins_duck")
    grade = registry.load("effects", "road_grade")
    mod.DUCK = types.SimpleNamespace(**{f.name: getattr(grade, f.name) for f in dataclasses.fields(grade)
                                        if f.name != "requires"} | {"name": "duck"})

    @numba.njit
    def body(phase, t, state, ctx, p, off):
        ctx[0] += undefined_name_in_a_hook * p[off]  # noqa: F821 - the defect under test

    mod.BODY = dataclasses.replace(grade, name="body", hook=body)
    monkeypatch.setitem(sys.modules, "probe_plugins_duck", mod)
    fake_group([EntryPoint(n, f"probe_plugins_duck:{n.upper()}", "workbench.effects") for n in ("duck", "body")])
    for name, rule in (("duck", "it is a SimpleNamespace, not a workbench.effects.Effect"),
                       ("body", "its hook does not compile as workbench.effects.HOOK_SIG (TypingError): NameError: "
                                "name 'undefined_name_in_a_hook' is not defined")):
        with pytest.raises(InputError, match="breaks the plugin contract") as exc:
            registry.load("effects", name)
        assert rule in str(exc.value), exc.value


def test_a_default_outside_its_own_valid_range_is_refused_at_load(fake_group, monkeypatch):
    """Session 34's probe: an effect or impact model whose declared default lies outside its own bounds
    (a restitution of 3.0 in [0, 1], a force of 500 N in [-100, 100]) loaded, `plugins` listed it, and a
    case that did not write the parameter ran with it and a 'plausible range' warning, where the same
    value written in the case is exit 2. Now the contract refuses it, naming the parameter."""
    import dataclasses
    import sys
    import types

    from workbench.params import ParamSpec

    grade = registry.load("effects", "road_grade")
    ish = registry.load("impact_models", "ishikawa")
    mod = types.ModuleType("probe_defaults_xyz")
    mod.STEEP = dataclasses.replace(grade, name="steep", params=(
        dataclasses.replace(grade.params[0], default=45.0),) + grade.params[1:])
    mod.BOUNCY = dataclasses.replace(ish, name="bouncy", params=(
        ParamSpec("e_n", "-", 3.0, (0.0, 1.0), "normal restitution"),) + ish.params[1:])
    monkeypatch.setitem(sys.modules, "probe_defaults_xyz", mod)
    fake_group([EntryPoint("steep", "probe_defaults_xyz:STEEP", "workbench.effects"),
                EntryPoint("bouncy", "probe_defaults_xyz:BOUNCY", "workbench.impact_models")])
    for kind, name, rule in (("effects", "steep", "its parameter 'grade_percent' has the default 45.0, outside its own "
                                                  "valid range [-30, 30]"),
                             ("impact_models", "bouncy", "its parameter 'e_n' has the default 3.0, outside its own "
                                                         "valid range [0, 1]")):
        with pytest.raises(InputError, match="breaks the plugin contract") as exc:
            registry.load(kind, name)
        assert rule in str(exc.value), exc.value


def test_a_tyre_force_that_runs_in_python_but_does_not_compile_is_refused_at_load(fake_group, monkeypatch):
    """Session 34's probe: a tyre force calling a plain-Python helper passes the load-time grid (it
    runs through py_func), so `plugins` listed it as fine, and `tire-curves` then failed with exit 1 in
    numba's words without the plugin's name. The force is now compiled at load for the kernel's argument
    types, as an effect's hook is, and the refusal names numba's cause line."""
    import dataclasses
    import sys
    import types

    import numba

    from tire_models import gim

    def helper(x):   # plain Python: numba cannot call it
        return -x

    @numba.njit
    def uncompilable(s, tan_a, fz, mu, v_slip, p):
        return helper(0.5 * mu * fz * s), helper(0.5 * mu * fz * tan_a)   # within mu F_z on the load grid

    assert uncompilable.py_func(0.2, 0.1, 4000.0, 0.8, 1.0, None) == (-320.0, -160.0)   # it runs in Python
    mod = types.ModuleType("probe_tyres_uncompilable")
    mod.MODEL = dataclasses.replace(registry.load("tire_models", "gim"), name="uncompilable", force=uncompilable)
    monkeypatch.setitem(sys.modules, "probe_tyres_uncompilable", mod)
    fake_group([EntryPoint("uncompilable", "probe_tyres_uncompilable:MODEL", "workbench.tire_models")])
    with pytest.raises(InputError, match="breaks the plugin contract") as exc:
        registry.load("tire_models", "uncompilable")
    assert "its force does not compile for (s, tan_a, fz, mu, v_slip: float64, p: float64 array) (TypingError): " \
           "Untyped global name 'helper'" in str(exc.value), exc.value
    real = dataclasses.replace(mod.MODEL, name="gim", force=gim.force)
    assert registry.contract_problems("tire_models", real) == [] and gim.force.signatures   # a built-in passes


def test_a_tyre_force_that_raises_or_is_not_finite_mid_run_is_named(fake_group, monkeypatch, capsys, tmp_path):
    """Session 32's plugin probe: a tyre force that raises, or returns NaN, only at states the load-time
    grid does not sample (here axle loads between 4.5 and 7 kN, which the case's axles carry; the grid uses
    2, 4 and 8 kN) gave `failed: ValueError:
    tyre blew up` with no name, or exit 2 blaming the case alone. The fault now names the plugins
    compiled into the run (exit 1), and the divergence names the tyre model as the other cause."""
    import dataclasses
    import sys
    import types
    from pathlib import Path

    import numba

    from tire_models import gim
    from workbench.cli import main

    import numpy as np

    @numba.njit
    def raiser(s, tan_a, fz, mu, v_slip, p):
        if 4500.0 < fz < 7000.0:
            raise ValueError("tyre blew up")
        return gim.force(s, tan_a, fz, mu, v_slip, p)

    @numba.njit
    def nan_force(s, tan_a, fz, mu, v_slip, p):
        if 4500.0 < fz < 7000.0:
            return np.nan, np.nan
        return gim.force(s, tan_a, fz, mu, v_slip, p)

    mod = types.ModuleType("probe_plugins_midrun")
    mod.RAISER = dataclasses.replace(gim.MODEL, name="raiser", force=raiser)
    mod.NANTYRE = dataclasses.replace(gim.MODEL, name="nantyre", force=nan_force)
    monkeypatch.setitem(sys.modules, "probe_plugins_midrun", mod)
    real = [e for g in ("workbench.impact_models", "workbench.effects", "workbench.estimators")
            for e in registry.entry_points(group=g)]   # the installed ones, beside the two tyre models
    fake_group(real + [EntryPoint(n, f"probe_plugins_midrun:{n.upper()}", "workbench.tire_models")
                       for n in ("raiser", "nantyre")])
    case = Path(__file__).resolve().parents[1] / "experiments" / "cases" / "front-to-rear.toml"
    assert main(["simulate", str(case), "--tire", "raiser", "--out", str(tmp_path / "a")]) == 1
    err = capsys.readouterr().err
    assert "ValueError raised inside the compiled simulation, which runs tyre model 'raiser'" in err, err
    assert "tyre blew up" in err and "Traceback" not in err
    assert main(["simulate", str(case), "--tire", "nantyre", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "diverged" in err and "or a plugin compiled into the run gives a force that is not finite" in err, err
    assert "(tyre model 'nantyre', impact model 'ishikawa')" in err, err
    # `estimate` (the answer's run diverged): said as a divergence with the plugin as a cause, not only
    # as a car that "never comes to rest ... check friction and slip ratios"
    assert main(["estimate", str(case), "--tire", "nantyre", "--max-evals", "100", "--out", str(tmp_path / "c")]) == 0
    err = capsys.readouterr().err
    # ... naming the plugins as the error does (checks.plugin_cause, one wording: session 33's review)
    assert "its run diverged (non-finite positions)" in err and "(tyre model 'nantyre'" in err, err


@pytest.fixture
def on_path(tmp_path, monkeypatch):
    """Put a distribution NAME with an entry_points.txt of TEXT on sys.path (a dist-info folder, as an
    installed one is found); returns its entry_points.txt. The registry's caches are cleared around it."""

    def install(name: str, text: str):
        info = tmp_path / f"{name}-0.1.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
        (info / "entry_points.txt").write_text(text)
        monkeypatch.syspath_prepend(str(tmp_path))
        registry._registered.cache_clear()
        registry.load.cache_clear()
        return info / "entry_points.txt"

    yield install
    monkeypatch.undo()
    registry._registered.cache_clear()
    registry.load.cache_clear()


def test_a_malformed_entry_points_file_is_named_with_its_distribution(on_path):
    """Session 34's probe: a distribution whose entry_points.txt has a line without '=' made every
    plugin lookup fail with exit 2 naming neither the file nor the distribution (importlib says
    neither). A distribution 'mal' on sys.path with such a file: the message names it and its file."""
    file = on_path("mal", "[workbench.tire_models]\nfoo bar\n")
    with pytest.raises(InputError) as exc:
        registry.names("tire_models")
    assert f"malformed entry_points.txt of mal ({file})" in str(exc.value), exc.value


def test_a_name_two_distributions_register_names_both_distributions(on_path):
    """Session 34's probe: the refusal of a name two distributions register gave both targets but not
    the distributions, which is what a user uninstalls. A distribution 'dupl' on sys.path registering
    the tyre model 'gim': the message names dupl and this project's distribution."""
    on_path("dupl", "[workbench.tire_models]\ngim = tire_models.sakai:MODEL\n")
    with pytest.raises(InputError) as exc:
        registry.load("tire_models", "gim")
    assert "tire_models.sakai:MODEL of dupl" in str(exc.value), exc.value
    assert "tire_models.gim:MODEL of accident-workbench" in str(exc.value), exc.value


def test_a_tyre_models_and_an_estimators_declarations_and_a_force_driving_at_mid_slip_are_refused(fake_group,
                                                                                                  monkeypatch):
    """Session 39's plugin probe: a tyre parameter's default outside its bounds, reversed bounds (no written value
    could pass), an estimator option's default outside its bounds all loaded; a NaN default was blamed on the
    force; and a force pushing forwards only at 0.3 < s < 0.9 passed the grid of s 0, 0.2 and 1. Each is now
    refused at load with the rule it breaks. Gim's stiffness is given per newton: 20 x (1 to 60 kN) = 2e4 to
    1.2e6, inside [5e3, 5e6]; 1e5 x (1 to 60 kN) = 1e8 to 6e9 is outside at every axle load, and so named
    (the review: a default outside at one load only, a truck's or a light car's, is a valid plugin)."""
    import dataclasses
    import math
    import sys
    import types

    import numba

    from tire_models import gim
    from workbench.params import ParamSpec

    stiff = gim.MODEL.params[0]

    @numba.njit
    def drives(s, tan_a, fz, mu, v_slip, p):   # gim's force, its braking force turned round at mid slip
        fx, fy = gim.force(s, tan_a, fz, mu, v_slip, p)
        return (-fx if 0.3 < s < 0.9 else fx), fy

    mod = types.ModuleType("probe_declared_xyz")
    mod.HIGH = dataclasses.replace(gim.MODEL, name="high", params=(dataclasses.replace(stiff, default=1e5),)
                                   + gim.MODEL.params[1:])
    mod.BACKWARDS = dataclasses.replace(gim.MODEL, name="backwards", params=(
        dataclasses.replace(stiff, bounds=(5.0e6, 5.0e3)),) + gim.MODEL.params[1:])
    mod.NANDEF = dataclasses.replace(gim.MODEL, name="nandef", params=(dataclasses.replace(stiff, default=math.nan),)
                                     + gim.MODEL.params[1:])
    mod.DRIVES = dataclasses.replace(gim.MODEL, name="drives", force=drives)
    mod.LISTED = dataclasses.replace(gim.MODEL, name="listed", params=(dataclasses.replace(stiff, bounds=[5.0e3, 5.0e6]),)
                                     + gim.MODEL.params[1:])   # (bounds as a list: valid, as before)
    box = registry.load("estimators", "box_complex")   # (a dataclass: its options replaced, one default outside)
    mod.WIDE = dataclasses.replace(box, name="wide", options=(ParamSpec("alpha", "-", 5000.0, (1.0, 1000.0), "x"),))
    monkeypatch.setitem(sys.modules, "probe_declared_xyz", mod)
    g = "workbench.tire_models"
    fake_group([EntryPoint(n, f"probe_declared_xyz:{n.upper()}", g) for n in ("high", "backwards", "nandef", "drives",
                                                                               "listed")]
               + [EntryPoint("wide", "probe_declared_xyz:WIDE", "workbench.estimators")])
    rules = [("tire_models", "high", "its parameter 'longitudinal_stiffness' has the default 100000.0 per newton, "
                                     "outside its own valid range [5000, 5e+06] at every axle load from 1000 to 60000 N"),
             ("tire_models", "backwards", "its parameter 'longitudinal_stiffness' has the bounds (5000000.0, 5000.0), "
                                          "not a pair (low, high) with low <= high"),
             ("tire_models", "nandef", "its parameter 'longitudinal_stiffness' has the default nan, not a finite number"),
             ("tire_models", "drives", "does not oppose the slip at s = 0.5"),
             ("estimators", "wide", "its parameter 'alpha' has the default 5000.0, outside its own valid range [1, 1000]")]
    for kind, name, rule in rules:
        with pytest.raises(InputError, match="breaks the plugin contract") as exc:
            registry.load(kind, name)
        assert rule in str(exc.value), exc.value
    assert registry.load("tire_models", "listed").name == "listed"


def test_a_package_that_shadows_the_workbenchs_own_is_named_not_the_workbench(fake_group, monkeypatch, tmp_path):
    """Session 39's plugin probe: a plugin distribution with a top-level package `estimators` (installed without
    -e) shadowed the workbench's: every built-in estimator failed to load, and the message said to repair or
    uninstall "that distribution", accident-workbench itself. Where one of the workbench's own top-level
    packages is imported from outside its folder, the refusal names the package, where it comes from, and
    what to do. Checked by a find_spec that places `estimators` in another folder; the real one is not."""
    import importlib.util
    from importlib.machinery import ModuleSpec

    assert registry.shadowed_packages() == []
    real = importlib.util.find_spec
    other = tmp_path / "site-packages" / "estimators" / "__init__.py"
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: ModuleSpec(name, None, origin=str(other))
                        if name == "estimators" else real(name, *a))
    found = registry.shadowed_packages()
    assert len(found) == 1 and f"the package 'estimators' is imported from {other.parent}" in found[0]
    fake_group([EntryPoint("box_complex", "no_such_module_xyz:ESTIMATOR", "workbench.estimators")])
    with pytest.raises(InputError, match="another installed distribution has a top-level package of that name") as exc:
        registry.load("estimators", "box_complex")
    assert "repair or uninstall that distribution" not in str(exc.value)


def test_all_of_a_kind_leaves_out_a_broken_plugin_with_a_warning(fake_group, capsys):
    """Session 39's plugin probe: one broken or clashing tyre model made `tire-curves --tire all` (and a default
    `precompile`) exit 2 for every model, while `plugins` listed the others. A command asked for all of a kind
    now takes those that load and names the others; none loading is exit 2."""
    from workbench.fit.speed import tire_list

    g = "workbench.tire_models"
    fake_group([EntryPoint("gim", "tire_models.gim:MODEL", g), EntryPoint("broken", "no_such_module_xyz:MODEL", g)])
    assert registry.loadable("tire_models") == ["gim"] and tire_list("all") == ["gim"]
    assert "tire model plugin 'broken'" in capsys.readouterr().err
    with pytest.raises(InputError, match="'broken'"):
        tire_list("gim,broken")   # (named, it is still asked for)
    fake_group([EntryPoint("broken", "no_such_module_xyz:MODEL", g)])
    with pytest.raises(InputError, match="no registered tire model can be loaded"):
        registry.loadable("tire_models")
