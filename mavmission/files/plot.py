"""Draw a planning problem and its result to PNG or SVG (matplotlib, no display needed).

Obstacles are drawn as one ``EllipseCollection`` per layer (inflated outline, and optionally the
raw circle inside), so a 5000-obstacle map renders in about a second. The figure is rendered to
memory and written atomically: an error never leaves a half-written image behind. 3D problems
get a top view (x-y) and a side view (x-z); spheres appear as their circular projections.
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import EllipseCollection
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from mavmission.atomic import write_bytes_atomic
from mavmission.errors import InputError
from mavmission.planning.problem import PlanResult, Problem, flown_polyline

__all__ = ["PLOT_FORMATS", "plot_plan", "plot_title"]

#: File suffix -> matplotlib format.
PLOT_FORMATS = {".png": "png", ".svg": "svg"}

_INFLATED = "#f6c9c4"
_INFLATED_EDGE = "#b03a2e"
_RAW = "#8e3b33"
_PATH = "#1f4e9c"
#: Above this many obstacles, SVG output embeds the obstacle layers as a bitmap (the path,
#: labels and title stay vector): thousands of SVG ellipses are slow to write and to view.
_RASTER_ABOVE = 1000
#: Waypoint numbers are drawn only up to this many waypoints (beyond, they are unreadable).
_MAX_LABELS = 60


def plot_plan(
    problem: Problem,
    result: PlanResult,
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
    raw_radii: np.ndarray | None = None,
) -> None:
    """Render ``problem`` and ``result`` to ``path`` (``.png`` or ``.svg``, by suffix).

    ``raw_radii`` (same order as the obstacles) draws each un-inflated circle inside its
    inflated outline. Raises :class:`InputError` naming the file for an unknown suffix, a
    wrong ``raw_radii`` length, or a file that cannot be written.
    """
    target = Path(path)
    fmt = PLOT_FORMATS.get(target.suffix.lower())
    if fmt is None:
        raise InputError(
            f"{target}: cannot plot to {target.suffix or 'a file without suffix'!r}; "
            f"use one of {', '.join(PLOT_FORMATS)}"
        )
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{target}: cannot write plot: directory {parent} does not exist")
    n = len(problem.radii)
    if raw_radii is not None and len(raw_radii) != n:
        raise InputError(f"{target}: raw_radii has {len(raw_radii)} values for {n} obstacles")
    data = _render(problem, result, fmt, title, raw_radii)
    try:
        write_bytes_atomic(target, data)
    except OSError as exc:
        raise InputError(f"{target}: cannot write plot: {exc.strerror or exc}") from None


def plot_title(problem: Problem, result: PlanResult) -> str:
    """The cost breakdown: ``cost = length + turns x turn_cost``, the lower bound and gap."""
    lb = f"{result.lower_bound:.2f}" if result.lower_bound > 0 else "none"
    if not result.found:
        reason = result.reason if len(result.reason) <= 90 else result.reason[:87] + "..."
        return f"{result.algorithm}: no path ({result.status.value}); lower bound {lb}\n{reason}"
    gap = f", gap x{result.gap:.3f}" if math.isfinite(result.gap) else ""
    if result.turn_radius:
        return (
            f"{result.algorithm}: cost {result.cost:.2f} = flown length "
            f"{result.flown_length:.2f} + {result.turns} "
            f"{'turn' if result.turns == 1 else 'turns'} x {result.turn_cost:g} "
            f"(turn radius {result.turn_radius:g} m)\n"
            f"lower bound {lb}{gap}; {result.status.value} in {result.time_s:.2f} s"
        )
    return (
        f"{result.algorithm}: cost {result.cost:.2f} = length {result.length:.2f} + "
        f"{result.turns} {'turn' if result.turns == 1 else 'turns'} x {result.turn_cost:g}\n"
        f"lower bound {lb}{gap}; {result.status.value} in {result.time_s:.2f} s"
    )


def _render(
    problem: Problem,
    result: PlanResult,
    fmt: str,
    title: str | None,
    raw_radii: np.ndarray | None,
) -> bytes:
    # Figure without pyplot: no global state, no GUI backend, safe in threads and tests.
    dim = problem.dim
    views = [(0, 1)] if dim == 2 else [(0, 1), (0, 2)]
    fig = Figure(figsize=(7.5 * len(views), 7.5), dpi=110, layout="constrained")
    axes = fig.subplots(1, len(views), squeeze=False)[0]
    centers = np.asarray(problem.centers, float).reshape(-1, dim)
    radii = np.asarray(problem.radii, float)
    waypoints = np.asarray(result.waypoints, float).reshape(-1, dim)
    for ax, (i, j) in zip(axes, views, strict=True):
        _draw_view(ax, problem, centers, radii, raw_radii, waypoints, i, j)
    if dim == 3:
        axes[0].set_title("top view (x-y)")
        axes[1].set_title("side view (x-z)")
    heading = plot_title(problem, result)
    fig.suptitle(heading if title is None else f"{title}\n{heading}", fontsize=11)
    buf = io.BytesIO()
    # A fixed salt makes SVG element ids (and so the file) the same on every run.
    with matplotlib.rc_context({"svg.hashsalt": "mavmission"}):
        fig.savefig(buf, format=fmt, metadata=_metadata(fmt))
    return buf.getvalue()


def _metadata(fmt: str) -> dict[str, str | None]:
    # Keep output reproducible: no creation dates in the file.
    if fmt == "svg":
        return {"Date": None}
    return {"Software": None}


def _draw_view(
    ax: Axes,
    problem: Problem,
    centers: np.ndarray,
    radii: np.ndarray,
    raw_radii: np.ndarray | None,
    waypoints: np.ndarray,
    i: int,
    j: int,
) -> None:
    names = "xyz"
    if len(radii):
        offsets = centers[:, [i, j]]
        ax.add_collection(_circles(ax, offsets, radii, _INFLATED, _INFLATED_EDGE, 1))
        if raw_radii is not None:
            # Only where the raw circle is smaller (vehicle radius or margin > 0); where they
            # coincide the inflated outline already is the obstacle. One collection each.
            raw = np.asarray(raw_radii, float)
            inner = raw < radii - 1e-12
            if inner.any():
                ax.add_collection(_circles(ax, offsets[inner], raw[inner], _RAW, "none", 2))
    box = _view_box(problem, i, j)
    if box is not None:
        (x0, y0), (x1, y1) = box
        ax.add_patch(
            Rectangle(
                (x0, y0),
                x1 - x0,
                y1 - y0,
                fill=False,
                edgecolor="0.3",
                linestyle="--",
                linewidth=1.0,
                zorder=0,
            )
        )
    if len(waypoints) >= 2 and problem.turn_radius and len(waypoints) > 2:
        # Fixed-wing: the polyline thin and dashed, the flown path (legs + arcs) on top.
        ax.plot(
            waypoints[:, i],
            waypoints[:, j],
            "--o",
            color=_PATH,
            markersize=4,
            linewidth=0.8,
            alpha=0.6,
            zorder=4,
        )
        flown = flown_polyline(waypoints, problem.turn_radius)
        ax.plot(
            flown[:, i],
            flown[:, j],
            "-",
            color=_PATH,
            linewidth=1.8,
            zorder=4,
            label=f"flown (turn radius {problem.turn_radius:g} m)",
        )
    elif len(waypoints) >= 2:
        ax.plot(
            waypoints[:, i],
            waypoints[:, j],
            "-o",
            color=_PATH,
            markersize=4,
            linewidth=1.8,
            zorder=4,
        )
        if len(waypoints) <= _MAX_LABELS:
            for k, p in enumerate(waypoints):
                ax.annotate(
                    str(k),
                    (p[i], p[j]),
                    xytext=(4, 4),
                    textcoords="offset points",
                    fontsize=8,
                    color=_PATH,
                    zorder=6,
                )
    start, goal = problem.start, problem.goal
    ax.plot(start[i], start[j], "o", color="#1e9e3a", markersize=9, zorder=5, label="start")
    ax.plot(goal[i], goal[j], "*", color="#d62728", markersize=14, zorder=5, label="goal")
    lo, hi = _limits(problem, centers, radii, waypoints, i, j, box)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel(f"{names[i]} (m)")
    ax.set_ylabel(f"{names[j]} (m)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    ax.legend(loc="upper left", fontsize=8)


def _circles(
    ax: Axes, offsets: np.ndarray, radii: np.ndarray, face: str, edge: str, zorder: int
) -> EllipseCollection:
    coll = EllipseCollection(
        2 * radii,
        2 * radii,
        np.zeros(len(radii)),
        units="xy",
        offsets=offsets,
        offset_transform=ax.transData,
        facecolors=face,
        edgecolors=edge,
        linewidths=0.6,
        zorder=zorder,
    )
    coll.set_rasterized(len(radii) > _RASTER_ABOVE)
    return coll


def _view_box(problem: Problem, i: int, j: int) -> tuple[tuple[float, float], ...] | None:
    """Bounds (and altitude limits in the side view) projected onto axes i, j."""
    lo = [-math.inf] * problem.dim
    hi = [math.inf] * problem.dim
    if problem.bounds is not None:
        lo, hi = list(problem.bounds[0]), list(problem.bounds[1])
    if problem.z_limits is not None and problem.dim == 3:
        lo[2], hi[2] = max(lo[2], problem.z_limits[0]), min(hi[2], problem.z_limits[1])
    if not all(math.isfinite(v) for v in (lo[i], lo[j], hi[i], hi[j])):
        return None
    return (lo[i], lo[j]), (hi[i], hi[j])


def _limits(
    problem: Problem,
    centers: np.ndarray,
    radii: np.ndarray,
    waypoints: np.ndarray,
    i: int,
    j: int,
    box: tuple[tuple[float, float], ...] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Axis limits that show the box, the endpoints, the path and every obstacle."""
    pts = [
        np.array([problem.start[i], problem.start[j]]),
        np.array([problem.goal[i], problem.goal[j]]),
    ]
    lo = np.minimum(*pts)
    hi = np.maximum(*pts)
    if len(waypoints):
        lo = np.minimum(lo, waypoints[:, [i, j]].min(axis=0))
        hi = np.maximum(hi, waypoints[:, [i, j]].max(axis=0))
    if box is not None:
        lo = np.minimum(lo, box[0])
        hi = np.maximum(hi, box[1])
    elif len(radii):
        lo = np.minimum(lo, (centers[:, [i, j]] - radii[:, None]).min(axis=0))
        hi = np.maximum(hi, (centers[:, [i, j]] + radii[:, None]).max(axis=0))
    pad = 0.03 * max(float((hi - lo).max()), 1.0)
    return lo - pad, hi + pad
