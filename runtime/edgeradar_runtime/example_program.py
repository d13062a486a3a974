"""The C example program ``er_detect`` (``runtime/examples/er_detect.c``) from Python.

``make -C runtime`` builds it beside the library (``runtime/build/er_detect``). It reads a
bundle and a frames file and prints the boxes; these functions write its input files, run it
and read its output, so the demo and the tests drive the same program a vehicle team starts
from. Its two input formats:

- tensor bundles: a ``.npy`` file of float32 tensors in the bundle's shape (4-D, or 5-D with
  frames first), written by :func:`write_tensor_frames`;
- point bundles: a text file (:func:`write_point_frames`)::

      # comment
      frame <timestamp s> <n_points>
      <16 numbers: the row-major 4x4 sensor-to-world pose>
      <n_points rows of x y z rcs v_r>
      reset                       (optional: a new sequence starts)

Its output, per frame, ``frame <i> boxes <n>`` then one line per box,
``x y z l w h yaw vx vy score label`` (:data:`OUTPUT_COLUMNS`), read by :func:`parse_output`.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Sequence

import numpy as np

from .clib import library_path
from .errors import EdgeRadarRuntimeError

OUTPUT_COLUMNS = ("x", "y", "z", "l", "w", "h", "yaw", "vx", "vy", "score", "label")
PROGRAM = "er_detect"


class ExampleProgramError(EdgeRadarRuntimeError):
    """The example program is not built, or it exited with an error (its ``error:`` line is the message)."""


def program_path() -> Path:
    """``er_detect`` beside the library :func:`edgeradar_runtime.clib.library_path` finds."""
    return library_path().parent / PROGRAM


def write_tensor_frames(path: str | Path, tensors: np.ndarray) -> Path:
    """Tensors (F, D, R, A, E) or one (D, R, A, E) as the program's float32 ``.npy`` input."""
    path = Path(path)
    with open(path, "wb") as fh:  # a file object: np.save would append .npy to a path without it
        np.save(fh, np.ascontiguousarray(tensors, dtype="<f4"))
    return path


def write_point_frames(path: str | Path, frames: Sequence[tuple[np.ndarray, np.ndarray, float]],
                       reset_after: int | None = None) -> Path:
    """Frames ``(points (N, 5) x y z rcs v_r, pose 4x4, timestamp s)`` as the program's text input.

    Numbers are written with ``repr`` so the program reads back exactly the float32 points and
    float64 poses and timestamps Python holds; ``reset_after=k`` writes ``reset`` after frame k.
    """
    lines = ["# edgeradar point frames: x y z rcs v_r"]
    for k, (points, pose, timestamp) in enumerate(frames):
        lines.append(f"frame {float(timestamp)!r} {len(points)}")
        lines.append(" ".join(repr(float(v)) for v in np.asarray(pose, dtype=np.float64).ravel()))
        lines.extend(" ".join(repr(float(v)) for v in row) for row in np.asarray(points, dtype=np.float32))
        if reset_after is not None and k == reset_after:
            lines.append("reset")
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def parse_output(text: str) -> list[np.ndarray]:
    """The program's stdout -> per frame an (N, 11) array in :data:`OUTPUT_COLUMNS` order."""
    frames, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        words = lines[i].split()
        if len(words) != 4 or words[0] != "frame" or words[2] != "boxes" or int(words[1]) != len(frames):
            raise ExampleProgramError(f"{PROGRAM} output line {i + 1}: expected 'frame {len(frames)} boxes N', "
                                      f"got {lines[i]!r}")
        count = int(words[3])
        rows = [list(map(float, line.split())) for line in lines[i + 1:i + 1 + count]]
        frames.append(np.asarray(rows, dtype=np.float64).reshape(-1, len(OUTPUT_COLUMNS)))
        i += 1 + count
    return frames


def run_program(bundle: str | Path, frames_file: str | Path, program: str | Path | None = None,
                timeout_s: float = 600.0) -> list[np.ndarray]:
    """Run ``er_detect BUNDLE FRAMES``; its boxes per frame (:func:`parse_output`)."""
    program = Path(program) if program is not None else program_path()
    if not program.is_file():
        raise ExampleProgramError(f"{program}: the C example is not built (make -C runtime builds it beside "
                                  f"libedgeradar.so)")
    proc = subprocess.run([str(program), str(bundle), str(frames_file)], capture_output=True, text=True,
                          timeout=timeout_s)
    if proc.returncode != 0:
        last = proc.stderr.strip().splitlines()[-1:] or [f"exit status {proc.returncode}"]
        raise ExampleProgramError(f"{program}: {last[0]}")
    return parse_output(proc.stdout)
