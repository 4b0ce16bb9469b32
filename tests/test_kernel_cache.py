"""The compiled kernel is reused from numba's cache by the next process, and the cache stops growing (issue 9).

The defect this guards against: the tyre function passed to the kernel as an
argument put its per-process address in numba's cache key, so every process
compiled the kernel again and appended an index entry, until at about a
hundred entries every command failed. Here separate processes share one
``NUMBA_CACHE_DIR`` (a fresh temporary folder) and each simulates two plugin
combinations: an in-repo tyre model without effects, and a tyre model from
another distribution (a package in a temporary folder, registered through
its own ``.dist-info`` entry points, as a third-party plugin would be) with
two effects, out of registry order, so in a kernel of their own (simulation.kernel_plan): the
same naming and fingerprint path as the kernel shared by every registered effect, whose first
compilation took 85 of this test's 100 s (session 27; the shared kernel itself is compiled once by
`workbench precompile` and loaded from the cache by every test that uses effects).
Compilations are counted with numba's ``numba:compile`` event,
fired only for a real compilation (not a load from the cache), and with the
kernels' own cache hit/miss counters; no timing. benchmarks/bench_cache.py is
the long version (150 ``workbench simulate`` processes).
"""

import json
import os
import subprocess
import sys
import textwrap

import pytest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

OTHER_DIST = '''
"""A tyre model from another distribution: a linear brush with a friction cap (test plugin)."""
import math
import numba
from tire_models import TireModel
from workbench.params import ParamSpec

@numba.njit(cache=True)
def _force(s, tan_a, fz, mu, v_slip, p):
    fx, fy = -p[0] * s, -p[1] * tan_a
    size = math.hypot(fx, fy)
    cap = mu * fz
    if size > cap:
        fx, fy = fx * cap / size, fy * cap / size
    return fx, fy

MODEL = TireModel(name="linear_test", description="linear brush capped at mu F_z (test plugin)",
                  params=(ParamSpec("c_s", "N", 20.0, (0.0, 1e7), "longitudinal stiffness per N of load",
                                    per_load=True),
                          ParamSpec("c_a", "N/rad", 17.0, (0.0, 1e7), "cornering stiffness per N of load",
                                    per_load=True)),
                  force=_force)
'''

CHILD = '''
import json
import numpy as np
from numba.core import event
compiled = []
class Count(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Count())

from workbench import registry
from workbench.physics.simulation import kernel_plan, kernels, run_batch

veh = np.array([[1300.0, 1900.0, 1.1, 1.5]])
fz = np.array([[7356.0, 5394.0]])
state0 = np.array([[0.0, 0.0, 0.2, 12.0, 4.0, 1.5], [1.0, -2.0, 2.0, -6.0, 8.0, -2.0]])
inp = np.array([[0.8, 0.1, 0.3, 1.0], [0.6, -0.2, 1.0, 0.0]])
times = np.linspace(0.0, 2.0, 5)
out = {}
for tire_name, effect_names in (("sakai", ()), ("linear_test", ("road_grade", "locked_wheel"))):
    tire = registry.load("tire_models", tire_name)
    effects = [registry.load("effects", n) for n in effect_names]
    tp = np.stack([tire.defaults(fz[0, 0]), tire.defaults(fz[0, 1])])[None]
    # packed SI rows: road_grade 4 % rising towards +x (cos, sin of the slope, downhill unit vector);
    # locked_wheel front-left of a 1.5 m track, friction ratio 1 (front, lateral offset, ratio)
    th = np.arctan(0.04)
    ep = np.array([[np.cos(th), np.sin(th), -1.0, 0.0, 1.0, 0.75, 1.0]]) if effects else None
    final, t_rest, samples = run_batch(tire, state0, veh, inp, fz, tp, 0.01, 10.0, times, 9.81, effects, ep)
    k = kernels(tire, kernel_plan(effects)[0]).simulate_runs  # the kernel run_batch used
    out[tire_name] = {"final": final.tolist(), "samples": samples.tolist(), "t_rest": t_rest.tolist(),
                      "hits": sum(k.stats.cache_hits.values()), "misses": sum(k.stats.cache_misses.values())}
print(json.dumps({"compiled": compiled, "runs": out}))
'''


