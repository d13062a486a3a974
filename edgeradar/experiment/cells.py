"""One table cell: train, evaluate on the test set, export, FPS through the runtime, profile; cached.

:func:`run_cell` is top-level, picklable and idempotent: everything a cell's numbers depend on
is in its :class:`~.spec.CellSpec`, whose hash names the cell's folder under
``work_dir/cells``. Each stage leaves its result there before the next starts, so an
interrupted cell resumes at the stage it was in (training at its last complete epoch), and a
finished cell (``cell.json``) is read back without running anything. The benchmark's sizes are
not in the hash (:data:`~.spec.MEASUREMENT_FIELDS`): a finished cell asked for other ones reads
its training, evaluation, bundle and counts back and times the bundle again
(``"retimed"`` in its result). So does a cell timed by another runtime (version or source) or library,
or on another machine where the run's cells all run here (``timed_with``, the benchmark's
``machine``, :func:`edgeradar_runtime.same_environment`), and every measured cell when the run asks to
``retime``. A folder named by the hash of earlier versions, which held the
benchmark's sizes, is renamed to the current name (:func:`adopt_legacy_folder`), so upgrading
trains no finished cell again (an interrupted one is found at the run's sizes or at the sizes
those versions ran by default). Cells share only the
cached preprocessing (``work_dir/points``, made before the cells run), so they can run in any
order, in any process.

Stages and what they use:

- train: :func:`edgeradar.train.train` on the training split (checkpoint ``model.pt``);
- evaluate: the checkpoint's detector on the cached test-split points, scored by
  :func:`edgeradar.eval.scoring.evaluate` (BEV AP, 3D AP at IoU 0.3, per weather, NDS) (``eval.json``);
- only in the cell with ``spec.measure`` (the runner sets it for one seed per row: the bundle's
  graphs, hence FPS, parameters and MACs, do not depend on the seed, and an export costs more
  than a short training here):
  export with :func:`edgeradar.export.bundle.export_bundle` and its parity check (``bundle/``);
  FPS with :func:`edgeradar_runtime.bench.bench_bundle`, the Python runtime (``bench.json``);
  the detector's parameters and MACs at the profiler's representative frame
  (:func:`edgeradar.profile.candidates.count_candidate`, ``count.json``).

ENS (:func:`edgeradar.profile.screening.score`, NetScore's units) is computed per seed when the
cells are aggregated: that seed's accuracy terms with the row's parameters and MACs.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

from .._io import write_json
from ..errors import FormatError
from .data import POINTS_CACHE
from .spec import EARLIER_BENCH_SIZES, CellSpec

CELLS_FOLDER = "cells"
CELL_FILE = "cell.json"
ACCURACY = ("bev_ap", "ap_3d", "ap_adverse", "nds")  # each seed's, on the test split
METRICS = ACCURACY + ("fps", "ens", "params", "macs")  # a row's numbers
# what the exported bundle gives, the same at every seed (same graphs, other weights): measured by one cell per row
SEED_INDEPENDENT = ("fps", "params", "macs", "macs_frame", "fps_basis", "timed_with")
FPS_BASIS = ("edgeradar_runtime.bench.bench_bundle on this machine: the exported bundle through the Python runtime "
             "(numpy + onnxruntime, CPU provider; preprocessing graph, detector graph, decoding and NMS), FPS = timed "
             "frames / sum of their wall times")


def cell_folder(spec: CellSpec, work_dir: str | Path) -> Path:
    return Path(work_dir) / CELLS_FOLDER / spec.folder_name()


def _read_json(path: Path) -> dict | None:
    """A JSON object written by a stage, or None where there is none (or it is not an object)."""
    if not path.is_file():
        return None
    try:
        held = json.loads(path.read_text())
    except ValueError:  # not JSON, or not UTF-8: cannot happen through the atomic write; recompute, never trust
        return None
    return held if isinstance(held, dict) else None


def _held_spec(result: dict | None) -> CellSpec | None:
    """The :class:`CellSpec` a ``cell.json`` records, or None where it records no spec of this version's fields."""
    spec = result.get("spec") if result else None
    if not isinstance(spec, dict) or set(spec) != {f.name for f in dataclasses.fields(CellSpec)}:
        return None
    return CellSpec(**spec)


