"""Walking a TOML table against a declarative schema, collecting every problem.

Owns the schema primitives (:class:`Key` and its constructors, the common
checks), the :class:`Walker` that checks data against a schema and reports each
fault with file, key and reason, and :func:`read_toml`, the one reader of TOML
files (cases, experiments, studies, vehicle specifications, validation files).
The case schema itself lives in :mod:`workbench.cases.loader`.
"""

from __future__ import annotations

import datetime
import difflib
import math
import os
import re
import stat
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from ..errors import InputError, Problem
from .addressing import DEG, KMH, MPH

#: the format of every file this workbench reads (cases, experiments, vehicle tables, ...): ``format = 1``
FORMAT = 1
BARE_KEY_RE = re.compile(r"[A-Za-z0-9_-]+")
#: unit suffixes of file keys -> factor to SI; longest first (``_deg_s`` before ``_deg``)
UNIT_SUFFIXES = (("_deg_s", DEG), ("_deg", DEG), ("_kmh", KMH), ("_mph", MPH))

Check = Callable[[Any], "str | None"]


# --------------------------------------------------------------------------- schema primitives

@dataclass(frozen=True)
class Key:
    """The rule for one key of a table.

    ``kind``: ``number``, ``integer``, ``string``, ``pair`` (a 2-list of numbers),
    ``strings`` / ``integers`` (lists of them), ``boolean``,
    ``table`` (``schema``), ``tables`` (array of tables, ``schema``), ``map``
    (free keys, every value by ``item``), ``raw_table`` (any table, checked later).
    ``default`` is in the file's unit; an optional ``table`` with ``default={}``
    is walked as empty when absent (its keys' defaults apply), else it is None.
    ``check`` gets the value in the file's unit and returns a message or None.
    ``to`` names the output; default the key without its unit suffix.
    ``extra``: a table that keeps unknown keys (under ``"_extra"``) for a plugin
    to check, instead of refusing them. ``convert=False``: a number that stays in
    the unit its name says (values of parameters, keyed by parameter name).
    """

    kind: str
    required: bool = False
    default: Any = None
    check: Check | None = None
    to: str | None = None
    schema: Mapping[str, "Key"] | None = None
    item: "Key | None" = None
    extra: bool = False
    convert: bool = True


def number(required=False, default=None, check=None, to=None, convert=True) -> Key:
    return Key("number", required, default, check, to, convert=convert)


def string(required=False, default=None, check=None) -> Key:
    return Key("string", required, default, check)


def table(schema, required=False, default=None, extra=False) -> Key:
    return Key("table", required, default, schema=schema, extra=extra)


def tables(schema, required=False, extra=False) -> Key:
    return Key("tables", required, schema=schema, extra=extra)


def mapping(item: Key) -> Key:
    return Key("map", item=item)


def positive(v):
    return None if v > 0 else f"must be positive, not {v!r}"


def nonnegative(v):
    return None if v >= 0 else f"must not be negative, not {v!r}"


def unit_interval(v):
    return None if 0 <= v <= 1 else f"must be in [0, 1] (0 free rolling .. 1 locked), not {v!r}"


def within(low: int, high: int, why: str) -> Check:
    """A whole number from ``low`` to ``high``; ``why`` says what the upper limit guards."""
    def check(v):
        if v < low:
            return f"must be at least {low}, not {v!r}"
        return None if v <= high else f"{v:,} is over {high:,} ({why})"
    return check


def listed_once(values) -> str | None:
    """A list (of names, numbers) in which nothing repeats: a repeat would run the same work twice
    and count it twice."""
    twice = sorted({repr(v) for v in values if list(values).count(v) > 1})
    return f"{', '.join(twice)} listed twice: values must not repeat" if twice else None


def every(*checks: Check) -> Check:
    """The first message of ``checks`` on a value, or None."""
    def check(v):
        return next((m for m in (c(v) for c in checks) if m), None)
    return check


def matches(regex: re.Pattern, what: str) -> Check:
    def check(v):
        return None if regex.fullmatch(v) else f"{v!r} is not a valid {what} (it must match {regex.pattern})"
    return check


def ordered(pair):
    lo, hi = pair
    return None if lo < hi else f"bounds must be [low, high] with low < high, not [{lo!r}, {hi!r}]"


#: seeds are whole numbers below this (a signed 64-bit integer): a seed of 2**63 ran every run and then
#: failed in the tables (pandas reads such a column as text)
SEED_LIMIT = 2 ** 63


