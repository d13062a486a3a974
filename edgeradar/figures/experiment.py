"""All figures in one folder: ``write_experiment_figures`` (``edgeradar experiment --figures DIR``) and
``write_figures`` (``edgeradar figures``).

Figures 1-3 show a simulated frame and sequence at ``seed`` (:mod:`.scenes`), each method's
points computed with the library's own methods (:func:`edgeradar.preprocess.extract_points`,
:func:`edgeradar.preprocess.process_frames`); figure 4 shows an experiment result's rows.
The folder is built under a temporary name and renamed when complete; an existing non-empty
folder is refused unless ``force``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from .._io import atomic_dir, check_output, read_json
from ..errors import FormatError, OutputError
from ..preprocess import extract_points, process_frames
from ..preprocess.p3dp import P3DPConfig, p3dp_density
from ..preprocess.tensor_common import tensor_grid
from .accuracy_fps import plot_accuracy_fps
from .point_density import plot_point_density
from .power_density import plot_power_density
from .scenes import simulated_point_scene, simulated_tensor_scene
from .tensor_points import FIGURE_METHODS, plot_tensor_points

FIGURE_FILES = {  # one home for the file names
    "tensor_points": "tensor_points.png",
    "power_density": "power_density.png",
    "point_density": "point_density.png",
    "accuracy_fps": "accuracy_fps.png",
}
ROW_KEYS = ("model", "preprocess")  # what every row must name
SCENE_FIGURES = 3  # figures 1-3 (from a simulation); figure 4 needs a result


def figure_count(result: dict | None) -> int:
    """How many figures :func:`write_figures` writes (for a progress bar)."""
    return SCENE_FIGURES + (result is not None)


def check_result(result: dict, where: str = "result") -> list[dict]:
    """The rows of an experiment result (contract: ``{"table", "seeds", "rows": [..]}``), checked."""
    if not isinstance(result, dict) or not isinstance(result.get("rows"), list):
        raise FormatError(f"{where}: expected an experiment result, a JSON object with a \"rows\" list "
                          f"(edgeradar experiment --json or its rows.json)")
    for i, row in enumerate(result["rows"]):
        if not isinstance(row, dict) or any(k not in row for k in ROW_KEYS):
            raise FormatError(f"{where}: rows[{i}] must be an object with {' and '.join(ROW_KEYS)}, got {row!r}")
    return result["rows"]


def read_result(path: str | Path) -> dict:
    """An experiment result from a JSON file (``rows.json``), with one-line errors."""
    result = read_json(path, "result")
    check_result(result, str(path))
    return result


def _tensor_figures(folder: Path, seed: int) -> list[Path]:
    scene = simulated_tensor_scene(seed)
    points = {m: extract_points(scene.input, scene.axes, m) for m in FIGURE_METHODS}
    density = p3dp_density(scene.input.cube, tensor_grid(scene.axes))
    candidates = extract_points(scene.input, scene.axes, "p3dp", P3DPConfig(keep=100), with_density=True)
    return [plot_tensor_points(scene.input.cube, scene.axes, points, scene.boxes, folder / FIGURE_FILES["tensor_points"]),
            plot_power_density(density, scene.axes, scene.boxes, folder / FIGURE_FILES["power_density"],
                               candidates=candidates, keep_percent=P3DPConfig().keep)]


def _point_figure(folder: Path, seed: int) -> Path:
    scene = simulated_point_scene(seed)
    return plot_point_density(process_frames(scene.frames, "mfkde"), process_frames(scene.frames, "doppdrive"),
                              scene.boxes, folder / FIGURE_FILES["point_density"])


def check_figures_folder(out_dir: str | Path, force: bool, inputs=(), flag: str = "--out") -> Path:
    """The figures folder's rule, checked before any work: not an input nor in one, writable (the
    output rules), a folder, and empty unless ``force``."""
    out_dir = check_output(out_dir, force=True, inputs=inputs, flag=flag)  # overlap, writability, leftovers
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{out_dir} exists and is not a folder; choose another {flag}")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not force:
        raise OutputError(f"{out_dir} exists and is not empty; choose another {flag} or pass --force")
    return out_dir


def write_figures(out_dir: str | Path, result: dict | None = None, *, seed: int = 0, force: bool = False,
                  inputs: tuple[str | Path, ...] = (), progress: Callable[..., None] | None = None) -> list[Path]:
    """Figures 1-3 from a simulation at ``seed``, and figure 4 when ``result`` is given; their final paths.

    ``inputs``: files the caller read (a result file): the folder may not be, hold or lie in one, whatever ``force``.
    """
    out_dir = check_figures_folder(out_dir, force, inputs)
    rows = check_result(result) if result is not None else None
    advance = progress or (lambda *a, **k: None)
    with atomic_dir(out_dir, force=True) as tmp:
        made = _tensor_figures(tmp, seed)
        advance(2)
        made.append(_point_figure(tmp, seed))
        advance(1)
        if rows is not None:
            title = f"{result.get('table', '')} preprocessing: BEV AP versus FPS; labels: ENS".strip()
            made.append(plot_accuracy_fps(rows, tmp / FIGURE_FILES["accuracy_fps"], title=title))
            advance(1)
    return [out_dir / p.name for p in made]


def write_experiment_figures(out_dir: str | Path, result: dict, *, seed: int = 0, force: bool = False) -> list[Path]:
    """The figures of an experiment (contract 3): figures 1-3 at ``seed`` and figure 4 from ``result``'s rows."""
    if result is None:
        raise FormatError("write_experiment_figures: result is None; expected the experiment's result object")
    return write_figures(out_dir, result, seed=seed, force=force)
