"""The timing environment a benchmark records: the runtime's version and source, its libraries, the machine."""

import json
import os
import platform

import numpy as np
import onnxruntime as ort

import edgeradar_runtime
from edgeradar_runtime import same_environment, timing_environment
from edgeradar_runtime.environment import MACHINE_KEYS, PACKAGE_DIR, SOFTWARE_KEYS, cpu_model, source_sha256


def test_the_environment_names_the_runtime_its_libraries_and_the_machine():
    env = timing_environment()
    assert tuple(env) == SOFTWARE_KEYS + MACHINE_KEYS   # the keys docs/runtime.md lists, in its order
    assert env["edgeradar_runtime"] == edgeradar_runtime.__version__ and env["onnxruntime"] == ort.__version__
    assert env["numpy"] == np.__version__ and env["python"] == platform.python_version()
    assert env["platform"] == platform.platform() and env["cpus"] == os.cpu_count() and env["cpu_model"] == cpu_model()
    assert env["runtime_source_sha256"] == source_sha256(PACKAGE_DIR) and len(env["runtime_source_sha256"]) == 64
    assert json.loads(json.dumps(env, allow_nan=False)) == env   # strict JSON as it is


def test_the_source_hash_moves_with_any_module_of_the_package(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    (tmp_path / "notes.txt").write_text("not code")
    first = source_sha256(tmp_path)
    (tmp_path / "notes.txt").write_text("other")
    assert source_sha256(tmp_path) == first                  # only the modules count
    (tmp_path / "b.py").write_text("y = 3\n")
    edited = source_sha256(tmp_path)
    assert edited != first
    (tmp_path / "b.py").rename(tmp_path / "c.py")            # the same bytes under another name
    assert source_sha256(tmp_path) not in (first, edited)


def test_editor_files_and_folders_named_like_modules_are_not_read(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    alone = source_sha256(tmp_path)
    (tmp_path / ".#a.py").symlink_to(tmp_path / "gone")      # an editor's lock file: a dangling link
    (tmp_path / "pkg.py").mkdir()
    assert source_sha256(tmp_path) == alone
    assert source_sha256(tmp_path / "pkg.py") is None       # no modules (a zipped install): no hash, not a constant


def test_same_environment_compares_the_software_and_with_machine_the_machine():
    here = timing_environment()
    assert same_environment(dict(here)) and same_environment(dict(here), machine=False)
    elsewhere = {**here, "cpus": here["cpus"] + 1, "cpu_model": "not this cpu"}
    assert not same_environment(elsewhere) and same_environment(elsewhere, machine=False)
    for key in SOFTWARE_KEYS:
        assert not same_environment({**here, key: "other"}, machine=False), key
    for recorded in (None, [], {}):                           # recorded nothing, or nothing usable
        assert not same_environment(recorded) and not same_environment(recorded, machine=False)