#: a measurement's standard deviation, per unit: finer than the lower limit no survey, tracker or test
#: measures (and a residual over 1e-300 m overflowed to inf: "no candidate could be evaluated"); an
#: observation more uncertain than the upper one says nothing and should be left out
SIGMA_LIMITS = {"m": (1e-4, 1e3), "deg": (1e-3, 180.0), "km/h or mph": (1e-2, 300.0)}
#: ... and above these an observation's sigma is allowed but warned of (plausibility.sigma_warnings):
#: a survey, tracker or video gives centimetres and degrees; 30 m is most often centimetres typed as metres
SIGMA_PLAUSIBLE = {"m": 2.0, "deg": 20.0}


def cell_number(cell: str) -> float:
    """A data file's number: float() without Python's digit separators ("2_1.23" read as 21.23: session
    30's probe); ValueError as float() gives, with a hint for a decimal comma ("0,743")."""
    if "_" in cell:
        raise ValueError("underscores are no part of a number")
    try:
        return float(cell)
    except ValueError:
        if re.fullmatch(r"\s*[-+]?\d+,\d+\s*", cell):
            raise ValueError("a decimal comma? write a decimal point (0.743)") from None
        raise


def number_text(cell: str, exc: ValueError) -> str:
    """" is not a number" for a cell cell_number refused, with its reason where it has one."""
    why = str(exc)
    return "is not a number" + (f" ({why})" if not why.startswith("could not convert") else "")


def sigma_problem(v: float, unit: str) -> str | None:
    """What is wrong with ``v`` as a standard deviation in ``unit`` (SIGMA_LIMITS), or None."""
    lo, hi = SIGMA_LIMITS[unit]
    if not v > 0:
        return f"must be positive, not {v!r}"
    if v < lo:
        return f"{v:g} {unit} is finer than any measurement (at least {lo:g} {unit})"
    if v > hi:
        return f"{v:g} {unit} is over {hi:g} {unit}: an observation that uncertain says nothing; leave it out"
    return None


def sigma(unit: str) -> Check:
    """A check of a standard deviation in ``unit``."""
    return lambda v: sigma_problem(v, unit)


def range_check(unit: str, high: float):
    """A normalising range of the paper's objective (eq. 30): finer than a measurement's sigma can be
    (SIGMA_LIMITS) overflowed every residual (1e-300 m: "no candidate could be evaluated", exit 0),
    and one wider than ``high`` (no scene is 10 km wide) squares every residual to nothing."""
    low = SIGMA_LIMITS[unit][0]

    def check(v):
        if not v > 0:
            return f"must be positive, not {v!r}"
        if not low <= v <= high:
            return f"{v:g} {unit} is outside [{low:g}, {high:g}] {unit} (a scale the rest errors are divided by)"
        return None
    return check


def positive_sd(pair):
    return None if pair[1] > 0 else f"prior sd must be positive, not {pair[1]!r} (give [mean, sd])"


# --------------------------------------------------------------------------- helpers

def join(where: str, key: str) -> str:
    """Dotted key of ``key`` inside ``where``; quoted where it is not a bare TOML key."""
    k = key if BARE_KEY_RE.fullmatch(key) else '"' + key.replace('"', '\\"') + '"'
    return f"{where}.{k}" if where else k


def unit_factor(key: str) -> float:
    if key in ("kmh", "mph"):
        return KMH if key == "kmh" else MPH
    for suffix, f in UNIT_SUFFIXES:
        if key.endswith(suffix):
            return f
    return 1.0


def output_name(key: str) -> str:
    for suffix, _ in UNIT_SUFFIXES:
        if key.endswith(suffix):
            return key[: -len(suffix)]
    return key


def describe(v: Any) -> str:
    """A value as the user wrote it, for messages."""
    if isinstance(v, bool):
        return f"the boolean {str(v).lower()}"
    if isinstance(v, str):
        return f"the string {v!r}"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array"
    if isinstance(v, (datetime.date, datetime.time)):
        return f"the date/time {v.isoformat()}"
    return repr(v)


def number_problem(v: Any) -> str | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return f"must be a number, not {describe(v)}"
    if not math.isfinite(v):
        return f"must be a finite number, not {v!r}"
    return None


def near(name: str, choices, what: str | None = None) -> str:
    """"; did you mean 'x'?" for the nearest choice; else, given ``what``, a list of the choices."""
    choices = list(choices)
    close = difflib.get_close_matches(name, choices, n=1, cutoff=0.6)
    if close:
        return f"; did you mean {close[0]!r}?"
    if what is None:
        return ""
    if not choices:
        return f" (there are no {what})"
    shown = ", ".join(choices[:12]) + (", ..." if len(choices) > 12 else "")
    return f" ({what}: {shown})"


