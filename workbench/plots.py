"""Figures for people: scale diagrams of an accident (metres, equal axes)."""

from __future__ import annotations

import math
import textwrap

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from workbench.cases.case import Case, Vehicle  # noqa: E402

COLOURS = ("tab:blue", "tab:orange")


def outline(vehicle: Vehicle, x: float, y: float, yaw: float) -> np.ndarray:
    """Corners (5, 2) of the vehicle's rectangle, closed, plus nothing else; global frame."""
    front = vehicle.front_extent
    rear = front - vehicle.length
    h = vehicle.width / 2
    body = np.array([[front, -h], [front, h], [rear, h], [rear, -h], [front, -h]])
    c, s = math.cos(yaw), math.sin(yaw)
    return body @ np.array([[c, s], [-s, c]]) + [x, y]


def draw_vehicle(ax, vehicle: Vehicle, x, y, yaw, colour, *, style="-", fill=False, label=None):
    pts = outline(vehicle, x, y, yaw)
    ax.plot(pts[:, 0], pts[:, 1], style, color=colour, lw=1.5, label=label)
    if fill:
        ax.fill(pts[:, 0], pts[:, 1], color=colour, alpha=0.25)
    # a wedge behind the front bumper shows which way the car points
    front = vehicle.front_extent
    h = 0.35 * vehicle.width
    wedge = np.array([[front - 0.15, 0.0], [front - 0.15 - 1.2 * h, h], [front - 0.15 - 1.2 * h, -h]])
    c, s = math.cos(yaw), math.sin(yaw)
    wedge = wedge @ np.array([[c, s], [-s, c]]) + [x, y]
    ax.fill(wedge[:, 0], wedge[:, 1], color=colour, alpha=0.8 if fill else 0.45, lw=0)
    ax.plot([x], [y], "o", color=colour, ms=3)


#: outlines along the paths at multiples of one of these intervals (s): the smallest giving at most
#: MAX_MARKS marks per vehicle
MARK_INTERVALS = (0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 60.0)
MAX_MARKS = 10
#: the drawing's height/width is kept within these (the short side is padded), so a long straight
#: skid still gives a readable plan, not a strip
ASPECT = (0.3, 1.25)
FIG_WIDTH = 9.0  # inches


def mark_interval(timed: dict) -> float:
    """The time between outlines along the paths, from the longest motion drawn."""
    span = max((float(np.ptp(t)) for t, *_ in timed.values() if len(t)), default=0.0)
    return next((m for m in MARK_INTERVALS if span / m <= MAX_MARKS), MARK_INTERVALS[-1])


def _nice_length(span: float) -> float:
    """A 1-2-5 length of about a fifth of ``span`` (m), for the scale bar."""
    target = max(span / 5.0, 1e-3)
    base = 10.0 ** math.floor(math.log10(target))
    return next(f * base for f in (5.0, 2.0, 1.0) if f * base <= target)


def _pad_to_aspect(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    span = hi - lo
    centre = (lo + hi) / 2
    if span[1] < ASPECT[0] * span[0]:
        span[1] = ASPECT[0] * span[0]
    elif span[1] > ASPECT[1] * span[0]:
        span[0] = span[1] / ASPECT[1]
    return centre - span / 2, centre + span / 2


def _draw_marks(ax, vehicle: Vehicle, timed, colour, interval: float, pts: list, side: int) -> None:
    """Thin outlines at t = k x interval (k != 0), each labelled with its time."""
    t, x, y, yaw = (np.asarray(a, dtype=float) for a in timed)
    if not len(t):
        return
    k = np.arange(math.ceil(t.min() / interval - 1e-9), math.floor(t.max() / interval + 1e-9) + 1)
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    last = None
    for tm in k[k != 0] * interval:
        j = int(np.argmin(np.abs(t - tm)))
        if abs(t[j] - tm) > 0.5 * step + 1e-9:
            continue  # no sample near this time (the path ends before it)
        if last is not None and math.hypot(x[j] - last[0], y[j] - last[1]) < 0.3 * vehicle.length:
            continue  # nearly stopped: another outline on top of the last one says nothing
        last = (x[j], y[j])
        o = outline(vehicle, x[j], y[j], yaw[j])
        ax.plot(o[:, 0], o[:, 1], "-", color=colour, lw=0.6, alpha=0.55)
        # labels of the first vehicle above its outlines, of the second below: they rarely collide
        ax.annotate(f"{tm:g} s", (x[j], y[j]), xytext=(0, 9 if side > 0 else -9), textcoords="offset points",
                    fontsize=6, color=colour, ha="center", va="center",
                    bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.75))
        pts.append(o)


