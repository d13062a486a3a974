"""The Ray engine on a local instance of 2 CPUs (started once for the module), and the message without Ray."""

import builtins

import pytest

from edgeradar.errors import ConfigError
from edgeradar.scale import ItemFailed, ScaleOptions, map_ordered
from edgeradar.scale.ray_tasks import RAY_MISSING

from . import items


def test_without_ray_the_ray_option_is_one_line_saying_how_to_install_it(monkeypatch):
    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(ConfigError) as err:
        ScaleOptions.from_cli(None, True, None).check_available()
    assert str(err.value) == RAY_MISSING and "pip install 'edgeradar[ray]'" in str(err.value)
    assert "\n" not in str(err.value)
    ScaleOptions.from_cli(2, False, None).check_available()  # everything else works without Ray
    assert map_ordered(items.square, range(3), workers=2) == [0, 1, 4]


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_tasks_give_results_in_input_order(local_ray):
    info = {}
    assert map_ordered(items.square, range(12), ray_address="local", workers=2, info=info) == \
        [x * x for x in range(12)]
    assert info["engine"] == "ray" and info["workers"] == 2


@pytest.mark.slow
def test_ray_reports_a_failed_item_by_name_and_does_the_others(local_ray):
    results = map_ordered(items.fail_on_three, range(5), ray_address="local", name=lambda x: f"frame-{x}")
    assert [r for i, r in enumerate(results) if i != 3] == [0, 1, 4, 16]
    assert results[3] == ItemFailed(3, "frame-3", "ValueError: item 3 is corrupt")


@pytest.mark.slow
def test_ray_retries_an_item_whose_worker_was_killed(local_ray, tmp_path):
    results = map_ordered(items.die_once, [(x, str(tmp_path)) for x in range(4)], ray_address="local")
    assert results == [0, 10, 20, 30] and (tmp_path / "died-2").exists()


def test_the_ray_option_without_ray_is_one_error_line_from_the_command(small_tensor_dataset, tmp_path, monkeypatch):
    import subprocess
    import sys

    hide_ray = ("import sys, builtins; real = builtins.__import__\n"
                "def imp(name, *a, **k):\n"
                "    if name == 'ray' or name.startswith('ray.'): raise ImportError(name)\n"
                "    return real(name, *a, **k)\n"
                "builtins.__import__ = imp\n"
                "from edgeradar.cli import main; sys.argv = ['edgeradar'] + sys.argv[1:]; main()\n")
    proc = subprocess.run([sys.executable, "-c", hide_ray, "preprocess", "tensor", str(small_tensor_dataset),
                           "--out", str(tmp_path / "o"), "--ray"], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.strip() == f"error: {RAY_MISSING}"
    assert not (tmp_path / "o").exists()


def _frame_bytes(out):
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*.npy"))}


@pytest.mark.slow
def test_preprocess_tensor_on_ray_writes_the_bytes_of_a_one_process_run(local_ray, small_tensor_dataset, tmp_path):
    import json

    from edgeradar.preprocess.tensor_runner import preprocess_tensor_dataset

    one = preprocess_tensor_dataset(small_tensor_dataset, tmp_path / "one", "p3dp", with_density=True)
    on_ray = preprocess_tensor_dataset(small_tensor_dataset, tmp_path / "ray", "p3dp", with_density=True,
                                       scale=ScaleOptions(workers=2, ray_address="local"))
    assert len(_frame_bytes(tmp_path / "ray")) == 4
    assert _frame_bytes(tmp_path / "ray") == _frame_bytes(tmp_path / "one")
    assert (on_ray["engine"], on_ray["workers"]) == ("ray", 2) and one["engine"] == "inline"
    a, b = (json.loads((tmp_path / d / "manifest.json").read_text()) for d in ("one", "ray"))
    assert {k for k in a if a[k] != b[k]} == {"engine", "workers"}


@pytest.mark.slow
def test_preprocess_points_on_ray_writes_the_bytes_of_a_one_process_run(local_ray, point_dataset, tmp_path):
    from edgeradar.preprocess.points_runner import preprocess_points_dataset

    preprocess_points_dataset(point_dataset, tmp_path / "one", "mfkde")
    on_ray = preprocess_points_dataset(point_dataset, tmp_path / "ray", "mfkde",
                                       scale=ScaleOptions(workers=2, ray_address="local"))
    assert len(_frame_bytes(tmp_path / "ray")) > 0
    assert _frame_bytes(tmp_path / "ray") == _frame_bytes(tmp_path / "one")
    assert on_ray["engine"] == "ray"