def placeholder(spec: Key) -> Any:
    """The stand-in for an invalid or missing value: keeps the walk going."""
    if spec.kind == "number":
        return math.nan
    if spec.kind == "pair":
        return (math.nan, math.nan)
    if spec.kind == "table":
        out = {(s.to or output_name(spec_key.split("|")[0])): placeholder(s)
               for spec_key, s in spec.schema.items()}
        out["_given"] = set()
        out["_extra"] = {}
        return out
    if spec.kind == "tables":
        return []
    if spec.kind in ("map", "raw_table"):
        return {}
    return None


def fields(d: dict) -> dict:
    """A walked table without its bookkeeping entries."""
    return {k: v for k, v in d.items() if not k.startswith("_")}


# --------------------------------------------------------------------------- the walker

class Walker:
    """Walks data against a schema, collecting problems."""

    def __init__(self, file: str):
        self.file = file
        self.problems: list[Problem] = []

    def add(self, key: str, message: str) -> None:
        self.problems.append(Problem(self.file, key, message))

    def clean(self, *prefixes: str) -> bool:
        """No problem so far at or under any of these keys."""
        return not any(p.key == pre or p.key.startswith(pre + ".") or p.key.startswith(pre + "[")
                       for p in self.problems for pre in prefixes)

    def table(self, data: dict, schema: Mapping[str, Key], where: str, extra: bool = False) -> dict:
        known = [alt for spec_key in schema for alt in spec_key.split("|")]
        out: dict[str, Any] = {"_given": set(k for k in data if k in known), "_extra": {}}
        suggested = set()   # known keys an unknown key was taken for: not reported missing as well
        for k, v in data.items():
            if k in known:
                continue
            if extra:
                out["_extra"][k] = v
            else:
                hint = near(k, known, "known keys here")
                suggested.update(difflib.get_close_matches(k, known, n=1, cutoff=0.6))
                self.add(join(where, k), f"unknown key {k!r}" + hint)
        for spec_key, spec in schema.items():
            alts = spec_key.split("|")
            name = spec.to or output_name(alts[0])
            given = [a for a in alts if a in data]
            if len(given) > 1:
                self.add(join(where, given[1]), "give only one of " + " and ".join(repr(a) for a in given))
                out[name] = placeholder(spec)
            elif given:
                out[name] = self.value(data[given[0]], spec, join(where, given[0]), given[0])
            elif spec.required and suggested.intersection(alts):
                out[name] = placeholder(spec)
            elif spec.required:
                what = "table" if spec.kind in ("table", "tables") else "key"
                alt = f" (or {' or '.join(repr(a) for a in alts[1:])})" if len(alts) > 1 else ""
                self.add(join(where, alts[0]), f"missing required {what} {alts[0]!r}{alt}")
                out[name] = placeholder(spec)
            elif spec.kind == "table" and spec.default is not None:
                out[name] = self.table(dict(spec.default), spec.schema, join(where, alts[0]), spec.extra)
            elif spec.default is not None:
                out[name] = spec.default * unit_factor(alts[0]) if spec.kind == "number" else spec.default
            else:
                out[name] = placeholder(spec) if spec.kind in ("tables", "map") else None
        return out

    def value(self, v: Any, spec: Key, where: str, key: str) -> Any:
        kind = spec.kind
        if kind == "number":
            msg = number_problem(v) or (spec.check(v) if spec.check else None)
            if msg:
                self.add(where, msg)
                return math.nan
            return float(v) * (unit_factor(key) if spec.convert else 1.0)
        if kind == "integer":
            msg = f"must be an integer, not {describe(v)}" if isinstance(v, bool) or not isinstance(v, int) else None
            msg = msg or (spec.check(v) if spec.check else None)
            if msg:
                self.add(where, msg)
                return None
            return v
        if kind == "string":
            msg = None if isinstance(v, str) else f"must be a string, not {describe(v)}"
            msg = msg or (spec.check(v) if spec.check else None)
            if msg:
                self.add(where, msg)
                return None
            return v
        if kind == "pair":
            if not isinstance(v, list) or len(v) != 2:
                self.add(where, f"must be a list of two numbers, not {describe(v)}"
                         + (f" of length {len(v)}" if isinstance(v, list) else ""))
                return (math.nan, math.nan)
            msgs = [number_problem(x) for x in v]
            if any(msgs):
                self.add(where, "both entries " + next(m for m in msgs if m))
                return (math.nan, math.nan)
            pair = (float(v[0]), float(v[1]))
            msg = spec.check(pair) if spec.check else None
            if msg:
                self.add(where, msg)
                return (math.nan, math.nan)
            return pair
        if kind in ("table", "raw_table"):
            if not isinstance(v, dict):
                self.add(where, f"must be a table, not {describe(v)}")
                return placeholder(spec)
            return dict(v) if kind == "raw_table" else self.table(v, spec.schema, where, spec.extra)
        if kind == "tables":
            if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
                self.add(where, f"must be an array of tables ([[{where}]]), not {describe(v)}")
                return []
            return [self.table(x, spec.schema, f"{where}[{i}]", spec.extra) for i, x in enumerate(v)]
        if kind == "map":
            if not isinstance(v, dict):
                self.add(where, f"must be a table, not {describe(v)}")
                return {}
            out = {}
            for k, x in v.items():
                if isinstance(x, dict) and spec.item.kind != "raw_table":
                    self.add(join(where, k), f"must be {'a list' if spec.item.kind == 'pair' else 'a number'}, "
                             f"not a table; a name with a dot is a quoted key: \"{k}.{next(iter(x), '')}\" = ...")
                    continue
                out[k] = self.value(x, spec.item, join(where, k), k)
            return out
        if kind == "boolean":
            if not isinstance(v, bool):
                self.add(where, f"must be true or false, not {describe(v)}")
                return None
            return v
        if kind in ("strings", "integers"):
            want = str if kind == "strings" else int
            what = "strings" if want is str else "integers"
            if not isinstance(v, list):
                self.add(where, f"must be a list of {what}, not {describe(v)}")
                return None
            bad = [(i, x) for i, x in enumerate(v) if not isinstance(x, want) or isinstance(x, bool)]
            if bad:
                i, x = bad[0]
                self.add(where, f"must be a list of {what}; entry {i} is {describe(x)}")
                return None
            msg = spec.check(v) if spec.check else None
            if msg:
                self.add(where, msg)
                return None
            return list(v)
        raise AssertionError(f"unknown schema kind {kind!r}")



