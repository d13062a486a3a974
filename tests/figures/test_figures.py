"""Each figure writes a valid PNG and draws the data it was given (read back from its artists)."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from edgeradar.data.axes import RadarAxes
from edgeradar.errors import FormatError, OutputError
from edgeradar.figures import (FIGURE_FILES, plot_accuracy_fps, plot_point_density, plot_power_density,
                               plot_tensor_points, read_result, write_experiment_figures, write_figures)
from edgeradar.figures._canvas import bev_xy
from edgeradar.figures.point_density import normalised_density
from edgeradar.figures.power_density import density_norm
from edgeradar.profile import load_target
from edgeradar.sim.scene import box_corners_bev

from ..conftest import SMALL_SHAPE

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
BOXES = np.array([[20.0, 3.0, 0.5, 4.5, 1.9, 1.6, 0.3], [45.0, -6.0, 0.8, 12.0, 2.5, 3.2, -0.1]])


def png_size(path) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk; fails on anything that is not a PNG."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and data[12:16] == b"IHDR", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


def assert_boxes_drawn(panel: dict, boxes: np.ndarray) -> None:
    drawn = [p["xy"] for p in panel["polygons"] if p["label"] == "ground truth"]
    assert len(drawn) == len(boxes) > 0
    for xy, box in zip(drawn, boxes):
        np.testing.assert_allclose(xy[:4], bev_xy(box_corners_bev(box)))


@pytest.fixture()
def small_axes() -> RadarAxes:
    return RadarAxes.uniform(SMALL_SHAPE)


def test_tensor_points_draws_each_methods_points_and_boxes(tmp_path, small_axes):
    rng = np.random.default_rng(0)
    cube = rng.random((2,) + SMALL_SHAPE[1:]).astype(np.float32)
    points = {m: rng.uniform([1, -15, -1, 0, 0], [70, 15, 3, 1, 1], (n, 5)).astype(np.float32)
              for m, n in (("percentile", 40), ("cfar", 7), ("p3dp", 19))}
    record: dict = {}
    path = plot_tensor_points(cube, small_axes, points, BOXES, tmp_path / "t.png", record=record)
    width, height = png_size(path)
    assert width > 300 and height > 300
    panels = record["panels"]
    assert [p["title"] for p in panels] == ["percentile: 40 points", "cfar: 7 points", "p3dp: 19 points"]
    for panel, (method, pts) in zip(panels, points.items()):
        (dots,) = [s for s in panel["scatter"] if s["label"] == method]
        np.testing.assert_allclose(dots["offsets"], bev_xy(pts[:, :2]), rtol=1e-6)
        assert_boxes_drawn(panel, BOXES)


def test_power_density_colours_candidates_by_their_density_around_p3dps_cut(tmp_path, small_axes):
    rng = np.random.default_rng(1)
    density = -np.abs(rng.normal(size=SMALL_SHAPE[1:]))
    candidates = np.column_stack([rng.uniform([2, -10, 0, 0, 0], [60, 10, 1, 1, 1], (30, 5)), -rng.random(30)])
    record: dict = {}
    png_size(plot_power_density(density, small_axes, BOXES, tmp_path / "d.png", candidates=candidates,
                                keep_percent=50, record=record))
    grid_panel, point_panel = record["panels"]
    assert_boxes_drawn(grid_panel, BOXES)
    (dots,) = point_panel["scatter"]
    np.testing.assert_allclose(dots["offsets"], bev_xy(candidates[:, :2]))
    np.testing.assert_allclose(dots["values"], candidates[:, -1])
    assert "lowest 50 %" in point_panel["title"]
    norm = density_norm(candidates[:, -1], 50)
    assert norm.vcenter == pytest.approx(np.median(candidates[:, -1]))


def test_point_density_colours_by_normalised_kde_and_shows_doppdrive_points(tmp_path):
    rng = np.random.default_rng(2)
    mfkde = rng.uniform([1, -15, -1, -5, 0, 0.01, -0.4], [70, 15, 3, 5, 10, 2.0, 0], (50, 7))
    doppdrive = rng.uniform([1, -15, -1, -5, 0, 0, -0.4], [70, 15, 3, 5, 10, 0, 0], (35, 7))
    record: dict = {}
    png_size(plot_point_density(mfkde, doppdrive, BOXES, tmp_path / "p.png", record=record))
    left, right = record["panels"]
    (mf,) = left["scatter"]
    np.testing.assert_allclose(mf["offsets"], bev_xy(mfkde[:, :2]))
    rho = mfkde[:, 5]
    np.testing.assert_allclose(mf["values"], (rho - rho.min()) / (rho.max() - rho.min()))
    assert mf["values"].min() == 0 and mf["values"].max() == 1
    (dd,) = right["scatter"]
    np.testing.assert_allclose(dd["offsets"], bev_xy(doppdrive[:, :2]))
    np.testing.assert_allclose(dd["values"], doppdrive[:, 6])
    assert left["title"] == "MF-KDE: 50 aligned points" and right["title"] == "DoppDrive: 35 kept points"
    assert_boxes_drawn(left, BOXES)
    assert_boxes_drawn(right, BOXES)


def test_normalised_density_of_equal_densities_is_zero():
    assert normalised_density(np.full(4, 3.0)).tolist() == [0, 0, 0, 0]


def rows_fixture() -> list[dict]:
    def row(model, method, ap, fps, ens):
        return {"model": model, "preprocess": method, "bev_ap": ap, "ap_3d": None, "ap_adverse": None, "nds": None,
                "fps": fps, "ens": ens, "params": 1e6, "macs": 1e9, "spread": {"bev_ap": 1.0, "fps": None},
                "per_seed": [], "fps_basis": "exported bundle through edgeradar_runtime on this machine"}
    return [row("rtnh", "p3dp", 41.5, 4.2, 23.4), row("rtnh", "cfar", 33.0, 6.1, 17.9),
            row("radarpillars", "p3dp", 47.25, 21.0, 51.0), row("radarpillars", "percentile", None, 18.0, None)]


def test_accuracy_fps_places_every_row_with_its_ens_and_both_budgets(tmp_path):
    rows = rows_fixture()
    record: dict = {}
    png_size(plot_accuracy_fps(rows, tmp_path / "a.png", record=record))
    (panel,) = record["panels"]
    placed = {s["label"]: s["offsets"][0].tolist() for s in panel["scatter"]}
    assert placed == {"rtnh + p3dp": [4.2, 41.5], "rtnh + cfar": [6.1, 33.0], "radarpillars + p3dp": [21.0, 47.25]}
    labels = {a["xy"]: a["text"] for a in panel["annotations"]}
    assert labels == {(4.2, 41.5): "23.4", (6.1, 33.0): "17.9", (21.0, 47.25): "51.0"}
    assert any("not placed" in t and "radarpillars + percentile (bev_ap)" in t for t in panel["texts"])
    for name in ("rtx3090", "cpu-here"):
        budget = load_target(name).budget
        fps_lines = [ln for ln in panel["lines"] if name in ln["label"] and "FPS >=" in ln["label"]]
        ap_lines = [ln for ln in panel["lines"] if name in ln["label"] and "BEV AP >=" in ln["label"]]
        assert [ln["x"][0] for ln in fps_lines] == [budget.min_fps]
        assert [ln["y"][0] for ln in ap_lines] == [budget.min_bev_ap]
    assert panel["xlabel"].replace("\n", " ") == "FPS (exported bundle through edgeradar_runtime on this machine)"


def test_accuracy_fps_refuses_a_row_value_that_is_not_a_number(tmp_path):
    rows = rows_fixture()
    rows[0]["fps"] = "fast"
    with pytest.raises(FormatError, match="rtnh\\+p3dp: fps must be a number or null, got 'fast'"):
        plot_accuracy_fps(rows, tmp_path / "a.png")
    assert not (tmp_path / "a.png").exists()


def test_read_result_refuses_what_is_not_an_experiment_result(tmp_path):
    bad = tmp_path / "rows.json"
    bad.write_text(json.dumps({"rows": [{"model": "rtnh"}]}))
    with pytest.raises(FormatError, match=r"rows\[0\] must be an object with model and preprocess"):
        read_result(bad)
    bad.write_text("{")
    with pytest.raises(FormatError, match="not valid JSON"):
        read_result(bad)


def test_write_figures_refuses_a_non_empty_folder_before_any_work(tmp_path):
    out = tmp_path / "figs"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(OutputError, match="exists and is not empty; choose another --out or pass --force"):
        write_experiment_figures(out, {"rows": []})
    assert (out / "keep.txt").read_text() == "mine"


def test_write_figures_refuses_an_output_holding_its_input(tmp_path):
    (tmp_path / "rows.json").write_text(json.dumps({"rows": []}))
    with pytest.raises(OutputError, match="rows.json"):
        write_figures(tmp_path, {"rows": []}, force=True, inputs=(tmp_path / "rows.json",))
    assert (tmp_path / "rows.json").exists()


@pytest.mark.slow
def test_write_experiment_figures_makes_all_four_from_a_simulation_and_the_rows(tmp_path):
    out = tmp_path / "figs"
    out.mkdir()  # an empty folder is accepted
    paths = write_experiment_figures(out, {"table": "tensor", "seeds": [0], "rows": rows_fixture()}, seed=0)
    assert [p.name for p in paths] == list(FIGURE_FILES.values())
    assert sorted(p.name for p in out.iterdir()) == sorted(FIGURE_FILES.values())  # no temporaries left
    for p in paths:
        assert png_size(p)[0] > 300
    again = write_figures(out, None, seed=1, force=True)
    assert [p.name for p in again] == [FIGURE_FILES[k] for k in ("tensor_points", "power_density", "point_density")]
    assert not (out / FIGURE_FILES["accuracy_fps"]).exists()
