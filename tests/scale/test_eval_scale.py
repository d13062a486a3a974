"""eval over workers: the same predictions and scores as one process, in the dataset's order."""

import pytest
import torch

from edgeradar.eval.model_eval import evaluate_checkpoint
from edgeradar.scale import ScaleOptions

SCORES = ("bev_ap", "ap_3d", "nds", "nds_parts", "frames", "gt_boxes", "predictions", "by_weather", "adverse")


@pytest.mark.parametrize("model,method,data", [("pointpillars", "p3dp", "tensor"),
                                               ("pointpillars", "mfkde", "points")])
def test_two_workers_give_the_scores_and_predictions_of_one_process(checkpoint_for, export_data, tmp_path,
                                                                     model, method, data):
    from edgeradar.train.checkpoint import load_checkpoint, save_checkpoint

    ckpt = load_checkpoint(checkpoint_for(model, method))
    ckpt["postprocess"]["score_threshold"] = 0.0  # a barely trained model: keep its boxes, so they are compared
    save_checkpoint(tmp_path / "low.pt", ckpt)
    ckpt = tmp_path / "low.pt"
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # what each of 2 workers on 2 cores gets (local_pool): the detector's float sums
    try:                      # depend on the intra-op thread count, not on the engine
        one = evaluate_checkpoint(ckpt, export_data / data, save_predictions=tmp_path / "one")
    finally:
        torch.set_num_threads(threads)
    two = evaluate_checkpoint(ckpt, export_data / data, save_predictions=tmp_path / "two",
                              scale=ScaleOptions(workers=2))
    assert {k: one[k] for k in SCORES} == {k: two[k] for k in SCORES} and one["predictions"] > 0
    files = sorted(p.relative_to(tmp_path / "one") for p in (tmp_path / "one").rglob("*.txt"))
    assert files and all((tmp_path / "one" / f).read_bytes() == (tmp_path / "two" / f).read_bytes() for f in files)
    assert (one["engine"], one["workers"], two["engine"], two["workers"]) == ("inline", 1, "local", 2)
