"""Shared fixtures (the repository's scenarios, a writer for small scenario files) and the hypothesis profiles."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# Property tests explore new examples on every local run; CI (HYPOTHESIS_PROFILE=ci, set by .ci/run) replays
# one fixed set, so a submission's CI result does not depend on which examples the draw happened to find.
settings.register_profile("ci", derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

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
