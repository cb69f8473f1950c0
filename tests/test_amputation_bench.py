"""The amputation bench's threshold overrides: they reach the skill, and a bad one is a parser error."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "bench" / "amputation_eval.py"


def _bench(*options: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(BENCH), *options], capture_output=True, text=True, timeout=300)


def test_a_threshold_set_on_the_command_line_reaches_the_verdicts() -> None:
    """No joint is seen in 100 views, so every limb of every case is not testable and no full circle is exact."""
    run = _bench("--cases", "6", "--seed", "3", "--set", "min_views=100")
    assert run.returncode == 0, run.stderr
    assert "thresholds min_views=100" in run.stdout
    total = next(line.split() for line in run.stdout.splitlines() if line.startswith("all ") and len(line.split()) == 9)
    cases, not_testable = int(total[1]), int(total[6])
    assert (cases, not_testable) == (6, 24)
    full = next(line.split() for line in run.stdout.splitlines() if line.startswith("all      full"))
    assert float(full[3]) == 0.0


def test_a_threshold_that_does_not_parse_is_a_parser_error_naming_it() -> None:
    for setting, says in (("nope=1", "NAME one of"), ("min_views=2.5", "min_views takes int"),
                          ("intact_chord=0.9", "intact_chord takes A,B"), ("short_reach", "short_reach takes float")):
        run = _bench("--cases", "1", "--set", setting)
        assert run.returncode == 2, setting
        assert f"--set '{setting}'" in run.stderr and says in run.stderr, run.stderr
