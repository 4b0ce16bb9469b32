"""Checks of an imported time history against its case: the warnings of ``workbench import-trajectory``.

Each finds a mistake a user makes with real exports and that the data still load with: a wrong
unit (feet as metres, radians as degrees and the reverse), another frame, a forgotten
``--impact-time`` (the approach imported as post-impact motion), a car declared at rest that
moves. Warnings, not errors: each has a legitimate case that looks the same (a car driving
along the x axis has headings of a few degrees).
"""

from __future__ import annotations

import math
import re

import numpy as np


#: a car's first sample after the impact is compared with where the case has it at the impact only
#: within this time (s) of the impact, and may lie this far (m) and turn this much (deg) from it,
#: plus what the faster car's impact speed and the plausible yaw rate (plausibility.QUANTITIES,
#: 360 deg/s) add by then: the case's impact position is itself a reconstruction's estimate, good
#: to a metre or so, while a wrong unit, frame or impact time puts the data metres or tens of
#: degrees away
FIRST_SAMPLE_WINDOW_S = 0.5
FIRST_SAMPLE_REACH_M = 2.0
FIRST_SAMPLE_TURN_DEG = 45.0


def first_sample_warnings(case, rows: list[dict]) -> list[str]:
    """Where a car's first sample after the impact is not where the case has it at the impact
    (its ``impact_state``; a one-vehicle case's ``initial_state`` at t = 0), beyond what it can
    have moved and turned since (the constants above)."""
    from workbench.cases.plausibility import QUANTITIES

    when = "at t = 0" if case.one_vehicle else "at the impact"
    after = "" if case.one_vehicle else "after the impact "

    v_max = max(v.impact_state.speed for v in case.vehicles)
    r_max = math.degrees(QUANTITIES["yaw_rate"].plausible[1])   # deg/s: the plausible yaw rate
    out = []
    for v in case.vehicles:
        mine = [r for r in rows if r["vehicle"] == v.id]
        if not mine or mine[0]["t"] > FIRST_SAMPLE_WINDOW_S:
            continue
        r, s = mine[0], v.impact_state
        d = math.hypot(r["x"] - s.x, r["y"] - s.y)
        turn = abs((r["yaw_deg"] - math.degrees(s.yaw) + 180.0) % 360.0 - 180.0)
        reach = FIRST_SAMPLE_REACH_M + 1.2 * v_max * r["t"]
        turns = FIRST_SAMPLE_TURN_DEG + r_max * r["t"]
        if d > reach or turn > turns:
            out.append(f"{v.id}: its first sample {after}(t = {r['t']:.3g} s) is at ({r['x']:.4g}, "
                       f"{r['y']:.4g}) m, heading {r['yaw_deg']:.4g} deg, but the case has it at ({s.x:.4g}, "
                       f"{s.y:.4g}) m, heading {math.degrees(s.yaw):.4g} deg {when}: {d:.3g} m and "
                       f"{turn:.3g} deg apart (more than {reach:.3g} m or {turns:.3g} deg): check --units, "
                       "--impact-time and whether the data and the case share one frame")
    return out


#: deg: headings read in degrees that all lie within this of zero, though the car turns, may be
#: radians read as degrees (2 pi: a heading in radians never leaves it); a warning, not an error,
#: since a car driving near the x axis has such headings in degrees too
RADIANS_AS_DEGREES_DEG = 2.0 * math.pi


def radians_warnings(samples: dict[str, np.ndarray], units: dict[str, str], yaw_column: str = "yaw") -> list[str]:
    """A warning where every heading read as degrees (no ``--units yaw=`` given) lies within +-2 pi of
    zero: radians read as degrees makes headings 57 times smaller, which the sample-to-sample check
    cannot catch (it catches the opposite mistake). Also where no car turns: headings of 2-8 deg read
    as 0.03-0.13 deg were silent and the estimate's speeds came out 38 and 32 km/h against 50 and 20,
    with a chi2 that looked adequate (session 34's probe); ``--units yaw=deg`` says they are degrees."""
    if "yaw" in units or named_unit("yaw", yaw_column) == "deg":
        # a column named in degrees (yaw_deg: `simulate`'s own trajectory.csv) says its unit: a nearly
        # straight slide in degrees was said to be radians (session 30's probe)
        return []
    yaw = np.concatenate([s[:, 3] for s in samples.values()])
    if not yaw.size or np.max(np.abs(yaw)) > RADIANS_AS_DEGREES_DEG:
        return []
    turn = max(float(np.ptp(s[:, 3])) for s in samples.values() if len(s))
    return [f"every heading read lies within +-{RADIANS_AS_DEGREES_DEG:.3g} deg of zero (a car turns by at most "
            f"{turn:.3g} deg): if the yaw column is in radians, give --units yaw=rad (read as degrees here, the "
            "headings are 57 times too small); if it is in degrees, --units yaw=deg says so"]


