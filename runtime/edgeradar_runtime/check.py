"""``edgeradar-runtime check BUNDLE``: replay the bundle's reference frames and compare boxes.

An integrator runs this on the vehicle to tell that the port gives the boxes the training
side gave: each reference frame goes through the Python :class:`~.pipeline.Pipeline` and,
when the C library is built, through the C pipeline; per path the result is pass/fail
with the largest difference of any box value (x, y, z, l, w, h, yaw wrapped to
[-pi, pi), vx, vy, score) against the stored boxes, paired greedily by their smallest
difference (near-equal scores may leave NMS in either order). A frame whose box count differs fails
whatever the values. The tolerance is the bundle's ``reference.boxes_atol`` (the export
parity check's box tolerance: 1e-3, 2e-2 for ``--fp16-weights`` bundles).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .bundle_format import read_manifest
from .errors import RuntimeInputError
from .native import c_pipeline_class, open_c_pipeline
from .pipeline import Pipeline
from .reference import read_reference, run_frame


def box_difference(det, want: dict) -> float | None:
    """Largest absolute difference of any box value, or ``None`` when the box counts differ.

    Boxes are paired greedily by their smallest difference, not by position: two boxes whose
    scores differ by less than the runtimes' rounding may come out of NMS in either order.
    """
    if len(det.scores) != len(want["scores"]):
        return None
    if len(det.scores) == 0:
        return 0.0
    got = np.column_stack([det.boxes, det.velocities, det.scores]).astype(np.float64)
    ref = np.column_stack([want["boxes"], want["velocities"], want["scores"]])
    diff = np.abs(got[:, None, :] - ref[None, :, :])                                  # (N, N, 10)
    yaw = got[:, None, 6] - ref[None, :, 6]
    diff[..., 6] = np.abs((yaw + np.pi) % (2 * np.pi) - np.pi)                       # yaw: +pi and -pi agree
    pair = diff.max(axis=2)
    worst = 0.0
    for _ in range(len(got)):
        i, j = np.unravel_index(np.argmin(pair), pair.shape)
        worst = max(worst, float(pair[i, j]))
        pair[i, :], pair[:, j] = np.inf, np.inf
    return worst


def replay(pipe, kind: str, frames, expected, atol: float) -> dict:
    """Run every reference frame on ``pipe`` (after a reset) and compare with ``expected``."""
    pipe.reset()
    max_diff, count_mismatch, value_mismatch, boxes = 0.0, [], [], 0
    for i, (frame, want) in enumerate(zip(frames, expected)):
        det = run_frame(pipe, kind, frame)
        boxes += len(det.scores)
        d = box_difference(det, want)
        if d is None:
            count_mismatch.append({"frame": i, "boxes": len(det.scores), "expected": len(want["scores"])})
            continue
        max_diff = max(max_diff, d)
        if d > atol:
            value_mismatch.append(i)
    return {"ok": not count_mismatch and not value_mismatch, "max_box_diff": max_diff, "boxes": boxes,
            "expected_boxes": int(sum(len(w["scores"]) for w in expected)),
            "count_mismatch": count_mismatch, "value_mismatch_frames": value_mismatch}


def check_bundle(bundle: str | Path, providers=None, threads: int | None = None, use_c: bool | None = None) -> dict:
    """Replay ``bundle``'s reference frames in Python and, when built (``use_c`` None: if available), in C.

    ``use_c=True`` makes an unavailable C library an error; ``False`` skips it. Raises
    :class:`~.errors.BundleError` when the bundle holds no reference frames.
    """
    bundle = Path(bundle)
    manifest = read_manifest(bundle)
    frames, expected = read_reference(bundle, manifest)
    kind, atol = manifest["preprocess"]["kind"], float(manifest["reference"]["boxes_atol"])
    pipe = Pipeline(bundle, providers=providers, threads=threads)
    paths = {"python": replay(pipe, kind, frames, expected, atol), "c": None}
    out = {"bundle": str(bundle), "kind": kind, "frames": len(frames), "boxes_atol": atol,
           "providers": pipe.providers, "paths": paths}
    pipe.close()
    c_class, reason = (None, "not requested (--no-c)") if use_c is False else c_pipeline_class()
    if c_class is None:
        if use_c:
            raise RuntimeInputError(f"check: the C library cannot be used: {reason}")
        out["c_unavailable"] = reason
    else:
        cpipe = open_c_pipeline(c_class, bundle, out["providers"], pipe.threads)
        try:
            paths["c"] = replay(cpipe, kind, frames, expected, atol)
        finally:
            cpipe.close()
    out["ok"] = all(p["ok"] for p in paths.values() if p is not None)
    return out
