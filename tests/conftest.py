"""Shared fixtures: paths to the repository's scenarios and a writer for small scenario files."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def scenario_dir() -> Path:
    """The repository's scenarios folder."""
    return REPO / "scenarios"


@pytest.fixture
def write_scenario(tmp_path):
    """Write YAML text to a file in tmp_path and return its path as a string."""
    def write(text: str, name: str = "scenario.yaml") -> str:
        path = tmp_path / name
        path.write_text(text)
        return str(path)
    return write
