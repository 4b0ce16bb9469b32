"""workbench: reconstruct traffic accidents and compare the estimators that do it."""

import os
import sys
import tempfile

__version__ = "0.1.0"


def _writable(folder: str) -> bool:
    """Whether ``folder`` (or, not there yet, the nearest folder above it that is) can be written."""
    while folder and not os.path.exists(folder):
        parent = os.path.dirname(folder)
        if parent == folder:
            return False
        folder = parent
    return os.path.isdir(folder) and os.access(folder, os.W_OK | os.X_OK)


def _numba_cache_folder() -> None:
    """A cache folder numba can write, chosen before numba is imported. numba caches beside the source
    (``__pycache__``) or in the user's cache folder (``$XDG_CACHE_HOME/numba``, ``~/.cache/numba``), or in
    ``NUMBA_CACHE_DIR`` where that is set; where it can write none of them, the first ``@njit(cache=True)``
    raises at import ("no locator available"), so every command, ``--version`` too, ended in a traceback
    (session 40's installation probe: a read-only install run by a user with no home). Then the kernels
    go to a folder of this user's in the temporary directory, said once on stderr."""
    if "numba" in sys.modules:   # configured already (a script that imported numba first): its choice
        return
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        if _writable(given):
            return
        why = f"NUMBA_CACHE_DIR={given} cannot be written"
    else:
        here = os.path.dirname(os.path.abspath(__file__))
        user = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "numba")
        if _writable(os.path.join(here, "__pycache__")) or (user.startswith(os.sep) and _writable(user)):
            return
        why = f"neither the installed package ({here}) nor the user's cache folder ({user}) can be written"
    folder = os.path.join(tempfile.gettempdir(), f"workbench-numba-cache-{os.getuid() if hasattr(os, 'getuid') else 0}")
    os.environ["NUMBA_CACHE_DIR"] = folder
    print(f"workbench: warning: {why}: numba's compiled kernels are cached in {folder} (set NUMBA_CACHE_DIR to a "
          "writable folder to choose one; docs/interface.md, precompile)", file=sys.stderr)


_numba_cache_folder()