def read_cell(spec: CellSpec, work_dir: str | Path, retime: bool = False, one_machine: bool = True) -> dict | None:
    """The finished cell's result, or None when it has not finished (or was made by another spec), or when
    its timing is to be made again: asked (``retime``), at other benchmark sizes, or by another runtime or
    library than this process's or, where the cells run on ``one_machine``, on another machine
    (``timed_with`` against :func:`edgeradar_runtime.same_environment`; on a cluster a cell runs on any
    node, so only the software is compared there). A cell that times nothing (``measure`` false)
    depends on none of these."""
    result = _read_json(cell_folder(spec, work_dir) / CELL_FILE)
    held = _held_spec(result)
    if held is None or held.identity() != spec.identity():
        return None
    if not spec.measure:
        return result
    current = held == spec and not retime and _still_current(result.get("timed_with"), one_machine)
    return result if current else None


def _still_current(timed_with, one_machine: bool) -> bool:
    """Whether a timing made with ``timed_with`` was made by this runtime (and, ``one_machine``, here)."""
    from edgeradar_runtime import same_environment

    return same_environment(timed_with, machine=one_machine)


def adopt_legacy_folder(spec: CellSpec, work_dir: str | Path) -> Path | None:
    """Rename the folder this cell had while the benchmark's sizes were in its hash to the current name.

    Candidates share the cell's table, row and seed. A finished one (``cell.json``) must record this
    cell's identity and bear the old hash of the spec it records; one at the spec's own sizes comes
    first, as it needs no re-timing. An interrupted one (no ``cell.json`` to read sizes from) is
    found by name, at the spec's sizes or at one of :data:`~.spec.EARLIER_BENCH_SIZES`. The adopted
    ``cell.json`` is rewritten with its new folder and hash. Returns the new folder, or None.
    """
    target = cell_folder(spec, work_dir)
    cells = target.parent
    if target.exists() or not cells.is_dir():
        return None
    at_sizes = {dataclasses.replace(spec, bench_frames=f, bench_warmup=w).legacy_folder_name()
                for f, w in ((spec.bench_frames, spec.bench_warmup), *EARLIER_BENCH_SIZES)}
    finished, interrupted = [], []
    for folder in sorted(p for p in cells.glob(spec.folder_prefix() + "*") if p.is_dir()):
        record = _read_json(folder / CELL_FILE)
        held = _held_spec(record)
        if held is None:
            if folder.name in at_sizes and not (folder / CELL_FILE).exists():
                interrupted.append((folder, None))
        elif held.identity() == spec.identity() and folder.name == held.legacy_folder_name():
            finished.append((held != spec, folder, record))
    chosen = min(finished)[1:] if finished else (interrupted[0] if interrupted else None)
    if chosen is None:
        return None
    folder, record = chosen
    folder.rename(target)
    if record is not None:
        write_json(target / CELL_FILE, {**record, "folder": str(target), "config_hash": spec.config_hash()})
    return target


def _stage(path: Path, compute, still_valid=lambda result: True) -> tuple[dict, bool]:
    """(``compute()``'s JSON result, written to ``path``; True) or, when an earlier run wrote one that is
    ``still_valid``, (that one, False)."""
    held = _read_json(path)
    if held is not None and still_valid(held):
        return held, False
    result = compute()
    write_json(path, result)
    return result, True


def _train(spec: CellSpec, folder: Path, cache: Path) -> dict:
    from ..models import GridConfig
    from ..train import TrainConfig, train
    from ..train.checkpoint import load_checkpoint

    ckpt = folder / "model.pt"
    resume = ckpt.is_file()  # an interrupted cell continues at its last complete epoch
    if resume:
        done = load_checkpoint(ckpt)["training"]
        if done["epochs_done"] >= spec.epochs:
            return done
    train(spec.model, spec.train_data, ckpt, preprocess=spec.preprocess, model_config=spec.model_config,
          grid=GridConfig(pillar_size_m=spec.pillar_size_m, max_pillars=spec.max_pillars),
          config=TrainConfig(epochs=spec.epochs, batch_size=spec.batch_size, lr=spec.lr, seed=spec.seed),
          cache_dir=cache, resume=resume)
    return load_checkpoint(ckpt)["training"]


