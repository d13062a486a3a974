"""Helpers of the C runtime tests: compiling against the library, the example's frame files."""

from __future__ import annotations

import subprocess
from pathlib import Path

from edgeradar_runtime.example_program import write_point_frames  # noqa: F401

RUNTIME = Path(__file__).resolve().parents[2] / "runtime"
HERE = Path(__file__).resolve().parent


def compile_c(source: Path, out: Path, build: Path) -> Path:
    """gcc a program against the built library (rpath to it, so it runs without LD_LIBRARY_PATH)."""
    cmd = ["gcc", "-std=c11", "-O1", "-g", "-Wall", "-Wextra", "-Werror", f"-I{RUNTIME / 'include'}", str(source),
           "-o", str(out), f"-L{build}", "-ledgeradar", f"-Wl,-rpath,{build}", "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out
