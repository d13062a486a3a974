"""A tiny experiment end to end: the result's shape, the cache (a rerun trains nothing), resuming, map_cells."""

import dataclasses
import json
import pickle

import pytest

import edgeradar.train
from edgeradar._io import strict_json
from edgeradar.errors import EdgeRadarError, FormatError, OutputError
from edgeradar.experiment import RunSizes, run_experiment
from edgeradar.experiment.cells import CELL_FILE, run_cell
from edgeradar.experiment.spec import CellSpec
from edgeradar.experiment.runner import ROWS_FILE, TABLE_FILE, sequential_map
from edgeradar_runtime import timing_environment

# three sequences: normal, overcast, fog (adverse); one epoch of a reduced PointPillars
TINY = RunSizes(train_sequences=3, train_frames_per_sequence=2, test_sequences=3, test_frames_per_sequence=2,
                epochs=1, bench_frames=1, bench_warmup=0)
ROW_KEYS = {"model", "preprocess", "bev_ap", "ap_3d", "ap_adverse", "nds", "fps", "ens", "params", "macs", "spread",
            "per_seed", "fps_basis"}


def _run(out, sizes=TINY, **kwargs):
    return run_experiment("points", out, seeds=[0, 1], sizes=sizes, models=["pointpillars"], preprocess=["none"],
                          **kwargs)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("experiment") / "exp"
    return out, _run(out)


def _no_training(*args, **kwargs):
    raise AssertionError("a cached cell was trained again")


@pytest.mark.slow
def test_the_result_has_the_contracts_shape(tiny):
    out, result = tiny
    assert result["table"] == "points" and result["seeds"] == [0, 1]
    (row,) = result["rows"]
    assert ROW_KEYS <= set(row)
    assert (row["model"], row["preprocess"]) == ("pointpillars", "none")
    assert [s["seed"] for s in row["per_seed"]] == [0, 1]
    assert row["fps"] > 0 and row["params"] > 0 and row["macs"] > 0
    assert "bench_bundle" in row["fps_basis"]
    assert set(row["spread"]) >= {"bev_ap", "ap_3d", "nds", "ens"}
    assert row["spread"]["fps"] is None  # one bundle per row
    assert 0 <= row["bev_ap"] <= 100 and 0 <= row["nds"] <= 1
    text = strict_json(result)
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}")) is not None
    assert json.loads((out / ROWS_FILE).read_text())["rows"][0]["model"] == "pointpillars"
    assert "PointPillars" in (out / TABLE_FILE).read_text()
    assert result["data"]["source"] == "simulated"


@pytest.mark.slow
def test_a_rerun_reads_every_cell_back_without_training(tiny, monkeypatch):
    out, first = tiny
    cells = sorted((out / "cells").glob(f"*/{CELL_FILE}"))
    assert len(cells) == 2
    before = {p: p.stat().st_mtime_ns for p in cells}
    monkeypatch.setattr(edgeradar.train, "train", _no_training)
    again = _run(out)
    assert again["cells_cached"] == again["cells"] == 2
    assert {p: p.stat().st_mtime_ns for p in cells} == before
    assert again["rows"][0]["bev_ap"] == first["rows"][0]["bev_ap"]


def _mtimes(folders, name):
    return {p: (p / name).stat().st_mtime_ns for p in folders if (p / name).is_file()}


@pytest.mark.slow
@pytest.mark.parametrize("field", ["bench_frames", "bench_warmup"])
def test_other_benchmark_sizes_time_the_bundle_again_and_train_nothing(tiny, monkeypatch, field):
    out, first = tiny
    folders = sorted(p.parent for p in (out / "cells").glob(f"*/{CELL_FILE}"))
    kept = {name: _mtimes(folders, name) for name in ("eval.json", "model.pt", "count.json", "bundle/manifest.json")}
    assert len(kept["bundle/manifest.json"]) == 1  # the row's one measured cell
    monkeypatch.setattr(edgeradar.train, "train", _no_training)
    for size in (getattr(TINY, field) + 1, getattr(TINY, field)):  # and back, for the module's other tests
        again = _run(out, sizes=dataclasses.replace(TINY, **{field: size}))
        assert sorted(p.parent for p in (out / "cells").glob(f"*/{CELL_FILE}")) == folders  # the same cells
        # the measured cell is timed again; the other one times nothing, so it is read back as it was
        assert (again["cells_retimed"], again["cells_cached"]) == (1, 1) and again["sizes"][field] == size
        timed = [json.loads((p / "bench.json").read_text()) for p in folders if (p / "bench.json").is_file()]
        assert [t[field.removeprefix("bench_")] for t in timed] == [size]
        assert again["rows"][0]["bev_ap"] == first["rows"][0]["bev_ap"]
    assert {name: _mtimes(folders, name) for name in kept} == kept  # trained, evaluated, exported, counted once