def degrees_as_radians_warnings(samples: dict[str, np.ndarray], units: dict[str, str],
                                yaw_column: str = "yaw") -> list[str]:
    """The mirror of :func:`radians_warnings`: headings given as radians (``--units yaw=rad``) that
    reach beyond a full turn, +-2 pi, from the frame's x axis, from a column whose name does not say
    radians. Degrees read as radians are 57 times too large: headings of 0-9 deg became a 515-deg
    spin, exit 0 (session 32's probe); a car that really turns more than a turn is rarer."""
    if units.get("yaw", "deg") != "rad" or named_unit("yaw", yaw_column) == "rad":
        return []
    top = max(float(np.max(np.abs(s[:, 3]))) for s in samples.values())   # (in degrees by now)
    if top <= 360.0:
        return []
    return [f"a heading read as radians reaches {top:.4g} deg, more than a full turn from the x axis: if the "
            "yaw column is in degrees, leave out --units yaw=rad (read as radians, the headings are 57 times "
            "too large)"]


#: a car's post-impact speed can exceed the fastest impact speed the case allows by at most this factor
#: (a light car struck by a heavy one: (1 + e) m_heavy / (m_heavy + m_light) < 2); a one-vehicle
#: case's first samples are the initial state itself, so its margin is only the tracking noise's
IMPLIED_SPEED_FACTOR = {1: 1.25, 2: 2.0}
#: s: the first samples over which the implied speed is taken (a least-squares slope, at least 3)
IMPLIED_SPEED_WINDOW_S = 0.5


def implied_speed_warnings(case, samples: dict[str, np.ndarray]) -> list[str]:
    """A warning where a car's first samples move faster than the case allows any car to move after the
    impact (one-vehicle: than its initial speed may be): feet read as metres gave a car at 236 km/h
    against speed bounds [40, 130] km/h, exit 0 without a word (session 32's probe). The bound is
    each speed parameter's upper bound, or the written speed where the speed is not estimated."""
    from workbench.cases.addressing import si_factor
    from workbench.fit.search import speed_parameter

    tops = []
    for v in case.vehicles:   # m/s; (a one-vehicle case's impact_state is its initial state)
        n = speed_parameter(case, v.id)
        tops.append(case.parameters[n][1] * si_factor(n) if n else v.impact_state.speed)
    top = max(tops, default=0.0)
    if not top > 0:
        return []
    factor = IMPLIED_SPEED_FACTOR[2 if len(case.vehicles) > 1 else 1]
    limit = factor * top
    out = []
    for vid, s in samples.items():
        s = s[(s[:, 0] >= 0.0) & (s[:, 0] <= s[s[:, 0] >= 0.0, 0].min(initial=np.inf) + IMPLIED_SPEED_WINDOW_S)]
        if len(s) < 3 or np.ptp(s[:, 0]) <= 0:
            continue
        tk = s[:, 0] - s[:, 0].mean()
        v = math.hypot(tk @ s[:, 1], tk @ s[:, 2]) / (tk @ tk)
        if v > limit:
            out.append(f"{vid}: its first samples move at {v * 3.6:.4g} km/h, more than {limit * 3.6:.4g} km/h, "
                       f"{factor:g} x the highest speed the case "
                       f"allows ({top * 3.6:.4g} km/h): check --units (feet read as metres are 3.28 x too "
                       "fast, seconds read as milliseconds, --units t=ms given wrongly, 1000 x) and --impact-time")
    return out


#: m: a car's samples that start this much farther from its impact position than they later come
#: to it, and come within FIRST_SAMPLE_REACH_M of it, approach the impact rather than leave it
APPROACH_M = 2.0


def approach_warnings(case, samples: dict[str, np.ndarray], impact_time: float) -> list[str]:
    """A warning where a car's samples after the impact (t >= 0) close in on its impact position and
    pass by it: the approach read as post-impact motion, ``--impact-time`` forgotten or wrong. A file
    on a clock with the impact at 5 s, imported without the option, put car A 28.8 m behind the impact
    point 3.1 s after it, exit 0 without a word (session 34's probe). After an impact a car slides
    away from where it was hit; it does not arrive there. The time of closest approach on the data's
    clock is offered as the impact time."""
    out = []
    for v in case.vehicles:
        s = samples.get(v.id)
        if s is None:
            continue
        s = s[s[:, 0] >= 0.0]
        if len(s) < 3:
            continue
        d = np.hypot(s[:, 1] - v.impact_state.x, s[:, 2] - v.impact_state.y)
        k = int(np.argmin(d))
        if k > 0 and d[0] - d[k] > APPROACH_M and d[k] <= FIRST_SAMPLE_REACH_M:
            where = "its initial position (t = 0)" if case.one_vehicle else "its impact position"
            out.append(f"{v.id}: its samples approach {where}: they start {d[0]:.3g} m from it (t = "
                       f"{s[0, 0]:.4g} s) and pass within {d[k]:.3g} m of it at t = {s[k, 0]:.4g} s: the motion "
                       f"before the impact read as after it? give --impact-time (the impact's time on the data's "
                       f"clock; the closest approach is at {s[k, 0] + impact_time:.6g} s there)")
    return out


