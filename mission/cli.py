"""The ``triage`` command: one subcommand per module in ``mission.commands``."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from typing import Sequence

from mission import commands


def build_parser() -> argparse.ArgumentParser:
    """Collect every subcommand module so a new command needs no edit here."""
    parser = argparse.ArgumentParser(prog="triage", description="Autonomous casualty triage for ground robots.")
    sub = parser.add_subparsers(dest="command", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse, dispatch, return the exit code (0 done, 2 bad input, 1 failure)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except BrokenPipeError:  # output piped into `head` and closed: not a failure of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
