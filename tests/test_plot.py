"""The path plot: PNG and SVG, 2D and 3D, atomic writes, clear errors for bad targets."""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from mavmission.errors import InputError
from mavmission.files.plot import plot_plan, plot_title
from mavmission.planning.problem import PlanResult, PlanStatus, Problem

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def problem_2d() -> Problem:
    return Problem(
        start=(0.0, 0.0),
        goal=(100.0, 0.0),
        centers=np.array([[50.0, 0.0], [70.0, 30.0]]),
        radii=np.array([10.0, 6.0]),
        bounds=((-10.0, -40.0), (110.0, 40.0)),
    )


def result_2d() -> PlanResult:
    return PlanResult(
        algorithm="seed",
        status=PlanStatus.SOLVED,
        waypoints=((0.0, 0.0), (50.0, 10.3), (100.0, 0.0)),
        lower_bound=110.0,
        time_s=0.01,
        turn_cost=10.0,
    )


def problem_3d() -> Problem:
    return Problem(
        start=(0.0, 0.0, 5.0),
        goal=(100.0, 0.0, 5.0),
        centers=np.array([[50.0, 0.0, 5.0]]),
        radii=np.array([10.0]),
        bounds=((-10.0, -30.0, 0.0), (110.0, 30.0, 40.0)),
        z_limits=(2.0, 30.0),
    )


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_MAGIC
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def test_png_2d(tmp_path: Path) -> None:
    out = tmp_path / "plan.png"
    plot_plan(problem_2d(), result_2d(), out, raw_radii=np.array([8.0, 6.0]))
    data = out.read_bytes()
    w, h = png_size(data)
    assert w > 400 and h > 400
    assert len(data) > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.png"]  # no temp file left


def test_svg_2d_has_title_and_numbers(tmp_path: Path) -> None:
    out = tmp_path / "plan.SVG"  # suffixes are case-insensitive
    plot_plan(problem_2d(), result_2d(), out, title="two circles")
    root = ET.fromstring(out.read_bytes())
    assert root.tag.endswith("svg")
    text = out.read_text()
    assert "two circles" in text
    # matplotlib renders text as glyph paths but keeps the string in a comment
    assert "cost" in text and "lower bound" in text


def test_3d_has_top_and_side_views(tmp_path: Path) -> None:
    problem = problem_3d()
    result = PlanResult(
        algorithm="seed",
        status=PlanStatus.SOLVED,
        waypoints=((0.0, 0.0, 5.0), (50.0, 10.5, 5.0), (100.0, 0.0, 5.0)),
        lower_bound=110.0,
        turn_cost=10.0,
    )
    out = tmp_path / "plan3d.png"
    plot_plan(problem, result, out)
    w, h = png_size(out.read_bytes())
    assert w > 1.7 * h  # two views side by side
    svg = tmp_path / "plan3d.svg"
    plot_plan(problem, result, svg)
    text = svg.read_text()
    assert "top view" in text and "side view" in text


def test_no_path_result_is_drawn(tmp_path: Path) -> None:
    result = PlanResult(
        algorithm="seed",
        status=PlanStatus.EXHAUSTED,
        reason="depth-limited search finished; this is not a proof that no path exists",
    )
    out = tmp_path / "none.svg"
    plot_plan(problem_2d(), result, out)
    assert "no path" in out.read_text()


def test_title_breakdown() -> None:
    title = plot_title(problem_2d(), result_2d())
    r = result_2d()
    assert f"cost {r.cost:.2f} = length {r.length:.2f} + 1 turn x 10" in title
    assert "lower bound 110.00" in title and f"gap x{r.gap:.3f}" in title


@pytest.mark.parametrize("name", ["plan.pdf", "plan", "plan.png.txt"])
def test_bad_suffix_is_input_error_and_writes_nothing(tmp_path: Path, name: str) -> None:
    out = tmp_path / name
    with pytest.raises(InputError) as err:
        plot_plan(problem_2d(), result_2d(), out)
    assert str(out) in str(err.value)
    assert ".png" in str(err.value) and ".svg" in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_target_is_input_error(tmp_path: Path) -> None:
    out = tmp_path / "missing-dir" / "plan.png"
    with pytest.raises(InputError) as err:
        plot_plan(problem_2d(), result_2d(), out)
    assert str(out) in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_raw_radii_length_checked(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="raw_radii"):
        plot_plan(problem_2d(), result_2d(), tmp_path / "a.png", raw_radii=np.array([1.0]))
    assert list(tmp_path.iterdir()) == []


def test_existing_file_is_replaced(tmp_path: Path) -> None:
    out = tmp_path / "plan.svg"
    out.write_text("old")
    plot_plan(problem_2d(), result_2d(), out)
    assert out.read_text().lstrip().startswith("<?xml")


def test_svg_output_is_reproducible(tmp_path: Path) -> None:
    a, b = tmp_path / "a.svg", tmp_path / "b.svg"
    plot_plan(problem_2d(), result_2d(), a)
    plot_plan(problem_2d(), result_2d(), b)
    assert a.read_bytes() == b.read_bytes()


def test_plots_a_seed_result_without_bounds(tmp_path: Path) -> None:
    from mavmission.planning.seed import plan_seed

    problem = Problem(
        start=(0.0, 0.0),
        goal=(100.0, 0.0),
        centers=np.array([[50.0, 0.0], [40.0, 60.0]]),
        radii=np.array([10.0, 30.0]),
    )
    result = plan_seed(problem)
    assert result.found
    out = tmp_path / "seed.png"
    plot_plan(problem, result, out, raw_radii=np.array([9.0, 29.0]))
    assert len(out.read_bytes()) > 10_000


def test_polygons_are_drawn_inside_their_rounded_inflated_outline(tmp_path: Path) -> None:
    from mavmission.world.mapfile import parse_map

    spec = parse_map(
        "version: 1\norigin: {lat: 47.4, lon: 8.5}\nstart: [0, 0]\ngoal: [100, 0]\n"
        "altitude: 30\nsafety_margin: 2\n"
        "bounds: {polygon: [[-10, -40], [110, -40], [110, 40], [50, 20], [-10, 40]]}\n"
        "obstacles:\n  - {polygon: [[40, -5], [60, -5], [60, 10], [40, 10]], name: hall}\n"
        "  - {polygon: [[70, 20], [80, 20], [80, 30]], height: 5, name: shed}\n",
        "m.yaml",
    )
    problem = Problem(start=spec.start, goal=spec.goal, centers=np.zeros((0, 2)), radii=np.zeros(0))
    out = tmp_path / "plan.svg"
    plot_plan(problem, result_2d(), out, world=spec)
    svg = ET.parse(out).getroot()
    ns = "{http://www.w3.org/2000/svg}"
    paths = [p.get("d", "") for p in svg.iter(f"{ns}path")]
    # hall: 4-vertex body and a rounded outline (16 segments per quarter, 4 corners); the
    # shed is flown over (5 m + 2 m < 30 m): an outline only; the workspace ring.
    assert len(paths) > 10 and any(d.count("L") >= 60 for d in paths)