def _evaluate(spec: CellSpec, folder: Path, cache: Path) -> dict:
    from ..eval.scoring import evaluate
    from ..predict import Predictor
    from ..train.data import ground_truth_of, load_samples, preprocess_spec

    samples = load_samples(spec.test_data, preprocess_spec(spec.preprocess), cache)
    if not samples:
        raise FormatError(f"{spec.test_data}: the test split holds no frames")
    predictor = Predictor(folder / "model.pt")
    return evaluate(ground_truth_of(samples), {s.key: predictor.detect(s.points) for s in samples})


def _bench(spec: CellSpec, bundle: Path) -> dict:
    from edgeradar_runtime.bench import bench_bundle

    return bench_bundle(bundle, frames=spec.bench_frames, warmup=spec.bench_warmup, use_c=False)


def _count(bundle: Path) -> dict:
    from ..profile.candidates import count_candidate

    det = count_candidate(bundle).frame["detector"]
    return {"params": det.params, "macs": det.macs, "macs_frame": det.frame}


def _measure(folder: Path, spec: CellSpec, retime: bool = False, one_machine: bool = True) -> tuple[dict, bool]:
    """Export the checkpoint, time the bundle through the runtime, count the detector (each stage kept);
    True when this call timed the bundle again (an earlier timing was there: at other sizes, by another
    runtime or machine, or ``retime``)."""
    from ..export.bundle import export_bundle

    bundle = folder / "bundle"
    if not (bundle / "manifest.json").is_file():
        export_bundle(folder / "model.pt", bundle, force=True, parity_seeds=(0,), reference_frames=0)
    timed_before = (folder / "bench.json").is_file()
    bench, timed = _stage(folder / "bench.json", lambda: _bench(spec, bundle), lambda held: not retime and (
        held.get("frames"), held.get("warmup")) == (spec.bench_frames, spec.bench_warmup)
        and _still_current(held.get("machine"), one_machine))
    counted, _ = _stage(folder / "count.json", lambda: _count(bundle))
    return {"fps": bench["paths"]["python"]["fps"], **counted, "timed_with": bench["machine"],
            "fps_basis": f"{FPS_BASIS}; input: {bench['input']['source']}"}, timed and timed_before


def run_cell(spec: CellSpec, work_dir: str | Path, retime: bool = False, one_machine: bool = True) -> dict:
    """Run (or read back) one cell; returns its result (``cell.json``). ``retime``: a measured cell times
    its bundle again even where its timing is current (training, evaluation, export, counts read back);
    ``one_machine``: the run's cells all run here, so a timing made on another machine is not current."""
    adopt_legacy_folder(spec, work_dir)
    done = read_cell(spec, work_dir, retime, one_machine)
    if done is not None:
        return {**done, "cached": True, "retimed": False}
    folder = cell_folder(spec, work_dir)
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    cache = Path(work_dir) / POINTS_CACHE
    training = _train(spec, folder, cache)
    ev, _ = _stage(folder / "eval.json", lambda: _evaluate(spec, folder, cache))
    measured, retimed = _measure(folder, spec, retime, one_machine) if spec.measure else (dict.fromkeys(SEED_INDEPENDENT), False)
    normal = (ev.get("by_weather") or {}).get("normal")
    adverse = ev.get("adverse")
    result = {
        "spec": spec.to_dict(), "config_hash": spec.config_hash(), "folder": str(folder),
        "table": spec.table, "model": spec.model, "preprocess": spec.preprocess, "seed": spec.seed,
        "measured": spec.measure, "bev_ap": ev["bev_ap"], "ap_3d": ev["ap_3d"],
        "ap_adverse": adverse["bev_ap"] if adverse else None, "ap_normal": normal["bev_ap"] if normal else None,
        "nds": ev["nds"], **measured,
        "test": {"frames": ev["frames"], "gt_boxes": ev["gt_boxes"], "predictions": ev["predictions"]},
        "training": {"epochs": training["epochs_done"], "steps": training["steps"], "frames": training["frames"],
                     "seconds": sum(h["seconds"] for h in training["history"]),
                     "last_loss": training["history"][-1]["loss"]},
        "seconds": time.perf_counter() - t0,
    }
    write_json(folder / CELL_FILE, result)
    # retimed: an earlier run timed this cell's bundle (other sizes, runtime or machine; or asked), this one again
    return {**result, "cached": False, "retimed": retimed}
