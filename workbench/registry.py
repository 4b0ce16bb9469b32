"""Plugin registry through ``importlib.metadata`` entry points.

Four kinds of plugin, one entry-point group each (docs/interface.md):
``workbench.tire_models``, ``workbench.estimators``, ``workbench.effects``,
``workbench.impact_models`` (impact_models/__init__.py).
A plugin is any object with ``name`` and ``description`` attributes; its entry
point name must equal its ``name``. Plugins are imported on first use, so an
optional back-end costs nothing until it is asked for. Two distributions that
register the same name in one group are refused: which one would win is not a
choice we leave to import order.
"""

from __future__ import annotations

import difflib
from functools import lru_cache
from importlib.metadata import EntryPoint, entry_points

from workbench.errors import InputError

KINDS = {
    "tire_models": "workbench.tire_models",
    "estimators": "workbench.estimators",
    "effects": "workbench.effects",
    "impact_models": "workbench.impact_models",
}
SINGULAR = {"tire_models": "tire model", "estimators": "estimator", "effects": "effect",
            "impact_models": "impact model"}


class RegistryError(RuntimeError):
    """The installed plugins are inconsistent (a duplicate name, a bad plugin)."""


@lru_cache(maxsize=None)
def _entry_points(kind: str) -> dict[str, EntryPoint]:
    group = KINDS[kind]
    found: dict[str, EntryPoint] = {}
    for ep in entry_points(group=group):
        if ep.name in found and found[ep.name].value != ep.value:
            raise RegistryError(
                f"duplicate {SINGULAR[kind]} name {ep.name!r} in entry-point group {group}: "
                f"{found[ep.name].value} and {ep.value}"
            )
        found[ep.name] = ep
    return dict(sorted(found.items()))


def names(kind: str) -> list[str]:
    """Registered names of one kind of plugin, sorted."""
    return list(_entry_points(kind))


def suggest(name: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(name, choices, n=3, cutoff=0.5)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    return f"{hint} (registered: {', '.join(choices) or 'none'})"


@lru_cache(maxsize=None)
def load(kind: str, name: str):
    """The plugin object registered as ``name``; InputError when there is none."""
    eps = _entry_points(kind)
    if name not in eps:
        raise InputError(f"unknown {SINGULAR[kind]} {name!r}" + suggest(name, list(eps)))
    ep = eps[name]
    try:
        obj = ep.load()
    except Exception as e:  # noqa: BLE001 - a broken distribution: said as such, not as a fault of ours
        dist = getattr(getattr(ep, "dist", None), "name", None)
        raise InputError(f"{SINGULAR[kind]} plugin {name!r} ({ep.value}"
                         + (f", from the installed distribution {dist!r}" if dist else "")
                         + f") cannot be loaded: {type(e).__name__}: {e}; repair or uninstall that distribution",
                         key=KINDS[kind]) from None
    if getattr(obj, "name", None) != name:
        raise RegistryError(
            f"{SINGULAR[kind]} entry point {name!r} ({eps[name].value}) loads an object named "
            f"{getattr(obj, 'name', None)!r}; the entry-point name and the plugin's name must agree"
        )
    return obj


def describe(kind: str) -> list[dict[str, str]]:
    """``[{"name", "description"}]`` for every registered plugin of a kind; a plugin that cannot be
    loaded is listed with ``"error"`` instead (one broken distribution must not hide the others)."""
    out = []
    for name in names(kind):
        try:
            obj = load(kind, name)
        except InputError as e:
            out.append({"name": name, "description": "(cannot be loaded)", "error": str(e.problems[0].message)})
            continue
        out.append({"name": name, "description": str(obj.description).strip().splitlines()[0]})
    return out
