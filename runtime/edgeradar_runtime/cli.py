"""The ``edgeradar-runtime`` command line: parses, calls one library function, prints.

    edgeradar-runtime run BUNDLE INPUT... [--json] [--out FILE [--force]]
    edgeradar-runtime bench BUNDLE [--frames N] [--warmup N] [--no-c] [--profile-dir [DIR] [--force]] [--json]
    edgeradar-runtime check BUNDLE [--no-c] [--json]

common options: ``--providers LIST`` (comma list; default ``EDGERADAR_PROVIDERS``, else CPU),
``--threads N``. ``--json`` prints one strict-JSON object (``null``, never ``NaN``). Errors
print one ``error: ...`` line and exit 2; ``check`` exits 1 when boxes differ; Ctrl-C exits 130;
a reader that closes stdout early (``| head``) ends the command quietly with 141 (128 + SIGPIPE,
what a program killed by the signal gives).
argparse, not typer: the runtime depends on numpy and onnxruntime only.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from .bench import DEFAULT_FRAMES, DEFAULT_WARMUP, bench_bundle
from .errors import EdgeRadarRuntimeError, RuntimeInputError
from .strict_json import finite_or_null

EXIT_USAGE, EXIT_MISMATCH, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 2, 1, 130, 141
TEMP_FOLDER = object()   # --profile-dir without a folder: profile_bundle makes a temporary one
PRINTED_OPS = 5          # operator types the text output names per graph


def _json_text(obj) -> str:
    return json.dumps(finite_or_null(obj), indent=2, allow_nan=False) + "\n"


def _check_output(path: Path, inputs: list[Path], force: bool) -> None:
    """Refuse an ``--out`` that is an input or inside one, a folder, or (without ``force``) an existing file."""
    from .inputs import check_not_an_input

    check_not_an_input("--out", path, inputs, "file")
    if path.is_dir():
        raise RuntimeInputError(f"--out {path}: is a folder; name a file (the JSON object is one file)")
    if path.exists() and not force:
        raise RuntimeInputError(f"--out {path}: exists; choose another file or pass --force")
    if not path.parent.is_dir():
        raise RuntimeInputError(f"--out {path}: folder {path.parent} does not exist")


def _write_output(path: Path, text: str, inputs: list[Path], force: bool) -> None:
    """Write ``text`` to ``path`` through a temporary name, with the umask's permissions."""
    _check_output(path, inputs, force)   # again: the run took a while
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except PermissionError:
        raise RuntimeInputError(f"--out {path}: folder {path.parent} is not writable") from None
    except OSError as exc:
        raise RuntimeInputError(f"--out {path}: cannot be written ({exc.strerror or type(exc).__name__})") from None
    finally:
        tmp.unlink(missing_ok=True)


# ----------------------------------------------------------------------------- run

def _check_input(inp: Path, kind: str) -> None:
    from .inputs import TENSOR_SUFFIXES

    if not inp.exists():
        raise RuntimeInputError(f"{inp}: does not exist")
    if kind == "tensor" and (inp.suffix not in TENSOR_SUFFIXES or not inp.is_file()):
        raise RuntimeInputError(f"{inp}: a tensor bundle reads tensor files ({', '.join(TENSOR_SUFFIXES)})")
    if kind == "points" and not inp.is_dir():
        raise RuntimeInputError(f"{inp}: a point bundle reads point sequence folders (radar/, poses.txt, "
                                f"timestamps.txt)")


def _detect(name: str, call, *args):
    """``call(*args)``; a RuntimeInputError then names the input file it came from."""
    try:
        return _record(name, call(*args))
    except RuntimeInputError as exc:
        raise RuntimeInputError(f"{name}: {exc}") from None


def run_inputs(bundle: str | Path, inputs: list[str | Path], providers=None, threads: int | None = None) -> dict:
    """Detections of every input (tensor files, or point sequence folders each replayed from a reset).

    Every input is checked to exist and be of the bundle's kind before the first runs; an input
    the pipeline refuses (NaN, shape, order, too many points) is named in the error: the tensor
    file, or the point frame's file in its sequence folder.
    """
    from .inputs import read_point_sequence, read_tensor_file
    from .pipeline import Pipeline

    pipe = Pipeline(bundle, providers=providers, threads=threads)
    inputs = [Path(inp) for inp in inputs]
    for inp in inputs:
        _check_input(inp, pipe.kind)
    frames = []
    for inp in inputs:
        if pipe.kind == "tensor":
            frames.append(_detect(str(inp), pipe.detect_tensor, read_tensor_file(inp)))
            continue
        pipe.reset()
        for name, points, pose, stamp in read_point_sequence(inp):
            frames.append(_detect(name, pipe.push, points, pose, stamp))
    return {"bundle": str(bundle), "kind": pipe.kind, "class": pipe.class_name, "providers": pipe.providers,
            "frames": frames}


