"""What the dataset runners share: the output folder check and the manifest's closing lines."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import write_json
from ..errors import InputError


def check_output(out_dir: str | Path, force: bool) -> Path:
    """``out_dir`` as a Path; an existing one is refused unless ``force``."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not force:
        raise InputError(f"preprocess: {out_dir} exists; choose another --out or pass --force")
    return out_dir


def finish_manifest(folder: Path, manifest: dict) -> None:
    """Add the points-per-frame summary and write ``manifest.json`` into ``folder``."""
    counts = [f["points"] for f in manifest["frames"]]
    manifest["points_per_frame"] = {"min": min(counts), "mean": float(np.mean(counts)), "max": max(counts)}
    write_json(folder / "manifest.json", manifest)
