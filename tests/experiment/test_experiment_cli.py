"""``edgeradar experiment``: help, and bad input as one line with exit status 2 before anything runs."""

import pytest
from typer.testing import CliRunner

from edgeradar.cli import app

from ..faults.cli_helpers import run_cli


@pytest.mark.parametrize("table", ["tensor", "points"])
def test_both_commands_have_help(table):
    result = CliRunner().invoke(app, ["experiment", table, "--help"])
    assert result.exit_code == 0
    assert "--seeds" in result.output and "--quick" in result.output and "--figures" in result.output


@pytest.mark.parametrize("args, message", [
    (["points", "--model", "pointnet"], "unknown model 'pointnet'; expected one of"),
    (["tensor", "--model", "mfnet"], "model 'mfnet' is not in the paper's tensor table"),
    (["points", "--preprocess", "p3dp"], "unknown point preprocessing method 'p3dp'"),
    (["tensor", "--seeds", "0"], "--seeds must be >= 1"),
])
def test_bad_names_are_one_line_exit_2(tmp_path, args, message):
    proc = run_cli("experiment", *args, "--out", str(tmp_path / "exp"))
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    assert not (tmp_path / "exp").exists()


def test_data_without_a_test_split_is_refused(tmp_path):
    (tmp_path / "mine" / "train").mkdir(parents=True)
    proc = run_cli("experiment", "tensor", "--data", str(tmp_path / "mine"), "--out", str(tmp_path / "exp"))
    assert proc.returncode == 2
    assert "no test/ folder; --data expects" in proc.stderr
    assert not (tmp_path / "exp").exists()


def test_an_output_inside_the_data_is_refused(tmp_path):
    for split in ("train", "test"):
        (tmp_path / "mine" / split / "1" / "info_label").mkdir(parents=True)
    proc = run_cli("experiment", "tensor", "--data", str(tmp_path / "mine"), "--out", str(tmp_path / "mine" / "exp"))
    assert proc.returncode == 2
    assert "lies inside the input" in proc.stderr


@pytest.mark.parametrize("existing, message", [
    ("file", "exists and is not a folder; choose another --figures"),
    ("full folder", "exists and is not empty; choose another --figures or pass --force"),
])
def test_a_figures_path_the_figures_would_refuse_is_refused_before_the_run(tmp_path, existing, message):
    figures = tmp_path / "figs"
    if existing == "file":
        figures.write_text("not a folder")
    else:
        figures.mkdir()
        (figures / "old.png").write_text("x")
    proc = run_cli("experiment", "points", "--quick", "--out", str(tmp_path / "exp"), "--figures", str(figures))
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and proc.stderr.strip().count("\n") == 0
    assert not (tmp_path / "exp").exists()


@pytest.mark.parametrize("flag, retime", [([], False), (["--retime"], True)])
def test_retime_reaches_the_run(tmp_path, monkeypatch, flag, retime):
    import edgeradar.experiment

    asked = {}

    def capture(table, out, **kwargs):
        asked.update(table=table, retime=kwargs["retime"])
        raise KeyboardInterrupt   # stop before anything runs; the CLI's Ctrl-C path exits 130

    monkeypatch.setattr(edgeradar.experiment, "run_experiment", capture)
    result = CliRunner().invoke(app, ["experiment", "points", "--quick", "--out", str(tmp_path / "exp"), *flag])
    assert asked == {"table": "points", "retime": retime}
    assert "--retime" in CliRunner().invoke(app, ["experiment", "points", "--help"]).output
    assert result.exit_code == 130