def _measured_folder(out):
    (folder,) = [p.parent for p in (out / "cells").glob("*/bench.json")]
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("made_by", ["another runtime source", "a version that recorded none"])
def test_a_timing_made_by_another_runtime_is_made_again_and_nothing_trained(tiny, monkeypatch, made_by):
    out, first = tiny
    folder = _measured_folder(out)
    folders = sorted(p.parent for p in (out / "cells").glob(f"*/{CELL_FILE}"))
    kept = {name: _mtimes(folders, name) for name in ("eval.json", "model.pt", "count.json", "bundle/manifest.json")}
    current = timing_environment()
    for name, key in ((CELL_FILE, "timed_with"), ("bench.json", "machine")):   # as an older runtime left them
        record = json.loads((folder / name).read_text())
        assert record[key] == current
        if made_by == "another runtime source":
            record[key] = {**current, "runtime_source_sha256": "0" * 64}
        else:
            del record[key]
        (folder / name).write_text(json.dumps(record))
    monkeypatch.setattr(edgeradar.train, "train", _no_training)
    again = _run(out)
    assert (again["cells_retimed"], again["cells_cached"]) == (1, 1)
    assert json.loads((folder / "bench.json").read_text())["machine"] == current
    assert json.loads((folder / CELL_FILE).read_text())["timed_with"] == current
    assert again["rows"][0]["timed_with"] == current and again["rows"][0]["bev_ap"] == first["rows"][0]["bev_ap"]
    assert {name: _mtimes(folders, name) for name in kept} == kept  # trained, evaluated, exported, counted once
    assert _run(out)["cells_cached"] == 2                          # and now current: read back


@pytest.mark.slow
def test_retime_times_every_rows_bundle_again_and_reads_the_rest_back(tiny, monkeypatch):
    out, first = tiny
    folder = _measured_folder(out)
    timed = (folder / "bench.json").stat().st_mtime_ns
    names = ("count.json", "eval.json", "model.pt", "bundle/manifest.json")
    kept = {name: _mtimes([folder], name) for name in names}
    assert all(kept.values())
    monkeypatch.setattr(edgeradar.train, "train", _no_training)
    again = _run(out, retime=True)
    assert (again["cells_retimed"], again["cells_cached"]) == (1, 1)
    assert (folder / "bench.json").stat().st_mtime_ns != timed
    assert {name: _mtimes([folder], name) for name in names} == kept   # trained, evaluated, exported, counted once
    assert again["rows"][0]["bev_ap"] == first["rows"][0]["bev_ap"] and again["rows"][0]["fps"] > 0


@pytest.mark.slow
def test_a_folder_named_by_the_old_hash_is_adopted_not_trained_again(tiny, monkeypatch):
    out, first = tiny
    for cell in sorted((out / "cells").glob(f"*/{CELL_FILE}")):
        spec = CellSpec(**json.loads(cell.read_text())["spec"])
        cell.parent.rename(cell.parent.with_name(spec.legacy_folder_name()))
    monkeypatch.setattr(edgeradar.train, "train", _no_training)
    again = _run(out)
    assert again["cells_cached"] == 2
    names = sorted(p.parent.name for p in (out / "cells").glob(f"*/{CELL_FILE}"))
    assert names == sorted(CellSpec(**c["spec"]).folder_name() for c in map(
        lambda p: json.loads(p.read_text()), (out / "cells").glob(f"*/{CELL_FILE}")))
    assert again["rows"][0]["bev_ap"] == first["rows"][0]["bev_ap"]


