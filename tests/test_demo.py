"""Parts of ``edgeradar demo`` that need no full run (the run itself: tests/test_cli.py::test_demo_json, slow)."""

from __future__ import annotations

from edgeradar.demo import BUILD_C, _c_runtime_step, _screen_line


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