def _cache_files(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_size for p in folder.rglob("*") if p.is_file()}


def test_separate_processes_reuse_the_kernel_and_the_cache_stops_growing(tmp_path):
    """Three processes on one cache folder: all succeed; the second and third compile nothing of ours.

    Checks: (1) exit status 0 everywhere; (2) the first process compiles (the
    cache is empty, so a zero here would mean the count is broken); (3) the
    later processes fire no compilation event at all and both kernels report
    a cache hit and no miss; (4) the cache folder's files and sizes after the
    second and third process equal those after the first: nothing is
    appended; (5) every process gets the same numbers, bit for bit, so a
    kernel loaded from the cache is the one compiled, and the two plugin
    combinations did not load each other's machine code (they give different
    numbers, checked too).
    """
    site = tmp_path / "site"
    (site / "other_tyres-0.1.dist-info").mkdir(parents=True)
    (site / "other_tyres.py").write_text(textwrap.dedent(OTHER_DIST))
    (site / "other_tyres-0.1.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: other-tyres\n"
                                                                  "Version: 0.1\n")
    (site / "other_tyres-0.1.dist-info" / "entry_points.txt").write_text(
        "[workbench.tire_models]\nlinear_test = other_tyres:MODEL\n")
    cache = tmp_path / "numba-cache"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache),
               PYTHONPATH=os.pathsep.join([str(site), str(ROOT)] + os.environ.get("PYTHONPATH", "").split(
                   os.pathsep)).rstrip(os.pathsep))
    outs, sizes = [], []
    for _ in range(3):
        proc = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        outs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        sizes.append(_cache_files(cache))
    assert len(outs[0]["compiled"]) > 0
    assert any("linear_test" in name for name in outs[0]["compiled"])  # the other distribution's kernel
    for later in outs[1:]:
        assert later["compiled"] == [], later["compiled"]
        for run in later["runs"].values():
            assert run["hits"] == 1 and run["misses"] == 0
    assert sizes[1] == sizes[0] and sizes[2] == sizes[0]
    for later in outs[1:]:
        for name, run in later["runs"].items():
            first = outs[0]["runs"][name]
            assert (run["final"], run["samples"], run["t_rest"]) == (first["final"], first["samples"],
                                                                       first["t_rest"])
    assert outs[0]["runs"]["sakai"]["final"] != outs[0]["runs"]["linear_test"]["final"]


def test_an_edit_of_a_core_file_gives_every_kernel_new_cache_files(tmp_path, monkeypatch):
    """numba checks a cached function against its own file only, and the kernels link code from other
    files (the residual evaluation links simulation.py's run, which links lanes.py's lanes), so an
    edit of one of those alone would leave stale machine code in the cache. The kernels' names carry
    a fingerprint of specialise.CORE_FILES: the same bytes give the same fingerprint (the cache is
    reused), one edited file another (new cache files). Checked on copies of the core files."""
    import shutil

    from workbench import registry
    from workbench.physics import specialise

    force = registry.load("tire_models", "gim").force
    for name in specialise.CORE_FILES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, tmp_path / name)
    original = specialise.fingerprint((force,))
    monkeypatch.setattr(specialise, "_ROOT", tmp_path)
    assert specialise.fingerprint((force,)) == original          # the same bytes elsewhere: the same names
    for name in specialise.CORE_FILES:
        path = tmp_path / name
        path.write_text(path.read_text() + "\n# an edit\n")
        specialise._file_digest.cache_clear()
        edited = specialise.fingerprint((force,))
        assert edited != original, name
        original = edited


