"""``triage run SCENARIO``: run a simulated mission end to end, with the live operator view or headless.

The simulator is a backend like any other: this command finds it by name, so the mission imports nothing
of it. SIGINT and SIGTERM stop the run safely (reports flushed, files written, exit 0).
"""

from __future__ import annotations

import argparse
import functools
import sys

from hardware.clock import WallClock
from mission.backends import BackendError, load_backend
from mission.scenario_schema import ScenarioError, check_size
from mission.outputs import DEFAULT_RUN_SPEED, MissionOutputs, verdict
from mission.overrides import OverrideError, one_value_each, parse_set
from mission.loop import StopRequest
from mission.keys import quit_key
from mission.reporting.session import ReportSession, SessionError, add_server_arguments, options_from_args
from mission.signals import stop_on_signals


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``run`` subcommand."""
    p = sub.add_parser("run", help="run a scenario end to end in the simulator and print its score")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--backend", choices=("sim", "loopback"), default="sim",
                   help="sim: the simulator, as fast as the machine allows (default); loopback: the simulated world "
                        "behind fakes of Spot, the gimbal and the phone, reached through the real drivers on the "
                        "wall clock (docs/loopback.md)")
    p.add_argument("--time-scale", type=float, default=None, metavar="X",
                   help="loopback only: mission seconds per wall second (default 4)")
    add_override_arguments(p)
    MissionOutputs.add_arguments(p, default_speed=DEFAULT_RUN_SPEED)
    add_server_arguments(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Exit 0 when the mission finished (and met the scenario's expectations), 2 on bad input, 1 otherwise.

    With ``--server`` the reports go through the outbox to the server, sent by a thread on the wall clock beside
    the simulated mission (the server is real); the mission never waits for it, so its report file is the same
    with or without a server. Reports still undelivered after ``--drain`` seconds make the exit 1.
    """
    try:
        check_size(args.scenario)  # an oversized file is refused before the simulator is even imported
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.time_scale is not None and args.backend == "sim":
        print("error: --time-scale: the sim backend runs as fast as the machine allows (it is for --backend "
              "loopback)", file=sys.stderr)
        return 2
    sim = load_backend("sim")
    overrides = overrides_or_explain(args, sys.stderr)
    if overrides is None:
        return 2
    scenario = sim.load_or_explain(args.scenario, sys.stderr, overrides)
    if scenario is None:
        return 2
    if args.backend == "sim":
        return _run(args, sim, scenario, functools.partial(sim.run_mission, skill_process=True))  # its own skills
    loopback = load_backend(args.backend)
    try:  # the fakes start before any output file is opened: a fake that cannot start is one message
        scale = loopback.default_time_scale() if args.time_scale is None else args.time_scale
        started = loopback.start(scenario, time_scale=scale)
    except BackendError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        return _run(args, sim, scenario, functools.partial(loopback.run_mission, backend=started))
    finally:
        started.close()


def _run(args: argparse.Namespace, sim, scenario, runner) -> int:
    """The run itself, on ``runner`` (the simulator's ``run_mission`` or the loopback's)."""
    try:
        options = options_from_args(args)
    except SessionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if scenario.robots:  # a fleet: a process per robot and the station, lockstep over Zenoh (docs/fleet.md)
        return sim.fleet_command(scenario, overrides, args, options)
    outputs = MissionOutputs.open(args, header={"scenario": scenario.name, "path": scenario.path, "seed": scenario.seed})
    if outputs is None:
        return 2
    session = None
    if options is not None:
        try:
            session = ReportSession.open(options, {"scenario": scenario.name, "seed": scenario.seed}, WallClock(),
                                         journal=outputs.event, say=lambda line: print(line, file=sys.stderr))
        except SessionError as exc:
            outputs.__exit__(None)
            print(f"error: {exc}", file=sys.stderr)
            return 2
        session.start()
    stop = StopRequest()
    with stop_on_signals(stop), quit_key(stop), outputs:
        result = runner(scenario, skills=sim.simulated_skills(scenario.world.casualties, scenario.seed),
                                 observers=outputs.observers, journal=outputs.event, stop=stop,
                                 reporter=session.reporter if session else None,
                                 known_casualties=session.known_casualties() if session else None,
                                 keep_evidence=bool(args.journal))  # only a journal keeps the debrief's evidence
        delivered = True
        if session is not None:  # still inside: the journal records the drain's transitions
            counts, lines = session.finish()
            for line in lines:
                print(line, file=sys.stderr if line.startswith(("error", "the undelivered")) else sys.stdout)
            delivered = counts["queued"] + counts["sending"] + counts["rejected"] == 0
    written = outputs.finish(result)
    problems = verdict(result, reported=None if options and options.resume else scenario.expected.reported,
                       min_score=None if options and options.resume else scenario.expected.min_score)
    return 0 if written and not problems and delivered else 1


def add_override_arguments(p: argparse.ArgumentParser) -> None:
    """``--seed N`` and ``--set KEY=VALUE``: change the scenario for this run without editing the file."""
    p.add_argument("--seed", metavar="N", help="the run's seed instead of the scenario's (same as --set seed=N)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="any scenario field by its dotted path, e.g. mission.radius_m=2.0 or "
                        "casualties[0].vitals.heart_rate_bpm=110; validated as the file is")


def overrides_or_explain(args: argparse.Namespace, stream) -> list[tuple[str, str]] | None:
    """The (key, value) pairs of ``--set`` and ``--seed``, or None after one message on ``stream``."""
    try:
        pairs = one_value_each([parse_set(text) for text in args.overrides], "triage run")
    except OverrideError as exc:
        print(f"error: {exc}", file=stream)
        return None
    return pairs + ([("seed", args.seed)] if args.seed is not None else [])
