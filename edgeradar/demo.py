"""``edgeradar demo``: the toolkit end to end on simulated data, on this machine.

Each capability adds its step; today: simulate a small K-Radar-layout tensor
dataset and a point-cloud dataset, and report what was made.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from .data import KRadarDataset, point_sequences
from .sim import simulate_points_dataset, simulate_tensor_dataset


def run_demo(out: str | Path, seed: int = 0, force: bool = True,
             progress: Callable[[str, int], Callable] | None = None) -> dict:
    """Run the demo into ``out``; returns a report (also what ``--json`` prints)."""
    out = Path(out)
    report: dict = {"out": str(out), "steps": []}
    tensor_dir, points_dir = out / "kradar_sim", out / "points_sim"
    n_seq, n_frames = 3, 2

    def bar(name, total):
        return progress(name, total) if progress else _null()

    with bar("simulate tensors", n_seq * n_frames) as adv:
        manifest = simulate_tensor_dataset(tensor_dir, sequences=n_seq, frames=n_frames, seed=seed,
                                           write_tensors=False, force=force, progress=adv)
    ds = KRadarDataset(tensor_dir)
    shares = {}
    for seq in manifest["sequences"]:
        for fr in seq["frames"]:
            for k, v in fr["power_share"].items():
                shares.setdefault(k, []).append(v)
    report["steps"].append({
        "step": "simulate tensor dataset",
        "path": str(tensor_dir),
        "shape": manifest["shape"],
        "sequences": [{"name": s["name"], "weather": s["weather"], "frames": len(s["frames"]),
                       "objects": sum(f["objects"] for f in s["frames"]),
                       "sedans": sum(f["sedans"] for f in s["frames"])} for s in manifest["sequences"]],
        "frames": len(ds.frames()),
        "mean_power_share": {k: float(np.mean(v)) for k, v in shares.items()},
    })
    with bar("simulate point clouds", n_seq * 10) as adv:
        pm = simulate_points_dataset(points_dir, sequences=n_seq, frames=10, seed=seed, force=force, progress=adv)
    seqs = point_sequences(points_dir)
    counts = [c for s in pm["sequences"] for c in s["points_per_frame"]]
    report["steps"].append({
        "step": "simulate point-cloud dataset",
        "path": str(points_dir),
        "sequences": [{"name": s["name"], "weather": s["weather"], "frames": len(s["points_per_frame"])}
                      for s in pm["sequences"]],
        "frames": sum(len(s.stems) for s in seqs),
        "points_per_frame": {"min": int(min(counts)), "mean": float(np.mean(counts)), "max": int(max(counts))},
    })
    return report


class _null:
    def __enter__(self):
        return lambda *a, **k: None

    def __exit__(self, *exc):
        return False