def scale_diagram(case: Case, paths: dict, rest: dict, *, title: str, approach: dict | None = None,
                  observed: dict | None = None, impact_centre=None, timed: dict | None = None):
    """A reconstructionist's plan view: a true-scale plan in metres, x east, y north.

    ``paths``: id -> (x (n,), y (n,)) post-impact CG path; ``rest``: id -> (x, y, yaw rad);
    ``approach``: id -> (x, y) pre-impact path; ``observed``: id -> (x, y, yaw rad);
    ``timed``: id -> (t, x, y, yaw rad) of the motion (t < 0 on the approach), from which
    outlines are drawn at regular time marks; ``impact_centre``: (x, y, normal rad).
    A one-vehicle case has no impact: the filled outline is the car's initial state.
    """
    start = "initial state" if case.one_vehicle else "impact"
    from matplotlib.font_manager import FontProperties
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    fig, ax = plt.subplots()
    ax.set_facecolor("#f2f2f2")  # the road plane
    pts = []
    interval = mark_interval(timed) if timed else None
    for k, (v, colour) in enumerate(zip(case.vehicles, COLOURS)):
        st = v.impact_state
        name = f"{v.id} ({v.label})" if v.label and v.label != v.id else v.id
        ax.plot([], [], "s", color=colour, alpha=0.6, label=name)
        pts.append(outline(v, st.x, st.y, st.yaw))
        if approach and v.id in approach and len(approach[v.id][0]):
            ax.plot(*approach[v.id], ":", color=colour, lw=1.2)
            pts.append(np.column_stack(approach[v.id]))
        draw_vehicle(ax, v, st.x, st.y, st.yaw, colour, fill=True)
        if v.id in paths:
            ax.plot(*paths[v.id], "-", color=colour, lw=1.0, alpha=0.8)
            pts.append(np.column_stack(paths[v.id]))
        if timed and v.id in timed:
            _draw_marks(ax, v, timed[v.id], colour, interval, pts, side=1 if k == 0 else -1)
        if v.id in rest:
            draw_vehicle(ax, v, *rest[v.id], colour, style="--")
            pts.append(outline(v, *rest[v.id]))
        if observed and v.id in observed:
            draw_vehicle(ax, v, *observed[v.id], "0.25", style=":")
            pts.append(outline(v, *observed[v.id]))
    # one legend entry per line style, not per line
    ax.plot([], [], "-", color="0.4", lw=1.5, label=f"outline at {start} (filled; wedge = front)")
    if approach and any(len(p[0]) for p in approach.values()):
        ax.plot([], [], ":", color="0.4", lw=1.2, label="approach (CG)")
    ax.plot([], [], "-", color="0.4", lw=1.0, label="path (CG)" if case.one_vehicle else "post-impact path (CG)")
    if interval:
        ax.plot([], [], "-", color="0.4", lw=0.6, alpha=0.55, label=f"outline every {interval:g} s (label: time from {start})")
    ax.plot([], [], "--", color="0.4", lw=1.5, label="rest, simulated")
    if observed:
        ax.plot([], [], ":", color="0.25", lw=1.5, label="rest, observed")
    allp = np.concatenate(pts)
    finite = np.isfinite(allp).all(axis=1)
    allp = allp[finite] if finite.any() else np.zeros((1, 2))
    lo, hi = allp.min(axis=0) - 2.0, allp.max(axis=0) + 2.0
    lo, hi = _pad_to_aspect(lo, hi)
    span = hi - lo
    if impact_centre is not None:
        cx, cy, normal = impact_centre
        arrow = 0.08 * float(max(span))  # long enough to read, short enough not to cover a car
        ax.plot([cx], [cy], "X", color="crimson", ms=9, label="impact centre")
        ax.annotate("", xy=(cx + arrow * math.cos(normal), cy + arrow * math.sin(normal)), xytext=(cx, cy),
                    arrowprops=dict(arrowstyle="-|>", color="crimson", lw=1.5))
        ax.text(cx + 1.15 * arrow * math.cos(normal), cy + 1.15 * arrow * math.sin(normal), "n",
                color="crimson", fontsize=9, fontstyle="italic", ha="center", va="center")
        ax.plot([], [], "-", color="crimson", lw=1.5,
                label=f"impact normal n ({math.degrees(normal):.0f} deg; the impulse on "
                      f"{case.vehicles[1].id} points along n)")
    height = float(np.clip(FIG_WIDTH * span[1] / span[0], 3.0, 11.0))
    fig.set_size_inches(FIG_WIDTH, height + 1.8)  # + title, axis labels and the legend below
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x, east (m)")
    ax.set_ylabel("y, north (m)")
    ax.set_title("\n".join(textwrap.wrap(title, 95)), fontsize=10)
    ax.grid(True, color="white", lw=0.8)
    bar = _nice_length(span[0])
    ax.add_artist(AnchoredSizeBar(ax.transData, bar, f"{bar:g} m", "lower right", pad=0.4, sep=3,
                                  color="black", frameon=True, size_vertical=span[1] / 150,
                                  fontproperties=FontProperties(size=7)))
    ax.annotate("N", xy=(0.03, 0.97), xytext=(0.03, 0.80), xycoords="axes fraction", ha="center", va="center",
                fontsize=8, fontweight="bold", arrowprops=dict(arrowstyle="-|>", color="black", lw=1.2))
    legend(ax)
    return fig


def legend(ax) -> None:
    """The legend below the drawing, never over it."""
    from matplotlib.transforms import offset_copy

    below = offset_copy(ax.transAxes, fig=ax.figure, y=-34, units="points")  # under the x label
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=below, ncol=3,
              frameon=False)
