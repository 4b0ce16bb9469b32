"""The plugin registry: entry points, duplicate refusal, helpful unknown-name errors."""

from importlib.metadata import EntryPoint

import pytest

from workbench import registry
from workbench.errors import InputError


@pytest.fixture
def fake_group(monkeypatch):
    """Replace the installed entry points of one group by a list we control."""

    def install(eps):
        registry._entry_points.cache_clear()
        registry.load.cache_clear()
        monkeypatch.setattr(registry, "entry_points", lambda group: [e for e in eps if e.group == group])

    yield install
    registry._entry_points.cache_clear()
    registry.load.cache_clear()


def test_the_three_seed_tyre_models_are_registered():
    """docs/interface.md: registered names others rely on."""
    assert {"sakai", "modified_sakai", "gim"} <= set(registry.names("tire_models"))


def test_duplicate_name_is_refused(fake_group):
    """Two distributions registering one name in one group: refused, naming both targets."""
    g = "workbench.tire_models"
    fake_group([EntryPoint("gim", "pkg_a:MODEL", g), EntryPoint("gim", "pkg_b:MODEL", g)])
    with pytest.raises(registry.RegistryError, match=r"duplicate tire model name 'gim'.*pkg_a:MODEL.*pkg_b:MODEL"):
        registry.names("tire_models")


def test_unknown_name_lists_near_matches():
    """A typo gets the nearest registered names and the full list, as an InputError (exit 2)."""
    with pytest.raises(InputError, match=r"unknown tire model 'gimm'; did you mean 'gim'\?"):
        registry.load("tire_models", "gimm")


def test_plugin_name_must_match_entry_point(fake_group):
    """An entry point whose object carries another name is a packaging error, said plainly."""
    g = "workbench.tire_models"
    fake_group([EntryPoint("other", "tire_models.gim:MODEL", g)])
    with pytest.raises(registry.RegistryError, match="must agree"):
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
