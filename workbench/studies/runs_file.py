"""An experiment's runs.csv (``workbench run``): its key columns, its rows written one at a time,
and read back for ``--resume`` (a file of another experiment, a damaged or repeated row refused
untouched; a torn last line cut off), and the rows of runs that ended in an estimator's fault taken
out so that a resume runs them again. The mismatch study reads its own runs.csv with :func:`read_done`.
"""

from __future__ import annotations

import csv
import io as _io
import math
from pathlib import Path

import numpy as np

from workbench import io
from workbench.errors import InputError, warn

KEY_COLUMNS = ["case", "truth_tire_model", "tire_model", "estimator", "seed", "max_evals", "objective"]
#: key columns an experiment that crosses impact models adds after tire_model (workbench.studies.impact_cross)
IMPACT_KEYS = ["truth_impact_model", "impact_model"]
#: the columns of the Jacobian's singular values, rank and condition (identifiability = true)
JACOBIAN = "jac_"
#: the start of a row's message where the estimator broke its contract (run_one; summary.run_lines)
FAULT = "estimator fault"


def _format(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "True" if v else "False"
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else repr(float(v))
    return str(v)


def _line(columns: list[str], row: dict) -> str:
    buf = _io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_format(row.get(c)) for c in columns])
    return buf.getvalue()


#: the parts of a run's identity (:func:`task_key`), the impact models inserted after tire_model where crossed
KEY_PARTS = ["case", "truth_tire_model", "tire_model", "estimator", "seed", "max_evals"]


def key_names(crossed: bool) -> list[str]:
    """The columns of a run's identity in :func:`task_key`'s order: :data:`KEY_PARTS`, the impact models after
    tire_model where the experiment crosses them."""
    return KEY_PARTS[:3] + (IMPACT_KEYS if crossed else []) + KEY_PARTS[3:]


def task_key(row: dict) -> tuple:
    """A run's identity (:func:`key_names`); the impact models are part of it only where the experiment crosses
    them. Seeds and budgets as whole numbers, the rest as text (an empty truth tyre model: observed data)."""
    crossed = any(row.get(k) for k in IMPACT_KEYS)
    return tuple(int(row[n]) if n in ("seed", "max_evals") else str(row.get(n) or "") for n in key_names(crossed))


def _first_difference(found: list[str], wanted: list[str]) -> str:
    """Where a runs.csv header first differs from the experiment's, for the refusal's message (the
    order of impact models or cases listed decides the order of their parameter columns)."""
    for k, (a, b) in enumerate(zip(found + [""] * len(wanted), wanted + [""] * len(found))):
        if a == b:
            continue
        where = f": column {k + 1} is {a!r} there, {b!r} here" if a and b else \
            f": {len(found)} columns there, {len(wanted)} here"
        if a.startswith(JACOBIAN) or b.startswith(JACOBIAN):
            # the one setting that adds columns (session 41's probe: identifiability switched off read as
            # a foreign file whose cases were listed in another order)
            return (f"{where}; the Jacobian columns ({JACOBIAN}*) are written where identifiability = true: "
                    f"it is {'on' if a.startswith(JACOBIAN) else 'off'} for the rows there")
        # (a count that differs is another set of columns, not another order: the review)
        return f"{where}; the order of the cases and impact models listed sets it" if a and b else where
    return ""


def _not_a_run(row_key: tuple, keys: set[tuple]) -> str:
    """Which part of a row's key (:func:`task_key`) no run of the experiment has, for `run`'s refusal
    (session 41's probe: "line 2 is not a run of this experiment" for a changed budget or seed list)."""
    crossed = len(row_key) == len(KEY_PARTS) + len(IMPACT_KEYS)
    names = key_names(crossed)
    alike = [k for k in keys if len(k) == len(row_key)]
    if not alike:
        return f" (it is a run of an experiment that {'crosses' if crossed else 'does not cross'} impact models)"
    for i, name in enumerate(names):
        have = sorted({k[i] for k in alike}, key=str)
        if row_key[i] not in have:
            shown = ", ".join(repr(v) for v in have[:6]) + (", ..." if len(have) > 6 else "")
            return f" (its {name} {row_key[i]!r} is none of this experiment's: {shown})"
    return " (each of its values is the experiment's, not in this combination: its cross or its pairs changed)"


