"""The folder lock: one workbench process writing into an output folder at a time.

Owns :data:`LOCK_NAME` and :func:`folder_lock` (re-exported by :mod:`workbench.io`, where the
commands find them, ``io.folder_lock``).
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path


LOCK_NAME = ".workbench.lock"


@contextmanager
def folder_lock(out_dir: Path, key: str = "--out"):
    """Hold ``out_dir/.workbench.lock`` while a command writes there; InputError naming the holder if taken.

    An advisory ``flock``: the kernel releases it when its holder dies, so the lock
    of a killed run is taken over by the next one (the pid in the file is only for
    the message).
    """
    import fcntl

    from workbench.errors import InputError

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / LOCK_NAME
    created = not path.exists()
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "unknown"
            raise InputError(f"{out_dir} is in use by another workbench process (pid {holder}, lock file "
                             f"{path}); wait for it to finish or choose another --out", key=key) from None
        before = os.pread(fd, 64, 0)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            yield path
        except InputError:
            # refused (bad input): a lock file this call put in the folder goes too, so that the
            # folder is left as it was (session 29's probe: a user's folder kept .workbench.lock).
            # Unlinked while held: a process that opened it meanwhile fails its non-blocking lock.
            # One that was there keeps what it held (a refused --resume rewrote it with its own pid)
            if created:
                path.unlink(missing_ok=True)
            else:
                os.ftruncate(fd, 0)
                os.pwrite(fd, before, 0)
            raise
    finally:
        os.close(fd)  # releases the lock; otherwise the file stays (removing it would race a waiting process)
