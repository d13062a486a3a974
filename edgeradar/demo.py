"""``edgeradar demo``: the toolkit end to end on simulated data, on this machine.

Steps (each capability adds its own):

1. simulate a K-Radar-layout tensor dataset (full-size 64 x 256 x 107 x 37 tensors) and an
   ARS548-like point-cloud dataset with poses;
2. tensor preprocessing: P3DP, percentile 5 %, CA-CFAR on the tensor frames (points per
   frame, share within 1 m of a road user, share farther than 2 m from all);
3. point preprocessing: MF-KDE over 5 aligned frames;
4. train a small PointPillars on the MF-KDE points (a short run: a demonstration, not a
   benchmark), evaluate it on the same frames (training data: the numbers show the
   pipeline works, not how well it generalises);
5. export it to an ONNX bundle with the torch-vs-onnxruntime parity check;
6. run the bundle through the standalone runtime on one sequence;
7. evaluate the bundle through the runtime and profile it against ``rtx3090`` (roofline
   estimate) and ``cpu-here`` (measured here): parameters, MACs, FPS, ENS, screening
   (``profile-<target>.json`` and ``.html``);
8. run the same sequence through the C library (``runtime/build/libedgeradar.so`` via
   ``edgeradar_runtime.clib``) and compare its boxes with the Python runtime's; when the library
   is not built, say so and how to build it.

The report ends with what a user does next (:data:`NEXT_COMMANDS`: the commands that take the
toolkit to their own data), every artefact's path and what each number means
(:data:`NUMBER_MEANINGS`).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Callable

import numpy as np

from ._io import write_json, write_text
from .data import KRadarDataset, point_sequences
from .profile.targets import REFERENCE_TARGETS
from .sim import simulate_points_dataset, simulate_tensor_dataset

DEMO_MODEL = {"pfn_channels": 32, "channels": [32, 64, 64], "layers": [1, 2, 2], "upsample_channels": 32}
PROFILE_TARGETS = REFERENCE_TARGETS  # a desktop GPU (the paper's) estimated, and this machine measured
BUILD_C = "make -C runtime PYTHON=$PWD/.venv/bin/python"
EXAMPLE_FRAMES = "er_detect_frames.txt"  # the sequence as the C example reads it
BUNDLE_EVAL = "eval_pointpillars_mfkde_bundle.json"

NEXT_COMMANDS = (  # the toolkit on your own data: DATA in K-Radar layout, edgeradar point sequences or View-of-Delft
    {"command": "edgeradar train MY_TRAIN --model radarpillars --preprocess mfkde --epochs 30 --out my_model.pt",
     "what": "train a detector on your data (tensors: --preprocess p3dp|percentile|cfar; points: none|align|"
             "doppdrive|mfkde)"},
    {"command": "edgeradar eval my_model.pt MY_TEST --json > my_eval.json",
     "what": "BEV AP, 3D AP, NDS and AP per weather on frames it did not train on"},
    {"command": "edgeradar export my_model.pt --out my_bundle",
     "what": "the ONNX bundle, with the torch-vs-onnxruntime parity check"},
    {"command": "edgeradar profile my_bundle --target rtx3090 --eval my_eval.json --report my_profile.html",
     "what": "parameters, MACs, FPS, ENS and the screening for your vehicle computer (--target a profiles/*.toml)"},
)

NUMBER_MEANINGS = {
    "points / frame": "points a tensor method keeps per frame (the detector's input size)",
    "within 1 m of a road user": "share of those points within 1 m of a labelled box: object returns",
    "> 2 m from all": "share farther than 2 m from every box: clutter, sidelobes, noise",
    "bev_ap, ap_3d": "average precision in percent (0-100), IoU 0.3, bird's-eye view and 3D boxes",
    "ap_adverse": "BEV AP on the adverse-weather sequences only",
    "nds": "nuScenes detection score, 0-1: mAP with the translation, scale, orientation, velocity and attribute "
           "errors of the matched boxes (as nuscenes-devkit)",
    "fps": "frames per second of preprocessing + detector (+ decoding where measured); the basis says where",
    "params, macs": "detector weights (count) and multiply-accumulates per frame (1 MAC = 2 FLOPs)",
    "ens": "the paper's Embedded & NetScore, in NetScore's units (docs/profile.md); higher is better",
    "screen": "pass or fail of the target's budget rules (profiles/<target>.toml [budget])",
    "max_abs_box_difference": "largest difference between the C and the Python runtime's box values",
    "parity max_abs": "largest difference between torch and onnxruntime outputs of the exported graphs",
}


@contextlib.contextmanager
def _null_bar(*_):
    yield lambda *a, **k: None


def run_demo(out: str | Path, seed: int = 0, force: bool = True,
             progress: Callable[[str, int], object] | None = None, train_epochs: int = 12) -> dict:
    """Run the demo into ``out``; returns a report (also what ``--json`` prints)."""
    from .geometry import box_distance
    from .eval.model_eval import evaluate_checkpoint
    from .export.bundle import export_bundle
    from .models import GridConfig
    from .preprocess.points_runner import preprocess_points_dataset
    from .preprocess.tensor_input import frame_input
    from .preprocess.tensor_methods import extract_points
    from .train import TrainConfig, train

    out = Path(out)
    bar = progress or _null_bar
    report: dict = {"out": str(out), "steps": []}
    tensor_dir, points_dir = out / "kradar_sim", out / "points_sim"
    n_seq = 3

    with bar("simulate tensors", n_seq * 2) as adv:
        manifest = simulate_tensor_dataset(tensor_dir, sequences=n_seq, frames=2, seed=seed, write_tensors=False,
                                           force=force, progress=adv)
    ds = KRadarDataset(tensor_dir)
    shares: dict = {}
    for seq in manifest["sequences"]:
        for fr in seq["frames"]:
            for k, v in fr["power_share"].items():
                shares.setdefault(k, []).append(v)
    report["steps"].append({
        "step": "simulate tensor dataset", "path": str(tensor_dir), "shape": manifest["shape"],
        "sequences": [{"name": s["name"], "weather": s["weather"], "frames": len(s["frames"]),
                       "objects": sum(f["objects"] for f in s["frames"]),
                       "sedans": sum(f["sedans"] for f in s["frames"])} for s in manifest["sequences"]],
        "frames": len(ds.frames()), "mean_power_share": {k: float(np.mean(v)) for k, v in shares.items()},
    })
    with bar("simulate point clouds", n_seq * 10) as adv:
        pm = simulate_points_dataset(points_dir, sequences=n_seq, frames=10, seed=seed, force=force, progress=adv)
    counts = [c for s in pm["sequences"] for c in s["points_per_frame"]]
    report["steps"].append({
        "step": "simulate point-cloud dataset", "path": str(points_dir),
        "sequences": [{"name": s["name"], "weather": s["weather"], "frames": len(s["points_per_frame"])}
                      for s in pm["sequences"]],
        "frames": len(counts), "points_per_frame": {"min": int(min(counts)), "mean": float(np.mean(counts)),
                                                    "max": int(max(counts))},
    })

    methods = {"p3dp": {}, "percentile": {}, "cfar": {}}
    acc = {m: {"points": [], "on_object": [], "on_clutter": []} for m in methods}
    frames = ds.frames()
    with bar("tensor preprocessing", len(frames)) as adv:
        for frame in frames:
            inp = frame_input(ds, frame)
            boxes = frame.label.boxes()
            for m in methods:
                pts = extract_points(inp, inp.axes, m)
                d = box_distance(pts[:, :3].astype(np.float64), boxes).min(axis=1) if len(boxes) else np.full(len(pts), np.inf)
                acc[m]["points"].append(len(pts))
                acc[m]["on_object"].append(float(np.mean(d <= 1.0)) if len(pts) else 0.0)
                acc[m]["on_clutter"].append(float(np.mean(d > 2.0)) if len(pts) else 0.0)
            adv(1)
    report["steps"].append({"step": "tensor preprocessing", "methods": {
        m: {k: float(np.mean(v)) for k, v in a.items()} for m, a in acc.items()}})

    with bar("MF-KDE", len(counts)) as adv:
        mk = preprocess_points_dataset(points_dir, out / "points_mfkde", "mfkde", force=force, progress=adv)
    report["steps"].append({"step": "point preprocessing (MF-KDE, 5 frames)", "path": str(out / "points_mfkde"),
                            "points_per_frame": mk["points_per_frame"]})

    ckpt = out / "pointpillars_mfkde.pt"
    steps = train_epochs * -(-len(counts) // 4)
    with bar("train pointpillars", steps) as adv:
        tr = train("pointpillars", points_dir, ckpt, preprocess="mfkde", model_config=DEMO_MODEL,
                   grid=GridConfig(max_pillars=3000), config=TrainConfig(epochs=train_epochs, batch_size=4, lr=3e-3,
                                                                          seed=seed),
                   cache_dir=out / "cache", progress=adv, force=force)
    with bar("evaluate", len(counts)) as adv:
        ev = evaluate_checkpoint(ckpt, points_dir, progress=adv)
    report["steps"].append({
        "step": "train + evaluate PointPillars (MF-KDE), on its training frames", "checkpoint": str(ckpt),
        "parameters": tr["parameters"], "steps": tr["steps"], "first_loss": tr["history"][0]["first_loss"],
        "last_loss": tr["history"][-1]["last_loss"],
        "bev_ap": ev["bev_ap"], "ap_3d": ev["ap_3d"], "nds": ev["nds"], "fps": ev["fps"]})

    bundle = out / "pointpillars_mfkde_bundle"
    with bar("export", 1) as adv:
        em = export_bundle(ckpt, bundle, force=True)
        adv(1)
    report["steps"].append({"step": "export ONNX bundle", "path": str(bundle),
                            "files": {k: v["bytes"] for k, v in em["files"].items()},
                            "parity": {k: em["parity"][k] for k in ("frames", "max_abs", "max_rel", "allclose",
                                                                     "boxes_equal", "ok")}})

    report["steps"] += deploy_steps(out, bundle, points_dir, bar)
    report["next"] = list(NEXT_COMMANDS)
    report["artefacts"] = {
        "tensor dataset": str(tensor_dir), "point dataset": str(points_dir), "MF-KDE points": str(out / "points_mfkde"),
        "preprocessing cache": str(out / "cache"), "checkpoint": str(ckpt), "bundle": str(bundle),
        "bundle evaluation": str(out / BUNDLE_EVAL),
        **{f"profile {t} ({kind})": str(out / f"profile-{t}.{kind}") for t in PROFILE_TARGETS for kind in ("json", "html")},
    }
    if (out / EXAMPLE_FRAMES).is_file():
        report["artefacts"]["C example's input (the sequence)"] = str(out / EXAMPLE_FRAMES)
    report["numbers"] = dict(NUMBER_MEANINGS)
    return report


def deploy_steps(out: Path, bundle: Path, points_dir: Path, bar=_null_bar) -> list[dict]:
    """Steps 6-9 on an exported point bundle: the Python runtime, the profile, the C library, the C example."""
    from edgeradar_runtime import Pipeline

    from .eval.bundle_eval import evaluate_bundle

    sequences = point_sequences(points_dir)
    frames = [(frame.points(), frame.pose, frame.timestamp) for frame in sequences[0].frames]
    python_dets = _push_all(Pipeline(bundle), frames)
    steps = [{"step": "runtime (numpy + onnxruntime) on one sequence", "frames": len(python_dets),
              "detections": sum(len(d) for d in python_dets), "ms_per_frame": _median_ms(python_dets)}]
    n_frames = sum(len(s.frames) for s in sequences)
    with bar("evaluate the bundle", n_frames) as adv:
        write_json(out / BUNDLE_EVAL, evaluate_bundle(bundle, points_dir, progress=adv))
    steps.append(_profile_step(out, bundle, out / BUNDLE_EVAL, bar))
    steps.append(_c_runtime_step(bundle, frames, python_dets))
    steps.append(_c_example_step(out, bundle, frames, python_dets))
    return steps


def _push_all(pipe, frames: list) -> list:
    """Detections of each frame, pushed in order into one pipeline (its frame history carries over)."""
    return [pipe.push(*frame) for frame in frames]


def _median_ms(dets) -> float:
    """Median per-frame milliseconds (all stages), the first frame (warm-up) left out when there are others."""
    ms = [sum(d.milliseconds.values()) for d in dets]
    return float(np.median(ms[1:] if len(ms) > 1 else ms))


def _profile_step(out: Path, bundle: Path, eval_path: Path, bar) -> dict:
    """The bundle against each of :data:`PROFILE_TARGETS` (the profiler's library function, not its CLI)."""
    from .profile import profile_candidates
    from .profile.report import html_page

    targets, result = {}, None
    for name in PROFILE_TARGETS:
        with bar(f"profile {name}", 3) as adv:
            result = profile_candidates([bundle], name, evals=[eval_path], progress=adv)
        write_json(out / f"profile-{name}.json", result)
        write_text(out / f"profile-{name}.html", html_page(result))
        (c,) = result["candidates"]
        targets[name] = {"latency": result["target"]["latency"], "fps": c["fps"], "fps_basis": c["latency"]["basis"],
                         "macs_preprocess": c["counts"]["frame"]["preprocess"]["macs"], "params": c["params"],
                         "macs": c["macs"], "ens": c["ens"], "ens_reason": c["ens_reason"], "passed": c["passed"],
                         "screen": _screen_line(c), "recommended": result["recommended"] == c["name"],
                         "json": str(out / f"profile-{name}.json"), "html": str(out / f"profile-{name}.html")}
    return {"step": f"profile against {' and '.join(PROFILE_TARGETS)}", "eval": str(eval_path),
            "accuracy": result["candidates"][0]["accuracy"], "ens_units": result["units"]["ens"], "targets": targets}


def _screen_line(candidate: dict) -> str:
    """``pass``, ``fail: <the failed rules>`` or ``undecided: <the unchecked ones>``."""
    failed = [r["reason"] for r in candidate["rules"] if r["passed"] is False]
    unknown = [r["reason"] for r in candidate["rules"] if r["passed"] is None]
    return "fail: " + "; ".join(failed) if failed else ("undecided: " + "; ".join(unknown) if unknown else "pass")


def _c_runtime_step(bundle: Path, frames: list, python_dets: list) -> dict:
    """The sequence through the C library; its boxes against the Python runtime's, frame by frame."""
    from edgeradar_runtime import clib

    step = {"step": "C runtime (libedgeradar.so) on the same sequence", "library": str(clib.library_path())}
    if not clib.available():
        return {**step, "available": False, "reason": clib.unavailable_reason(), "build": BUILD_C}
    with clib.CPipeline(bundle) as cpipe:
        c_dets = _push_all(cpipe, frames)
    return {**step, "available": True, "version": clib.version(), "frames": len(c_dets),
            "detections": sum(len(d) for d in c_dets), "ms_per_frame": _median_ms(c_dets),
            **_box_agreement([np.column_stack([d.boxes, d.scores]) for d in c_dets], python_dets)}


def _box_agreement(c_rows: list, python_dets: list) -> dict:
    """Frames where C found Python's box count, and the largest box/score difference over those frames."""
    same = [len(c) == len(p) for c, p in zip(c_rows, python_dets)]
    diffs = [float(np.abs(c - np.column_stack([p.boxes, p.scores])).max(initial=0))
             for c, p, ok in zip(c_rows, python_dets, same) if ok]
    return {"frames_with_the_same_box_count": int(sum(same)), "max_abs_box_difference": max(diffs) if diffs else None}


def _c_example_step(out: Path, bundle: Path, frames: list, python_dets: list) -> dict:
    """The same sequence through the C example program (``runtime/build/er_detect``), as a vehicle team runs it."""
    from edgeradar_runtime.example_program import ExampleProgramError, program_path, run_program, write_point_frames

    program = program_path()
    step = {"step": "C example program on the same sequence", "program": str(program)}
    if not program.is_file():
        return {**step, "available": False, "reason": f"{program} is not built", "build": BUILD_C}
    frames_file = write_point_frames(out / EXAMPLE_FRAMES, frames)
    command = f"{program} {bundle} {frames_file}"
    try:
        rows = run_program(bundle, frames_file, program)
    except ExampleProgramError as exc:  # the program ran and refused: that is a finding, said as such
        return {**step, "available": True, "command": command, "error": str(exc)}
    # the program prints x y z l w h yaw vx vy score label; compare boxes and score as the library step does
    c_rows = [np.column_stack([r[:, :7], r[:, 9]]) for r in rows]
    return {**step, "available": True, "command": command, "frames": len(rows),
            "detections": int(sum(len(r) for r in rows)), **_box_agreement(c_rows, python_dets)}