def read_done(runs_csv: Path, columns: list[str], keys: set[tuple] | None = None, key=None,
              what: str = "experiment") -> set[tuple]:
    """Keys of the whole rows of an existing runs.csv; a torn last line is cut off the file.

    The file is checked to be this experiment's first (its header is ``columns``
    and every whole row is one of its runs, ``keys``): a foreign file is refused
    untouched. ``key``: a run's identity from its row (default :func:`task_key`; the mismatch
    study passes its own, and ``what`` = "study" for its messages).
    """
    key_of = task_key if key is None else key
    raw = runs_csv.read_bytes()
    whole = raw[: raw.rfind(b"\n") + 1]
    header = ",".join(columns).encode() + b"\n"
    if not whole and header.startswith(raw):
        rows = []  # empty, or our own header torn by a kill
    else:
        try:
            rows = list(csv.reader(_io.StringIO(whole.decode("utf-8"))))
        except (UnicodeDecodeError, csv.Error):
            rows = None
        if not rows or rows[0] != columns:
            where = _first_difference(rows[0] if rows else [], columns)
            raise InputError(f"{runs_csv} was not written by this {what} (its columns differ{where}); "
                             "left as it is: move it away or choose another --out", key="--resume")
    done, first = set(), {}
    for n, values in enumerate(rows[1:], 2):
        if len(values) != len(columns):
            # only the last line can be torn by a kill (cut off above); a short row inside the file was
            # skipped, its run made again and appended, and the tables then counted both
            raise InputError(f"{runs_csv} line {n} has {len(values)} values for {len(columns)} columns: the file was "
                             "edited or damaged; left as it is: mend or remove that line, or choose another --out",
                             key="--resume")
        try:
            row_key = key_of(dict(zip(columns, values)))
        except ValueError:
            row_key = None
        if keys is not None and row_key not in keys:
            # (the mismatch study keys a run by its budget and seed too: session 40's probe, a changed max_evals or
            # a smaller --seeds was "not a run", as if the file were another's)
            other = (" (or a run of it under other settings: another max_evals, or a seed that --seeds now leaves "
                     "out)") if what == "study" else _not_a_run(row_key, keys) if key is None and row_key else ""
            raise InputError(f"{runs_csv} line {n} is not a run of this {what}{other}; left as it is: move it away "
                             "or choose another --out", key="--resume")
        if row_key is not None and row_key in first:
            # (two files joined, a line pasted twice: every table counted the run twice, session 38's probe)
            raise InputError(f"{runs_csv} line {n} is the run of line {first[row_key]} again: the file was edited "
                             "or joined; left as it is: remove one of the two lines, or choose another --out",
                             key="--resume")
        first[row_key] = n
        done.add(row_key)
    if raw != whole:
        with open(runs_csv, "r+b") as fh:
            fh.truncate(len(whole) if rows else 0)
        if rows:   # (said: a resume cut it without a word, session 39's probe)
            warn(f"{runs_csv}: its last line was torn (a run cut off while it was written) and is dropped; that "
                 f"run is made again ({len(done):,} whole rows kept)")
    return done


def drop_fault_rows(runs_csv: Path, columns: list[str]) -> set[tuple]:
    """The rows of runs that ended in an estimator's fault (FAULT), taken out of runs.csv (rewritten
    whole, atomically) so that a resume runs them again, after the plugin was mended; their keys."""
    with open(runs_csv, encoding="utf-8", newline="") as fh:
        rows = list(csv.reader(fh))
    k = columns.index("message")
    faulty = [len(r) > k and r[k].startswith(FAULT) for r in rows[1:]]
    if not any(faulty):
        return set()
    keep = [r for r, f in zip(rows[1:], faulty) if not f]
    dropped = {task_key(dict(zip(columns, r))) for r, f in zip(rows[1:], faulty) if f}
    buf = _io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([rows[0]] + keep)
    io.write_text(runs_csv, buf.getvalue())
    return dropped
