"""A cell's cache folder without training: reading a finished cell back, adopting a folder named by the old hash."""

import dataclasses
import hashlib
import json

from edgeradar import __version__
from edgeradar.experiment import QUICK_SIZES
from edgeradar.experiment.cells import CELL_FILE, _stage, adopt_legacy_folder, cell_folder, read_cell
from edgeradar.experiment.spec import EARLIER_BENCH_SIZES, CellSpec
from edgeradar.models.registry import MODELS
from edgeradar_runtime import timing_environment


def _spec(**changes):
    spec = CellSpec.build("points", "pointpillars", "mfkde", 0, QUICK_SIZES["points"], "/d/train", "/d/test", "abc")
    return dataclasses.replace(spec, **changes)


def _finished(work_dir, spec, name=None, timed_with="here"):
    """A finished cell's folder; ``timed_with`` "here": timed by this runtime on this machine."""
    folder = work_dir / "cells" / (name or spec.folder_name())
    folder.mkdir(parents=True, exist_ok=True)
    timed_with = timing_environment() if timed_with == "here" else timed_with
    (folder / CELL_FILE).write_text(json.dumps({"spec": spec.to_dict(), "folder": str(folder), "bev_ap": 12.5,
                                                "timed_with": timed_with if spec.measure else None}))
    return folder


def _old_name(spec):
    return spec.legacy_folder_name()


def test_the_old_hash_is_the_one_cells_were_named_by_before():
    spec = _spec()
    # config_hash as it was written before the benchmark's sizes left it (389398e): every field, the version,
    # the model's revision past its first
    fields = {**spec.to_dict(), "edgeradar_version": __version__}
    if MODELS.get(spec.model).revision != 1:
        fields["model_revision"] = MODELS.get(spec.model).revision
    assert spec.legacy_config_hash() == hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]


def test_a_finished_cell_is_read_back_and_other_sizes_only_matter_where_it_times(tmp_path):
    spec = _spec()
    _finished(tmp_path, spec)
    assert read_cell(spec, tmp_path)["bev_ap"] == 12.5
    other_sizes = dataclasses.replace(spec, bench_frames=spec.bench_frames + 3)
    assert read_cell(other_sizes, tmp_path) is None  # it times its bundle: timed again at the new sizes
    unmeasured = dataclasses.replace(spec, measure=False)
    _finished(tmp_path, unmeasured)
    assert read_cell(dataclasses.replace(unmeasured, bench_warmup=7), tmp_path)["bev_ap"] == 12.5
    assert read_cell(unmeasured, tmp_path, retime=True)["bev_ap"] == 12.5  # it times nothing to time again


def test_a_finished_cell_timed_by_another_runtime_or_asked_to_retime_is_timed_again(tmp_path):
    spec = _spec()
    _finished(tmp_path, spec)
    assert read_cell(spec, tmp_path)["bev_ap"] == 12.5
    assert read_cell(spec, tmp_path, retime=True) is None
    here = timing_environment()
    another_machine = {**here, "cpus": here["cpus"] + 1, "cpu_model": "not this cpu"}
    for other in ({**here, "runtime_source_sha256": "0" * 64}, another_machine,
                  None):   # another runtime's source, another machine, a version that recorded nothing
        _finished(tmp_path, spec, timed_with=other)
        assert read_cell(spec, tmp_path) is None, other
    # a cluster's cells run on any node: there only the software must be this process's
    assert read_cell(spec, tmp_path, one_machine=False) is None                       # recorded nothing
    _finished(tmp_path, spec, timed_with=another_machine)
    assert read_cell(spec, tmp_path, one_machine=False)["bev_ap"] == 12.5
    _finished(tmp_path, spec, timed_with={**another_machine, "onnxruntime": "0.0.1"})
    assert read_cell(spec, tmp_path, one_machine=False) is None