def _record(name: str, det) -> dict:
    return {"input": name, "boxes": det.boxes.tolist(), "velocities": det.velocities.tolist(),
            "scores": det.scores.tolist(), "dropped_points": det.dropped_points,
            "dropped_pillars": det.dropped_pillars}


def _print_run(result: dict) -> None:
    print(f"{result['bundle']} ({result['kind']}, class {result['class']}): x y z l w h yaw vx vy score")
    for fr in result["frames"]:
        print(f"{fr['input']}: {len(fr['scores'])} boxes"
              + (f" ({fr['dropped_points']} points, {fr['dropped_pillars']} pillars past the graph's capacity)"
                 if fr["dropped_points"] or fr["dropped_pillars"] else ""))
        for b, v, s in zip(fr["boxes"], fr["velocities"], fr["scores"]):
            print("  " + " ".join(f"{x:8.3f}" for x in (*b, *v)) + f"  {s:.3f}")


# ----------------------------------------------------------------------------- bench / check

def _print_bench(r: dict) -> None:
    inp = ", ".join(f"{k} {v}" for k, v in r["input"].items())
    print(f"{r['bundle']}: {r['model']} / {r['preprocess']} ({r['kind']}; {inp}); {r['frames']} frames after "
          f"{r['warmup']} warm-up; providers {', '.join(r['providers'])}")
    if r["memory_pass_ms"] is not None:
        print(f"memory pass (np.sum over the input): {r['memory_pass_ms']:.2f} ms")
    for name, p in r["paths"].items():
        if p is None:
            print(f"{name}: not measured ({r.get('c_unavailable')})")
            continue
        stages = "; ".join(f"{s} {v['median_ms']:.2f} (p99 {v['p99_ms']:.2f})" for s, v in p["stages"].items())
        print(f"{name}: {stages} ms; {p['fps']:.1f} FPS; peak RSS {p['peak_rss_mb']:.0f} MB; {p['boxes']} boxes")
    if r.get("profile"):
        _print_profile(r["profile"])


def _print_profile(p: dict) -> None:
    print(f"profile ({p['frames']} frames, onnxruntime's profiler; files in {p['dir']}):")
    for graph, g in p["graphs"].items():
        top = ", ".join(f"{o['op']} {100 * o['share']:.0f} %" for o in g["ops"][:PRINTED_OPS] if o["share"] is not None)
        print(f"  {graph}: {g['node_ms_per_run']:.2f} ms of operators a frame: {top}")


def _print_check(r: dict) -> None:
    print(f"{r['bundle']}: {r['frames']} reference frames ({r['kind']}), tolerance {r['boxes_atol']:.0e}")
    for name, p in r["paths"].items():
        if p is None:
            print(f"{name}: not checked ({r.get('c_unavailable')})")
            continue
        verdict = "pass" if p["ok"] else "FAIL"
        counts = "".join(f"; frame {m['frame']}: {m['boxes']} boxes, expected {m['expected']}"
                         for m in p["count_mismatch"])
        print(f"{name}: {verdict}: {p['boxes']} boxes (expected {p['expected_boxes']}), largest box difference "
              f"{p['max_box_diff']:.2e}{counts}")


# ----------------------------------------------------------------------------- parser

