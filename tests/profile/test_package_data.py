"""The shipped targets travel with the package: a built wheel holds profiles/*.toml as edgeradar/profile/profiles."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_wheel_ships_the_target_profiles(tmp_path):
    src = tmp_path / "src"  # a copy, so the build leaves nothing in the repository
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for name in ("edgeradar", "export", "profiles"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
                           "-w", str(tmp_path), str(src)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (wheel,) = tmp_path.glob("edgeradar-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {p.name for p in (ROOT / "profiles").glob("*.toml")}
    assert shipped >= {"rtx3090.toml", "cpu-here.toml"}
    assert {f"edgeradar/profile/profiles/{n}" for n in shipped} <= names
    assert "edgeradar/profile/targets.py" in names
    # every package of the source tree travels (pyproject lists them one by one)
    packages = {f"edgeradar/{init.parent.relative_to(ROOT / 'edgeradar').as_posix()}/__init__.py"
                for init in (ROOT / "edgeradar").rglob("__init__.py") if init.parent != ROOT / "edgeradar"}
    assert packages, "no subpackages found"
    assert sorted(packages - names) == []