def test_a_cell_json_that_is_not_this_cells_is_not_read_back(tmp_path):
    spec = _spec()
    folder = cell_folder(spec, tmp_path)
    folder.mkdir(parents=True)
    for text in ('{"spec": [1]}', '{"spec": {"table": "points"}}', "[1, 2]", "{not json"):
        (folder / CELL_FILE).write_text(text)
        assert read_cell(spec, tmp_path) is None, text
    (folder / CELL_FILE).write_bytes(b"\xff\xfe not utf-8")
    assert read_cell(spec, tmp_path) is None
    (folder / CELL_FILE).write_text(json.dumps({"spec": _spec(epochs=99).to_dict()}))  # same folder, another cell
    assert read_cell(spec, tmp_path) is None


def test_a_finished_folder_of_the_old_hash_is_adopted_and_its_record_renamed(tmp_path):
    spec = _spec()
    earlier = dataclasses.replace(spec, bench_frames=3, bench_warmup=1)  # timed at other sizes then
    old = _finished(tmp_path, earlier, _old_name(earlier))
    assert adopt_legacy_folder(spec, tmp_path) == cell_folder(spec, tmp_path)
    assert not old.exists()
    record = json.loads((cell_folder(spec, tmp_path) / CELL_FILE).read_text())
    assert record["folder"] == str(cell_folder(spec, tmp_path)) and record["config_hash"] == spec.config_hash()
    assert record["bev_ap"] == 12.5 and read_cell(spec, tmp_path) is None  # adopted, to be timed again
    assert adopt_legacy_folder(spec, tmp_path) is None  # the current folder exists: nothing to adopt


def test_the_old_folder_at_the_cells_own_sizes_is_preferred(tmp_path):
    spec = _spec()
    earlier = dataclasses.replace(spec, bench_frames=3, bench_warmup=1)
    _finished(tmp_path, earlier, _old_name(earlier))
    same = _finished(tmp_path, spec, _old_name(spec))
    (same / "marker").write_text("")
    adopt_legacy_folder(spec, tmp_path)
    assert (cell_folder(spec, tmp_path) / "marker").exists()
    assert read_cell(spec, tmp_path)["bev_ap"] == 12.5  # read back: nothing to train or time


def test_an_interrupted_folder_of_an_earlier_default_size_is_adopted(tmp_path):
    spec = _spec()
    frames, warmup = EARLIER_BENCH_SIZES[0]
    old = tmp_path / "cells" / _old_name(dataclasses.replace(spec, bench_frames=frames, bench_warmup=warmup))
    old.mkdir(parents=True)
    (old / "model.pt").write_text("a checkpoint half way")
    assert adopt_legacy_folder(spec, tmp_path) == cell_folder(spec, tmp_path)
    assert (cell_folder(spec, tmp_path) / "model.pt").read_text() == "a checkpoint half way"


def test_another_cells_folder_is_never_adopted(tmp_path):
    spec = _spec()
    other = _spec(epochs=99)
    _finished(tmp_path, other, _old_name(other))  # same table, row and seed; trained otherwise
    odd = tmp_path / "cells" / (spec.folder_prefix() + "0123456789abcdef")  # a name no hash of this cell gives
    odd.mkdir()
    assert adopt_legacy_folder(spec, tmp_path) is None
    assert not cell_folder(spec, tmp_path).exists() and odd.exists()


def test_a_stage_is_read_back_only_while_still_valid(tmp_path):
    path = tmp_path / "bench.json"
    assert _stage(path, lambda: {"frames": 3}) == ({"frames": 3}, True)
    assert _stage(path, lambda: {"frames": 9}) == ({"frames": 3}, False)  # written before: read back
    assert _stage(path, lambda: {"frames": 9}, lambda held: held.get("frames") == 9) == ({"frames": 9}, True)
    path.write_text("[1, 2]")  # not a stage's object (a foreign file): computed again, never trusted
    assert _stage(path, lambda: {"frames": 4}) == ({"frames": 4}, True)