class _OneLineParser(argparse.ArgumentParser):
    """argparse, with a usage error as one ``error:`` line naming the command (exit 2), as every other error."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"error: {self.prog}: {message} (see --help)\n")


def _parser() -> argparse.ArgumentParser:
    ap = _OneLineParser(prog="edgeradar-runtime", description="Run, benchmark and check edgeradar bundles "
                                 "(numpy + onnxruntime; the C library side by side when it is built).")
    sub = ap.add_subparsers(dest="command", required=True)

    def common(p, json_help):
        p.add_argument("bundle", type=Path, help="Bundle folder written by edgeradar export.")
        p.add_argument("--providers", default=None, help="onnxruntime execution providers, a comma list (cpu, cuda, "
                       "tensorrt or full names) [default: $EDGERADAR_PROVIDERS, else cpu].")
        p.add_argument("--threads", type=int, default=None, help="onnxruntime intra-op threads [default: "
                       "$EDGERADAR_THREADS, else all cores].")
        p.add_argument("--json", dest="as_json", action="store_true", help=json_help)

    run = sub.add_parser("run", help="Detect in tensor files (.npy, .mat) or point sequence folders; print the boxes.")
    common(run, "Print {bundle, kind, class, frames: [{input, boxes, velocities, scores, ...}]} as JSON.")
    run.add_argument("inputs", nargs="+", type=Path, metavar="INPUT", help="Tensor files or point sequence folders.")
    run.add_argument("--out", type=Path, default=None, help="Write the JSON object to this file instead.")
    run.add_argument("--force", action="store_true", help="Replace an existing --out file (never an input).")

    bench = sub.add_parser("bench", help="Per-stage latency (median, p99), FPS, peak memory; Python and C.")
    common(bench, "Print the benchmark as one JSON object (docs/runtime.md).")
    bench.add_argument("--frames", type=int, default=DEFAULT_FRAMES, help=f"Timed frames [default: {DEFAULT_FRAMES}].")
    bench.add_argument("--warmup", type=int, default=DEFAULT_WARMUP,
                       help=f"Untimed frames first [default: {DEFAULT_WARMUP}].")
    bench.add_argument("--no-c", dest="use_c", action="store_false", default=None, help="Skip the C path.")
    bench.add_argument("--profile-dir", nargs="?", const=TEMP_FOLDER, default=None, type=Path, metavar="DIR",
                       help="Then profile the graphs by operator (onnxruntime's profiler, a separate run of the "
                       "Python path): write its JSON files to DIR [without DIR: a new temporary folder].")
    bench.add_argument("--force", action="store_true", help="Replace existing profile files in --profile-dir.")

    check = sub.add_parser("check", help="Replay the bundle's reference frames; exit 1 if the boxes differ.")
    common(check, "Print the result as one JSON object.")
    check.add_argument("--no-c", dest="use_c", action="store_false", default=None, help="Skip the C path.")
    return ap


def _dispatch(args) -> int:
    opts = {"providers": args.providers, "threads": args.threads}
    if args.command == "run":
        if args.out is not None:
            _check_output(args.out, [args.bundle, *args.inputs], args.force)   # before the run, not after it
        result = run_inputs(args.bundle, args.inputs, **opts)
        if args.out is not None:
            _write_output(args.out, _json_text(result), [args.bundle, *args.inputs], args.force)
        elif args.as_json:
            sys.stdout.write(_json_text(result))
        else:
            _print_run(result)
        return 0
    if args.command == "bench":
        if args.profile_dir is not None and args.profile_dir is not TEMP_FOLDER:
            from .op_profile import check_profile_dir

            check_profile_dir(args.profile_dir, args.force, args.bundle)  # refused before the timed run, not after it
        result = bench_bundle(args.bundle, frames=args.frames, warmup=args.warmup, use_c=args.use_c, **opts)
        if args.profile_dir is not None:
            from .op_profile import profile_bundle

            result["profile"] = profile_bundle(args.bundle, None if args.profile_dir is TEMP_FOLDER else
                                               args.profile_dir, frames=args.frames, warmup=args.warmup,
                                               force=args.force, **opts)
        _show(result, args.as_json, _print_bench)
        return 0
    from .check import check_bundle

    result = check_bundle(args.bundle, use_c=args.use_c, **opts)
    _show(result, args.as_json, _print_check)
    return 0 if result["ok"] else EXIT_MISMATCH


def _show(result: dict, as_json: bool, printer) -> None:
    if as_json:
        sys.stdout.write(_json_text(result))
    else:
        printer(result)


def main(argv: list[str] | None = None) -> int:
    """Console entry point (``edgeradar-runtime``); returns the exit status."""
    args = _parser().parse_args(argv)   # usage errors: argparse prints them and exits 2
    try:
        code = _dispatch(args)
        sys.stdout.flush()   # here, where a closed pipe is caught, not at the interpreter's exit
        return code
    except EdgeRadarRuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("error: interrupted; no output written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _drop_stdout()
        return EXIT_BROKEN_PIPE


def _drop_stdout() -> None:
    """The reader closed stdout (``| head -1``): what is still buffered cannot be written, so point the
    stdout descriptor at /dev/null, and the interpreter's last flush does not fail with a traceback."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):   # a stdout without a descriptor: nothing flushes to a pipe
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
