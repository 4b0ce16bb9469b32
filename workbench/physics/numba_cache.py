"""numba's on-disk cache told apart from a plugin's fault, and mended where it can be.

The first call of a compiled kernel in a process loads it from numba's cache (or compiles and saves
it). An exception raised there is no plugin's: a cache file torn by a power cut or a full disk
(EOFError, "pickle data was truncated"), a cache folder out of space or not writable (OSError).
Both were reported as "raised inside the compiled simulation ... a plugin's is the likely source"
(session 40's installation probe), and a damaged file failed every later command until deleted by
hand. Here: a damaged index or data file is removed and the call made once more (numba then
compiles the kernel and saves it anew: the cache only saves compile time); a folder numba cannot
read or write is an error naming it. Which frames are numba's cache: those of
``numba/core/caching.py`` (its ``IndexDataCacheFile`` holds the index's path).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Callable

from workbench.errors import InputError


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
    return [p for f in frames if isinstance(p := getattr(f.f_locals.get("self"), attr, None), str)]


def compiled_call(call: Callable, fault: Callable[[Exception], Exception]):
    """``call()``, a compiled kernel's first call perhaps: InputError and MemoryError pass as they are; an
    exception of numba's cache is mended (a damaged file removed, the call made once more) or raised as
    :class:`CacheFault`; any other is ``fault(e)`` (CaseModel.plugin_fault: a plugin raised)."""
    for attempt in (1, 2):
        try:
            return call()
        except (InputError, MemoryError):
            raise
        except Exception as e:
            frames = _cache_frames(e)
            if not frames:
                raise fault(e) from e
            folder = (_paths(frames, "_cache_path") or ["numba's cache folder"])[0]
            if isinstance(e, OSError):   # out of space, read-only, no permission: the folder, not a file's content
                raise CacheFault(f"numba could not use its cache in {folder}: {e}; free space there or make it "
                                 "writable, or set NUMBA_CACHE_DIR to a writable folder with room (the cache only "
                                 "saves compile time)") from e
            index = _paths(frames, "_index_path")
            if attempt == 2 or not index:
                raise CacheFault(f"numba's cache in {folder} is damaged ({type(e).__name__}: {e}); delete that "
                                 "folder's .nbi and .nbc files, or set NUMBA_CACHE_DIR to another folder") from e
            try:
                os.remove(index[0])   # without its index numba finds no entry: it compiles and saves anew
            except FileNotFoundError:
                pass
            except OSError as err:
                raise CacheFault(f"numba's cache file {index[0]} is damaged ({type(e).__name__}: {e}) and could "
                                 f"not be removed ({err}); delete it, or set NUMBA_CACHE_DIR to another folder") from e
            warnings.warn(f"numba's cache file {index[0]} was damaged ({type(e).__name__}: {e}): removed, and its "
                          "kernel compiled again", CacheMended, stacklevel=2)
    raise AssertionError("unreachable")
