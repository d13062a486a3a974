"""experiment over 2 workers: the cells' accuracy of a one-process run, in the same order, engine recorded."""

import pytest
import torch

from edgeradar.experiment import RunSizes, run_experiment
from edgeradar.scale import ScaleOptions
from edgeradar.scale.cells import CellMapper

TINY = RunSizes(train_sequences=3, train_frames_per_sequence=2, test_sequences=3, test_frames_per_sequence=2,
                epochs=1, bench_frames=1, bench_warmup=0)
ACCURACY = ("bev_ap", "ap_3d", "ap_adverse", "nds", "params", "macs")  # FPS (and ENS with it) is timed, not compared


def _run(out, **kwargs):
    return run_experiment("points", out, seeds=[0, 1], sizes=TINY, models=["pointpillars"], preprocess=["none"],
                          **kwargs)


@pytest.mark.slow
def test_two_workers_give_the_cells_of_one_process(tmp_path):
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # what each of 2 workers on 2 cores gets: training's float sums depend on it
    try:
        one = _run(tmp_path / "one")
    finally:
        torch.set_num_threads(threads)
    two = _run(tmp_path / "two", map_cells=CellMapper(ScaleOptions(workers=2)))
    (row_one,), (row_two,) = one["rows"], two["rows"]
    assert {k: row_one[k] for k in ACCURACY} == {k: row_two[k] for k in ACCURACY}
    assert [{k: s.get(k) for k in ("seed", "bev_ap", "nds")} for s in row_one["per_seed"]] == \
        [{k: s.get(k) for k in ("seed", "bev_ap", "nds")} for s in row_two["per_seed"]]
    assert (one["engine"], one["workers"], two["engine"], two["workers"]) == ("inline", 1, "local", 2)
    assert "fps_alongside" in two and "fps_alongside" not in one
