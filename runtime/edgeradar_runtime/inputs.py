"""Inputs of ``edgeradar-runtime run``: tensor files and point sequence folders, read without edgeradar.

- a tensor file: ``.npy`` holding the (D, R, A, E) tensor the bundle reads, or a K-Radar
  tesseract ``.mat`` (variable ``arrDREA``, stored Doppler, range, elevation, azimuth;
  transposed to D, R, A, E as edgeradar's K-Radar reader does; needs scipy, which the
  runtime does not depend on: without it convert to ``.npy``);
- a point sequence folder (edgeradar's point format, docs/point_preprocessing.md):
  ``radar/*.bin`` (float32 x, y, z, rcs, v_r per point, files in name order),
  ``poses.txt`` (one 3x4 row-major sensor-to-world matrix a line), ``timestamps.txt``.

Every problem is a :class:`~.errors.RuntimeInputError` naming the file (and line). What the
commands write (``run --out``, ``bench --profile-dir``) is never an input nor inside one
(:func:`check_not_an_input`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from .bundle_format import POINT_INPUT_COLUMNS
from .errors import RuntimeInputError

TENSOR_SUFFIXES = (".npy", ".mat")


def check_not_an_input(option: str, out: str | Path, inputs, what: str) -> None:
    """Refuse an output path (``option``'s) that is one of ``inputs`` or inside one, even with --force."""
    resolved = Path(out).resolve()
    for inp in map(Path, inputs):
        held = inp.resolve()
        if resolved == held or held in resolved.parents:
            raise RuntimeInputError(f"{option} {out}: is an input ({inp}) or inside one; choose another {what}")


def read_tensor_file(path: str | Path) -> np.ndarray:
    path = Path(path)
    if path.suffix == ".npy":
        try:
            return np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise RuntimeInputError(f"{path}: not a readable .npy file ({exc})") from None
    try:
        import scipy.io
    except ImportError:
        raise RuntimeInputError(f"{path}: reading .mat files needs scipy (pip install scipy), which the runtime "
                                f"does not depend on; or save the tensor as .npy") from None
    try:
        mat = scipy.io.loadmat(path, variable_names=["arrDREA"])
    except Exception as exc:
        raise RuntimeInputError(f"{path}: not a readable MATLAB file ({type(exc).__name__}: {exc})") from None
    arr = mat.get("arrDREA")
    if arr is None or arr.ndim != 4:
        raise RuntimeInputError(f"{path}: no 4-axis variable 'arrDREA' (doppler, range, elevation, azimuth)")
    return np.ascontiguousarray(np.transpose(arr, (0, 1, 3, 2)))


def _read_lines(path: Path, width: int) -> np.ndarray:
    if not path.is_file():
        raise RuntimeInputError(f"{path}: not found (a point sequence folder has radar/, poses.txt, timestamps.txt)")
    rows = []
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            vals = [float(v) for v in line.split()]
        except ValueError:
            raise RuntimeInputError(f"{path}:{lineno}: non-numeric value") from None
        if len(vals) != width:
            raise RuntimeInputError(f"{path}:{lineno}: {len(vals)} values; expected {width}")
        rows.append(vals)
    return np.asarray(rows, dtype=np.float64).reshape(-1, width)


def _read_bin(path: Path) -> np.ndarray:
    raw = path.read_bytes()
    row = 4 * len(POINT_INPUT_COLUMNS)
    if len(raw) % row:
        raise RuntimeInputError(f"{path}: {len(raw)} bytes is not a whole number of {len(POINT_INPUT_COLUMNS)}-float32 "
                                f"points (truncated file?)")
    return np.frombuffer(raw, dtype="<f4").reshape(-1, len(POINT_INPUT_COLUMNS))


def read_point_sequence(folder: str | Path) -> Iterator[tuple[str, np.ndarray, np.ndarray, float]]:
    """``(frame path, points (N, 5), pose (4, 4), timestamp)`` per frame of a sequence folder, in order."""
    folder = Path(folder)
    bins = sorted((folder / "radar").glob("*.bin"))
    if not bins:
        raise RuntimeInputError(f"{folder}: no radar/*.bin frames (not a point sequence folder?)")
    poses = _read_lines(folder / "poses.txt", 12)
    times = _read_lines(folder / "timestamps.txt", 1)[:, 0]
    if not len(poses) == len(times) == len(bins):
        raise RuntimeInputError(f"{folder}: {len(bins)} frames in radar/ but {len(poses)} poses and {len(times)} "
                                f"timestamps")
    for path, p, t in zip(bins, poses, times):
        pose = np.eye(4)
        pose[:3, :] = p.reshape(3, 4)
        yield str(path), _read_bin(path), pose, float(t)