def test_an_edit_of_a_helper_in_another_file_gives_the_plugins_kernel_new_cache_files(monkeypatch):
    """Probe (session 29): the impulse and crash3 impact models call compiled helpers in
    impact_models/_rigid.py, ishikawa those of workbench/physics/impact.py; the cache key hashed only
    the plugin's own file, so after an edit of a helper the next process ran the old machine code
    (the estimate's objective 0.04308 where a fresh cache gives 0.01257). The key now covers the
    files of every compiled function a plugin calls (by the names its code uses). Checked by
    making the digest of one helper file read as edited: the kernels that call into it get another
    fingerprint, the others keep theirs."""
    from workbench import registry
    from workbench.physics import specialise

    kernels = {n: registry.load("impact_models", n).kernel for n in ("impulse", "crash3", "ishikawa", "smac")}
    deps = {n: [m for m, _ in specialise.compiled_dependencies(k.py_func)] for n, k in kernels.items()}
    assert "impact_models._rigid" in deps["impulse"] and "impact_models._rigid" in deps["crash3"]
    assert "workbench.physics.impact" in deps["ishikawa"] and deps["smac"] == ["impact_models.smac"]
    before = {n: specialise.fingerprint((k,)) for n, k in kernels.items()}
    real = specialise._file_digest

    def edited(path):
        return "edited" if path.endswith("_rigid.py") else real(path)

    monkeypatch.setattr(specialise, "_file_digest", edited)
    after = {n: specialise.fingerprint((k,)) for n, k in kernels.items()}
    assert {n for n in kernels if after[n] != before[n]} == {"impulse", "crash3"}


