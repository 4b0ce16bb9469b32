"""Plugin registry through ``importlib.metadata`` entry points.

Four kinds of plugin, one entry-point group each (docs/interface.md):
``workbench.tire_models``, ``workbench.estimators``, ``workbench.effects``,
``workbench.impact_models`` (impact_models/__init__.py).
A tyre model, effect or impact model is an object of its kind's type (:func:`_types`: the kernels
and the case loader use its fields and methods); an estimator is any object with ``name``,
``description``, ``options`` and ``minimize``. What each kind needs (:data:`CONTRACT`) is checked
on loading: exit 2 naming the plugin and the rule. Its entry point name must equal its ``name``. Plugins are imported on first use, so an
optional back-end costs nothing until it is asked for. Two distributions that
register the same name in one group are refused when that name is asked for: which one
would win is not a choice we leave to import order.
"""

from __future__ import annotations

import difflib
import math
import re
from functools import lru_cache
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

from workbench.errors import InputError
from workbench.params import span

KINDS = {
    "tire_models": "workbench.tire_models",
    "estimators": "workbench.estimators",
    "effects": "workbench.effects",
    "impact_models": "workbench.impact_models",
}
SINGULAR = {"tire_models": "tire model", "estimators": "estimator", "effects": "effect",
            "impact_models": "impact model"}



@lru_cache(maxsize=None)
def _registered(kind: str) -> tuple[dict[str, EntryPoint], dict[str, str]]:
    """The entry points of a kind by name, and the names two distributions register (name -> both
    targets): refused when that name is asked for (a clash broke every command of the kind, the
    other plugins' too)."""
    group = KINDS[kind]
    found: dict[str, EntryPoint] = {}
    try:
        eps = list(entry_points(group=group))
    except Exception as e:  # noqa: BLE001 - a malformed entry_points.txt of some installed distribution
        # the file named: importlib says neither which one nor whose (session 34's probe), and every group's
        # lookup fails alike (the key is the group the command asked for first, not the file's)
        raise InputError(f"the installed distributions' entry points cannot be read ({type(e).__name__}: {e}): "
                         f"{_malformed_entry_points() or 'an entry_points.txt is malformed'}; repair or uninstall "
                         "that distribution", key=group) from None
    conflicts: dict[str, str] = {}
    def whose(ep) -> str:   # the target and, where importlib knows it, the distribution (session 34's probe)
        dist = getattr(ep, "dist", None)
        return f"{ep.value}" + (f" of {dist.metadata['Name']}" if dist is not None and dist.metadata['Name'] else "")

    for ep in eps:
        if ep.name in found and found[ep.name].value != ep.value:
            conflicts[ep.name] = f"{whose(found[ep.name])} and {whose(ep)}"
        found[ep.name] = ep
    return dict(sorted(found.items())), conflicts


def _malformed_entry_points() -> str:
    """Which installed distributions' entry_points.txt cannot be parsed, named with its file ("" if none is found)."""
    from importlib.metadata import distributions

    bad = []
    for dist in distributions():
        try:
            list(dist.entry_points)
        except Exception:  # noqa: BLE001 - the parse error is what is looked for
            where = getattr(dist, "_path", None)
            bad.append(f"{dist.metadata['Name'] or '?'} ({where / 'entry_points.txt' if where else 'its entry_points.txt'})")
    return ("malformed entry_points.txt of " + ", ".join(bad)) if bad else ""


def _entry_points(kind: str) -> dict[str, EntryPoint]:
    return _registered(kind)[0]


#: the workbench's own distribution (pyproject.toml), whose plugins its version and commit already say
OWN_DISTRIBUTION = "accident-workbench"


