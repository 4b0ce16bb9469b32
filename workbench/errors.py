"""Errors that the command line turns into exit status 2 (bad input), and SIGTERM as an interrupt."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One thing wrong with an input: where (file, key) and what."""

    file: str
    key: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}: " if self.file else ""
        key = f"{self.key}: " if self.key else ""
        return f"{where}{key}{self.message}"


class InputError(Exception):
    """Bad input (a case or experiment file, a plugin name, an option value).

    Carries every problem found, so a user fixes a file in one pass.
    """

    def __init__(self, problems: list[Problem] | Problem | str, *, file: str = "", key: str = ""):
        if isinstance(problems, str):
            problems = [Problem(file, key, problems)]
        elif isinstance(problems, Problem):
            problems = [problems]
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


def have_none(ids) -> str:
    """"A has none" / "A and B have none": the vehicles a table is missing from, in a sentence."""
    ids = list(ids)
    return (f"{ids[0]} has none" if len(ids) == 1
            else f"{', '.join(ids[:-1])} and {ids[-1]} have none")


#: the running command's name, set by the command line (workbench.cli.main): warnings printed from
#: inside the work carry it, as errors do ("workbench run: warning: ...")
COMMAND = ""


def warn(message: str) -> None:
    """One warning line on stderr in the commands' format."""
    import sys

    print(f"workbench {COMMAND}: warning: {message}" if COMMAND else f"warning: {message}", file=sys.stderr)



class Terminated(KeyboardInterrupt):
    """SIGTERM (a batch system's kill, ``kill PID``) in the command's own process: ended as Ctrl-C
    is, with the same word on how to go on (it was exit 143 with nothing said)."""


#: the interrupts (Ctrl-C, SIGTERM) that came while :func:`terminated_as_interrupt` ran, and the exception of the
#: last: one raised inside a C callback (numba's compiler) is printed and dropped there, and what fails after it
#: is the interrupt's doing (session 40's probe: "no compiled object yet", reported as a damaged cache, exit 1).
#: A count, so that a call can tell an interrupt during itself from an earlier one (workbench.physics.numba_cache)
SIGNALS = [0, KeyboardInterrupt]


def raise_if_interrupted(since: int, exc: BaseException) -> None:
    """Raise the interrupt that came after ``since`` (a :data:`SIGNALS` count), from ``exc``, if one did."""
    if SIGNALS[0] != since:
        raise SIGNALS[1]() from exc


@contextlib.contextmanager
def terminated_as_interrupt():
    """SIGTERM raises :class:`Terminated` in this process while the block runs (the handler before
    it restored after). A worker process forked meanwhile inherits the handler; there it dies of
    the signal as it would have. Ctrl-C raises KeyboardInterrupt as before; both are counted in
    :data:`SIGNALS`."""
    import os
    import signal

    pid = os.getpid()

    def handler(signum, frame):
        if os.getpid() != pid:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGTERM)
            return
        SIGNALS[0], SIGNALS[1] = SIGNALS[0] + 1, Terminated
        raise Terminated

    def on_int(signum, frame):
        SIGNALS[0], SIGNALS[1] = SIGNALS[0] + 1, KeyboardInterrupt
        signal.default_int_handler(signum, frame)

    try:
        previous = signal.signal(signal.SIGTERM, handler)
        previous_int = signal.signal(signal.SIGINT, on_int) if signal.getsignal(signal.SIGINT) is \
            signal.default_int_handler else None
    except ValueError:   # not the main thread (a program embedding workbench): SIGTERM left as it is
        previous = previous_int = None
    try:
        yield
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if previous_int is not None:
            signal.signal(signal.SIGINT, previous_int)


def interrupted(exc: KeyboardInterrupt, command: str = "", how: str = "") -> int:
    """Ctrl-C (exit 130) or SIGTERM (:class:`Terminated`, exit 143): one line on stderr, with ``how``
    to go on where a command has a way; ``command`` "" before the command is known."""
    import sys

    term = isinstance(exc, Terminated)
    print(f"workbench{' ' + command if command else ''}: " + ("terminated (SIGTERM)" if term else "interrupted")
          + how, file=sys.stderr)
    return 143 if term else 130