#: largest case, experiment or trajectory file read, bytes (read in chunks: a bigger file is refused
#: without being read whole; 64 MiB is ~ a million trajectory rows)
MAX_FILE_BYTES = 64 * 2 ** 20
_CHUNK = 2 ** 20


#: every file read through :func:`read_limited` since the command began (real paths; cli.main clears
#: it): no output replaces one, --force or not (io.OutputSet). Why: a case's trajectory file named
#: like an output (trajectory.csv) was replaced by `simulate --force`, its observations lost
INPUTS_READ: set[str] = set()


def read_limited(path: Path, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of ``path``, read in chunks; ValueError past ``limit`` bytes (before reading it all)."""
    parts, n = [], 0
    mode = os.stat(path).st_mode
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):   # a FIFO would block the command for ever (a folder: open says so)
        raise ValueError("is not a regular file (a pipe, a device or a socket)")
    with open(path, "rb") as fh:
        INPUTS_READ.add(os.path.realpath(path))
        while block := fh.read(_CHUNK):
            n += len(block)
            if n > limit:
                raise ValueError(f"larger than the limit of {limit // 2 ** 20} MiB")
            parts.append(block)
    return b"".join(parts)


def read_toml(path: Path, what: str) -> tuple[bytes, dict]:
    """Bytes and table of a TOML file; InputError naming the file for every way it can fail.

    ``what`` names the kind of file in messages ("case", "experiment", ...).
    """
    path = Path(path)
    file = str(path)
    try:
        raw = read_limited(path)
    except ValueError as e:
        raise InputError(Problem(file, "", f"{what} file {e}")) from None
    except FileNotFoundError:
        raise InputError(Problem(file, "", f"{what} file not found")) from None
    except IsADirectoryError:
        raise InputError(Problem(file, "", f"is a directory, not {'an' if what[:1] in 'aeiou' else 'a'} {what} file")) from None
    except OSError as e:
        raise InputError(Problem(file, "", f"cannot read {what} file: {e.strerror or e}")) from None
    try:
        data = tomllib.loads(raw.decode("utf-8-sig"))  # a BOM (Windows editors) is not TOML: dropped, as in CSVs
    except UnicodeDecodeError as e:
        raise InputError(Problem(file, "", f"not UTF-8 text (byte {e.start})")) from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(Problem(file, "", f"TOML syntax error: {e}")) from None
    except RecursionError:
        raise InputError(Problem(file, "", "arrays or tables nested too deeply")) from None
    fmt = data.get("format")
    if fmt is not None and (isinstance(fmt, bool) or fmt != FORMAT):
        # every file this workbench reads is of FORMAT; a later format would be read as if it were
        raise InputError(Problem(file, "format", f"unsupported format {fmt!r}; this workbench reads {what} files "
                                                 f"of format = {FORMAT}"))
    return raw, data
