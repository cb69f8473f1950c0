"""Shared fixtures (the repository's scenarios, a writer for small scenario files, one headless demo run per
session) and the hypothesis profiles."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import runpy
import sys
from pathlib import Path

# The CPU code paths the frozen sets were checksummed with (bench/frozen_cpu.py says why), pinned before anything
# imports numpy; a user's own run may set them otherwise.
runpy.run_path(str(Path(__file__).resolve().parents[1] / "bench" / "frozen_cpu.py"))
if "numpy" in sys.modules:  # a plugin loaded it first: the pin may not hold, and frozen checksums may drift
    import warnings

    warnings.warn("numpy was imported before tests/conftest.py could pin its CPU code paths (OPENBLAS_CORETYPE, "
                  "NPY_DISABLE_CPU_FEATURES)")

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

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


@dataclasses.dataclass(frozen=True)
class DemoRun:
    """The files and the printed lines of one ``triage run scenarios/demo.yaml --headless`` (read them, never
    write them: every test of the session that asks for the demo run gets these same files)."""

    journal: Path
    report: Path
    stdout: str


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory) -> DemoRun:
    """One real headless demo run (one casualty, ~2 simulated minutes, every skill), made once per session in
    this process (as ``triage run`` makes it: ``mission.cli.main``): the debrief page, the replay, the
    determinism check (which makes its second run in this same process, as it always did) and the field and
    loopback runs' reference all read this one run instead of each making its own."""
    from mission.cli import main

    root = tmp_path_factory.mktemp("demo_run")
    journal, report = root / "run.jsonl", root / "out.json"
    printed, errors = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(errors):
        code = main(["run", str(REPO / "scenarios" / "demo.yaml"), "--headless", "--journal", str(journal),
                     "--report", str(report)])
    assert code == 0, errors.getvalue()[-2000:]
    return DemoRun(journal=journal, report=report, stdout=printed.getvalue())
