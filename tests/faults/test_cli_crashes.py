"""Crashes a user meets early: one ``error:`` line naming the file and the problem, exit 2."""

from __future__ import annotations

import re

import pytest
import torch

from edgeradar.errors import CheckpointError
from edgeradar.train.checkpoint import load_checkpoint

from .cli_helpers import assert_one_error_line, run_cli


@pytest.fixture()
def empty_datasets(tmp_path):
    """Sequence folders without frames, in both layouts."""
    kradar = tmp_path / "kradar"
    for sub in ("radar_tesseract", "rdr_polar_3d", "info_label", "info_calib"):
        (kradar / "1" / sub).mkdir(parents=True)
    points = tmp_path / "points"
    (points / "0001" / "radar").mkdir(parents=True)
    (points / "0001" / "poses.txt").write_text("")
    (points / "0001" / "timestamps.txt").write_text("")
    return {"kradar": kradar, "points": points}


@pytest.mark.parametrize("command", [
    ["preprocess", "tensor", "{kradar}", "--out", "{tmp}/o"],
    ["preprocess", "points", "{points}", "--out", "{tmp}/o"],
    ["train", "{points}", "--model", "pointpillars", "--preprocess", "mfkde", "--out", "{tmp}/m.pt"],
    ["train", "{kradar}", "--model", "rtnh", "--preprocess", "p3dp", "--out", "{tmp}/m.pt"],
    ["eval-boxes", "{tmp}", "{points}"],
])
def test_an_empty_dataset_is_one_error_line(empty_datasets, tmp_path, command):
    args = [a.format(tmp=tmp_path, **empty_datasets) for a in command]
    dataset = next(a for a in args if a in map(str, empty_datasets.values()))
    assert_one_error_line(run_cli(*args), dataset, "holds no frames")
    assert not (tmp_path / "o").exists() and not (tmp_path / "m.pt").exists()


@pytest.mark.parametrize("entry, value, message", [
    (("model",), "pointpillars", "'model' is a str; expected a dict"),
    (("model", "features"), "x,y,z", "'model.features' is a str; expected a list"),
    (("preprocess", "params"), [1, 2], "'preprocess.params' is a list; expected a dict"),
    (("preprocess", "kind"), "voxels", "'preprocess.kind' is 'voxels'"),
    (("class",), 3, "'class' is a int; expected a str"),
    (("state_dict", "bias"), [0.0, 1.0], "'state_dict.bias' is a list; expected a tensor"),
    (("postprocess", "score_threshold"), "a", "postprocess: 'score_threshold' is text"),  # was a numpy traceback
    (("postprocess", "pre_nms_max"), 0, "postprocess 'pre_nms_max' is 0; expected at least 1"),
    (("postprocess", "score_threshold"), 2.0, "postprocess 'score_threshold' is 2.0; expected a number from 0 to 1"),
    (("postprocess", "nms_iou"), -0.5, "postprocess 'nms_iou' is -0.5; expected a number from 0 to 1"),
])
def test_checkpoint_entries_of_the_wrong_type_are_one_error_line(tmp_path, entry, value, message):
    ckpt = _valid_looking_checkpoint()
    target = ckpt
    for key in entry[:-1]:
        target = target[key]
    target[entry[-1]] = value
    path = tmp_path / "bad.pt"
    torch.save(ckpt, path)
    with pytest.raises(CheckpointError, match=f"{path}: checkpoint entry:? {message}"):
        load_checkpoint(path)


def test_a_checkpoint_of_the_wrong_types_through_the_cli(tmp_path):
    ckpt = _valid_looking_checkpoint()
    ckpt["model"]["features"] = "x,y,z"
    torch.save(ckpt, tmp_path / "bad.pt")
    assert_one_error_line(run_cli("export", tmp_path / "bad.pt", "--out", tmp_path / "b"), str(tmp_path / "bad.pt"),
                    "'model.features' is a str")


def _valid_looking_checkpoint() -> dict:
    from edgeradar.train.checkpoint import FORMAT, FORMAT_VERSION

    return {"format": FORMAT, "format_version": FORMAT_VERSION,
            "model": {"name": "pointpillars", "config": {}, "features": ["x"], "grid": {}, "roi": {},
                      "feature_stats": {}, "bev_shape": [1, 1], "anchors": {}},
            "preprocess": {"kind": "points", "method": "none", "params": {}, "with_density": False,
                           "features": ["x"]},
            "class": "Car", "head": {}, "training": {},
            "postprocess": {"score_threshold": 0.1, "nms_iou": 0.1, "pre_nms_max": 256, "post_nms_max": 64},
            "state_dict": {"weight": torch.zeros(2)}}


@pytest.mark.parametrize("content, reason", [(b"hi\n", "not a torch file"), (b"", "not a torch file"),
                                             (b"PK\x03\x04garbage", "not a ZIP archive")])
def test_an_unreadable_checkpoint_says_why_in_words(tmp_path, content, reason):
    path = tmp_path / "f.txt"
    path.write_bytes(content)
    proc = run_cli("export", path, "--out", tmp_path / "b")
    assert_one_error_line(proc, "not a readable checkpoint", reason)
    assert not re.search(r"[:'\d]\s*$", proc.stderr), proc.stderr  # no bare key or cut-off fragment at the end
