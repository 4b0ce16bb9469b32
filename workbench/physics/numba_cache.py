"""numba's on-disk cache told apart from a plugin's fault, and mended where it can be.

The first call of a compiled kernel in a process loads it from numba's cache (or compiles and saves
it). An exception raised there is no plugin's: a cache file torn by a crash or a power cut
(EOFError, "pickle data was truncated"), a cache folder out of space or not writable (OSError).
Both were reported as "raised inside the compiled simulation ... a plugin's is the likely source"
(session 40's installation probe), and a damaged file failed every later command until deleted by
hand. Here: a damaged index or data file is removed and the call made again (numba then
compiles the kernel and saves it anew: the cache only saves compile time), once for each damaged
file; a save that fails (no space left) leaves the kernel running uncached, with a warning; a
folder numba cannot read is an error naming it. Which frames are numba's cache: those of
``numba/core/caching.py`` (its ``IndexDataCacheFile`` holds the index's path).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Callable

from workbench.errors import SIGNALS, InputError, raise_if_interrupted


class CacheFault(RuntimeError):
    """numba's cache folder cannot be read or written (exit 1, naming the folder)."""


class CacheMended(UserWarning):
    """A damaged cache file was removed and its kernel compiled again."""


def _cache_frames(exc: BaseException) -> list:
    frames, tb = [], exc.__traceback__
    while tb is not None:
        if Path(tb.tb_frame.f_code.co_filename).parts[-3:] == ("numba", "core", "caching.py"):
            frames.append(tb.tb_frame)
        tb = tb.tb_next
    return frames


def _paths(frames, attr: str) -> list[str]:
    """``attr`` of each frame's ``self`` (numba's IndexDataCacheFile), or of the file object a ``Cache`` holds."""
    out = []
    for f in frames:
        slf = f.f_locals.get("self")
        for obj in (slf, getattr(slf, "_cache_file", None)):
            if isinstance(p := getattr(obj, attr, None), str) and p not in out:
                out.append(p)
    return out


#: numba's cache functions that write (a save's OSError leaves the compiled kernel in memory: numba adds it
#: before saving, so the call made again runs; dispatcher.Dispatcher.compile)
_SAVING = ("save_overload", "_save_overload", "save", "_save_index", "_save_data", "_open_for_write",
           "ensure_cache_path")
#: damaged files mended in one call at most (kernels call kernels: one torn file each)
MAX_MENDS = 16


def compiled_call(call: Callable, fault: Callable[[Exception], Exception]):
    """``call()``, a compiled kernel's first call perhaps: InputError and MemoryError pass as they are; an
    exception of numba's cache is mended (a damaged file removed, the call made again, for each damaged file
    in turn), passed over with a warning (a save that failed: the kernel runs, uncached) or raised as
    :class:`CacheFault`; any other is ``fault(e)`` (CaseModel.plugin_fault: a plugin raised)."""
    removed: list[str] = []
    unsaved = False
    while True:
        since = SIGNALS[0]
        try:
            return call()
        except (InputError, MemoryError):
            raise
        except Exception as e:
            # Ctrl-C or SIGTERM during this call, dropped inside numba's compiler: this is its doing, not a fault
            raise_if_interrupted(since, e)
            frames = _cache_frames(e)
            if not frames:
                raise fault(e) from e
            folder = (_paths(frames, "_cache_path") or ["numba's cache folder"])[0]
            if isinstance(e, OSError):   # out of space, read-only, no permission: the folder, not a file's content
                if not unsaved and any(f.f_code.co_name in _SAVING for f in frames):
                    unsaved = True
                    warnings.warn(f"numba could not save a compiled kernel in {folder}: {e}; it runs uncached, and "
                                  "the next command compiles it again (free space there, or set NUMBA_CACHE_DIR to "
                                  "a writable folder with room)", CacheMended, stacklevel=2)
                    continue
                raise CacheFault(f"numba could not use its cache in {folder}: {e}; free space there or make it "
                                 "writable, or set NUMBA_CACHE_DIR to a writable folder with room (the cache only "
                                 "saves compile time)") from e
            index = [p for p in _paths(frames, "_index_path") if p not in removed]
            if not index or len(removed) >= MAX_MENDS:
                raise CacheFault(f"numba's cache in {folder} failed ({type(e).__name__}: {e}); if its files are "
                                 "damaged, delete that folder's .nbi and .nbc files, or set NUMBA_CACHE_DIR to "
                                 "another folder") from e
            try:
                os.remove(index[0])   # without its index numba finds no entry: it compiles and saves anew
            except FileNotFoundError:
                pass
            except OSError as err:
                raise CacheFault(f"numba's cache file {index[0]} is damaged ({type(e).__name__}: {e}) and could "
                                 f"not be removed ({err}); delete it, or set NUMBA_CACHE_DIR to another folder") from e
            removed.append(index[0])
            warnings.warn(f"numba's cache file {index[0]} was damaged ({type(e).__name__}: {e}): removed, and its "
                          "kernel compiled again", CacheMended, stacklevel=2)
