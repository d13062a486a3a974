"""The ``edgeradar`` command line: parses, calls one library function, prints.

Every command has ``--help``; long work shows a progress bar on stderr;
``--json`` prints one JSON object on stdout for machines. User errors print
``error: <one line>`` and exit with status 2.
"""

from __future__ import annotations

import atexit
import signal
import sys
from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from edgeradar_runtime.bundle_format import (  # numpy only: no torch at startup
    CALIBRATION_METHODS, DEFAULT_CALIBRATION_METHOD, DEFAULT_PRECISION, PRECISIONS,
)

from ._io import check_output, strict_json
from ._progress import progress_bar
from .errors import EdgeRadarError

app = typer.Typer(
    help="edgeradar: 4D-radar preprocessing (P3DP, MF-KDE), a radar simulator, detectors, evaluation, ONNX export "
         "and a standalone runtime.",
    no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
)
simulate_app = typer.Typer(help="Simulate K-Radar-layout 4D tensor datasets or ARS548-like point-cloud sequences.",
                           no_args_is_help=True)
app.add_typer(simulate_app, name="simulate")
preprocess_app = typer.Typer(help="Turn radar tensors or point-cloud sequences into detector input points.",
                             no_args_is_help=True)
app.add_typer(preprocess_app, name="preprocess")
bench_app = typer.Typer(help="Benchmarks: measured side by side in one run, printed as a table (--json: one JSON "
                        "object).", no_args_is_help=True)
app.add_typer(bench_app, name="bench")
experiment_app = typer.Typer(help="The paper's tables on simulated or your own data: train, evaluate, export, "
                             "FPS, ENS for every row at several seeds.", no_args_is_help=True)
app.add_typer(experiment_app, name="experiment")
console = Console()


def _print_json(obj) -> None:
    """Every --json output goes through here: one strict-JSON object (``null``, never ``NaN``)."""
    sys.stdout.write(strict_json(obj) + "\n")


def _shape(text: str) -> tuple[int, int, int, int]:
    from ._config import parse_ints

    return parse_ints(text, 4, "simulate", "shape")  # type: ignore[return-value]


def _resume_option():
    return typer.Option(False, "--resume", help="Continue an existing --out of the same configuration: keep its "
                        "frames whose input and output are unchanged, redo the others (an interrupted run is "
                        "continued without it).")


def _scale_note(manifest: dict) -> str:
    done = manifest.get("resumed_frames", 0)
    return f" ({manifest['engine']}, {manifest['workers']} workers" + (f"; {done} frames kept from an earlier run)"
                                                                        if done else ")")


def _workers_option():
    return typer.Option(None, "--workers", help="Worker processes (default: one per core; 1 = this process only). "
                        "With --ray: CPUs of the local Ray instance, or the tasks in flight on a cluster.")


def _ray_option(unit: str = "per-frame"):
    return typer.Option(False, "--ray", help=f"Run the same {unit} function as Ray tasks on a local Ray instance "
                        "(pip install 'edgeradar\\[ray]').")


def _ray_address_option():
    return typer.Option(None, "--ray-address", help="Ray on an existing cluster (implies --ray): 'auto' or an "
                        "address such as ray://head:10001.")


def _scale(workers: Optional[int], ray: bool, ray_address: Optional[str], for_experiment: bool = False):
    from .scale import ScaleOptions

    options = (ScaleOptions.for_experiment if for_experiment else ScaleOptions.from_cli)(workers, ray, ray_address)
    options.check_available()  # --ray without Ray installed: one line, before any work
    return options


@simulate_app.command("tensor")
def simulate_tensor(
    out: Path = typer.Option(..., "--out", help="Dataset folder to create (K-Radar layout)."),
    sequences: int = typer.Option(2, "--sequences", help="Number of sequences."),
    frames: int = typer.Option(3, "--frames", help="Frames per sequence (10 Hz)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Random seed: the same seed writes the same files."),
    weather: Optional[str] = typer.Option(
        None, "--weather", help="normal|overcast|fog|rain|sleet|lightsnow|heavysnow for every sequence; "
        "default: K-Radar's seven conditions in turn."),
    shape: str = typer.Option("64,256,107,37", "--shape", help="Tensor shape D,R,A,E (Doppler, range, azimuth, "
                              "elevation). Default is K-Radar's, with its real bin axes; smaller shapes keep "
                              "K-Radar's extents on fewer bins (for tests)."),
    cubes_only: bool = typer.Option(False, "--cubes-only", help="Write only the Doppler-reduced (2,R,A,E) cubes, "
                                    "not the 4D .mat tensors (260 MB per full-size frame)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --out folder (only once complete)."),
    as_json: bool = typer.Option(False, "--json", help="Print the dataset manifest as JSON."),
) -> None:
    """Write simulated 4D radar tensors with labels, in K-Radar's layout.

    Per sequence: radar_tesseract/tesseract_XXXXX.mat (arrDREA), rdr_polar_3d/polar3d_XXXXX.npy
    (mean power and power-weighted Doppler), info_label/*.txt, info_calib/, description.txt;
    info_arr.mat and arr_doppler.mat at the root. The physics (windowed-FFT sidelobes,
    clutter, multipath, noise, weather, Doppler wrap-around) is described in docs/simulator.md.
    """
    from .sim import simulate_tensor_dataset

    check_output(out, force)

    with progress_bar("simulating", sequences * frames, enabled=not as_json) as adv:
        manifest = simulate_tensor_dataset(out, sequences, frames, seed, weather, _shape(shape),
                                           write_tensors=not cubes_only, force=force, progress=adv)
    if as_json:
        _print_json(manifest)
        return
    table = Table(title=f"{out} ({'x'.join(map(str, manifest['shape']))} tensors)")
    for col in ("sequence", "weather", "frames", "objects", "sedans"):
        table.add_column(col)
    for s in manifest["sequences"]:
        table.add_row(s["name"], s["weather"], str(len(s["frames"])), str(sum(f["objects"] for f in s["frames"])),
                      str(sum(f["sedans"] for f in s["frames"])))
    console.print(table)


