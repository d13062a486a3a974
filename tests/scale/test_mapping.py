import functools

import pytest

from edgeradar.scale import ItemFailed, ItemsFailedError, map_ordered, raise_failures

from . import items


@pytest.mark.parametrize("workers", [1, 2])
def test_results_come_back_in_input_order(workers):
    info = {}
    assert map_ordered(items.square, range(9), workers=workers, info=info) == [x * x for x in range(9)]
    assert info["engine"] == ("inline" if workers == 1 else "local") and info["workers"] == workers


def test_two_workers_are_two_other_processes():
    import os

    pids = {pid for _, pid in map_ordered(items.pid_of, range(6), workers=2)}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2


@pytest.mark.parametrize("workers", [1, 2])
def test_an_item_that_fails_is_named_and_the_others_are_done(workers):
    results = map_ordered(items.fail_on_three, range(6), workers=workers, name=lambda x: f"frame-{x}")
    assert [r for i, r in enumerate(results) if i != 3] == [0, 1, 4, 16, 25]
    failed = results[3]
    assert isinstance(failed, ItemFailed) and failed.name == "frame-3"
    assert failed.reason == "ValueError: item 3 is corrupt"
    with pytest.raises(ItemsFailedError, match=r"1 of 6 frames failed: frame-3: ValueError: item 3 is corrupt"):
        raise_failures(results, "frames")


def test_a_killed_worker_costs_its_item_which_is_retried(tmp_path):
    info = {}
    results = map_ordered(items.die_once, [(x, str(tmp_path)) for x in range(5)], workers=2, info=info)
    assert results == [0, 10, 20, 30, 40]
    assert (tmp_path / "died-2").exists()  # the worker did die
    assert info["processes_started"] == 3  # the dead one was replaced


def test_an_item_whose_worker_always_dies_is_reported_after_the_retries(tmp_path):
    results = map_ordered(items.always_die, [(x, str(tmp_path)) for x in range(3)], workers=2, retries=1,
                          name=lambda a: f"item-{a[0]}")
    assert results[0] == 0 and results[2] == 2
    assert isinstance(results[1], ItemFailed) and results[1].name == "item-1"
    assert "worker process died 2 times" in results[1].reason


def test_progress_counts_every_item_with_a_rate():
    calls = []
    map_ordered(items.square, range(4), workers=2, progress=lambda n=1, **f: calls.append((n, f)))
    assert [n for n, _ in calls] == [1, 1, 1, 1]
    assert all(f["per_s"] > 0 for _, f in calls) and calls[-1][1]["left_s"] == 0


def test_a_partial_of_a_top_level_function_runs_in_workers():
    fn = functools.partial(pow, 2)
    assert map_ordered(fn, range(5), workers=2) == [1, 2, 4, 8, 16]


def test_the_experiment_cell_mapper_keeps_order_and_puts_a_failed_cell_in_its_place():
    from edgeradar.scale import ScaleOptions
    from edgeradar.scale.cells import CellMapper, engine_record

    map_cells = CellMapper(ScaleOptions(workers=2))
    assert map_cells(items.square, [3, 1, 2], None) == [9, 1, 4]
    assert engine_record(map_cells) == {"engine": "local", "workers": 2}
    results = map_cells(items.fail_on_three, [0, 1, 2, 3], None)
    assert results[:3] == [0, 1, 4] and str(results[3]) == "ValueError: item 3 is corrupt"
    assert engine_record(lambda fn, items, progress: []) == {"engine": "inline", "workers": 1}


def test_each_of_two_workers_gets_its_share_of_the_cores_even_when_fns_module_imports_torch(tmp_path, monkeypatch):
    import os
    import sys

    (tmp_path / "toptorch_items.py").write_text("import torch\n\n\ndef threads(_):\n    return torch.get_num_threads()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import toptorch_items

    assert map_ordered(toptorch_items.threads, range(2), workers=2) == [max(1, os.cpu_count() // 2)] * 2
    sys.modules.pop("toptorch_items", None)


def test_in_this_process_progress_says_which_item_runs_before_it_runs():
    calls = []
    map_ordered(items.square, [2, 3], workers=1, name=lambda v: f"item-{v}",
                progress=lambda n, **fields: calls.append((n, fields.get("now"))))
    assert [c for c in calls if c[0] == 0] == [(0, "item-2"), (0, "item-3")]
    assert calls[0] == (0, "item-2") and calls[1][0] == 1  # announced, then counted


def test_progress_fields_read_as_words():
    from edgeradar._progress import describe_fields

    assert describe_fields({"now": "tensor-rtnh-p3dp-seed0"}) == "running tensor-rtnh-p3dp-seed0"
    assert describe_fields({"per_s": 0.2134, "left_s": 123.4}) == "0.213/s  ~123 s left"
    assert describe_fields({"frames": 3, "left_s": None}) == "frames 3  left_s None"


def test_an_experiment_runs_one_cell_at_a_time_unless_asked():
    from edgeradar.scale import ScaleOptions

    assert ScaleOptions.for_experiment(None, False, None).record() == {"engine": "inline", "workers": 1}
    assert ScaleOptions.for_experiment(2, False, None).record() == {"engine": "local", "workers": 2}
    ray = ScaleOptions.for_experiment(None, True, None)
    assert ray.engine == "ray" and ray.workers is None  # Ray: its CPUs decide
    assert ScaleOptions.from_cli(None, False, None).workers is None  # the other commands: one per core


def test_only_a_ray_cluster_runs_cells_on_other_machines():
    from edgeradar.scale import ScaleOptions
    from edgeradar.scale.cells import CellMapper

    here = [ScaleOptions.for_experiment(None, False, None), ScaleOptions.for_experiment(2, False, None),
            ScaleOptions.for_experiment(None, True, None)]            # one process, a pool, a local Ray instance
    assert [o.one_machine for o in here] == [True, True, True]
    cluster = ScaleOptions.for_experiment(None, False, "ray://head:10001")
    assert not cluster.one_machine and not CellMapper(cluster).one_machine and CellMapper(here[1]).one_machine


def test_a_failure_report_can_name_every_failed_item():
    results = [ItemFailed(i, f"cell-{i}", "worker lost") for i in range(7)]
    with pytest.raises(ItemsFailedError, match=r"7 of 7 cells failed: cell-0: worker lost; .*; cell-4: worker "
                                               r"lost; and 2 more$"):
        raise_failures(results, "cells")
    with pytest.raises(ItemsFailedError, match=r"7 of 7 cells failed: .*cell-5: worker lost; cell-6: worker lost$"):
        raise_failures(results, "cells", shown=None)