def _normalised(name: str) -> str:
    """A distribution's name as PEP 503 compares them (accident_workbench is accident-workbench)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def plugin_distributions() -> dict[str, str]:
    """Name -> version of every other installed distribution that registers a plugin of any kind. Recorded
    with a study's code (studies/settings.py) because such a plugin can make its rows: an estimator when
    named, an effect in every kernel (the registered effects share one). Session 41's probe: rows of two
    versions of a plugin were pooled on --resume without a word. A plugin changed without a new version (an
    editable install) is not seen."""
    out = {}
    for kind in KINDS:
        for ep in _entry_points(kind).values():
            dist = getattr(ep, "dist", None)
            name = dist.metadata["Name"] if dist is not None else None
            if name and _normalised(name) != _normalised(OWN_DISTRIBUTION):
                out[name] = str(dist.version)
    return dict(sorted(out.items()))


def _compiled(x) -> bool:
    return hasattr(x, "py_func")   # a numba dispatcher (@numba.njit): the kernels call it


def _specs(x) -> bool:
    from workbench.params import ParamSpec

    return isinstance(x, (tuple, list)) and all(isinstance(p, ParamSpec) for p in x)


#: what each kind of plugin must have (attribute -> (test, what it is)), checked when it is loaded, so
#: that a plugin of the wrong shape is named with the rule it breaks (an AttributeError deep in a
#: command, or a numba error 20 lines long, exit 1, before)
CONTRACT = {
    "tire_models": {"force": (_compiled, "a @numba.njit function force(s, tan_a, fz, mu, v_slip, p)"),
                    "params": (_specs, "a tuple of workbench.params.ParamSpec")},
    "estimators": {"minimize": (callable, "a method minimize(problem, max_evals, seed, **options)"),
                   "options": (_specs, "a tuple of workbench.params.ParamSpec (its options)")},
    "effects": {"hook": (_compiled, "a @numba.njit hook(phase, t, st, ctx, p, off)"),
                "params": (_specs, "a tuple of workbench.params.ParamSpec"),
                "pack": (callable, "a function pack(values, vehicle, gravity) returning an (N, n_packed) array"),
                "n_packed": (lambda n: isinstance(n, int) and not isinstance(n, bool) and n >= 0,
                             "a whole number >= 0 (the SI values pack returns per candidate)")},
    "impact_models": {"kernel": (_compiled, "a @numba.njit batched kernel"),
                      "params": (_specs, "a tuple of workbench.params.ParamSpec"),
                      "pack": (callable, "a function pack(vehicles) returning the kernel's vehicle data")},
}


def _hook_signature_problems(hook) -> list[str]:
    """An effect hook that the shared kernel could not call as ``HOOK_SIG``: its own signatures, where
    it declares them, are not that one, or its Python function takes another number of arguments.
    Why (session 29's probe): a five-argument hook loaded, and then every case using any effect
    failed in the shared kernel's compilation (exit 1, 20 lines of numba)."""
    from workbench.effects import HOOK_SIG

    py = getattr(hook, "py_func", None)
    n_args = len(HOOK_SIG.args)
    if py is not None and py.__code__.co_argcount != n_args:
        return [f"its hook takes {py.__code__.co_argcount} arguments, not the {n_args} of "
                "workbench.effects.HOOK_SIG (phase, t, state, ctx, p, off)"]
    wrong = [s for s in getattr(hook, "signatures", ()) if tuple(s) != tuple(HOOK_SIG.args)]
    if wrong:
        return [f"its hook is compiled for {wrong[0]}, not workbench.effects.HOOK_SIG {HOOK_SIG}"]
    if not getattr(hook, "signatures", ()):
        # a lazily compiled hook (@njit without a signature) is compiled here, once (numba's cache if
        # the plugin asks for one): a body that does not compile joined the kernel every registered
        # effect shares and broke every case with any effect, built-in ones too (session 32's probe)
        try:
            hook.compile(HOOK_SIG)
        except Exception as e:  # noqa: BLE001 - numba's typing errors have no common base worth naming
            return [f"its hook does not compile as workbench.effects.HOOK_SIG ({type(e).__name__}): {_cause(e)}"]
    return []


def _cause(e: Exception) -> str:
    """The line of a numba compilation error that says what is wrong: its first line names the
    pipeline step, the cause follows ("NameError: name 'x' is not defined", "Untyped global name")."""
    lines = [line.strip() for line in str(e).splitlines() if line.strip()] or [type(e).__name__]
    return next((line for line in lines[1:] if "Error" in line.split(":")[0] or "Untyped" in line), lines[0])


def _requires_problems(requires) -> list[str]:
    """``requires`` must name attributes a case's vehicle has (workbench.cases.case.Vehicle): a
    misspelt one was met only as an AttributeError inside a command (exit 1)."""
    import dataclasses

    from workbench.cases.case import Vehicle

    if not (isinstance(requires, (tuple, list)) and all(isinstance(a, str) for a in requires)):
        return [f"its requires is not a tuple of vehicle attribute names: {requires!r}"]
    known = [f.name for f in dataclasses.fields(Vehicle)] + [   # properties of Vehicle and of its bases
        n for n in dir(Vehicle) if isinstance(getattr(Vehicle, n, None), property)]
    return [f"its requires names {a!r}, which is no vehicle attribute" + suggest(a, known).split(" (registered")[0]
            for a in requires if a not in known]


def _tyre_force_problems(model) -> list[str]:
    """A tyre force's basic physics on a small grid (fz 2000, 4000 and 8000 N, mu 0.8, v_slip 1 m/s; s
    0 to 1 in six steps, tan_a -1 to 1 in seven), through its plain-Python function (``py_func``), then
    that it compiles: finite, the resultant within mu F_z, the braking force not driving (fx <= 0), the
    side force against the slip angle (fy tan_a <= 0). The rules of tests/test_tire_conformance.py, on
    a grid small enough for every load (126 plain-Python calls, a few milliseconds). Why: a force returning
    inf stopped both cars after 0.08 s, and one pushing forwards ran with exit 0, the warnings blaming
    the case; one pushing forwards only at 0.3 < s < 0.9 passed the grid of s 0, 0.2 and 1 (session 39's
    probe; a run's kinetic energy is checked too: checks.tyre_energy_warnings)."""
    mu = 0.8
    try:
        for fz in (2000.0, 4000.0, 8000.0):
            p = model.defaults(fz)
            for s in (0.0, 0.05, 0.2, 0.5, 0.8, 1.0):
                for tan_a in (-1.0, -0.3, -0.1, 0.0, 0.1, 0.3, 1.0):
                    fx, fy = model.force.py_func(s, tan_a, fz, mu, 1.0, p)
                    where = f"at s = {s:g}, tan_a = {tan_a:g}, F_z = {fz:g} N, mu = {mu:g}"
                    if not (math.isfinite(fx) and math.isfinite(fy)):
                        return [f"its force is not finite {where} ({fx!r}, {fy!r})"]
                    tol = 1e-9 * mu * fz
                    if math.hypot(fx, fy) > mu * fz + tol:
                        return [f"its force {math.hypot(fx, fy):.6g} N exceeds mu F_z = {mu * fz:g} N {where}"]
                    if fx > tol or fy * tan_a > tol:
                        return [f"its force ({fx:.6g}, {fy:.6g}) N does not oppose the slip {where} (fx <= 0 and "
                                "fy tan_a <= 0: friction acts against the patch's sliding)"]
    except Exception as e:  # noqa: BLE001 - a force that raises is a broken plugin, said as such
        return [f"its force (or defaults) raised {type(e).__name__}: {e}"]
    if not model.force.signatures:
        # compiled here for the kernel's argument types (once; numba's cache if the plugin asks for one): a
        # body that runs in Python but does not compile (a call of a plain-Python helper) passed the check
        # above and failed later, exit 1 in numba's words without the plugin's name (session 34's probe)
        from numba import types

        try:
            model.force.compile((types.float64,) * 5 + (types.float64[::1],))
        except Exception as e:  # noqa: BLE001 - numba's typing errors have no common base worth naming
            return [f"its force does not compile for (s, tan_a, fz, mu, v_slip: float64, p: float64 array) "
                    f"({type(e).__name__}): {_cause(e)}"]
    else:
        # compiled by the plugin for its own signatures only: one call as the plots and tests make it
        # (TireModel.evaluate; session 41's probe: a float32 array signature passed, then `tire-curves` was
        # exit 1, numba's "No matching definition" without the plugin's name)
        import numpy as np

        try:
            model.force(0.2, 0.1, 4000.0, mu, 1.0, np.ascontiguousarray(model.defaults(4000.0), dtype=float))
        except TypeError as e:
            return [f"its force is compiled for {', '.join(str(sig) for sig in model.force.signatures)} only, not "
                    f"for (s, tan_a, fz, mu, v_slip: float64, p: float64 array): {_cause(e)}"]
        except Exception as e:  # noqa: BLE001 - a compiled force that raises is a broken plugin, said as such
            return [f"its compiled force raised {type(e).__name__}: {e}"]
    return []


def _effect_field_problems(effect) -> list[str]:
    """An effect's name usable as a case's effect id, and the fields the diagnosis reads (``null``,
    ``fit_starts``, ``fit_fixed``, each parameter's ``plausible`` range and ``whole`` default) consistent
    with its parameters. Why (session 41's plugin probe): a dotted name (``acme.wind``) passed, and every
    diagnosis then failed with a KeyError (its parameters are addressed as ``<id>.<name>``); a misspelt
    name in ``null`` or ``fit_starts`` was dropped without a word (the refit then started elsewhere), a
    reversed plausible range flagged every fit (the effect could never be kept)."""
    from workbench.cases.loader import ID_RE

    out = [] if isinstance(effect.name, str) and ID_RE.fullmatch(effect.name) else [
        f"its name {effect.name!r} is no valid effect id (pattern {ID_RE.pattern}): the diagnosis and `synth` "
        "declare an effect under its name, whose parameters are then addressed as <name>.<parameter>; name it "
        f"{re.sub(r'[^A-Za-z0-9_-]', '_', effect.name or 'x')!r}, say"]
    specs = {p.name: p for p in effect.params}
    starts = [("null", effect.null)] + [(f"fit_starts[{k}]", d) for k, d in enumerate(effect.fit_starts)]
    for where, values in starts:
        if not isinstance(values, dict):
            out.append(f"its {where} is not a dict of parameter name -> value")
            continue
        for name, v in values.items():
            if name not in specs:
                out.append(f"its {where} names {name!r}, which is none of its parameters ({', '.join(specs)})")
            else:
                bad = specs[name].check(v)
                if bad:
                    out.append(f"its {where} gives {name!r} a value that {bad}" if bad.startswith("must") else
                               f"its {where} gives {name!r}: {bad}")
    out += [f"its fit_fixed names {n!r}, which is none of its parameters" for n in effect.fit_fixed if n not in specs]
    return out


#: the axle loads (N) a tyre parameter given per newton (``per_load``) may meet, lightest car to a loaded truck's
#: axle: its default is refused only where it lies outside the bounds at every load of this range
AXLE_LOADS = (1.0e3, 6.0e4)


def _declaration_problems(kind: str, params) -> list[str]:
    """Each declared parameter's bounds a pair (low, high) with low <= high and its default a number inside
    them (a tyre parameter given per newton at some load of :data:`AXLE_LOADS`). Why: a default outside the
    plugin's own valid range ran with only a "plausible range" warning, where the same value written in a
    case is exit 2 (session 34's probe: restitution 3.0 in [0, 1]); tyre models went unchecked, reversed
    bounds (no written value could pass) and a NaN default blamed on the force (session 39's probe). None:
    required."""
    out = []
    for p in params:
        pair = tuple(p.bounds) if isinstance(p.bounds, (tuple, list)) else ()
        lo, hi = pair if len(pair) == 2 else (None, None)
        if not (isinstance(lo, (int, float)) and isinstance(hi, (int, float)) and lo <= hi):   # (NaN fails <=)
            out.append(f"its parameter {p.name!r} has the bounds {p.bounds!r}, not a pair (low, high) with low <= high")
            continue
        if p.default is None:
            continue
        if not isinstance(p.default, (int, float)) or not math.isfinite(p.default):
            out.append(f"its parameter {p.name!r} has the default {p.default!r}, not a finite number")
            continue
        if kind == "tire_models" and getattr(p, "per_load", False):
            ends = sorted(p.default * f for f in AXLE_LOADS)
            if ends[1] < lo or ends[0] > hi:
                out.append(f"its parameter {p.name!r} has the default {p.default!r} per newton, outside its own valid "
                           f"range {span(lo, hi)} at every axle load from {AXLE_LOADS[0]:g} to {AXLE_LOADS[1]:g} N "
                           f"({ends[0]:g} to {ends[1]:g})")
        elif not lo <= p.default <= hi:
            out.append(f"its parameter {p.name!r} has the default {p.default!r}, outside its own valid range "
                       f"{span(lo, hi)}")
        elif getattr(p, "whole", False) and not float(p.default).is_integer():
            out.append(f"its parameter {p.name!r} is whole (a category or a count) but its default is {p.default!r}")
        pl = getattr(p, "plausible", None)
        # (read by the diagnosis and the case's warnings: a reversed range flagged every fit, session 41's probe)
        if pl is not None and not (isinstance(pl, (tuple, list)) and len(pl) == 2
                                   and all(isinstance(v, (int, float)) for v in pl) and lo <= pl[0] < pl[1] <= hi):
            out.append(f"its parameter {p.name!r} has the plausible range {pl!r}, not a pair (low, high) with "
                       f"low < high inside its bounds {span(lo, hi)}")
    return out


def _types() -> dict:
    """Kind -> the type its plugins must be (an estimator: any object with what CONTRACT says)."""
    from impact_models import ImpactModel
    from tire_models import TireModel
    from workbench.effects import Effect

    return {"tire_models": TireModel, "effects": Effect, "impact_models": ImpactModel}


def contract_problems(kind: str, obj) -> list[str]:
    """How ``obj`` breaks the contract of its kind (docs/interface.md, "Plugins"), or []."""
    want = _types().get(kind)
    if want is not None and not isinstance(obj, want):
        # an object with the listed attributes but not the type met an AttributeError later (an
        # effect's `requires`, a tyre model's `defaults`), exit 1 unnamed (session 32's plugin probe)
        return [f"it is a {type(obj).__name__}, not a {want.__module__}.{want.__qualname__} (a plugin of this kind "
                "is an object of that type: the kernels and the case loader use its fields and methods)"]
    out = [f"its {attr} is not {what}" for attr, (ok, what) in CONTRACT[kind].items()
           if not ok(getattr(obj, attr, None))]
    if not isinstance(getattr(obj, "description", None), str):
        out.append("its description is not a string")
    declared = getattr(obj, "options" if kind == "estimators" else "params", None)
    if not out and _specs(declared):
        out += _declaration_problems(kind, declared)
    if kind == "tire_models" and not out:
        out += _tyre_force_problems(obj)
    if kind == "effects" and not out:
        out += _hook_signature_problems(obj.hook)
        out += _requires_problems(getattr(obj, "requires", ()))
        out += _effect_field_problems(obj)
    if kind == "impact_models" and not out:
        out += _requires_problems(getattr(obj, "requires", ()))
    if kind == "impact_models" and _specs(getattr(obj, "params", None)):
        # the case addresses an impact parameter by its bare name: a dotted one would be a vehicle's
        out += [f"its parameter {p.name!r} has a dot in its name, which addresses a vehicle's parameter "
                "(A.friction would be car A's friction)" for p in obj.params if "." in p.name]
        # a quantity's limits and messages are looked up by name where a case uses the model (session 41's
        # plugin probe: a misspelt one passed here and the case was exit 1, KeyError)
        from workbench.cases.plausibility import QUANTITIES

        out += [f"its parameter {p.name!r} declares the quantity {p.quantity!r}, which is none of "
                f"{', '.join(sorted(QUANTITIES))} (or \"\" for its bounds alone)"
                for p in obj.params if p.quantity and p.quantity not in QUANTITIES]
    if kind in ("impact_models", "effects") and _specs(getattr(obj, "params", None)):
        # its parameters are written in the case's table beside the table's own keys: a parameter of
        # such a name could never be written (session 29's probe: an effect parameter `vehicle` was
        # refused as "must be a string", an impact parameter `x` as "missing required key 'x'")
        from workbench.cases.loader import EFFECT, IMPACT

        table, own = ("[impact]", IMPACT) if kind == "impact_models" else ("[[effects]]", EFFECT)
        out += [f"its parameter {p.name!r} has the name of a key of the case's {table} table itself "
                f"({', '.join(own)}); rename it" for p in obj.params if p.name in own]
    return out


def names(kind: str) -> list[str]:
    """Registered names of one kind of plugin, sorted."""
    return list(_entry_points(kind))


def loadable(kind: str) -> list[str]:
    """The registered names of one kind that load, for a command asked for all of them (`--tire all`,
    `precompile`); each that does not is left out with a warning naming why (one broken or clashing
    distribution made every such command exit 2: session 39's plugin probe). InputError if none loads."""
    from workbench.errors import warn

    listed = describe(kind)   # (its one try of each: the broken listed with their "error")
    for d in listed:
        if "error" in d:
            warn(f"{d['error']} (left out of all the {kind.replace('_', ' ')})")
    out = [d["name"] for d in listed if "error" not in d]
    if not out:
        raise InputError(f"no registered {SINGULAR[kind]} can be loaded", key=KINDS[kind])
    return out


def suggest(name: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(name, choices, n=3, cutoff=0.6)   # (0.5 offered nlopt.gn_esch for "nosuch"; near() uses 0.6 too)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    return f"{hint} (registered: {', '.join(choices) or 'none'})"


@lru_cache(maxsize=None)
def load(kind: str, name: str):
    """The plugin object registered as ``name``; InputError when there is none."""
    eps = _entry_points(kind)
    if name not in eps:
        raise InputError(f"unknown {SINGULAR[kind]} {name!r}" + suggest(name, list(eps)))
    conflict = _registered(kind)[1].get(name)
    if conflict:
        raise InputError(f"two installed distributions register the {SINGULAR[kind]} {name!r} ({conflict}): "
                         "which one would run is not left to import order; uninstall one", key=KINDS[kind])
    ep = eps[name]
    try:
        obj = ep.load()
    except Exception as e:  # noqa: BLE001 - a broken distribution: said as such, not as a fault of ours
        shadow = shadowed_packages()
        if shadow:   # (the built-ins failed to load, and the message blamed accident-workbench: session 39's probe)
            raise InputError(f"{SINGULAR[kind]} plugin {name!r} ({ep.value}) cannot be loaded: " + "; ".join(shadow),
                             key=KINDS[kind]) from None
        dist = getattr(getattr(ep, "dist", None), "name", None)
        raise InputError(f"{SINGULAR[kind]} plugin {name!r} ({ep.value}"
                         + (f", from the installed distribution {dist!r}" if dist else "")
                         + f") cannot be loaded: {type(e).__name__}: {e}; repair or uninstall that distribution",
                         key=KINDS[kind]) from None
    problems = contract_problems(kind, obj)
    if getattr(obj, "name", None) != name:
        problems.insert(0, f"it is named {getattr(obj, 'name', None)!r}, and the entry-point name and the "
                           "plugin's name must agree")
    if problems:
        raise InputError(f"{SINGULAR[kind]} plugin {name!r} ({ep.value}) breaks the plugin contract "
                         f"(docs/interface.md, \"Plugins\"): {'; '.join(problems)}", key=KINDS[kind])
    if kind == "effects":
        from workbench.errors import warn

        for w in _unit_warnings(obj):
            warn(f"effect plugin {name!r}: {w}")
    return obj


def _unit_warnings(effect) -> list[str]:
    """Where a parameter's name and its declared unit disagree about the conversion its ``pack`` gets:
    values arrive converted by the name's suffix (``_deg``, ``_deg_s`` to rad, ``_kmh``, ``_mph`` to m/s;
    cases.addressing.si_factor), not by the unit. Session 41's probe: a ``pack`` that converted a
    ``direction_deg`` again mapped the whole circle to +-6 deg, exit 0, and the diagnosis still kept it."""
    from workbench.cases.addressing import si_factor, unit_of

    converted = ("deg", "deg/s", "km/h", "mph")   # what the suffixes convert from (addressing.unit_of)
    si = ("rad", "rad/s", "m", "m/s", "s", "N", "kg", "-", "1", "")   # units no suffix converts to or from
    out = []
    for p in effect.params:
        got, suffix_unit = si_factor(p.name), unit_of(p.name)
        # only where the declared unit is one whose conversion is known to disagree ("degree" or "kph" may be
        # a plugin's own spelling of the suffix's unit: not said, the review)
        if (p.unit in converted and p.unit != suffix_unit) or (p.unit in si and suffix_unit in converted):
            out.append(f"its parameter {p.name!r} is declared in {p.unit or 'no unit'!r} but reaches pack "
                       + (f"multiplied by {got:.6g} (its name's suffix)" if got != 1.0 else "unconverted (its name has "
                          "no _deg / _deg_s / _kmh / _mph suffix)")
                       + " (docs/effects.md: pack gets SI by each name's suffix)")
    return out


#: the workbench's own top-level packages beside `workbench` (the fixed layout): a plugin distribution must
#: not install packages of these names
OWN_PACKAGES = ("estimators", "tire_models", "impact_models")


def shadowed_packages() -> list[str]:
    """Each of :data:`OWN_PACKAGES` that Python imports from outside this workbench's own folder: another
    distribution installs a top-level package of that name (a plugin author's natural ``estimators``), and
    every built-in plugin of the kind then fails to load."""
    import importlib.util

    home = Path(__file__).resolve().parent.parent
    out = []
    for pkg in OWN_PACKAGES:
        try:
            spec = importlib.util.find_spec(pkg)
        except (ImportError, ValueError):
            spec = None
        origin = Path(spec.origin).resolve() if spec is not None and spec.origin else None
        if origin is not None and origin.parent.parent != home:
            out.append(f"the package {pkg!r} is imported from {origin.parent}, not from this workbench ({home / pkg}): "
                       f"another installed distribution has a top-level package of that name; rename that "
                       f"distribution's package (workbench, {', '.join(OWN_PACKAGES)} are this workbench's) and "
                       "reinstall it")
    return out


def _json_number(v):
    return v if isinstance(v, (int, float)) and math.isfinite(v) else None


def describe(kind: str) -> list[dict[str, str]]:
    """``[{"name", "description", "params"}]`` for every registered plugin of a kind; a plugin that cannot be
    loaded is listed with ``"error"`` instead (one broken distribution must not hide the others)."""
    out = []
    for name in names(kind):
        try:
            obj = load(kind, name)
        except InputError as e:
            out.append({"name": name, "description": "(cannot be loaded)", "error": str(e.problems[0].message),
                        "params": []})
            continue
        item = {"name": name, "description": (str(obj.description).strip().splitlines() or [""])[0]}
        # the declared parameters (an estimator's options), which a case or experiment file names (session 40's
        # probe: the listing gave no name, unit, bounds or default; the docs' tables were the only place)
        declared = getattr(obj, "options" if kind == "estimators" else "params", None) or ()
        # (a bound or default that is no finite number is null: strict JSON has no Infinity)
        item["params"] = [{"name": p.name, "unit": p.unit, "default": _json_number(p.default),
                           "bounds": [_json_number(b) for b in p.bounds],
                           **({"per_load": True} if getattr(p, "per_load", False) else {})}
                          for p in declared if hasattr(p, "name")]
        out.append(item)
    return out


#: the commands whose --tire takes a list (or "all") and checks it itself
LIST_TIRE_COMMANDS = ("speed", "tire-curves")   # commands whose --tire may be a comma list or `all` (their tire_list)


def check_command_options(args) -> None:
    """An unknown ``--estimator``, ``--impact-model`` or single ``--tire`` on the command line, or a
    ``--data-root`` that is no folder: InputError naming the option. Why: the plugin loader's message
    named the model but not where it came from (``speed --estimator nosuch``; ``posterior --tire
    gim,sakai`` did not say it takes one model), and a mistyped ``--data-root`` was taken without a
    word (session 31's probe). Each of a repeatable ``--tire`` (a list) is checked too."""
    from pathlib import Path

    root = getattr(args, "data_root", None)
    if root and not Path(root).is_dir():
        raise InputError(f"{root}: no such folder (the folder a case's data files may lie in)", key="--data-root")
    for option, kind in (("estimator", "estimators"), ("impact_model", "impact_models"), ("tire", "tire_models")):
        value = getattr(args, option, None)
        if option == "tire" and args.command in LIST_TIRE_COMMANDS:
            continue
        known = names(kind)
        # a repeatable --tire (tire-curves, precompile) is a list: each checked (session 32's probe)
        for v in value if isinstance(value, list) else [value] if isinstance(value, str) else []:
            if v not in known:
                one = ("; this command takes one (`workbench speed` profiles a list)"
                       if option == "tire" and not isinstance(value, list) and ("," in v or v == "all") else "")
                raise InputError(f"unknown {SINGULAR[kind]} {v!r}{one}" + suggest(v, known),
                                 key="--" + option.replace("_", "-"))