@simulate_app.command("points")
def simulate_points(
    out: Path = typer.Option(..., "--out", help="Dataset folder to create (edgeradar point format)."),
    sequences: int = typer.Option(2, "--sequences", help="Number of sequences."),
    frames: int = typer.Option(10, "--frames", help="Frames per sequence (10 Hz)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Random seed: the same seed writes the same files."),
    weather: Optional[str] = typer.Option(None, "--weather", help="One condition for every sequence; default: "
                                          "K-Radar's seven in turn."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --out folder (only once complete)."),
    as_json: bool = typer.Option(False, "--json", help="Print the dataset manifest as JSON."),
) -> None:
    """Write ARS548-like radar point-cloud sequences with ego poses and box labels.

    Per sequence: radar/NNNNNN.bin (float32 x, y, z, rcs, v_r), poses.txt (sensor-to-world,
    3x4 per line), timestamps.txt, labels/NNNNNN.txt (class x y z l w h yaw vx vy),
    description.txt. See edgeradar/data/points.py for the conventions.
    """
    from .sim import simulate_points_dataset

    check_output(out, force)

    with progress_bar("simulating", sequences * frames, enabled=not as_json) as adv:
        manifest = simulate_points_dataset(out, sequences, frames, seed, weather, force=force, progress=adv)
    if as_json:
        _print_json(manifest)
        return
    table = Table(title=str(out))
    for col in ("sequence", "weather", "frames", "points/frame (min-max)"):
        table.add_column(col)
    for s in manifest["sequences"]:
        c = s["points_per_frame"]
        table.add_row(s["name"], s["weather"], str(len(c)), f"{min(c)}-{max(c)}")
    console.print(table)


def _refuse_foreign_flags(registry, method: str, flag_fields: dict) -> None:
    """A flag whose config field ``method``'s config lacks names the method it belongs to (from the registry)."""
    from .errors import ConfigError
    from .registry import owners_of_field

    registry.get(method)  # an unknown method is named first
    for flag, field in flag_fields.items():
        owners = owners_of_field(registry, field)
        if method not in owners:
            raise ConfigError(f"preprocess: {flag} applies to --method {' / '.join(owners)}, not {method}")


def _tensor_params(method, k_percent, keep, sigma1, sigma2, domain, percent, guard, train, pfa) -> dict:
    """Map the CLI flags to the method's config fields; a flag of another method is an error."""
    from ._config import parse_triple
    from .preprocess.tensor_methods import TENSOR_METHODS

    given = {"--k-percent": k_percent, "--keep": keep, "--sigma1": sigma1, "--sigma2": sigma2, "--domain": domain,
             "--percent": percent, "--guard": guard, "--train": train, "--pfa": pfa}
    fields = {"--k-percent": "k_percent", "--keep": "keep", "--sigma1": "sigma1_cells", "--sigma2": "sigma2_cells",
              "--domain": "domain", "--percent": "percent", "--pfa": "pfa", "--guard": "guard_cells",
              "--train": "train_cells"}
    _refuse_foreign_flags(TENSOR_METHODS, method, {f: fields[f] for f, v in given.items() if v is not None})
    params = {fields[f]: v for f, v in given.items() if v is not None and f not in ("--guard", "--train")}
    if guard is not None:
        params["guard_cells"] = parse_triple(guard, "CFARConfig", "guard_cells")
    if train is not None:
        params["train_cells"] = parse_triple(train, "CFARConfig", "train_cells")
    return params


@preprocess_app.command("tensor")
def preprocess_tensor(
    source: Path = typer.Argument(..., help="K-Radar-layout dataset folder, or one FILE.mat (arrDREA) or "
                                  "FILE.npy (2,R,A,E cube)."),
    method: str = typer.Option("p3dp", "--method", help="p3dp | percentile | cfar."),
    out: Path = typer.Option(..., "--out", help="Output folder (dataset) or .npy file (one input file)."),
    axes: Optional[Path] = typer.Option(None, "--axes", help="Folder with info_arr.mat and arr_doppler.mat for "
                                        "one input file (default: K-Radar's real axes, full-size shape only)."),
    k_percent: Optional[float] = typer.Option(None, "--k-percent", help="P3DP: candidates, top K % of ROI cells "
                                              "by r^2-normalised power (default 10)."),
    keep: Optional[float] = typer.Option(None, "--keep", help="P3DP: percent of candidates kept, lowest density "
                                         "first (default 50)."),
    sigma1: Optional[float] = typer.Option(None, "--sigma1", help="P3DP: DoG inner sigma, cells (default 1)."),
    sigma2: Optional[float] = typer.Option(None, "--sigma2", help="P3DP: DoG outer sigma, cells (default 2)."),
    domain: Optional[str] = typer.Option(None, "--domain", help="P3DP: DoG on power in db or linear (default db)."),
    percent: Optional[float] = typer.Option(None, "--percent", help="percentile: top percent of ROI cells by "
                                            "power (default 5)."),
    guard: Optional[str] = typer.Option(None, "--guard", help="cfar: guard half-widths R,A,E in cells (default 2,2,2)."),
    train: Optional[str] = typer.Option(None, "--train", help="cfar: training half-widths R,A,E (default 4,4,4)."),
    pfa: Optional[float] = typer.Option(None, "--pfa", help="cfar: probability of false alarm (default 1e-3)."),
    with_density: bool = typer.Option(False, "--with-density", help="Append P3DP's density as a sixth column."),
    reference: bool = typer.Option(False, "--reference", help="Run the numpy/scipy reference instead of the torch graph."),
    force: bool = typer.Option(False, "--force", help="Replace an existing output folder (once complete)."),
    resume: bool = _resume_option(),
    workers: Optional[int] = _workers_option(),
    ray: bool = _ray_option(),
    ray_address: Optional[str] = _ray_address_option(),
    as_json: bool = typer.Option(False, "--json", help="Print the manifest (or the file summary) as JSON."),
) -> None:
    """Extract points (x, y, z, power, doppler) from 4D radar tensors with P3DP, percentile or CA-CFAR.

    Points are ROI cells (0<x<73, -16<y<16, -2<z<6 m) sorted by cell index; power is the
    Doppler-mean power, doppler the power-weighted mean Doppler (m/s). A dataset folder writes
    OUT/<sequence>/tesseract_XXXXX.npy and OUT/manifest.json; one file writes OUT.npy.
    """
    from .preprocess.tensor_runner import preprocess_tensor_dataset, preprocess_tensor_file

    check_output(out, force or source.is_dir(), [source, axes])  # a dataset's existing --out: see --resume
    scale = _scale(workers, ray, ray_address)
    params = _tensor_params(method, k_percent, keep, sigma1, sigma2, domain, percent, guard, train, pfa)
    from .preprocess.tensor_methods import method_config

    config = method_config(method, **params)
    if not source.exists():
        from .errors import FormatError

        raise FormatError(f"{source}: not found; expected a K-Radar-layout dataset folder or a .mat / .npy file")
    if not source.is_dir():
        summary = preprocess_tensor_file(source, out, method, config, axes_dir=axes, with_density=with_density,
                                         reference=reference, force=force)
        if as_json:
            _print_json(summary)
        else:
            console.print(f"{summary['points']} points ({', '.join(summary['columns'])}) -> {out}")
        return
    from .predict import count_frames

    with progress_bar(f"{method}", count_frames(source), enabled=not as_json) as adv:
        manifest = preprocess_tensor_dataset(source, out, method, config, with_density=with_density,
                                             reference=reference, force=force, resume=resume, scale=scale,
                                             progress=adv)
    if as_json:
        _print_json(manifest)
        return
    p = manifest["points_per_frame"]
    console.print(f"{len(manifest['frames'])} frames -> {out}; points per frame min {p['min']}, "
                  f"mean {p['mean']:.0f}, max {p['max']}{_scale_note(manifest)}")


@preprocess_app.command("points")
def preprocess_points(
    in_dir: Path = typer.Argument(..., help="Point dataset (<seq>/radar/*.bin, poses.txt, timestamps.txt) or a "
                                  "View-of-Delft radar folder (velodyne/, calib/, pose/)."),
    method: str = typer.Option("mfkde", "--method", help="none | align | doppdrive | mfkde."),
    out: Path = typer.Option(..., "--out", help="Output folder: <sequence>/<frame>.npy + manifest.json."),
    history_frames: Optional[int] = typer.Option(None, "--history-frames", help="Frames aligned, current "
                                                 "included (default 5; 1 for none)."),
    bandwidth: Optional[float] = typer.Option(None, "--bandwidth", help="mfkde: kernel bandwidth h in metres "
                                              "(default 0.5)."),
    tolerance: Optional[float] = typer.Option(None, "--tolerance", help="doppdrive: largest predicted tangential "
                                              "error of a kept older point, metres (default 0.5)."),
    reference: bool = typer.Option(False, "--reference", help="Run the numpy/scipy (cKDTree) reference instead "
                                   "of the torch graph."),
    force: bool = typer.Option(False, "--force", help="Replace an existing output folder (once complete)."),
    resume: bool = _resume_option(),
    workers: Optional[int] = _workers_option(),
    ray: bool = _ray_option(),
    ray_address: Optional[str] = _ray_address_option(),
    as_json: bool = typer.Option(False, "--json", help="Print the manifest as JSON."),
) -> None:
    """Align multi-frame radar point clouds into the current frame, optionally with DoppDrive or MF-KDE.

    Output per frame: float32 N x 7 (x, y, z, v_r, rcs, rho, dt), the current frame first,
    then older frames newest first; dt = t_k - t_cur (s); rho the MF-KDE density (0 otherwise).
    """
    from .predict import count_frames
    from .preprocess.point_methods import POINT_METHODS, point_config
    from .preprocess.points_runner import preprocess_points_dataset

    params = {}
    if history_frames is not None:
        params["frames"] = history_frames
    given = {"--bandwidth": ("bandwidth_m", bandwidth), "--tolerance": ("tangential_tolerance_m", tolerance)}
    given = {flag: fv for flag, fv in given.items() if fv[1] is not None}
    _refuse_foreign_flags(POINT_METHODS, method, {flag: field for flag, (field, _) in given.items()})
    params.update(dict(given.values()))
    config = point_config(method, **params)
    check_output(out, True, [in_dir])  # an existing --out: see --resume
    scale = _scale(workers, ray, ray_address)
    with progress_bar(method, count_frames(in_dir), enabled=not as_json) as adv:
        manifest = preprocess_points_dataset(in_dir, out, method, config, reference=reference, force=force,
                                             resume=resume, scale=scale, progress=adv)
    if as_json:
        _print_json(manifest)
        return
    p = manifest["points_per_frame"]
    console.print(f"{len(manifest['frames'])} frames -> {out}; points per frame min {p['min']}, "
                  f"mean {p['mean']:.0f}, max {p['max']}{_scale_note(manifest)}")


@bench_app.command("speed")
def bench_speed_cmd(
    only: str = typer.Option("tensor", "--only", help="tensor (full-size K-Radar tensor), points, detectors "
                             "(every model: ONNX vs torch eager, latency against occupied pillars), or nms (the "
                             "runtime's rotated NMS in rounds against box by box)."),
    repeat: int = typer.Option(7, "--repeat", min=1, help="Interleaved timed runs per contender (median reported)."),
    exporter: Optional[str] = typer.Option(None, "--exporter", help="ONNX exporter: dynamo, torchscript, or auto "
                                           "(the one edgeradar export uses for that graph: dynamo for tensor graphs, "
                                           "torchscript for point graphs, by measurement) [default: auto]. Not "
                                           "with --only nms."),
    seed: int = typer.Option(0, "--seed", min=0, help="Scene seed (--only nms: the candidate boxes' seed)."),
    models: Optional[list[str]] = typer.Option(None, "--model", help="With --only detectors: only this detector "
                                               "(repeatable; default every registered model)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON (default: a table)."),
) -> None:
    """Time the preprocessing (numpy reference, torch module and ONNX graph side by side, as ratios), the
    detector graphs (ONNX against torch eager, and against occupied pillars) or the runtime's NMS (in rounds
    against box by box)."""
    from .export import PREFERRED_EXPORTER
    from .errors import ConfigError

    if only == "nms" and exporter is not None:
        raise ConfigError("bench speed: --exporter applies to --only tensor, points or detectors, not --only nms")
    if exporter in (None, "auto"):
        exporter = PREFERRED_EXPORTER[{"tensor": "tensor", "points": "points"}.get(only, "model")]
    if models and only != "detectors":
        raise ConfigError(f"bench speed: --model applies to --only detectors, not --only {only}")

    if only == "tensor":
        from .bench.speed import bench_tensor

        result = bench_tensor(repeat=repeat, seed=seed, exporter=exporter)
    elif only == "points":
        from .bench.speed import bench_points

        result = bench_points(repeat=repeat, seed=seed, exporter=exporter)
    elif only == "detectors":
        from .bench.speed import bench_detectors

        result = bench_detectors(repeat=repeat, seed=seed, models=models, exporter=exporter)
    elif only == "nms":
        from .bench.nms import bench_nms

        result = bench_nms(repeat=repeat, seed=seed)
    else:
        raise ConfigError(f"bench speed: --only expects tensor, points, detectors or nms, got {only!r}")
    if as_json:
        _print_json(result)
        return
    table = Table(title=f"bench speed --only {only} (*_ms: median ms)")
    keys = list(dict.fromkeys(k for v in result["methods"].values() for k in v))  # each section's own order
    table.add_column("method")
    for k in keys:
        table.add_column(k, justify="right")
    for m, v in result["methods"].items():
        table.add_row(m, *(f"{v[k]:.2f}" if isinstance(v.get(k), float) else
                           "-" if v.get(k) is None else str(v[k]) for k in keys))
    console.print(table)


@bench_app.command("ablation")
def bench_ablation_cmd(
    scenes: int = typer.Option(8, "--scenes", help="Simulated full-size frames, one scene each."),
    seed: int = typer.Option(0, "--seed", min=0, help="Scene seed."),
    weather: Optional[str] = typer.Option(None, "--weather", help="One condition, or K-Radar's seven in turn."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON (default: a table)."),
) -> None:
    """Which points each tensor method keeps on simulated frames: share on objects, on clutter, sedans hit."""
    from .bench.ablation import bench_ablation

    with progress_bar("ablation", scenes, enabled=not as_json) as adv:
        result = bench_ablation(frames=scenes, seed=seed, weather=weather, progress=adv)
    if as_json:
        _print_json(result)
        return
    table = Table(title=f"tensor methods on {scenes} simulated frames")
    cols = ("points", "on_object", "on_clutter", "sedans_hit", "far_sedans_hit")
    table.add_column("variant")
    for c in cols:
        table.add_column(c, justify="right")
    for name, r in result["results"].items():
        table.add_row(name, *(f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]) for c in cols))
    console.print(table)