@pytest.mark.slow
def test_an_interrupted_cell_resumes_at_its_stage(tiny, monkeypatch):
    out, first = tiny
    folder = next(p.parent for p in (out / "cells").glob(f"*/{CELL_FILE}") if "seed1" in p.parent.name)
    (folder / CELL_FILE).unlink()  # killed after evaluating: the checkpoint and eval.json are there
    monkeypatch.setattr(edgeradar.train, "train", _no_training)
    again = _run(out)
    assert again["cells_cached"] == 1
    assert (folder / CELL_FILE).is_file()
    assert again["rows"][0]["per_seed"][1]["bev_ap"] == first["rows"][0]["per_seed"][1]["bev_ap"]


@pytest.mark.slow
def test_map_cells_gets_picklable_work_in_order(tiny):
    out, _ = tiny
    seen, fns = [], []

    def recording_map(fn, items, progress):
        pickle.dumps(fn)
        fns.append(fn)
        seen.extend(items)
        return sequential_map(fn, items, progress)

    result = _run(out, map_cells=recording_map)
    assert [(s.model, s.seed, s.measure) for s in seen] == [("pointpillars", 0, True), ("pointpillars", 1, False)]
    assert fns[0].func is run_cell and fns[0].keywords == {"work_dir": out, "retime": False,
                                                                   "one_machine": True}
    assert result["cells_cached"] == 2


@pytest.mark.slow
def test_another_experiments_folder_is_refused(tiny):
    out, _ = tiny
    with pytest.raises(OutputError, match="holds another experiment"):
        run_experiment("points", out, seeds=[0], sizes=RunSizes(train_sequences=4), models=["pointpillars"],
                       preprocess=["none"])


def test_a_folder_that_is_not_an_experiment_is_refused(tmp_path):
    (tmp_path / "x").mkdir()
    with pytest.raises(OutputError, match="not an experiment folder"):
        run_experiment("points", tmp_path / "x", seeds=[0], sizes=TINY)


def test_user_data_needs_a_train_and_a_test_split(tmp_path):
    (tmp_path / "mine" / "train").mkdir(parents=True)
    with pytest.raises(FormatError, match=r"no test/ folder; --data expects .*mine/train and .*mine/test"):
        run_experiment("points", tmp_path / "exp", data=tmp_path / "mine", seeds=[0], sizes=TINY)
    assert not (tmp_path / "exp").exists()


def test_user_data_of_the_wrong_kind_is_refused(tmp_path):
    for split in ("train", "test"):
        (tmp_path / "mine" / split / "1" / "info_label").mkdir(parents=True)  # K-Radar layout
    with pytest.raises(FormatError, match="the points experiment needs an edgeradar point dataset"):
        run_experiment("points", tmp_path / "exp", data=tmp_path / "mine", seeds=[0], sizes=TINY)


@pytest.mark.slow
def test_failed_cells_are_named_and_the_others_kept(tiny):
    out, _ = tiny

    def failing_map(fn, items, progress):
        return [fn(items[0]), RuntimeError("worker killed")]

    with pytest.raises(EdgeRadarError, match=r"1 of 2 experiment cells failed \(the others are kept in .*exp; rerun "
                                              r"to retry these\): pointpillars \+ none, seed 1: RuntimeError: worker killed$"):
        _run(out, map_cells=failing_map)


def test_every_failed_cell_is_named(tmp_path):
    def lost_cluster(fn, items, progress):
        return [RuntimeError("node lost") for _ in items]

    seeds = list(range(7))  # more failures than a frame report names
    with pytest.raises(EdgeRadarError) as failed:
        run_experiment("points", tmp_path / "exp", seeds=seeds, sizes=TINY, models=["pointpillars"],
                       preprocess=["none"], map_cells=lost_cluster)
    message = str(failed.value)
    assert message.startswith("7 of 7 experiment cells failed") and "more" not in message
    assert all(f"pointpillars + none, seed {s}: RuntimeError: node lost" in message for s in seeds)
