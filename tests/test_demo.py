"""Parts of ``edgeradar demo`` that need no full run (the run itself: tests/test_cli.py::test_demo_json, slow)."""

from __future__ import annotations

import numpy as np
import pytest

from edgeradar.demo import BUILD_C, _c_example_step, _c_runtime_step, _screen_line
from edgeradar_runtime.example_program import ExampleProgramError, parse_output, run_program, write_point_frames


def test_c_step_without_the_library_says_so_and_how_to_build_it(tmp_path, monkeypatch):
    monkeypatch.setenv("EDGERADAR_LIB", str(tmp_path / "absent" / "libedgeradar.so"))
    step = _c_runtime_step(tmp_path / "bundle", [], [])
    assert step["available"] is False
    assert step["library"] == str(tmp_path / "absent" / "libedgeradar.so")
    assert "is not a file" in step["reason"] and step["build"] == BUILD_C
    assert BUILD_C.startswith("make -C runtime")


def test_screen_line_names_the_failed_rules_only():
    rules = [{"passed": True, "reason": "fps 553 >= 10"}, {"passed": False, "reason": "bev_ap 12 < 30"},
             {"passed": None, "reason": "memory_mb: not checked (unknown)"}]
    assert _screen_line({"rules": rules}) == "fail: bev_ap 12 < 30"
    assert _screen_line({"rules": rules[2:]}) == "undecided: memory_mb: not checked (unknown)"
    assert _screen_line({"rules": rules[:1]}) == "pass"


def test_example_step_without_the_program_says_so_and_how_to_build_it(tmp_path, monkeypatch):
    monkeypatch.setenv("EDGERADAR_LIB", str(tmp_path / "absent" / "libedgeradar.so"))
    step = _c_example_step(tmp_path, tmp_path / "bundle", [], [])
    assert step == {"step": "C example program on the same sequence", "program": str(tmp_path / "absent" / "er_detect"),
                    "available": False, "reason": f"{tmp_path / 'absent' / 'er_detect'} is not built", "build": BUILD_C}


def test_run_program_names_a_missing_program(tmp_path):
    with pytest.raises(ExampleProgramError, match="er_detect: the C example is not built"):
        run_program(tmp_path / "bundle", tmp_path / "frames.txt", program=tmp_path / "er_detect")


def test_run_program_reports_the_programs_error_line(tmp_path):
    fake = tmp_path / "er_detect"
    fake.write_text("#!/bin/sh\necho 'error: bundle: no manifest.json' >&2\nexit 2\n")
    fake.chmod(0o755)
    with pytest.raises(ExampleProgramError, match="error: bundle: no manifest.json"):
        run_program(tmp_path / "bundle", tmp_path / "frames.txt", program=fake)


def test_parse_output_reads_boxes_per_frame_and_refuses_other_text():
    frames = parse_output("frame 0 boxes 1\n1 2 3 4 5 6 0.5 0.1 0.2 0.9 0\nframe 1 boxes 0\n")
    assert [f.shape for f in frames] == [(1, 11), (0, 11)]
    assert frames[0][0, 9] == pytest.approx(0.9)
    with pytest.raises(ExampleProgramError, match="line 1: expected 'frame 0 boxes N'"):
        parse_output("hello\n")


def test_point_frames_file_round_trips_the_numbers(tmp_path):
    points = np.array([[1.5, -2.25, 0.1, 3.0, -0.7]], dtype=np.float32)
    pose = np.eye(4)
    pose[0, 3] = 12.345678901234
    path = write_point_frames(tmp_path / "f.txt", [(points, pose, 0.1), (points[:0], pose, 0.2)], reset_after=0)
    lines = path.read_text().splitlines()
    assert lines[1] == "frame 0.1 1" and lines[4] == "reset" and lines[5] == "frame 0.2 0"
    assert float(lines[2].split()[3]) == pose[0, 3]
    assert np.array(lines[3].split(), dtype=np.float32).tolist() == points[0].tolist()
