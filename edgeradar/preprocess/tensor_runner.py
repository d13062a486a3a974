"""Run a tensor method over a whole dataset or one file (``edgeradar preprocess tensor``).

Dataset mode writes ``OUT/<sequence>/tesseract_XXXXX.npy`` per frame (the frame's
tensor stem, whether the cube or the tensor file was read) and ``OUT/manifest.json``
with the method, its parameters, the columns and per-frame counts. The folder is
built under a temporary name and renamed when complete. Each frame is read from its
Doppler-reduced cube when the dataset has one (16 MB instead of 260 MB), else from the
4D tensor.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import __version__
from .._io import atomic_dir, write_npy
from ..data.axes import axes_for, read_axes
from ..data.kradar import KRadarDataset, read_polar_cube, read_tesseract
from ..errors import FormatError
from ..geometry import PAPER_ROI
from .output import check_output, finish_manifest
from .tensor_common import DENSITY_COLUMN, POINT_COLUMNS
from .tensor_methods import extract_points, method_config

MANIFEST_FORMAT = "edgeradar-points/1"


def columns(with_density: bool) -> list[str]:
    return list(POINT_COLUMNS) + ([DENSITY_COLUMN] if with_density else [])


def load_tensor_file(path: str | Path) -> np.ndarray:
    """A DRAE tensor (.mat, arrDREA) or a cube / DRAE array (.npy)."""
    path = Path(path)
    if path.suffix == ".mat":
        return read_tesseract(path)
    if path.suffix == ".npy":
        if not path.is_file():
            raise FormatError(f"{path}: file not found")
        try:
            arr = np.load(path, allow_pickle=False)
        except Exception as exc:
            raise FormatError(f"{path}: not a readable .npy file ({type(exc).__name__})") from None
        if arr.ndim == 4 and arr.shape[0] == 2:
            return read_polar_cube(path)
        return np.asarray(arr, dtype=np.float32)
    raise FormatError(f"{path}: expected a .mat tensor or a .npy cube, got '{path.suffix}'")


def preprocess_tensor_file(path: str | Path, out: str | Path, method: str, config: Any = None, *,
                           axes_dir: str | Path | None = None, with_density: bool = False,
                           reference: bool = False) -> dict:
    """Process one file; writes ``out`` (.npy) and returns a summary."""
    x = load_tensor_file(path)
    axes = read_axes(axes_dir) if axes_dir is not None else axes_for(None, x.shape, str(path))
    config = method_config(method, config)
    pts = extract_points(x, axes, method, config, with_density=with_density,
                         backend="reference" if reference else "torch")
    write_npy(out, pts)
    return {"input": str(path), "output": str(out), "method": method, "params": config.to_dict(),
            "columns": columns(with_density), "points": int(len(pts))}


def preprocess_tensor_dataset(in_dir: str | Path, out_dir: str | Path, method: str, config: Any = None, *,
                              with_density: bool = False, reference: bool = False, force: bool = False,
                              progress: Callable[..., None] | None = None) -> dict:
    """Process every frame of a K-Radar-layout dataset; returns the manifest."""
    ds = KRadarDataset(in_dir)
    out_dir = check_output(out_dir, force)
    config = method_config(method, config)
    frames = ds.frames()
    manifest = {
        "format": MANIFEST_FORMAT, "kind": "tensor", "edgeradar_version": __version__, "input": str(Path(in_dir)),
        "method": method, "params": config.to_dict(), "with_density": with_density,
        "backend": "reference" if reference else "torch", "roi": PAPER_ROI.to_dict(),
        "columns": columns(with_density), "frames": [],
    }
    with atomic_dir(out_dir, force=force) as tmp:
        for frame in frames:
            cube = frame.cube()
            axes = ds.axes_for_shape(cube.shape, frame.tesseract_path)
            pts = extract_points(cube, axes, method, config, with_density=with_density,
                                 backend="reference" if reference else "torch")
            rel = Path(frame.sequence.name) / f"tesseract_{frame.rdr_idx}.npy"
            write_npy(tmp / rel, pts)
            manifest["frames"].append({"sequence": frame.sequence.name, "label": frame.label_path.name,
                                       "weather": frame.sequence.weather, "file": str(rel), "points": int(len(pts))})
            if progress:
                progress(1, points=len(pts))
        finish_manifest(tmp, manifest)
    return manifest