@bench_app.command("bandwidth")
def bench_bandwidth_cmd(
    sequences: int = typer.Option(8, "--sequences", help="Simulated point sequences."),
    frames: int = typer.Option(12, "--frames", help="Frames per sequence."),
    seed: int = typer.Option(0, "--seed", min=0, help="Simulation seed."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON (default: a table)."),
) -> None:
    """Which MF-KDE bandwidth best separates object points from noise (ROC AUC of rho)."""
    from .bench.bandwidth import bench_bandwidth

    result = bench_bandwidth(sequences=sequences, frames=frames, seed=seed)
    if as_json:
        _print_json(result)
        return
    table = Table(title=f"MF-KDE bandwidth on {result['points']} aligned points ({result['object_points']} on "
                        f"objects); best {result['best_bandwidth_m']} m")
    table.add_column("bandwidth_m", justify="right")
    table.add_column("auc", justify="right")
    for h, r in result["results"].items():
        table.add_row(h, f"{r['auc']:.3f}")
    console.print(table)


@bench_app.command("eval")
def bench_eval_cmd(
    box_frames: int = typer.Option(1000, "--box-frames", help="Frames of random boxes scored."),
    boxes: int = typer.Option(20, "--boxes", help="Ground-truth and predicted boxes per frame."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON (default: a table)."),
) -> None:
    """Seconds to compute BEV AP, 3D AP and NDS on BOX_FRAMES x BOXES random boxes."""
    from .bench.eval import bench_eval

    result = bench_eval(frames=box_frames, boxes=boxes)
    if as_json:
        _print_json(result)
        return
    table = Table(title=f"metrics on {result['frames']} frames x {result['boxes_per_frame']} boxes (seconds)")
    table.add_column("metric")
    table.add_column("s", justify="right")
    for key in ("bev_ap_s", "ap_3d_s", "nds_s"):
        table.add_row(key.removesuffix("_s"), f"{result[key]:.3f}")
    console.print(table)


@bench_app.command("sim")
def bench_sim_cmd(
    repeat: int = typer.Option(5, "--repeat", min=1, help="Timed runs per step (median reported)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Scene seed."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON (default: a table)."),
) -> None:
    """Time generating one full-size (64, 256, 107, 37) K-Radar frame: render, Doppler reduction, writes."""
    from .bench.sim import bench_sim

    result = bench_sim(repeat=repeat, seed=seed)
    if as_json:
        _print_json(result)
        return
    table = Table(title="simulator, one full-size frame (median ms)")
    table.add_column("step")
    table.add_column("ms", justify="right")
    for key in ("tensor_render_ms", "doppler_reduce_ms", "write_tesseract_mat_ms", "write_polar_cube_ms",
                "point_frame_ms"):
        table.add_row(key.removesuffix("_ms"), f"{result[key]['median_ms']:.1f}")
    console.print(table)


@bench_app.command("scale")
def bench_scale_cmd(
    sequences: int = typer.Option(2, "--sequences", help="Simulated sequences (in a temporary folder)."),
    frames: int = typer.Option(4, "--frames", help="Frames per sequence: full-size, 260 MB .mat each."),
    seed: int = typer.Option(0, "--seed", min=0, help="Simulation seed."),
    ray: bool = typer.Option(True, "--with-ray/--no-ray", help="Also time a local Ray instance of 2 CPUs (the "
                             "other commands' --ray runs the work on Ray)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON (default: a table)."),
) -> None:
    """P3DP frames per second with 1 and 2 local workers and Ray: scaling efficiency, Ray's start, per-frame split."""
    from .bench.scale import bench_scale

    result = bench_scale(sequences=sequences, frames=frames, seed=seed, ray=ray)
    if as_json:
        _print_json(result)
        return
    load = result["load_average_1m"]
    table = Table(title=f"P3DP on {result['frames']} full-size frames (load average {load['before']:.1f} -> "
                        f"{load['after']:.1f})")
    for col in ("run", "workers", "frames/s", "efficiency", "read s", "graph s", "write s", "CPU s/frame",
                "peak RSS/worker MB"):
        table.add_column(col, justify="right")
    for name, r in result["runs"].items():
        eff = result["scaling_efficiency"].get(name)
        table.add_row(name, str(r["workers"]), f"{r['frames_per_s']:.3f}", "" if eff is None else f"{eff:.2f}",
                      *(f"{r['split_median_s'][k]:.2f}" for k in ("read_s", "graph_s", "write_s")),
                      f"{r['frame_cpu_median_s']:.2f}", ", ".join(f"{m:.0f}" for m in r["peak_rss_mb_per_worker"]))
    console.print(table)
    if result["ray_start_s"] is not None:
        console.print(f"Ray start: {result['ray_start_s']:.2f} s")
    elif result["ray_unavailable"]:
        console.print(f"Ray not measured: {result['ray_unavailable']}", highlight=False)


def _print_scores(result: dict, title: str) -> None:
    table = Table(title=title)
    for col in ("subset", "frames", "GT", "BEV AP@0.3", "3D AP@0.3", "NDS", "mATE", "mAVE"):
        table.add_column(col, justify="right")

    def num(value, spec):  # an undefined metric is None (the reason is printed under the table)
        return "n/a" if value is None else format(value, spec)

    def row(name, r):
        if r is None:
            return
        p = r["nds_parts"] or {}
        table.add_row(name, str(r["frames"]), str(r["gt_boxes"]), num(r["bev_ap"], ".2f"), num(r["ap_3d"], ".2f"),
                      num(r["nds"], ".3f"), num(p.get("mate"), ".3f"), num(p.get("mave"), ".3f"))

    row("all", result)
    for w, r in result["by_weather"].items():
        row(w, r)
    row("adverse", result["adverse"])
    if result.get("fps") is not None:
        console.print(f"FPS (preprocessing + model, this machine): {result['fps']:.1f}")
    console.print(table)
    for key, why in result.get("undefined", {}).items():
        console.print(f"{key}: n/a ({why})", highlight=False)
    for kind in ("labels", "predictions"):
        ignored = result.get(f"ignored_{kind}")
        if ignored:
            console.print(f"not scored (other classes): {', '.join(f'{n} {c}' for c, n in ignored.items())} {kind}",
                          highlight=False)


def _calib_default_option():
    from .data.kradar import DEFAULT_CALIB

    return typer.Option(False, "--calib-default", help="K-Radar: a sequence without info_calib/calib_radar_lidar.txt "
                        f"gets K-Radar's constant LiDAR-to-radar offsets (dx {DEFAULT_CALIB[1]} m, dy "
                        f"{DEFAULT_CALIB[2]} m) instead of an error.")


@app.command("train")
def train_cmd(
    data: Path = typer.Argument(..., help="Training dataset: K-Radar layout (tensor methods) or a point "
                                "dataset / VoD folder (point methods)."),
    model: str = typer.Option(..., "--model", help="pointpillars | radarpillars | rpfa | mfnet | rtnh."),
    preprocess: str = typer.Option("p3dp", "--preprocess", help="p3dp | percentile | cfar (tensors) or "
                                   "none | align | doppdrive | mfkde (points); default parameters."),
    epochs: int = typer.Option(10, "--epochs", help="Passes over the dataset."),
    out: Path = typer.Option(Path("model.pt"), "--out", help="Checkpoint to write (after every epoch)."),
    batch_size: int = typer.Option(4, "--batch-size", help="Frames per step."),
    lr: float = typer.Option(2e-3, "--lr", help="Peak learning rate (Adam, warm-up then cosine decay)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed: the same seed trains the same weights."),
    with_density: bool = typer.Option(False, "--with-density", help="Tensor methods: add P3DP's density feature."),
    max_pillars: int = typer.Option(6000, "--max-pillars", help="Non-empty pillars the model holds per frame."),
    cache: Optional[Path] = typer.Option(None, "--cache", help="Folder for the cached preprocessing "
                                         "(default ~/.cache/edgeradar or $EDGERADAR_CACHE)."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run saved in --out (an existing --out is "
                                "otherwise refused)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --out checkpoint (when the first epoch "
                               "is done)."),
    calib_default: bool = _calib_default_option(),
    as_json: bool = typer.Option(False, "--json", help="Print the training summary as JSON."),
) -> None:
    """Train a detector on preprocessed radar points; the checkpoint exports without extra arguments."""
    from .models import GridConfig
    from .predict import count_frames
    from .train import TrainConfig, check_train_names, train

    check_train_names(model, preprocess, with_density)
    if not resume:
        check_output(out, force, [data])
    n = count_frames(data)
    steps = epochs * -(-n // batch_size)
    with progress_bar("preprocess (once, cached)", n, enabled=not as_json) as pre_adv, \
            progress_bar(f"train {model}", steps, enabled=not as_json) as adv:
        result = train(model, data, out, preprocess=preprocess, with_density=with_density,
                       grid=GridConfig(max_pillars=max_pillars),
                       config=TrainConfig(epochs=epochs, batch_size=batch_size, lr=lr, seed=seed),
                       cache_dir=cache, resume=resume, progress=adv, preprocess_progress=pre_adv,
                       calib_default=calib_default, force=force)
    if as_json:
        _print_json(result)
        return
    h = result["history"]
    console.print(f"{model} ({result['parameters'] / 1e6:.3f} M parameters) on {result['dataset']['frames']} frames: "
                  f"loss {h[0]['first_loss']:.3f} -> {h[-1]['last_loss']:.3f} in {result['steps']} steps; "
                  f"{np.mean([e['seconds'] for e in h]):.1f} s per epoch -> {out}")


@app.command("eval")
def eval_cmd(
    checkpoint: Path = typer.Argument(..., help="Checkpoint written by edgeradar train, or a bundle folder written "
                                      "by edgeradar export (run through edgeradar_runtime)."),
    data: Path = typer.Argument(..., help="Dataset with labels (the kind the model was trained on)."),
    save_predictions: Optional[Path] = typer.Option(None, "--save-predictions", help="Also write predictions as "
                                                    "<sequence>/<frame>.txt (edgeradar eval-boxes reads them)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --save-predictions folder (once "
                               "complete)."),
    calib_default: bool = _calib_default_option(),
    workers: Optional[int] = _workers_option(),
    ray: bool = _ray_option(),
    ray_address: Optional[str] = _ray_address_option(),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Run the model's preprocessing and the model on every frame: BEV AP, 3D AP (IoU 0.3), NDS, FPS, per weather.

    A bundle folder is evaluated through edgeradar_runtime.Pipeline (the artefact that ships), same JSON."""
    from .eval.bundle_eval import evaluate_bundle
    from .eval.model_eval import evaluate_checkpoint
    from .eval.scoring import check_predictions_output
    from .predict import count_frames

    check_predictions_output(save_predictions, force, checkpoint, data)
    scale = _scale(workers, ray, ray_address)
    evaluate_fn = evaluate_bundle if checkpoint.is_dir() else evaluate_checkpoint
    with progress_bar("evaluate", count_frames(data), enabled=not as_json) as adv:
        result = evaluate_fn(checkpoint, data, save_predictions, progress=adv, calib_default=calib_default,
                             force=force, scale=scale)
    if as_json:
        _print_json(result)
    else:
        _print_scores(result, f"{checkpoint} ({result['model']}, {result['preprocess']}) on {data}")


def _lower_precision_line(lower: dict, calib: dict | None) -> str:
    bounds = lower["bounds"]
    found = (f"{lower['confident_recall']:.0%} of {lower['confident_boxes']}" if lower["confident_boxes"]
             else "none (no confident box; the score bound alone)")
    line = (f"{lower['precision']} detector against the fp32 torch model: score error max {lower['score_max_abs']:.3g} "
            f"(bound {bounds['score_atol']}); confident torch boxes found: {found} (bound "
            f"{bounds['confident_recall']:.0%}); all boxes matched {lower['boxes_matched']} of {lower['boxes_torch']} "
            f"torch / {lower['boxes_onnx']} bundle")
    return line + (f"; calibrated on {calib['frames']} frames of {calib['dataset']}" if calib else "")


@app.command("export")
def export_cmd(
    checkpoint: Path = typer.Argument(..., help="Checkpoint written by edgeradar train."),
    out: Optional[Path] = typer.Option(None, "--out", help="Bundle folder to write (default next to the "
                                       "checkpoint, <name>_bundle)."),
    opset: int = typer.Option(18, "--opset", help="ONNX opset (18 by default; the dynamo exporter needs >= 18)."),
    fp16: bool = typer.Option(False, "--fp16-weights", help="Store the detector's weights in float16: a smaller file, "
                              "compute stays float32 (for float16 arithmetic see --precision fp16)."),
    max_points: int = typer.Option(1024, "--max-points", help="Point bundles: most points per frame the graph holds."),
    reference_frames: Optional[int] = typer.Option(None, "--reference-frames", help="Simulated input frames stored "
                                                   "with the training side's boxes, for edgeradar-runtime check "
                                                   "(default 6 for point bundles, 0 for tensor bundles (260 MB a "
                                                   "full-size frame))."),
    precision: str = typer.Option(DEFAULT_PRECISION, "--precision", help="The detector graph's arithmetic: "
                                  + " | ".join(PRECISIONS) + " (int8: static, calibrated on training frames); "
                                  "preprocessing stays fp32 (docs/export.md#precision)."),
    calibration: Optional[Path] = typer.Option(None, "--calibration", help="--precision int8: dataset whose "
                                               "frames calibrate the quantization (default: the training "
                                               "dataset the checkpoint records)."),
    calibration_frames: Optional[int] = typer.Option(None, "--calibration-frames", help="--precision int8: "
                                                     "frames to calibrate on, evenly spread (default 32)."),
    calibration_method: Optional[str] = typer.Option(None, "--calibration-method", help="--precision int8: "
                                                     "activation ranges from the frames: "
                                                     + " | ".join(CALIBRATION_METHODS) + f" (default "
                                                     f"{DEFAULT_CALIBRATION_METHOD}; percentile clips rare "
                                                     "outliers, docs/export.md#precision)."),
    cache: Optional[Path] = typer.Option(None, "--cache", help="--precision int8: folder for the cached "
                                         "preprocessing of the calibration frames (as edgeradar train; "
                                         "default: ~/.cache/edgeradar or $EDGERADAR_CACHE)."),
    calib_default: bool = _calib_default_option(),
    force: bool = typer.Option(False, "--force", help="Replace an existing bundle (only after the new one passed)."),
    as_json: bool = typer.Option(False, "--json", help="Print {files, parity, opset, precision} as JSON."),
) -> None:
    """Export a checkpoint to a deployable ONNX bundle (preprocess.onnx, model.onnx, manifest.json) and check
    torch-vs-onnxruntime parity on simulated frames; exit 1 if parity fails (files kept as <out>.failed)."""
    from .export.bundle import export_bundle

    out = Path(out or checkpoint.with_name(checkpoint.stem + "_bundle"))  # export_bundle checks it before reading
    manifest = export_bundle(checkpoint, out, opset=opset, fp16=fp16, force=force, max_points=max_points,
                             reference_frames=reference_frames, precision=precision, calibration=calibration,
                             calibration_frame_count=calibration_frames, calibration_method=calibration_method,
                             cache_dir=cache,
                             calib_default=calib_default)
    p = manifest["parity"]
    if as_json:
        reference = manifest.get("reference", {})
        _print_json({"files": [str(out / f) for f in (*manifest["files"], "manifest.json", *reference.get("files", {}))],
                     "reference_frames": reference.get("frames", 0),
                     "parity": {"max_abs": p["max_abs"], "max_rel": p["max_rel"], "allclose": p["allclose"],
                                "boxes_equal": p["boxes_equal"], "frames": p["frames"], "outputs": {**p["preprocess"],
                                **p["model"]}, "lower_precision": p.get("lower_precision")},
                     "opset": manifest["opset"], "exporters": manifest["exporters"],
                     "precision": manifest["precision"]})
        return
    console.print(f"{out}: preprocess.onnx ({manifest['files']['preprocess.onnx']['bytes'] / 1e6:.2f} MB), "
                  f"model.onnx ({manifest['files']['model.onnx']['bytes'] / 1e6:.2f} MB), manifest.json; opset {opset}")
    console.print(f"parity on {p['frames']} simulated frames: max |onnx - torch| {p['max_abs']:.2e}, max rel "
                  f"{p['max_rel']:.2e}, allclose {p['allclose']}, final boxes equal {p['boxes_equal']} ({p['boxes']} boxes)")
    if p.get("lower_precision"):
        console.print(_lower_precision_line(p["lower_precision"], manifest["precision"]["calibration"]))
    if "reference" in manifest:
        console.print(f"{manifest['reference']['frames']} reference frames stored (edgeradar-runtime check {out})")


def _dims(values: list[str]) -> dict[str, int]:
    from .errors import ConfigError

    out = {}
    for v in values:
        name, _, num = v.partition("=")
        if not name or not num.strip().isdigit():
            raise ConfigError(f"profile: --dim expects NAME=N (a whole number), got {v!r}")
        out[name] = int(num)
    return out


@app.command("profile")
def profile_cmd(
    candidates: Optional[list[Path]] = typer.Argument(None, help="Checkpoints, bundle folders or .onnx files "
                                                      "(default every bundle under the current folder)."),
    target: str = typer.Option("rtx3090", "--target", help="A shipped target (rtx3090, jetson-orin-nx, "
                               "jetson-agx-orin, drive-orin, cpu-here) or a path to a .toml file."),
    data: Optional[Path] = typer.Option(None, "--data", help="Evaluate every candidate on this labelled dataset "
                                        "for the accuracy terms."),
    evals: Optional[list[Path]] = typer.Option(None, "--eval", help="Saved `edgeradar eval --json` output, one per "
                                               "candidate in the same order (instead of --data)."),
    measured: Optional[list[Path]] = typer.Option(None, "--measured", help="`edgeradar-runtime bench --json` "
                                                  "output taken on the device; used instead of the estimate."),
    dim: Optional[list[str]] = typer.Option(None, "--dim", help="NAME=N: a representative size for a symbolic "
                                            "input dim of a bare .onnx (e.g. num_points=1000)."),
    repeat: int = typer.Option(20, "--repeat", min=1, help="Timed runs per candidate on a measure target (cpu-here)."),
    report: Optional[Path] = typer.Option(None, "--report", help="Write a self-contained HTML report here."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --report file."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Parameters, MACs (preprocessing and detector apart), FPS on a target, accuracy, ENS; screen by the
    target's budget and recommend the highest ENS among those that pass."""
    from ._io import write_text
    from .profile import profile_candidates
    from .profile.candidates import discover
    from .profile.report import detail_lines, html_page, rich_table

    paths = discover(list(candidates or []))
    if report is not None:  # never over an input: a candidate, a dataset, a saved eval or bench, a target file
        from .profile.targets import resolve_target

        target = resolve_target(target)   # the file load_target will read: read once, checked as an input
        check_output(report, force, [*paths, data, *(evals or []), *(measured or []), target],
                     flag="--report", expects_file=True)
    with progress_bar("profile", 3 * len(paths), enabled=not as_json) as adv:
        result = profile_candidates(paths, target, data=data, evals=list(evals or []),
                                    measured=list(measured or []), dims=_dims(list(dim or [])), repeat=repeat,
                                    progress=adv)
    if report is not None:
        write_text(report, html_page(result))
    if as_json:
        _print_json(result)
        return
    console.print(rich_table(result))
    for line in detail_lines(result):
        console.print(line, highlight=False)
    if report is not None:
        console.print(f"report: {report}")


@app.command("eval-boxes")
def eval_boxes(
    pred: Path = typer.Argument(..., help="Prediction folder: <sequence>/<frame>.txt lines "
                                "'class x y z l w h yaw vx vy score'."),
    gt: Path = typer.Argument(..., help="Dataset folder with labels: K-Radar layout, point dataset or VoD."),
    allow_missing: bool = typer.Option(False, "--allow-missing", help="Score ground-truth frames without a "
                                       "prediction file as frames without detections (warn) instead of refusing."),
    calib_default: bool = _calib_default_option(),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Score prediction files (any detector's) against a dataset: BEV AP, 3D AP at IoU 0.3, NDS, per weather.

    Every ground-truth frame needs its prediction file (an empty file: no detections); a folder
    missing some is refused unless --allow-missing."""
    from .data.ground_truth import load_ground_truth
    from .eval.scoring import evaluate, missing_predictions, read_prediction_dir

    from .predict import count_frames

    count_frames(gt)  # a dataset without frames is refused here, with its name
    frames, preds = load_ground_truth(gt, calib_default=calib_default), read_prediction_dir(pred)
    missing = missing_predictions(frames, preds, pred, allow_missing)
    if missing:
        _warn(f"{pred}: no predictions for {len(missing)} of {len(frames)} ground-truth frames (e.g. "
              f"{'/'.join(missing[0])}.txt); scored as frames without detections")
    result = evaluate(frames, preds)
    result["missing_prediction_frames"] = len(missing)
    if as_json:
        _print_json(result)
    else:
        _print_scores(result, f"{pred} on {gt}")


def _experiment(table: str, out: Path, data: Optional[Path], seeds: Optional[int], quick: bool,
                models: Optional[list[str]], preprocess: Optional[list[str]], figures: Optional[Path], force: bool,
                as_json: bool, scale, retime: bool = False) -> None:
    from .experiment import FULL_SEEDS, FULL_SIZES, QUICK_SEEDS, QUICK_SIZES, run_experiment
    from .scale.cells import CellMapper
    from .experiment.spec import table_rows
    from .experiment.table import claims_text, rich_table

    n_seeds = seeds if seeds is not None else (QUICK_SEEDS if quick else FULL_SEEDS)
    if n_seeds < 1:
        _fail(f"experiment: --seeds must be >= 1, got {n_seeds}")
    cells = len(table_rows(table, models, preprocess)) * n_seeds
    if figures is not None:  # refused before the run, by the figures' own rule
        from .figures.experiment import check_figures_folder

        check_figures_folder(figures, force, [out, data], flag="--figures")
    with progress_bar(f"experiment {table}", cells, enabled=not as_json) as adv:
        result = run_experiment(table, out, seeds=range(n_seeds), sizes=(QUICK_SIZES if quick else FULL_SIZES)[table],
                                data=data, models=models, preprocess=preprocess, progress=adv,
                                map_cells=CellMapper(scale), retime=retime)
    if figures is not None:
        from .figures import write_experiment_figures  # engineer fig14's module (contract 3)

        result["figures"] = [str(p) for p in write_experiment_figures(figures, result, seed=0, force=force)]
    if as_json:
        _print_json(result)
        return
    Console(width=max(console.width, 170)).print(rich_table(result))  # 16 columns: never cut, a narrow terminal wraps
    console.print("claims of the paper on these data:\n" + claims_text(result, markdown=False), markup=False)
    retimed = (f", {result['cells_retimed']} timed again (--retime, other benchmark sizes, or timed by another "
               f"runtime or machine)" if result["cells_retimed"] else "")
    console.print(f"{result['cells']} cells ({result['cells_cached']} read back from the cache{retimed}) in "
                  f"{result['wall_seconds'] / 60:.1f} min; {out / 'rows.json'}, {out / 'table.md'}"
                  + (f"; figures in {figures}" if figures is not None else ""), markup=False)


def _experiment_options(table: str):
    """The options both experiment commands take (one name per meaning, as the other commands)."""
    def command(
        out: Path = typer.Option(..., "--out", help="Experiment folder: data, cached preprocessing, one folder per "
                                 "cell, rows.json, table.md. Rerun with the same arguments: finished cells are read "
                                 "back, an interrupted run resumes; another experiment's folder is refused."),
        data: Optional[Path] = typer.Option(None, "--data", help="Your own data: DIR/train and DIR/test, "
                                            + ("K-Radar-layout tensor datasets." if table == "tensor" else
                                               "edgeradar point datasets or View-of-Delft folders.")
                                            + " Default: simulated, normal and adverse weather."),
        seeds: Optional[int] = typer.Option(None, "--seeds", help="Training seeds per row, for the mean and "
                                            "spread (default 3; with --quick 1)."),
        quick: bool = typer.Option(False, "--quick", help="The same rows on fewer frames and epochs, one seed "
                                   "(under 10 minutes here)."),
        models: Optional[list[str]] = typer.Option(None, "--model", help="Only this detector's rows (repeatable)."),
        preprocess: Optional[list[str]] = typer.Option(None, "--preprocess", help="Only this preprocessing's rows "
                                                       "(repeatable)."),
        figures: Optional[Path] = typer.Option(None, "--figures", help="Also write the figures (PNG) to this folder."),
        force: bool = typer.Option(False, "--force", help="Replace an existing --figures folder."),
        retime: bool = typer.Option(False, "--retime", help="Time every row's bundle again (training, evaluation, "
                                    "export and counts read back): for a quieter machine. A timing made by another "
                                    "runtime or machine is made again without it."),
        workers: Optional[int] = typer.Option(None, "--workers", help="Cells run at once. Default: 1 on this "
                                              "machine, so each cell's FPS is measured with the machine to itself; "
                                              "with --ray the Ray CPUs. N > 1 runs N cells at once (worker "
                                              "processes, or Ray tasks in flight) and rows.json records "
                                              "fps_alongside."),
        ray: bool = _ray_option("per-cell"),
        ray_address: Optional[str] = _ray_address_option(),
        as_json: bool = typer.Option(False, "--json", help="Print the result as one JSON object."),
    ) -> None:
        _experiment(table, out, data, seeds, quick, models, preprocess, figures, force, as_json,
                    _scale(workers, ray, ray_address, for_experiment=True), retime)
    return command


experiment_app.command("tensor", help="Table 'Results of tensor preprocessing': RTNH-style, RadarPillar-Net, "
                       "RPFA-Net with CA-CFAR, percentile 5 %, P3DP; BEV / 3D AP, AP adverse, NDS, FPS (the "
                       "exported bundle through the runtime, here), ENS, beside the paper.")(_experiment_options("tensor"))
experiment_app.command("points", help="Table 'Results of point-cloud preprocessing': PointPillars, RadarPillar-Net, "
                       "RPFA-Net, MF-Net-style with none, alignment, DoppDrive, MF-KDE; the same columns, beside the "
                       "paper.")(_experiment_options("points"))


@app.command("figures")
def figures_cmd(
    result: Optional[Path] = typer.Argument(None, help="An experiment result (its rows.json, or edgeradar experiment "
                                            "--json output): adds the accuracy-versus-FPS figure of its rows."),
    out: Path = typer.Option(..., "--out", help="Folder for the PNG files (an existing non-empty one needs --force)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the simulated frame and sequence the scene figures show."),
    force: bool = typer.Option(False, "--force", help="Replace an existing non-empty --out folder (once complete)."),
    as_json: bool = typer.Option(False, "--json", help="Print the written paths as JSON."),
) -> None:
    """Write the paper's figures as PNG: a simulated tensor frame with percentile, CA-CFAR and P3DP points; P3DP's
    power density; MF-KDE's density beside DoppDrive; and, given a RESULT, BEV AP versus FPS with ENS and budgets."""
    from .figures import read_result, write_figures
    from .figures.experiment import figure_count

    doc = read_result(result) if result is not None else None
    with progress_bar("figures", figure_count(doc), enabled=not as_json) as adv:
        paths = write_figures(out, doc, seed=seed, force=force, inputs=(result,) if result else (), progress=adv)
    skipped = None if doc is not None else "accuracy versus FPS: no RESULT given (an experiment's rows.json)"
    if as_json:
        _print_json({"out": str(out), "seed": seed, "figures": [str(p) for p in paths], "skipped": skipped})
        return
    for p in paths:
        console.print(f"written {p}")
    if skipped:
        console.print(f"not written: {skipped}")


@app.command("demo")
def demo(
    out: Path = typer.Option(Path("edgeradar-demo"), "--out", help="Folder for everything the demo makes."),
    seed: int = typer.Option(0, "--seed", min=0, help="Random seed."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Run the toolkit end to end on simulated data: simulate, preprocess, train, evaluate, export, run."""
    from .demo import run_demo

    report = run_demo(out, seed=seed, progress=(None if as_json else lambda name, total: progress_bar(name, total)))
    if as_json:
        _print_json(report)
        return
    for step in report["steps"]:
        console.rule(step["step"])
        if "path" in step:
            console.print(f"written to {step['path']}")
        if "shape" in step:
            console.print(f"tensor shape (Doppler, range, azimuth, elevation): {tuple(step['shape'])}")
            table = Table()
            for col in ("sequence", "weather", "frames", "objects", "sedans"):
                table.add_column(col)
            for s in step["sequences"]:
                table.add_row(s["name"], s["weather"], str(s["frames"]), str(s["objects"]), str(s["sedans"]))
            console.print(table)
            shares = Table(title="share of tensor power (mean over frames)")
            shares.add_column("part")
            shares.add_column("share", justify="right")
            for k, v in step["mean_power_share"].items():
                shares.add_row(k, f"{100 * v:.3f} %")
            console.print(shares)
        elif "methods" in step:
            table = Table()
            for col in ("method", "points / frame", "within 1 m of a road user", "> 2 m from all"):
                table.add_column(col, justify="right")
            for m, r in step["methods"].items():
                table.add_row(m, f"{r['points']:.0f}", f"{r['on_object']:.3f}", f"{r['on_clutter']:.3f}")
            console.print(table)
        elif "points_per_frame" in step:
            p = step["points_per_frame"]
            console.print(f"points per frame min {p['min']}, mean {p['mean']:.0f}, max {p['max']}")
        if "bev_ap" in step:
            console.print(f"{step['parameters'] / 1e6:.3f} M parameters, {step['steps']} steps, loss "
                          f"{step['first_loss']:.3f} -> {step['last_loss']:.3f}; on its training frames: BEV AP "
                          f"{step['bev_ap']:.1f}, 3D AP {step['ap_3d']:.1f}, NDS {step['nds']:.3f}, "
                          f"{step['fps']:.1f} FPS (preprocessing + model, this machine)")
        if "parity" in step:
            p = step["parity"]
            console.print(f"files {step['files']}; parity on {p['frames']} frames: max abs {p['max_abs']:.2e}, "
                          f"allclose {p['allclose']}, boxes equal {p['boxes_equal']}")
        if "ms_per_frame" in step:
            console.print(f"{step['frames']} frames, {step['detections']} detections, "
                          f"{step['ms_per_frame']:.1f} ms per frame (median)")
        if "targets" in step:
            _print_demo_profile(step)
        if "available" in step:
            _print_demo_c(step)
    _print_demo_epilogue(report)


def _print_demo_profile(step: dict) -> None:
    acc = step["accuracy"] or {}
    console.print(f"accuracy of the bundle ({step['eval']}, its training frames): BEV AP {_num(acc.get('bev_ap'))}, "
                  f"3D AP {_num(acc.get('ap_3d'))}, AP adverse {_num(acc.get('ap_adverse'))}, NDS "
                  f"{_num(acc.get('nds'), '{:.3f}')}", highlight=False)
    table = Table()
    for col in ("target", "FPS", "params (M)", "MACs pre / det (G)", "ENS", "screen"):
        table.add_column(col, justify="right")
    for name, t in step["targets"].items():
        table.add_row(f"{name} ({t['latency']})", _num(t["fps"], "{:.1f}"), f"{t['params'] / 1e6:.3f}",
                      f"{t['macs_preprocess'] / 1e9:.5f} / {t['macs'] / 1e9:.3f}", _num(t["ens"]),
                      t["screen"] + (", recommended" if t["recommended"] else ""))
    console.print(table)
    for name, t in step["targets"].items():
        console.print(f"{name}: FPS {t['fps_basis']}; {t['json']}, {t['html']}", highlight=False, markup=False)
    console.print("ENS units: " + "; ".join(f"{k} {v}" for k, v in step["ens_units"].items()), highlight=False,
                  markup=False)


def _print_demo_c(step: dict) -> None:
    if not step["available"]:
        console.print(f"{step['step']}: not run: {step['reason']}. Build it with `{step['build']}` and rerun the "
                      "demo.", highlight=False, markup=False)
        return
    if "program" in step:
        console.print(f"ran: {step['command']}", highlight=False, markup=False)
        if "error" in step:
            console.print(f"the example program failed: {step['error']}", highlight=False, markup=False)
            return
        console.print(f"{step['frames_with_the_same_box_count']} of {step['frames']} frames with the Python "
                      f"runtime's box count; largest box difference {_num(step['max_abs_box_difference'], '{:.2e}')}",
                      highlight=False)
        return
    console.print(f"{step['library']} (version {step['version']}): {step['frames_with_the_same_box_count']} of "
                  f"{step['frames']} frames with the Python runtime's box count; largest box difference "
                  f"{_num(step['max_abs_box_difference'], '{:.2e}')}", highlight=False)


def _print_demo_epilogue(report: dict) -> None:
    console.rule("next: your own data")
    for n, c in enumerate(report["next"], 1):
        console.print(f"{n}. {c['command']}\n   {c['what']}", highlight=False, markup=False)
    console.rule("what the demo wrote")
    for what, path in report["artefacts"].items():
        console.print(f"{what}: {path}", highlight=False, markup=False)
    console.rule("what the numbers mean")
    for what, meaning in report["numbers"].items():
        console.print(f"{what}: {meaning}", highlight=False, markup=False)


def _num(value, fmt: str = "{:.2f}") -> str:
    return "null" if value is None else fmt.format(value)


INTERRUPTED = 130  # 128 + SIGINT, what shells report for Ctrl-C
INTERRUPTED_MESSAGE = ("interrupted: nothing half-written is left (unfinished outputs were discarded, earlier ones "
                       "are as they were; train keeps its last complete epoch for --resume, preprocess its finished "
                       "frames for the same command to continue)")


def _stderr_line(prefix: str, message) -> None:
    from rich.markup import escape

    Console(stderr=True).print(f"{prefix} {escape(str(message))}", highlight=False, soft_wrap=True)


def _warn(message: str) -> None:
    _stderr_line("[yellow]warning:[/yellow]", message)


def _fail(exc, code: int = 2) -> None:
    _stderr_line("[red]error:[/red]", exc)
    sys.exit(code)


def _usage_line(exc) -> str | None:
    """A usage error (bad option value, unknown option, missing argument) as one line naming the command,
    or None where the exception carries no message of its own."""
    format_message = getattr(exc, "format_message", None)
    if format_message is None or type(exc).__name__ == "NoArgsIsHelpError":  # a group without its command: help
        return None
    text = format_message().strip()
    if not text:
        return None
    ctx = getattr(exc, "ctx", None)
    where = f"{ctx.command_path}: " if ctx is not None else ""
    return f"{where}{text} (see --help)"


def _os_error(exc: OSError) -> str:
    """One line naming the file the system refused (permission, full disk, read-only file system ...)."""
    where = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f)
    return f"{where}: {exc.strerror}" if where and exc.strerror else str(exc)


def _ignore_ctrl_c() -> None:
    """At exit the work is done and reported: a Ctrl-C while the interpreter shuts down (torch's finalizers take
    about a second) would otherwise turn a finished run into a KeyboardInterrupt traceback or a death by SIGINT."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def main() -> None:
    """Console entry point: user errors become one line and exit status 2 (a failed parity check: 1);
    Ctrl-C exits 130 with one line."""
    from edgeradar_runtime import BundleError, RuntimeInputError

    atexit.unregister(_ignore_ctrl_c)
    atexit.register(_ignore_ctrl_c)
    try:
        code = app(standalone_mode=False, prog_name="edgeradar")  # returns the exit code typer would have exited with (130 on Ctrl-C)
    except KeyboardInterrupt:  # outside the command itself (typer turns one inside it into exit code 130)
        code = INTERRUPTED
    except EdgeRadarError as exc:
        from .export.onnx_export import ParityError

        _fail(exc, 1 if isinstance(exc, ParityError) else 2)
    except (BundleError, RuntimeInputError) as exc:
        _fail(exc)
    except OSError as exc:
        _fail(_os_error(exc))
    except (typer.Exit, SystemExit) as exc:
        code = getattr(exc, "exit_code", getattr(exc, "code", 0))
    except typer.Abort:
        code = 1
    except typer.TyperException as exc:  # usage errors arrive here in standalone_mode=False
        message = _usage_line(exc)
        if message is not None:
            _fail(message, getattr(exc, "exit_code", 2))
        show = getattr(exc, "show", None)
        if show is not None:
            show()
        else:
            _fail(exc)
        sys.exit(getattr(exc, "exit_code", 2))
    code = code if isinstance(code, int) else 0
    if code == INTERRUPTED:
        _stderr_line("[red]error:[/red]", INTERRUPTED_MESSAGE)
    sys.exit(code)


if __name__ == "__main__":
    main()
