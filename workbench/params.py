"""One declaration per parameter: name, unit, default, valid range, meaning."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    """A plugin's parameter, declared once.

    ``per_load``: the default is given per newton of the axle's static normal
    load (a stiffness that scales with load, e.g. cornering stiffness = 17 x F_z
    per rad); a value written in a case file is always absolute, in ``unit``.
    ``quantity``: a quantity of ``workbench.cases.plausibility.QUANTITIES`` whose
    physical limit and plausible range apply (their messages and warnings), for
    a parameter that is one (Ishikawa's restitutions); "" for ``bounds`` alone.
    ``whole``: only whole numbers are valid: a category written as a number (which wheel) or a count.
    ``reported_only``: the parameter shapes a reported figure alone, never the motion (smac's crush
    share): nothing observed can estimate it, so `--impact-model` holds it at its value.
    """

    name: str
    unit: str
    default: float
    bounds: tuple[float, float]
    meaning: str
    per_load: bool = False
    quantity: str = ""
    plausible: tuple[float, float] | None = None
    whole: bool = False
    reported_only: bool = False

    def plausible_range(self) -> tuple[float, float]:
        return self.plausible if self.plausible is not None else self.bounds

    def check(self, value: float) -> str | None:
        """Return a message when ``value`` is not valid, else None."""
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            return f"must be a number, not {value!r}"
        if not math.isfinite(value):
            return f"must be finite, not {value!r}"
        lo, hi = self.bounds
        if not lo <= value <= hi:
            return f"{value!r} is outside the valid range {span(lo, hi)}{unit_suffix(self.unit)}"
        if self.whole and not float(value).is_integer():   # (2.5 was rounded to a wheel without a word)
            return f"must be a whole number from {lo:g} to {hi:g}, not {value!r}"
        return None


def span(lo: float, hi: float) -> str:
    """A range as printed in messages, "[lo, hi]", with as many digits as tell its ends apart (bounds of
    [0.5, 0.5000000001] read "[0.5, 0.5]", like the equal bounds refused elsewhere: session 41's probe)."""
    for digits in (6, 10, 17):
        a, b = f"{lo:.{digits}g}", f"{hi:.{digits}g}"
        if a != b or lo == hi:
            return f"[{a}, {b}]"
    return f"[{lo!r}, {hi!r}]"


def unit_suffix(unit: str | None) -> str:
    """A unit as printed after a number: " m", or nothing for "", "1" and "-" (dimensionless; "[0, 1] -"
    read as a stray dash: session 33's probe)."""
    return f" {unit}" if unit and unit not in ("1", "-") else ""


def param_table(specs: tuple[ParamSpec, ...]) -> str:
    """A Markdown table of parameters, for documentation and `--help`."""
    rows = ["| name | unit | default | range | meaning |", "| --- | --- | --- | --- | --- |"]
    for p in specs:
        default = f"{p.default:g}" + (" x F_z,static" if p.per_load else "")
        rows.append(f"| `{p.name}` | {p.unit} | {default} | [{p.bounds[0]:g}, {p.bounds[1]:g}] | {p.meaning} |")
    return "\n".join(rows)
