"""``edgeradar figures``: thin over write_figures; bad input is one line, exit 2, before any work."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ..faults.cli_helpers import assert_one_error_line, run_cli
from .test_figures import png_size, rows_fixture


def test_figures_refuses_a_result_that_is_not_one(tmp_path):
    bad = tmp_path / "rows.json"
    bad.write_text(json.dumps({"table": "tensor"}))
    assert_one_error_line(run_cli("figures", bad, "--out", tmp_path / "figs"), "rows.json", '"rows" list')
    assert not (tmp_path / "figs").exists()


def test_figures_refuses_a_non_empty_out_without_force(tmp_path):
    (tmp_path / "old.png").write_bytes(b"x")
    assert_one_error_line(run_cli("figures", "--out", tmp_path), "not empty", "--force")
    assert (tmp_path / "old.png").read_bytes() == b"x"


@pytest.mark.slow
def test_figures_json_lists_every_png_it_wrote(tmp_path):
    rows = tmp_path / "rows.json"
    rows.write_text(json.dumps({"table": "points", "seeds": [0], "rows": rows_fixture()}))
    ran = run_cli("figures", rows, "--out", tmp_path / "figs", "--seed", "2", "--json")
    assert ran.returncode == 0, ran.stderr
    doc = json.loads(ran.stdout)
    assert doc["skipped"] is None and doc["seed"] == 2 and len(doc["figures"]) == 4
    for p in doc["figures"]:
        png_size(Path(p))
