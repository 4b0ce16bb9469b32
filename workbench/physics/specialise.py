"""Compiled kernels specialised to one choice of plugins, reusable from numba's cache by the next process.

The post-impact kernel calls a tyre model's function and the effects' hooks.
How they reach the compiled code decides whether numba's on-disk cache works
(numba/core/caching.py, ``_CacheImpl`` and ``Cache._index_key``):

- as an *argument*, a jitted function has the type ``type(CPUDispatcher(<function
  ... at 0x7f...>))``, named after its address in this process: every process
  makes a new signature, compiles again and appends an entry to the cache
  index, which breaks after about a hundred entries (issue 9);
- as a *closure* variable, it is pickled into the cache key, and a pickled
  dispatcher carries a random per-instance uuid: again one entry per process;
- as a *global*, numba freezes it into the code as a constant and keys the
  cache on the signature and the function's bytecode only.

So a specialisation is a copy of plain module-level Python functions (the
*templates*) whose globals bind fixed names (``_TIRE``, ``_HOOKS``, ...) to the
chosen plugins' functions and to each other's compiled copies. Because the
bytecode is the same for every choice, each copy gets a qualified name of its
own, after which numba names its cache files: the plugin names and a
fingerprint of the plugins' functions (module, name and the bytes of their
source file). numba does not notice an edited global function (a documented
limitation of its cache), so an edited plugin gets new cache files rather
than stale machine code. Nor does it notice an edit of another file whose code
a cached function calls ("changes in symbols defined in a different file",
numba's Notes on Caching): the residual evaluation (fit/residual_kernel.py)
links the run of physics/simulation.py, which links the lanes of
physics/lanes.py. So the fingerprint also holds the bytes of those core files
(:data:`CORE_FILES`): after a ``git pull`` that changes one of them, every
kernel gets new cache files; and the bytes of the files of every compiled function a plugin's
function calls (:func:`compiled_dependencies`: impact_models/_rigid.py for the impulse model, a
third party's helper module), whose edit left stale machine code before session 29. A plugin whose function is a closure cannot be fingerprinted from its
source: its kernel is compiled in every process and not written to the cache.

One cache entry per plugin combination and signature (registered effects share one combination:
simulation.kernel_plan), whatever the number of
runs or processes; ``tests/test_kernel_cache.py`` checks it across processes.
"""

from __future__ import annotations

import hashlib
import inspect
import re
import types
from functools import lru_cache
from pathlib import Path

import numba as nb
import numpy as np


def kernel_array(a, dtype=np.float64) -> np.ndarray:
    """``a`` as the kernels take every array: C-contiguous, of ``dtype``, and writeable.

    Why writeable: numba types a read-only array (a ``np.broadcast_to`` view, a
    pandas column, an array with ``writeable=False``) as another type, so the same
    kernel called once with such an array and once without compiles twice (15-35 s
    each for the simulation and residual kernels) and writes a second cache entry.
    A read-only input is copied (the kernels never write their inputs).
    """
    a = np.ascontiguousarray(a, dtype=dtype)
    return a if a.flags.writeable else a.copy()


