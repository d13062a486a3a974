import pytest
import torch

from edgeradar_runtime.boxes import iou_bev

from edgeradar.errors import CheckpointError
from edgeradar.models import GridConfig
from edgeradar.predict import Predictor
from edgeradar.train import TrainConfig, load_checkpoint, train
from edgeradar.train.checkpoint import save_checkpoint
from edgeradar.train.data import load_samples, preprocess_spec

pytestmark = pytest.mark.slow  # trains, exports or simulates many frames

class Code:  # a checkpoint holding code must not load
    pass


SMALL = {"pfn_channels": 32, "channels": [32, 64, 64], "layers": [1, 2, 2], "upsample_channels": 32}


@pytest.fixture(scope="module")
def trained(point_dataset, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("train")
    out = tmp / "pp.pt"
    result = train("pointpillars", point_dataset, out, preprocess="mfkde", model_config=SMALL,
                   grid=GridConfig(max_pillars=3000), config=TrainConfig(epochs=50, batch_size=4, lr=3e-3),
                   cache_dir=tmp / "cache")
    return out, result, tmp


def test_a_small_model_learns_its_training_boxes(trained, point_dataset):
    out, result, tmp = trained
    hist = result["history"]
    assert result["steps"] >= 200
    assert hist[-1]["loss"] < 0.15 * hist[0]["first_loss"]
    predictor = Predictor(out)
    samples = load_samples(point_dataset, preprocess_spec("mfkde"), tmp / "cache")
    found = total = 0
    for s in samples:
        det = predictor.detect(s.points)
        keep = det.scores >= 0.3
        total += len(s.boxes)
        if len(s.boxes) and keep.any():
            found += int((iou_bev(s.boxes, det.boxes[keep]).max(axis=1) >= 0.3).sum())
    assert total > 20
    assert found / total >= 0.8, (found, total)


def test_checkpoint_is_data_and_carries_everything(trained):
    out, result, _ = trained
    ckpt = torch.load(out, weights_only=True)
    assert ckpt["format"] == "edgeradar-checkpoint" and ckpt["format_version"] == 1
    assert ckpt["model"]["name"] == "pointpillars" and ckpt["model"]["config"]["pfn_channels"] == 32
    assert ckpt["model"]["features"] == ["x", "y", "z", "v_r", "rcs", "rho", "dt"]
    assert ckpt["preprocess"]["method"] == "mfkde" and ckpt["preprocess"]["params"]["bandwidth_m"] == 0.5
    assert ckpt["class"] == "Car" and ckpt["model"]["grid"]["max_pillars"] == 3000
    assert ckpt["training"]["frames"] == 16 and ckpt["training"]["seed"] == 0
    assert "edgeradar_version" in ckpt and len(ckpt["training"]["history"]) == 50


def test_checkpoint_errors(trained, tmp_path):
    out, _, _ = trained
    with pytest.raises(CheckpointError, match="checkpoint not found"):
        load_checkpoint(tmp_path / "none.pt")
    (tmp_path / "junk.pt").write_bytes(b"\x00garbage" * 100)
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_checkpoint(tmp_path / "junk.pt")
    torch.save({"weights": torch.zeros(3)}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="not an edgeradar checkpoint"):
        load_checkpoint(tmp_path / "other.pt")
    ckpt = torch.load(out, weights_only=True)
    ckpt["format_version"] = 99
    torch.save(ckpt, tmp_path / "future.pt")
    with pytest.raises(CheckpointError, match="format version 99"):
        load_checkpoint(tmp_path / "future.pt")
    ckpt = torch.load(out, weights_only=True)
    ckpt["model"]["name"] = "yolo"
    for k in ("format", "format_version", "edgeradar_version", "torch_version"):
        ckpt.pop(k)
    save_checkpoint(tmp_path / "unknown.pt", ckpt)
    with pytest.raises(CheckpointError, match="unknown model 'yolo'; known: pointpillars"):
        load_checkpoint(tmp_path / "unknown.pt")
    torch.save({"format": "edgeradar-checkpoint", "x": Code()}, tmp_path / "code.pt")
    with pytest.raises(CheckpointError, match="holds code"):
        load_checkpoint(tmp_path / "code.pt")


def _short(point_dataset, out, cache, **kw):
    cfg = dict(epochs=2, batch_size=4, lr=3e-3, seed=7)
    cfg.update(kw)
    return train("radarpillars", point_dataset, out, preprocess="align", model_config={"channels": 16, "embed": 16,
                 "layers": [1, 1, 1]}, grid=GridConfig(max_pillars=2000), config=TrainConfig(**cfg), cache_dir=cache)


def test_same_seed_same_weights_and_resume_continues_exactly(point_dataset, tmp_path):
    _short(point_dataset, tmp_path / "a.pt", tmp_path / "c")
    _short(point_dataset, tmp_path / "b.pt", tmp_path / "c")
    a, b = (torch.load(tmp_path / f"{n}.pt", weights_only=True)["state_dict"] for n in "ab")
    assert all(torch.equal(a[k], b[k]) for k in a)
    _short(point_dataset, tmp_path / "r.pt", tmp_path / "c", max_steps=4)  # interrupted after epoch 1 (4 steps)
    assert torch.load(tmp_path / "r.pt", weights_only=True)["training"]["epochs_done"] == 1
    # resuming the interrupted run gives the same weights as two epochs in one go
    train("radarpillars", point_dataset, tmp_path / "r.pt", preprocess="align",
          grid=GridConfig(max_pillars=2000), config=TrainConfig(epochs=2, batch_size=4, lr=3e-3, seed=7),
          cache_dir=tmp_path / "c", resume=True)
    r = torch.load(tmp_path / "r.pt", weights_only=True)
    assert r["training"]["epochs_done"] == 2
    assert all(torch.allclose(a[k].float(), r["state_dict"][k].float(), atol=1e-6) for k in a)


def test_resuming_a_checkpoint_of_another_revision_is_refused(checkpoint_for, export_data, tmp_path):
    from tests.conftest import SMALL as SMALL_MODELS

    ckpt = torch.load(checkpoint_for("rtnh", "p3dp"), weights_only=True)
    ckpt["model"]["revision"] = 1  # RTNH-style's dense revision
    for k in ("format", "format_version", "edgeradar_version", "torch_version"):
        ckpt.pop(k)
    old = tmp_path / "old.pt"
    save_checkpoint(old, ckpt)
    before = old.read_bytes()
    with pytest.raises(CheckpointError, match=r"old.pt: model 'rtnh' is revision 1; this edgeradar builds revision 2 "
                                              r"\(sparse 3-D convolutions.*retrain it"):
        train("rtnh", export_data / "tensor", old, preprocess="p3dp", model_config=SMALL_MODELS["rtnh"],
              grid=GridConfig(max_pillars=1500), config=TrainConfig(epochs=2, batch_size=2),
              cache_dir=tmp_path / "cache", resume=True)
    assert old.read_bytes() == before  # the refused checkpoint is left as it was
