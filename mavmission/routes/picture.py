"""The before/after picture of a reroute: original legs dashed, rerouted legs solid."""

from __future__ import annotations

import os

from mavmission.routes.reroute import Reroute

__all__ = ["plot_reroute"]


def plot_reroute(reroute: Reroute, path: str | os.PathLike[str]) -> None:
    """Draw ``reroute`` to ``path`` (.png or .svg) over its world's obstacles."""
    from mavmission.files.plot import plot_legs

    spec = reroute.after.world.spec
    before = [[leg.a.xy, leg.b.xy] for leg in reroute.before.stops.legs]
    after = [[leg.a.xy, leg.b.xy] for leg in reroute.after.stops.legs]
    kept = [s for s in reroute.before.stops.stops if not s.implied]
    added = sum(c.added for c in reroute.changed)
    title = (
        f"{len(reroute.changed)} of {len(before)} legs rerouted: +{added} waypoints, "
        f"+{reroute.extra_length:.1f} m, extra cost {reroute.extra_cost:.1f}\n"
        f"clearance {reroute.after.world.clearance:g} m; the original items by seq"
    )
    plot_legs(
        path,
        centers=spec.centers()[:, :2] if spec.obstacles else spec.centers(),
        radii=spec.inflated_radii(),
        raw_radii=spec.radii(),
        legs=after,
        original=before,
        stops=[s.xy for s in kept],
        stop_labels=[str(s.seq) for s in kept],
        title=title,
        world=spec,
    )
