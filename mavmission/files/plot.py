"""Draw a planning problem and its result to PNG or SVG (matplotlib, no display needed).

Polygon and corridor obstacles (from the map, ``world``) are drawn as the obstacle itself
and its inflated outline, the exact Minkowski sum with a disc: rounded corners (shapely's
buffer, 16 segments per quarter circle). A polygon workspace is drawn as its ring.

Obstacles are drawn as one ``EllipseCollection`` per layer (inflated outline, and optionally the
raw circle inside), so a 5000-obstacle map renders in about a second. The figure is rendered to
memory and written atomically: an error never leaves a half-written image behind. 3D problems
get a top view (x-y) and a side view (x-z); spheres appear as their circular projections.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import EllipseCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch
from matplotlib.patches import Rectangle

from mavmission.atomic import write_bytes_atomic
from mavmission.errors import InputError
from mavmission.planning.problem import PlanResult, Problem, flown_polyline
from mavmission.world.mapfile import MapSpec

__all__ = ["PLOT_FORMATS", "plot_legs", "plot_plan", "plot_title"]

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
    via: Sequence[Sequence[float]] = (),
    world: MapSpec | None = None,
) -> None:
    """Render ``problem`` and ``result`` to ``path`` (``.png`` or ``.svg``, by suffix).

    ``via`` (a route's via points) are marked and named ``via[i]``.

    ``raw_radii`` (same order as the obstacles) draws each un-inflated circle inside its
    inflated outline. ``world`` (the map) adds its polygons and corridors, each inside its
    rounded inflated outline, and its polygon workspace. Raises :class:`InputError` naming
    the file for an unknown suffix, a wrong ``raw_radii`` length, or a file that cannot be
    written.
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
    data = _render(problem, result, fmt, title, raw_radii, via, world)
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
    via: Sequence[Sequence[float]] = (),
    world: MapSpec | None = None,
) -> bytes:
    # Figure without pyplot: no global state, no GUI backend, safe in threads and tests.
    dim = problem.dim
    views = [(0, 1)] if dim == 2 else [(0, 1), (0, 2)]
    fig = Figure(figsize=(7.5 * len(views), 7.5), dpi=110, layout="constrained")
    axes = fig.subplots(1, len(views), squeeze=False)[0]
    centers = np.asarray(problem.centers, float).reshape(-1, dim)
    radii = np.asarray(problem.radii, float)
    waypoints = np.asarray(result.waypoints, float).reshape(-1, dim)
    shapes = _world_shapes(world) if world is not None and dim == 2 else None
    for ax, (i, j) in zip(axes, views, strict=True):
        _draw_view(ax, problem, centers, radii, raw_radii, waypoints, i, j, shapes)
        for k, p in enumerate(via):
            ax.plot(
                p[i], p[j], "D", color="#e08e0b", markersize=8, zorder=5,
                label="via" if k == 0 else None,
            )  # fmt: skip
            ax.annotate(
                f"via[{k}]", (p[i], p[j]), xytext=(5, -11), textcoords="offset points",
                fontsize=8, color="#a05f00", zorder=6,
            )  # fmt: skip
        if via:
            ax.legend(loc="upper left", fontsize=8)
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
    shapes: _Shapes | None = None,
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
    if shapes is not None:
        _draw_shapes(ax, shapes)
        if shapes.workspace is not None:
            ring = np.asarray(shapes.workspace)
            box = (tuple(ring.min(axis=0)), tuple(ring.max(axis=0)))
    if shapes is not None and shapes.workspace is not None:
        ax.add_patch(
            PolygonPatch(
                shapes.workspace,
                closed=True,
                fill=False,
                edgecolor="0.3",
                linestyle="--",
                linewidth=1.0,
                zorder=0,
            )
        )
    elif box is not None:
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
    if len(waypoints) >= 2 and len(waypoints) <= _MAX_LABELS:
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
    if shapes is not None and shapes.extent is not None and box is None:
        lo = np.minimum(lo, shapes.extent[0])
        hi = np.maximum(hi, shapes.extent[1])
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel(f"{names[i]} (m)")
    ax.set_ylabel(f"{names[j]} (m)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    ax.legend(loc="upper left", fontsize=8)


class _Shapes:
    """The map's polygons and corridors as drawable rings: raw and inflated outlines."""

    def __init__(
        self,
        raw: list[np.ndarray],
        inflated: list[np.ndarray],
        workspace: np.ndarray | None,
        low: list[np.ndarray],
    ) -> None:
        self.raw = raw
        self.inflated = inflated
        self.workspace = workspace
        #: Obstacles the path flies over (lower than the flight altitude): outline only.
        self.low = low
        rings = raw + inflated + low
        self.extent = (
            None
            if not rings
            else (
                np.min([r.min(axis=0) for r in rings], axis=0),
                np.max([r.max(axis=0) for r in rings], axis=0),
            )
        )


def _world_shapes(world: MapSpec) -> _Shapes:
    import shapely

    raw: list[np.ndarray] = []
    inflated: list[np.ndarray] = []
    low: list[np.ndarray] = []
    pad = world.inflation
    for poly in world.polygons:
        if world.flies_over(poly.height):
            low.append(np.asarray(poly.vertices, float))
            continue
        geom = shapely.Polygon(poly.vertices)
        raw.append(np.asarray(poly.vertices, float))
        if pad > 0:
            inflated.append(_exterior(geom.buffer(pad, quad_segs=16)))
    for cor in world.corridors:
        line = shapely.LineString(cor.points)
        body = _exterior(line.buffer(cor.radius, quad_segs=16))
        if world.flies_over(cor.height):
            low.append(body)
            continue
        raw.append(body)
        if pad > 0:
            inflated.append(_exterior(line.buffer(cor.radius + pad, quad_segs=16)))
    workspace = None
    if world.bounds is not None and world.bounds.polygon is not None:
        workspace = np.asarray(world.bounds.polygon, float)
    return _Shapes(raw, inflated, workspace, low)


def _exterior(geom: object) -> np.ndarray:
    import shapely

    assert isinstance(geom, shapely.Polygon)
    return np.asarray(geom.exterior.coords, float)[:-1]


def _draw_shapes(ax: Axes, shapes: _Shapes) -> None:
    if shapes.inflated:
        outline = PolyCollection(
            shapes.inflated,
            facecolors=_INFLATED,
            edgecolors=_INFLATED_EDGE,
            linewidths=0.6,
            zorder=1,
        )
        outline.set_rasterized(len(shapes.inflated) > _RASTER_ABOVE)
        ax.add_collection(outline)
    if shapes.raw:
        body = PolyCollection(
            shapes.raw, facecolors=_RAW, edgecolors="none", linewidths=0.0, zorder=2
        )
        body.set_rasterized(len(shapes.raw) > _RASTER_ABOVE)
        ax.add_collection(body)
    if shapes.low:
        ax.add_collection(
            PolyCollection(
                shapes.low,
                facecolors="none",
                edgecolors=_RAW,
                linestyles="dotted",
                linewidths=0.8,
                zorder=2,
            )
        )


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


_ORIGINAL = "#7f7f7f"


def plot_legs(
    path: str | os.PathLike[str],
    *,
    centers: np.ndarray,
    radii: np.ndarray,
    legs: Sequence[Sequence[Sequence[float]]],
    original: Sequence[Sequence[Sequence[float]]] = (),
    stops: Sequence[Sequence[float]] = (),
    stop_labels: Sequence[str] = (),
    raw_radii: np.ndarray | None = None,
    title: str = "",
    world: MapSpec | None = None,
) -> None:
    """Draw a mission's legs (2D, local metres) over its obstacles (circles, and the
    polygons and corridors of ``world``): ``legs`` solid,
    ``original`` (the legs before a reroute) dashed, ``stops`` as dots named by
    ``stop_labels`` (default: their order).

    Same output rules as :func:`plot_plan`: ``.png`` or ``.svg`` by suffix, written
    atomically, :class:`InputError` naming the file when it cannot be.
    """
    target = Path(path)
    fmt = PLOT_FORMATS.get(target.suffix.lower())
    if fmt is None:
        raise InputError(
            f"{target}: cannot plot to {target.suffix or 'a file without suffix'!r}; "
            f"use one of {', '.join(PLOT_FORMATS)}"
        )
    fig = Figure(figsize=(8, 8), dpi=110, layout="constrained")
    ax = fig.subplots()
    offsets = np.asarray(centers, float).reshape(-1, 2)
    inflated = np.asarray(radii, float)
    if len(inflated):
        ax.add_collection(_circles(ax, offsets, inflated, _INFLATED, _INFLATED_EDGE, 1))
        if raw_radii is not None:
            raw = np.asarray(raw_radii, float)
            inner = raw < inflated - 1e-12
            if inner.any():
                ax.add_collection(_circles(ax, offsets[inner], raw[inner], _RAW, "none", 2))
    if world is not None and (world.polygons or world.corridors):
        _draw_shapes(ax, _world_shapes(world))
    points: list[np.ndarray] = []
    styles: tuple[tuple[Sequence[Any], str, str, dict[str, Any]], ...] = (
        (original, "--", "before", {"color": _ORIGINAL, "linewidth": 1.4, "zorder": 3}),
        (legs, "-o", "after", {"color": _PATH, "markersize": 3, "linewidth": 1.8, "zorder": 4}),
    )
    for lines, marker, label, style in styles:
        for k, line in enumerate(lines):
            xy = np.asarray(line, float).reshape(-1, 2)
            points.append(xy)
            ax.plot(xy[:, 0], xy[:, 1], marker, label=label if k == 0 else None, **style)
    marks = np.asarray(stops, float).reshape(-1, 2)
    if len(marks):
        ax.plot(marks[:, 0], marks[:, 1], "o", color="#1e9e3a", markersize=6, zorder=5)
        if len(marks) <= _MAX_LABELS:
            for k, p in enumerate(marks):
                ax.annotate(
                    stop_labels[k] if k < len(stop_labels) else str(k),
                    (p[0], p[1]),
                    xytext=(4, 4),
                    textcoords="offset points",
                    fontsize=8,
                    color="#1e9e3a",
                    zorder=6,
                )
    if points:
        every = np.concatenate(points)
        lo, hi = every.min(axis=0), every.max(axis=0)
        pad = 0.08 * max(float((hi - lo).max()), 1.0)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    if points:
        ax.legend(loc="upper left", fontsize=8)
    fig.suptitle(title, fontsize=11)
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "mavmission"}):
        fig.savefig(buf, format=fmt, metadata=_metadata(fmt))
    try:
        write_bytes_atomic(target, buf.getvalue())
    except OSError as exc:
        raise InputError(f"{target}: cannot write plot: {exc.strerror or exc}") from None
