"""Run a tensor method over a whole dataset or one file (``edgeradar preprocess tensor``).

Dataset mode writes ``OUT/<sequence>/tesseract_XXXXX.npy`` per frame (the frame's
tensor stem, whether the cube or the tensor file was read) and ``OUT/manifest.json``
with the method, its parameters, the columns and per-frame counts. The folder is
built under a temporary name and renamed when complete. Each frame is read from its
Doppler-reduced cube when the dataset has one (16 MB instead of 260 MB), else from the
4D tensor.
"""

from __future__ import annotations

import dataclasses
import secrets
from pathlib import Path
from typing import Any, Callable

from .. import __version__
from .._io import check_output as check_output_rules, write_npy
from ..data.axes import axes_for, read_axes
from ..data.kradar import KRadarDataset, read_radar_file
from ..geometry import PAPER_ROI
from ..scale import ScaleOptions
from ..scale.frames_run import FrameTask, clock, frame_result, run_frames
from ..scale.resume import file_sha256, sources_stat
from ..scale.worker_cache import per_run
from .output import check_output, finish_manifest
from .tensor_common import DENSITY_COLUMN, POINT_COLUMNS
from .tensor_input import TensorInput, frame_input, tensor_input
from .tensor_methods import extract_points, method_config

MANIFEST_FORMAT = "edgeradar-points/1"


def columns(with_density: bool) -> list[str]:
    return list(POINT_COLUMNS) + ([DENSITY_COLUMN] if with_density else [])


def load_tensor_file(path: str | Path, axes_dir: str | Path | None = None) -> TensorInput:
    """A DRAE tensor (.mat, arrDREA) or a cube / DRAE array (.npy), checked against its bin axes."""
    array = read_radar_file(path)
    axes = read_axes(axes_dir) if axes_dir is not None else axes_for(None, array.shape, str(path))
    return tensor_input(array, axes, str(path))


def preprocess_tensor_file(path: str | Path, out: str | Path, method: str, config: Any = None, *,
                           axes_dir: str | Path | None = None, with_density: bool = False,
                           reference: bool = False, force: bool = False) -> dict:
    """Process one file; writes ``out`` (.npy) and returns a summary.

    ``out`` is checked before the file is read: the input itself is always refused, an existing
    ``out`` unless ``force``.
    """
    out = check_output_rules(out, force, [path, axes_dir])
    inp = load_tensor_file(path, axes_dir)
    config = method_config(method, config)
    pts = extract_points(inp, inp.axes, method, config, with_density=with_density,
                         backend="reference" if reference else "torch")
    write_npy(out, pts)
    return {"input": str(path), "output": str(out), "method": method, "params": config.to_dict(),
            "columns": columns(with_density), "points": int(len(pts))}


def frame_source(frame) -> Path:
    """The file :meth:`KRadarFrame.radar_data` reads: the cube when there is one, else the 4D tensor."""
    return frame.cube_path or frame.tesseract_path


def frame_file(frame) -> str:
    return str(Path(frame.sequence.name) / f"tesseract_{frame.rdr_idx}.npy")


@dataclasses.dataclass(frozen=True)
class TensorFrameJob:
    """One frame of a dataset run (picklable: it is what a worker process or Ray task receives).

    Holds one frame's tensor at a time and returns its manifest entry, the time split
    (read, graph, write) and the worker's peak resident memory; never the tensor.
    """

    in_dir: str
    method: str
    config: Any
    with_density: bool
    backend: str
    run_id: str
    folder: str = ""

    def __call__(self, index: int) -> dict:
        ds = per_run(self.run_id, lambda: KRadarDataset(self.in_dir))
        frame = ds.frames()[index]
        t0 = clock()
        inp = frame_input(ds, frame)
        t1 = clock()
        pts = extract_points(inp, inp.axes, self.method, self.config, with_density=self.with_density,
                             backend=self.backend)
        t2 = clock()
        rel = frame_file(frame)
        write_npy(Path(self.folder) / rel, pts)
        entry = {"sequence": frame.sequence.name, "label": frame.label_path.name, "weather": frame.sequence.weather,
                 "file": rel, "points": int(len(pts)), "sha256": file_sha256(Path(self.folder) / rel),
                 "source_stat": sources_stat([frame_source(frame)])}
        del inp, pts  # one tensor at a time: nothing of this frame outlives the call
        return frame_result(entry, t0, t1, t2)


def preprocess_tensor_dataset(in_dir: str | Path, out_dir: str | Path, method: str, config: Any = None, *,
                              with_density: bool = False, reference: bool = False, force: bool = False,
                              resume: bool = False, scale: ScaleOptions | None = None,
                              progress: Callable[..., None] | None = None, frame_stats: list | None = None) -> dict:
    """Process every frame of a K-Radar-layout dataset; returns the manifest.

    ``scale``: where frames run (default: this process; :class:`~edgeradar.scale.ScaleOptions`).
    The output is resumable (:mod:`edgeradar.scale.resume`): a rerun continues an interrupted
    or partly failed run of the same configuration; ``resume`` keeps the matching frames of a
    complete ``out_dir``. Frames that fail for their own reason are named at the end
    (:class:`~edgeradar.scale.ItemsFailedError`) with the others written.
    """
    ds = KRadarDataset(in_dir)
    out_dir = check_output(out_dir, True, in_dir)  # an existing out_dir is decided by run_frames (--resume)
    config = method_config(method, config)
    frames = ds.frames()
    backend = "reference" if reference else "torch"
    header = {
        "format": MANIFEST_FORMAT, "kind": "tensor", "edgeradar_version": __version__, "input": str(Path(in_dir)),
        "method": method, "params": config.to_dict(), "with_density": with_density,
        "backend": backend, "roi": PAPER_ROI.to_dict(), "columns": columns(with_density),
    }
    tasks = [FrameTask(frame_file(f), (frame_source(f),)) for f in frames]
    job = TensorFrameJob(str(Path(in_dir).resolve()), method, config, with_density, backend, secrets.token_hex(8))
    return run_frames(out_dir, header, tasks, job, scale=scale, force=force, resume=resume, finish=finish_manifest,
                      progress=progress, frame_stats=frame_stats)
