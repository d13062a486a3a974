"""Shared fixtures: small simulated datasets (made once per session) and the real fixture files."""

from __future__ import annotations

from pathlib import Path

import pytest

FIXTURES = Path(__file__).parent / "fixtures"
SMALL_SHAPE = (16, 64, 27, 9)  # K-Radar's extents on fewer bins


@pytest.fixture(scope="session")
def fixtures() -> Path:
    return FIXTURES


@pytest.fixture(scope="session")
def small_tensor_dataset(tmp_path_factory) -> Path:
    from edgeradar.sim import simulate_tensor_dataset

    out = tmp_path_factory.mktemp("sim") / "kradar_small"
    simulate_tensor_dataset(out, sequences=2, frames=2, seed=3, shape=SMALL_SHAPE)
    return out


@pytest.fixture(scope="session")
def point_dataset(tmp_path_factory) -> Path:
    from edgeradar.sim import simulate_points_dataset

    out = tmp_path_factory.mktemp("sim") / "points"
    simulate_points_dataset(out, sequences=2, frames=8, seed=5)
    return out