@lru_cache(maxsize=None)
def _file_digest(path: str) -> str:
    try:
        with open(path, "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()
    except OSError:
        return "no-source"


#: the files (relative to the repository root) whose code the kernels compile in besides the plugins'
#: own: the kernels' templates and the modules they take functions and constants from
CORE_FILES = ("workbench/physics/simulation.py", "workbench/physics/lanes.py", "workbench/fit/residual_kernel.py",
              "workbench/effects/__init__.py", "tire_models/__init__.py", "impact_models/__init__.py")
_ROOT = Path(__file__).resolve().parents[2]


#: the types of a global a compiled function reads whose value numba freezes into its machine code
_FROZEN = (bool, int, float, complex, str, bytes, tuple, np.ndarray, np.generic)


def _value_digest(v) -> str:
    if isinstance(v, np.ndarray):
        return hashlib.sha256(f"{v.dtype}{v.shape}".encode() + np.ascontiguousarray(v).tobytes()).hexdigest()[:16]
    return hashlib.sha256(repr(v).encode()).hexdigest()[:16]


def compiled_dependencies(py, frozen: dict[str, str] | None = None) -> list[tuple[str, str]]:
    """(module, source file) of the compiled functions ``py`` calls, transitively (by the names its code
    uses: a global dispatcher, or one reached through modules, ``_rigid.apply``, ``pkg.helpers.sat``),
    its own file first. ``frozen`` (if given) collects a digest of each constant those functions read
    as a global (a number, a string, a tuple, an array), by ``module.name``.

    Why: a kernel compiles in every function it calls, so a cache key from the plugin's own file
    alone kept a stale kernel after an edit of a helper in another file (session 29's probe: the
    impulse model's helpers in impact_models/_rigid.py, a third party's tyre helper; exit 0, the old
    numbers); and numba freezes a global constant's value into the code, so an edit of the module it
    was imported from (``from pkg.consts import SCALE``) or of a helper reached through a package path
    (``pkg.helpers.sat``) kept it too (session 32's probe, exit 0 with the old numbers)."""
    files, seen, todo = [], set(), [py]
    while todo:
        f = todo.pop()
        if id(f) in seen or not hasattr(f, "__code__"):
            continue
        seen.add(id(f))
        try:
            path = inspect.getfile(f)
        except TypeError:
            continue
        if (f.__module__, path) not in files:
            files.append((f.__module__, path))
        names, codes = set(), [f.__code__]
        while codes:   # the function's own names and those of any code nested in it
            c = codes.pop()
            names.update(c.co_names)
            codes += [k for k in c.co_consts if isinstance(k, types.CodeType)]
        # the names as the function's globals, then as attributes of every module reached through them
        # (pkg.helpers.sat, np.pi): a dispatcher is followed, a module walked, a constant digested
        scopes, walked = [(f.__module__, getattr(f, "__globals__", {}).get)], set()
        while scopes:
            where, lookup = scopes.pop()
            for n in names:
                v = lookup(n)
                if getattr(v, "py_func", None) is not None:
                    todo.append(v.py_func)
                elif isinstance(v, types.ModuleType) and id(v) not in walked:
                    walked.add(id(v))
                    scopes.append((v.__name__, lambda a, m=v: getattr(m, a, None)))
                elif frozen is not None and isinstance(v, _FROZEN):
                    frozen[f"{where}.{n}"] = _value_digest(v)
    return files


def fingerprint(functions) -> str | None:
    """Short hash naming what a specialisation binds (and the :data:`CORE_FILES` it is compiled with,
    the files of every compiled function the bound ones call and the constants those read); None when
    one of them is a closure (not cacheable)."""
    h = hashlib.sha256()
    for name in CORE_FILES:
        h.update(f"{name}:{_file_digest(str(_ROOT / name))};".encode())
    for fn in functions:
        py = getattr(fn, "py_func", fn)
        if py.__closure__ is not None:
            return None
        h.update(f"{py.__module__}.{py.__qualname__}:".encode())
        frozen: dict[str, str] = {}
        for module, path in compiled_dependencies(py, frozen):   # by module name: the same bytes elsewhere,
            h.update(f"{module}:{_file_digest(path)};".encode())   # the same key
        h.update("".join(f"{k}={v};" for k, v in sorted(frozen.items())).encode())
    return h.hexdigest()[:12]


def tag(names) -> str:
    """Plugin names as an identifier fragment for qualified names (and so cache file names)."""
    text = "__".join(re.sub(r"\W", "_", n) for n in names)
    return text if len(text) <= 80 else text[:80] + f"_{len(names)}"


def specialise(templates: dict[str, types.FunctionType], bindings: dict[str, object], suffix: str,
               cache: bool = True, options: dict | None = None) -> dict[str, object]:
    """Compile-on-demand copies of ``templates`` (global name -> plain function) with ``bindings`` as globals.

    Each copy sees its own module's globals, overridden by ``bindings`` and by
    the copies of all the templates under their global names, so templates
    call each other's specialised versions. ``suffix`` (plugin names and
    fingerprint) is appended to every copy's qualified name. Returns the
    global name -> numba dispatcher.
    """
    spaces: dict[int, dict] = {}
    out = {}
    for name, fn in templates.items():
        g = spaces.setdefault(id(fn.__globals__), dict(fn.__globals__))
        copy = types.FunctionType(fn.__code__, g, f"{fn.__name__}__{suffix}", fn.__defaults__, fn.__closure__)
        copy.__qualname__ = f"{fn.__qualname__}__{suffix}"
        copy.__module__ = fn.__module__
        copy.__doc__ = fn.__doc__
        out[name] = nb.njit(cache=cache, **(options or {}))(copy)
    for g in spaces.values():
        g.update(bindings)
        g.update(out)
    return out
