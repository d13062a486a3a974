"""The timing environment a benchmark records: the runtime's version and source, its libraries, the machine."""

import json
import os
import platform

import onnxruntime as ort

import edgeradar_runtime
from edgeradar_runtime.environment import PACKAGE_DIR, source_sha256, timing_environment


def test_the_environment_names_the_runtime_its_libraries_and_the_machine():
    env = timing_environment()
    assert env["edgeradar_runtime"] == edgeradar_runtime.__version__ and env["onnxruntime"] == ort.__version__
    assert env["python"] == platform.python_version() and env["cpus"] == os.cpu_count()
    assert env["runtime_source_sha256"] == source_sha256(PACKAGE_DIR) and len(env["runtime_source_sha256"]) == 64
    assert json.loads(json.dumps(env, allow_nan=False)) == env   # strict JSON as it is


def test_the_source_hash_moves_with_any_python_file_of_the_package(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    (tmp_path / "notes.txt").write_text("not code")
    first = source_sha256(tmp_path)
    (tmp_path / "notes.txt").write_text("other")
    assert source_sha256(tmp_path) == first                  # only the Python files count
    (tmp_path / "b.py").write_text("y = 3\n")
    edited = source_sha256(tmp_path)
    assert edited != first
    (tmp_path / "b.py").rename(tmp_path / "c.py")            # the same bytes under another name
    assert source_sha256(tmp_path) not in (first, edited)
