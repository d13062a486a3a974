"""The defaults the CLI's help states for config-backed options are the configs' defaults.

The options default to ``None`` (the config decides; the CLI does not import torch to learn
its value), so the help repeats the value in words; this test keeps the two from drifting.
"""

from __future__ import annotations

import re

import pytest
import typer
import typer.main

from edgeradar.cli import app
from edgeradar.experiment.spec import FULL_SEEDS, QUICK_SEEDS
from edgeradar.export.calibration import DEFAULT_CALIBRATION_FRAMES
from edgeradar.preprocess.align import ALIGNED_FRAMES
from edgeradar.preprocess.cfar import CFARConfig
from edgeradar.preprocess.doppdrive import DoppDriveConfig
from edgeradar.preprocess.mfkde import MFKDEConfig
from edgeradar.preprocess.p3dp import P3DPConfig
from edgeradar.preprocess.percentile import PercentileConfig

STATED = {  # (command path, option) -> the default it stands for
    (("preprocess", "tensor"), "--k-percent"): P3DPConfig().k_percent,
    (("preprocess", "tensor"), "--keep"): P3DPConfig().keep,
    (("preprocess", "tensor"), "--sigma1"): P3DPConfig().sigma1_cells,
    (("preprocess", "tensor"), "--sigma2"): P3DPConfig().sigma2_cells,
    (("preprocess", "tensor"), "--domain"): P3DPConfig().domain,
    (("preprocess", "tensor"), "--percent"): PercentileConfig().percent,
    (("preprocess", "tensor"), "--guard"): CFARConfig().guard_cells,
    (("preprocess", "tensor"), "--train"): CFARConfig().train_cells,
    (("preprocess", "tensor"), "--pfa"): CFARConfig().pfa,
    (("preprocess", "points"), "--history-frames"): ALIGNED_FRAMES,
    (("preprocess", "points"), "--bandwidth"): MFKDEConfig().bandwidth_m,
    (("preprocess", "points"), "--tolerance"): DoppDriveConfig().tangential_tolerance_m,
    (("export",), "--calibration-frames"): DEFAULT_CALIBRATION_FRAMES,
    (("experiment", "tensor"), "--seeds"): FULL_SEEDS,
}


def _option_help(path: tuple[str, ...], flag: str) -> str:
    command = typer.main.get_command(app)
    ctx = typer.Context(command)
    for name in path:
        command = command.get_command(ctx, name)
    (param,) = [p for p in command.params if flag in p.opts]
    return param.help


def _parse(text: str, like):
    if isinstance(like, tuple):
        return tuple(type(like[0])(v) for v in text.split(","))
    return type(like)(text) if isinstance(like, str) else float(text)


@pytest.mark.parametrize("path, flag", list(STATED), ids=[f"{' '.join(p)} {f}" for p, f in STATED])
def test_help_states_the_configs_default(path, flag):
    text = _option_help(path, flag)
    match = re.search(r"\(default ([^;)]+)[;)]", text)
    assert match, f"{flag}: no '(default ...)' in {text!r}"
    want = STATED[(path, flag)]
    assert _parse(match.group(1), want) == (want if isinstance(want, (str, tuple)) else pytest.approx(float(want)))


def test_help_shows_the_stated_defaults():
    # rich reads '[default 10]' as markup and drops it; '(default 10)' reaches the user
    from typer.testing import CliRunner

    result = CliRunner().invoke(app, ["preprocess", "tensor", "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    assert "(default 10)" in result.output and "(default 2,2,2)" in result.output


def test_seeds_help_states_the_quick_runs_seeds_too():
    assert f"with --quick {QUICK_SEEDS}" in _option_help(("experiment", "tensor"), "--seeds")
