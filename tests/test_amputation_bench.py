"""The amputation bench's parameter overrides: they reach the skill, and a bad one is a parser error."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bench import amputation_eval

BENCH = Path(__file__).resolve().parents[1] / "bench" / "amputation_eval.py"


def _bench(*options: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(BENCH.parents[1])}  # this checkout's packages, not an installed copy
    return subprocess.run([sys.executable, str(BENCH), *options], capture_output=True, text=True, timeout=300, env=env)


def _row(table: str, *label: str) -> list[str]:
    """The numbers of the table row named ``label`` (``all`` alone is the total, ``all full`` the full circles)."""
    for line in table.splitlines():
        words = line.split()
        if words[: len(label)] == list(label) and words[len(label)].isdigit():
            return words[len(label):]
    raise AssertionError(f"no row {' '.join(label)!r} in:\n{table}")


def test_a_threshold_set_on_the_command_line_reaches_the_verdicts() -> None:
    """No joint is seen in 100 views, so every limb of every case is not testable and no full circle is exact."""
    run = _bench("--cases", "6", "--seed", "3", "--set", "min_views=100", "--sets", "none")
    assert run.returncode == 0, run.stderr
    assert "thresholds min_views=100" in run.stdout
    total = _row(run.stdout, "all")
    cases, not_testable = int(total[0]), int(total[5])
    assert (cases, not_testable) == (6, 24)
    assert float(_row(run.stdout, "all", "full")[1]) == 0.0


def test_a_threshold_that_does_not_parse_is_a_parser_error_naming_it(capsys) -> None:
    run = _bench("--cases", "1", "--set", "nope=1")  # the command line itself: exit 2 and the message
    assert run.returncode == 2
    assert "--set 'nope=1'" in run.stderr and "NAME one of" in run.stderr, run.stderr
    for setting, says in (("min_views=2.5", "min_views takes int"), ("method=bayes", "method takes likelihood or thesis"),
                          ("llr_normal", "llr_normal takes float")):  # the same parser, in this process
        with pytest.raises(SystemExit) as exit_:
            amputation_eval._thresholds(argparse.ArgumentParser(), [setting])
        assert exit_.value.code == 2, setting
        stderr = capsys.readouterr().err
        assert f"--set '{setting}'" in stderr and says in stderr, stderr