#: a unit a column's name states (its last word: x_ft, "X [ft]", yaw(rad), time-ms), per quantity, as
#: the importer's unit names (--units); other endings say nothing. "in" (inches) only in brackets, "X (in)":
#: as a last word it is as often the English word (x_in, an input series)
NAMED_UNITS = {
    "t": {"s": "s", "sec": "s", "secs": "s", "second": "s", "seconds": "s",
          "ms": "ms", "msec": "ms", "millisecond": "ms", "milliseconds": "ms"},
    "x": {"m": "m", "metre": "m", "metres": "m", "meter": "m", "meters": "m", "ft": "ft", "foot": "ft",
          "feet": "ft", "inch": "in", "inches": "in", "cm": "cm", "mm": "mm"},
    "yaw": {"deg": "deg", "degree": "deg", "degrees": "deg", "rad": "rad", "radian": "rad", "radians": "rad"},
}
NAMED_UNITS["y"] = NAMED_UNITS["x"]
#: units a column's name may state that the importer does not read (convert the column first)
UNREAD_UNITS = {"t": {"us", "min", "h"}, "x": {"km", "mi", "yd"}, "y": {"km", "mi", "yd"}, "yaw": {"grad", "rev"}}
_UNIT_WORD = re.compile(r"(?:^|[\s_\-\[\(/])([A-Za-z]+)([\]\)]?)\s*$")
#: the unit each quantity is read in where --units does not say (import_trajectory.unit_factors)
DEFAULT_UNITS = {"t": "s", "x": "m", "y": "m", "yaw": "deg"}


def named_unit(quantity: str, column: str) -> str | None:
    """The unit the column's name states for ``quantity``: an importer unit name, a unit of
    UNREAD_UNITS as itself, or None."""
    m = _UNIT_WORD.search(column)
    if m is None or m.group(1).lower() == column.strip().lower():
        return None
    word = m.group(1).lower()
    if word == "in":
        return "in" if m.group(2) else None
    return NAMED_UNITS.get(quantity, {}).get(word) or (word if word in UNREAD_UNITS.get(quantity, ()) else None)


def named_unit_problems(names: dict[str, str], units: dict[str, str]) -> tuple[list[str], list[str]]:
    """(errors, warnings): where a column's name states a unit other than the one it is read in.
    Not given with --units, the default unit would be applied against what the file says: an error
    (session 38's probe: x_ft, y_ft read as metres gave 119.9 km/h for a slide at 45, exit 0 and no
    word at the import; a spin in yaw_rad read as degrees, silent). Given with --units, the user said
    so: a warning, since a column's name can be stale. A unit the importer does not read: an error.
    The positions x and y are said once where both columns say the same unit."""
    errors, warnings, said = [], [], {}
    for q, default in DEFAULT_UNITS.items():
        u = named_unit(q, names.get(q, q))
        if u is None or u == units.get(q, default):
            continue
        if u in UNREAD_UNITS[q]:
            errors.append(f"column {names[q]!r} says {u}, a unit the importer does not read ({q} in "
                          f"{', '.join(dict.fromkeys(NAMED_UNITS[q].values()))}"
                          "): convert the column")
        else:
            said[q] = u
    pair = {"x", "y"} <= set(said) and said["x"] == said["y"] and "x" not in units and "y" not in units
    for q, u in said.items():
        read = units.get(q, DEFAULT_UNITS[q])
        if q in units:
            warnings.append(f"column {names[q]!r} says {u}, but --units {q}={read} reads it in {read}: check "
                            "which is right")
        elif pair and q == "y":
            continue
        elif pair and q == "x":   # (the pair's one message; t and yaw have their own: session 40's probe)
            errors.append(f"columns {names['x']!r} and {names['y']!r} say {u}, but the positions would be read "
                          f"in {read} (the default): give --units x={u},y={u}, or --units x={read},y={read} to "
                          f"read them in {read}")
        else:
            errors.append(f"column {names[q]!r} says {u}, but {q} would be read in {read} (the default): give "
                          f"--units {q}={u}, or --units {q}={read} to read it in {read}")
    return errors, warnings