def test_a_constant_or_package_path_helper_a_plugin_uses_is_in_its_cache_key(tmp_path, monkeypatch):
    """Session 32's probe: a third-party tyre model read a constant from another module of its package
    (``from plug.consts import SCALE``; numba freezes the value into the machine code) and called a
    helper through a package path (``plug.helpers.sat``); an edit of either kept the old kernel,
    exit 0 with the old numbers. The key now covers every constant the compiled code reads as a
    global and helpers reached through modules. Checked on such a package written here: another
    value of the constant, or the helper's file read as edited, gives another fingerprint."""
    import importlib

    from workbench.physics import specialise

    pkg = tmp_path / "plug32"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "consts.py").write_text("SCALE = 1.0\n")
    (pkg / "helpers.py").write_text("from numba import njit\n\n\n@njit\ndef sat(x):\n    return min(x, 1.0)\n")
    (pkg / "tyre.py").write_text("from numba import njit\n\nimport plug32.helpers\nfrom plug32.consts import SCALE\n\n\n"
                                 "@njit\ndef force(s, tan_a, fz, mu, v_slip, p):\n"
                                 "    return -SCALE * plug32.helpers.sat(s) * mu * fz, 0.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    tyre = importlib.import_module("plug32.tyre")
    files = [m for m, _ in specialise.compiled_dependencies(tyre.force.py_func)]
    assert files == ["plug32.tyre", "plug32.helpers"], files
    before = specialise.fingerprint((tyre.force,))
    assert specialise.fingerprint((tyre.force,)) == before           # the same code: the same key
    monkeypatch.setattr(tyre, "SCALE", 0.5)                          # consts.py edited, imported anew
    assert specialise.fingerprint((tyre.force,)) != before
    monkeypatch.setattr(tyre, "SCALE", 1.0)
    assert specialise.fingerprint((tyre.force,)) == before
    real = specialise._file_digest
    monkeypatch.setattr(specialise, "_file_digest", lambda path: "edited" if path.endswith("helpers.py") else real(path))
    assert specialise.fingerprint((tyre.force,)) != before


DAMAGED = '''
import sys, warnings
import numba
from workbench.physics.numba_cache import compiled_call

@numba.njit(cache=True)
def inner(x):
    return 2.0 * x

@numba.njit(cache=True)
def twice(x):
    return inner(x)

def fault(e):
    return RuntimeError("a plugin's fault: " + type(e).__name__)

with warnings.catch_warnings(record=True) as said:
    warnings.simplefilter("always")
    print(compiled_call(lambda: twice(21.0), fault))
print("mended" if any("was damaged" in str(w.message) for w in said) else "clean",
      sum("was damaged" in str(w.message) for w in said))
'''


def test_a_damaged_cache_file_is_removed_and_compiled_again_and_a_full_cache_is_named(tmp_path, monkeypatch):
    """Session 40's installation probe: a cache file torn (truncated to 0 bytes, as a power cut or a full disk
    leaves it) failed every later command with "EOFError raised inside the compiled simulation ... a plugin's
    is the likely source", and deleting the cache by hand was the only mend; a full disk under the cache was a
    plugin fault too. Reference: a real numba cache of a one-line function (its own module in a temporary
    folder, its own NUMBA_CACHE_DIR): first process compiles and saves (clean), then its data file (.nbc) and
    then its index (.nbi) are truncated, and each next process gets the right value 42 with the damaged file
    removed and said (mended), and the one after loads clean; with both kernels' indexes torn (one calls the
    other), one process mends both. An OSError inside numba's cache is no plugin's fault: reading, a CacheFault
    naming the folder; saving (no space left), the kernel runs uncached with a warning."""
    import errno

    from workbench.physics import numba_cache

    (tmp_path / "damaged_mod.py").write_text(DAMAGED)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"}

    def run():
        out = subprocess.run([sys.executable, "-c", "import damaged_mod"], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        return out.stdout.split()

    assert run() == ["42.0", "clean", "0"]
    for pattern in ("*.nbc", "*.nbi"):
        (hit,) = list((tmp_path / "cache").rglob(f"damaged_mod.twice-*{pattern[1:]}"))
        hit.write_bytes(b"")
        assert run() == ["42.0", "mended", "1"], pattern
        assert run() == ["42.0", "clean", "0"], pattern
    # both kernels' indexes torn (a kernel calls a kernel: the review of this change mended one per command)
    for hit in (tmp_path / "cache").rglob("damaged_mod.*.nbi"):
        hit.write_bytes(b"")
    assert run() == ["42.0", "mended", "2"]
    assert run() == ["42.0", "clean", "0"]

    # an OSError raised in numba's cache code: a frame of a file named numba/core/caching.py whose `self`
    # holds the folder, as numba's IndexDataCacheFile does
    # (reading: exit 1 naming the folder; saving: numba has the kernel in memory already, so the call made again
    # runs, uncached, with a warning)
    src = ("def _load_index(self):\n    raise OSError(13, 'Permission denied')\n"
           "def _save_data(self, calls):\n    calls.append(1)\n    if len(calls) == 1:\n"
           "        raise OSError(28, 'No space left on device')\n    return 42\n")
    scope = {}
    exec(compile(src, str(tmp_path / "numba" / "core" / "caching.py"), "exec"), scope)
    holder = type("IndexDataCacheFile", (), {"_cache_path": "/cache/folder", "_index_path": "/cache/folder/x.nbi"})()
    with pytest.raises(numba_cache.CacheFault, match=r"numba could not use its cache in /cache/folder: .*Permission"):
        numba_cache.compiled_call(lambda: scope["_load_index"](holder), lambda e: RuntimeError("plugin"))
    calls = []
    with pytest.warns(numba_cache.CacheMended, match="could not save a compiled kernel in /cache/folder"):
        assert numba_cache.compiled_call(lambda: scope["_save_data"](holder, calls), lambda e: RuntimeError()) == 42
    assert calls == [1, 1]
    with pytest.raises(RuntimeError, match="plugin"):   # raised elsewhere: a plugin's, as before
        numba_cache.compiled_call(lambda: 1 / 0, lambda e: RuntimeError("plugin"))
    assert errno.ENOSPC == 28


def test_a_cache_folder_numba_cannot_write_is_replaced_before_numba_is_imported(tmp_path):
    """Session 40's installation probe: where numba can write no cache folder (a read-only install run by a
    user with no home, or an unwritable NUMBA_CACHE_DIR) the first @njit(cache=True) raised at import, so every
    command, --version too, ended in a traceback. workbench/__init__.py sets an unwritable NUMBA_CACHE_DIR aside
    for numba's own folders where one can be written, else picks a private folder of the user's in the
    temporary directory, and says so on stderr. Reference: NUMBA_CACHE_DIR inside a regular file (no folder can
    be made there, whatever the user's rights: the test may run as root) is set aside, this checkout's own
    __pycache__ being writable, and the command runs; a writable one, relative and not made yet, is kept
    without a word. The temporary folder is used only where it is this user's, a real folder and closed to
    others (numba loads its files with pickle: the review of this change)."""
    from workbench import _own_private_folder

    afile = tmp_path / "afile"
    afile.write_text("")
    probe = "import os, workbench; print(os.environ.get('NUMBA_CACHE_DIR'))"
    for given, kept in ((str(afile / "cache"), False), ("relative-cache-not-made-yet", True)):
        env = {**os.environ, "NUMBA_CACHE_DIR": given, "PYTHONPATH": str(ROOT)}
        out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=120,
                             cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == (given if kept else "None"), out.stdout
        assert ("cannot be written" in out.stderr) == (not kept), out.stderr
    env = {**os.environ, "NUMBA_CACHE_DIR": str(afile / "cache"), "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-m", "workbench.cli", "--version"], env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr
    mine = tmp_path / "private"
    assert _own_private_folder(str(mine)) and (mine.stat().st_mode & 0o777) == 0o700
    mine.chmod(0o777)
    assert not _own_private_folder(str(mine))                     # open to others: not used
    (tmp_path / "link").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    (tmp_path / "elsewhere").mkdir(mode=0o700)
    assert not _own_private_folder(str(tmp_path / "link"))        # a symlink: not used


def test_ctrl_c_dropped_inside_numbas_compiler_ends_as_an_interrupt():
    """Session 40's probe: Ctrl-C while numba compiled was raised inside a ctypes callback, printed and dropped
    there ("Exception ignored"), and the RuntimeError that followed ("no compiled object yet") was reported as
    a damaged cache, exit 1. The command's signal handlers count each interrupt (errors.SIGNALS): an exception
    of a compiled call during which one came is that interrupt (KeyboardInterrupt, exit 130; SIGTERM's
    Terminated, 143), not a cache's or plugin's fault; one that came before the call changes nothing (the
    review: a flag set once turned every later fault of the process into an interrupt). The handler itself:
    SIGINT sent to this process inside terminated_as_interrupt raises KeyboardInterrupt and is counted, and
    the previous handler is back after the block."""
    import os
    import signal

    from workbench import errors
    from workbench.physics.numba_cache import compiled_call

    # Python's own Ctrl-C handler, as a command's process has it (a pytest-xdist worker ignores SIGINT)
    outer = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        count = errors.SIGNALS[0]
        with errors.terminated_as_interrupt():
            with pytest.raises(KeyboardInterrupt):
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(10 ** 6):   # the handler runs between bytecodes
                    pass
        assert errors.SIGNALS[0] == count + 1 and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, outer)

    def boom():
        raise RuntimeError("no compiled object yet")

    with pytest.raises(RuntimeError, match="plugin"):   # an interrupt before the call: a plugin's fault as before
        compiled_call(boom, lambda e: RuntimeError("plugin"))

    def interrupted_inside(kind):
        def call():
            errors.SIGNALS[0], errors.SIGNALS[1] = errors.SIGNALS[0] + 1, kind   # as the handler does, dropped
            raise RuntimeError("no compiled object yet")
        return call

    with pytest.raises(KeyboardInterrupt) as got:
        compiled_call(interrupted_inside(KeyboardInterrupt), lambda e: RuntimeError("plugin"))
    assert type(got.value) is KeyboardInterrupt
    with pytest.raises(errors.Terminated):
        compiled_call(interrupted_inside(errors.Terminated), lambda e: RuntimeError("plugin"))
