"""Ctrl-C: exit 130 with one line, the previous output as it was, no temporary left behind.

Before: ``main`` dropped the exit code typer returns in ``standalone_mode=False``, so an
interrupted command (``export --force`` included) exited 0.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest


def _default_sigint() -> None:
    """The child's Ctrl-C as a terminal's: a shell without job control starts background commands
    with SIGINT ignored, which their children (this test's pytest, then the CLI) inherit, and a
    Python started with SIGINT ignored never raises KeyboardInterrupt (seen: CI run with `&`)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt_when(proc: subprocess.Popen, ready, timeout_s: float = 300.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not ready():
        if proc.poll() is not None:
            pytest.fail(f"finished before it could be interrupted: {proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("never got to writing its output")
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)


@pytest.mark.slow  # a real interpreter, interrupted while it writes
def test_ctrl_c_exits_130_with_one_line_and_leaves_the_previous_output(tmp_path):
    out = tmp_path / "ds"
    out.mkdir()
    (out / "previous.txt").write_text("the previous output")
    proc = subprocess.Popen([sys.executable, "-m", "edgeradar.cli", "simulate", "points", "--out", str(out),
                             "--sequences", "50", "--frames", "100", "--force"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    # interrupt once it is writing (its temporary folder holds a frame), not while it imports
    _interrupt_when(proc, lambda: any(p.is_dir() and any(p.rglob("*.bin")) for p in tmp_path.glob(".ds.tmp-*")))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.startswith("error: interrupted") and err.strip().count("\n") == 0, err
    assert sorted(os.listdir(tmp_path)) == ["ds"]  # no temporary left
    assert [p.name for p in out.iterdir()] == ["previous.txt"]
    assert (out / "previous.txt").read_text() == "the previous output"


def test_exit_codes_typer_returns_are_kept(monkeypatch, capsys):
    from edgeradar import cli

    monkeypatch.setattr(cli, "app", lambda **_: cli.INTERRUPTED)
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    assert exit_.value.code == 130
    assert capsys.readouterr().err.startswith("error: interrupted")


def test_ctrl_c_while_a_finished_command_shuts_down_changes_nothing(tmp_path):
    # Seen: `export --force` interrupted after its bundle was written died by SIGINT (exit -2) or printed a
    # KeyboardInterrupt traceback from torch's finalizers. Here the Ctrl-C comes from an exit handler that runs
    # after main's own (registered earlier, so called later), while the interpreter shuts down.
    script = (
        "import atexit, os, signal, sys, time\n"
        "def late_ctrl_c():\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    time.sleep(0.5)\n"
        "atexit.register(late_ctrl_c)\n"
        "from edgeradar import cli\n"
        f"sys.argv = ['edgeradar', 'simulate', 'points', '--out', {str(tmp_path / 'sim')!r}, '--sequences', '1',"
        " '--frames', '1']\n"
        "cli.main()\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "KeyboardInterrupt" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert (tmp_path / "sim" / "manifest.json").is_file()
