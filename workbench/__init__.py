"""workbench: reconstruct traffic accidents and compare the estimators that do it."""

import os
import stat
import sys
import tempfile

__version__ = "0.1.0"


def _writable(folder: str) -> bool:
    """Whether ``folder`` (or, not there yet, the nearest folder above it that is) can be written."""
    folder = os.path.abspath(folder)
    while not os.path.exists(folder):
        parent = os.path.dirname(folder)
        if parent == folder:
            return False
        folder = parent
    return os.path.isdir(folder) and os.access(folder, os.W_OK | os.X_OK)


def _user_cache() -> str:
    """numba's user-wide cache folder, as its appdirs rule gives it per platform (without importing numba,
    which would read its configuration before NUMBA_CACHE_DIR is chosen)."""
    if sys.platform.startswith("win"):
        return os.path.join(os.environ.get("LOCALAPPDATA") or os.path.expanduser("~"), "numba")
    if sys.platform == "darwin":
        return os.path.expanduser("~/Library/Caches/numba")
    return os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "numba")


def _own_private_folder(folder: str) -> bool:
    """Whether ``folder`` is a real folder of this user's that no one else may write (a cache numba loads
    with pickle must not be one another user can plant files in: the review of session 40)."""
    try:
        if not os.path.isdir(folder):
            os.makedirs(folder, mode=0o700)
        st = os.lstat(folder)
    except OSError:
        return False
    mine = not hasattr(os, "getuid") or st.st_uid == os.getuid()
    return stat.S_ISDIR(st.st_mode) and mine and not st.st_mode & 0o022 and os.access(folder, os.W_OK | os.X_OK)


def _numba_cache_folder() -> None:
    """A cache folder numba can write, chosen before numba is imported. numba caches in ``NUMBA_CACHE_DIR``
    where that is set, else beside the source (``__pycache__``), else in the user's cache folder; where it
    can write none of them the first ``@njit(cache=True)`` raised at import ("no locator available"), so
    every command, ``--version`` too, ended in a traceback (session 40's installation probe: a read-only
    install run by a user with no home). An unwritable NUMBA_CACHE_DIR is set aside for numba's own
    folders where one can be written; where none can, the kernels go to a private folder of this user's
    in the temporary directory. Said once on stderr."""
    if "numba" in sys.modules:   # configured already (a script that imported numba first): its choice
        return
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given and _writable(given):
        return
    here = os.path.dirname(os.path.abspath(__file__))
    user = _user_cache()
    own = _writable(os.path.join(here, "__pycache__")) or (os.path.isabs(user) and _writable(user))
    if not given and own:
        return
    why = (f"NUMBA_CACHE_DIR={given} cannot be written" if given else
           f"neither the installed package ({here}) nor the user's cache folder ({user}) can be written")
    if own:   # numba's own folders, as without the setting
        del os.environ["NUMBA_CACHE_DIR"]
        print(f"workbench: warning: {why}: numba's compiled kernels are cached in its own folders instead",
              file=sys.stderr)
        return
    try:
        folder = os.path.join(tempfile.gettempdir(),
                              f"workbench-numba-cache-{os.getuid() if hasattr(os, 'getuid') else 'user'}")
        if not _own_private_folder(folder):   # taken by another user, or open to others: a fresh one
            folder = tempfile.mkdtemp(prefix="workbench-numba-cache-")
    except OSError:   # no temporary folder either: numba's own error, then
        return
    os.environ["NUMBA_CACHE_DIR"] = folder
    print(f"workbench: warning: {why}: numba's compiled kernels are cached in {folder} (set NUMBA_CACHE_DIR to a "
          "writable folder to choose one; docs/interface.md, precompile)", file=sys.stderr)


_numba_cache_folder()
