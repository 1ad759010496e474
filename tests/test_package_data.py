"""What the installed command needs ships as package data; configs/ holds the copies users edit."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAIRS = [
    ("default_profile.yaml", "configs/default.yaml"),
    ("default_trajectory.yaml", "configs/trajectories/default.yaml"),
]


@pytest.mark.parametrize("packaged, user_copy", PAIRS)
def test_package_data_and_configs_never_drift(packaged: str, user_copy: str) -> None:
    data = resources.files("gaitwalk") / "data" / packaged
    assert data.read_bytes() == (REPO / user_copy).read_bytes()


@pytest.mark.parametrize("name", ["walk.bvh", "walk.glb", "default_profile.yaml", "default_trajectory.yaml"])
def test_runtime_data_is_packaged(name: str) -> None:
    assert (resources.files("gaitwalk") / "data" / name).is_file()
