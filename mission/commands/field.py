"""``triage field ROBOT.yaml``: the mission on the robot the file describes, paced 20 Hz on the wall clock.

``--dry-run`` connects every device, prints one row per device (name, backend, state, latency) and exits
0 when all are healthy, 1 otherwise. SIGINT, SIGTERM or the operator's Ctrl-C stop safely (exit 0).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from rich.console import Console
from rich.table import Table

from hardware.clock import Stopwatch, WallClock
from mission.field import FieldRobot, field_inputs, open_robot
from mission.loop import TICK_S, StopRequest, WallPacing, run_loop
from mission.outputs import MissionOutputs, verdict
from mission.result import mission_result
from mission.reporting.session import ReportSession, SessionError
from mission.robot_file import RobotFile, load_or_explain
from mission.runtime import build_mission
from mission.keys import quit_key
from mission.signals import stop_on_signals


#: How long a worker thread may hold the GIL before the tick loop gets it back (CPython's default is 5 ms, a
#: tenth of a tick: a scan or a skill in Python code would then delay a tick by several of them).
GIL_SWITCH_S = 0.0005


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``field`` subcommand."""
    p = sub.add_parser("field", help="run the mission on the robot a robot file describes (wall clock, 20 Hz)")
    p.add_argument("robot", help="robot YAML file (docs/robot.md)")
    p.add_argument("--dry-run", action="store_true", help="connect every device, print a health table, exit 0 or 1")
    p.add_argument("--time-scale", type=float, default=None,
                   help="mission seconds per wall second, for simulated devices only (default: the file's clock)")
    p.add_argument("--record", metavar="DIR", default=None,
                   help="record the ARKit stream into DIR (headers.jsonl + JPEGs) for triage arkit-play")
    p.add_argument("--resume", action="store_true",
                   help="continue the server: block's outbox: send what is queued, skip casualties it holds")
    p.add_argument("--fleet", metavar="STATION.yaml", default=None,
                   help="join the fleet the station file names: work only on what the station gives (docs/fleet.md)")
    MissionOutputs.add_arguments(p, default_speed=None)
    p.set_defaults(handler=run)


def connect_all(opened: FieldRobot) -> list[tuple[str, str, str, float, str]]:
    """Connect each device and time it: (name, backend, state, latency in ms, reason or the driver's detail)."""
    rows = []
    for name, device in opened.devices.named().items():
        watch = Stopwatch()
        try:
            refused = device.connect() if hasattr(device, "connect") else device.lifecycle.go("connect")
        except Exception as exc:  # a driver that cannot reach its device says why; the table shows it
            refused = f"{type(exc).__name__}: {exc}"
        life = device.lifecycle
        rows.append((name, opened.backend_of.get(name, "?"), life.state, watch.elapsed() * 1000.0,
                     refused or life.reason or getattr(device, "detail", "")))
    return rows


def print_health(rows: list[tuple[str, str, str, float, str]]) -> bool:
    """The health table; True when every device is connected."""
    table = Table(title="devices")
    for column in ("device", "backend", "state", "latency ms", "reason"):
        table.add_column(column)
    for name, backend, state, latency, reason in rows:
        table.add_row(name, backend, state, f"{latency:.1f}", reason)
    Console(file=sys.stdout, width=120).print(table)
    return all(state == "connected" for _, _, state, _, _ in rows)


def start_recording(opened: FieldRobot, directory: str) -> bool:
    """Have every backend that can record (the ``arkit`` stream) record into ``directory``; False after saying why not."""
    recorders = [backend for backend in opened.backends.values() if hasattr(backend, "record")]
    if not recorders:
        print(f"error: --record: no device of {opened.robot.path} has a stream to record (an arkit device has)",
              file=sys.stderr)
        return False
    try:
        for backend in recorders:
            backend.record(directory)
    except ValueError as exc:  # the directory cannot be written, or already holds a session
        print(f"error: --record: {exc}", file=sys.stderr)
        return False
    return True


def open_reports(robot: RobotFile, resume: bool, clock: WallClock, outputs: MissionOutputs) -> ReportSession | None:
    """The robot file's server and outbox (None without a ``server:`` block); SessionError when unusable.

    The outbox belongs to this robot and site: the robot's name and the site origin are its identity.
    """
    if robot.server is None:
        return None
    origin = robot.mission.site.origin
    identity = {"robot": robot.name, "site_origin": [origin.latitude, origin.longitude]}
    return ReportSession.open(dataclasses.replace(robot.server, resume=resume), identity, clock, journal=outputs.event,
                              say=lambda line: print(line, file=sys.stderr))


def run(args: argparse.Namespace) -> int:
    """Exit 0 when the mission finished or was stopped safely (and its reports were delivered), 2 on bad input,
    1 otherwise."""
    robot = load_or_explain(args.robot, sys.stderr)
    if robot is None:
        return 2
    if args.resume and robot.server is None:
        print(f"error: {robot.path}: --resume needs a server: block (the outbox to resume)", file=sys.stderr)
        return 2
    scale = robot.time_scale if args.time_scale is None else args.time_scale
    if not scale > 0:
        print("error: --time-scale must be positive", file=sys.stderr)
        return 2
    if scale != 1.0 and any(spec.backend != "sim" for spec in robot.devices.values()):
        print("error: --time-scale: only simulated devices can run faster than real time", file=sys.stderr)
        return 2
    clock = WallClock(time_scale=scale)
    fleet = _fleet_file(args, robot.name)
    if fleet is False:
        return 2
    try:
        opened = open_robot(robot, clock)
    except (ValueError, OSError) as exc:  # a backend refusing its devices' fields, a device path gone
        print(f"error: {robot.path}: {exc}", file=sys.stderr)
        return 2
    try:
        if args.record is not None and not start_recording(opened, args.record):
            return 2
        if args.dry_run:
            return 0 if print_health(connect_all(opened)) else 1
        outputs = MissionOutputs.open(args, header={"robot": robot.name, "path": robot.path, "time_scale": scale})
        if outputs is None:
            return 2
        try:
            session = open_reports(robot, args.resume, clock, outputs)
        except SessionError as exc:
            outputs.__exit__(None)
            print(f"error: {robot.path}: server: {exc}", file=sys.stderr)
            return 2
        inputs = field_inputs(robot, opened, clock)
        inputs.keep_evidence = bool(args.journal)  # only a journal keeps the debrief's evidence
        if session is not None:
            inputs.reporter, inputs.known_casualties = session.reporter, session.known_casualties()
            session.start()
        stop = StopRequest()
        sys.setswitchinterval(GIL_SWITCH_S)
        delivered = True
        with stop_on_signals(stop), quit_key(stop), outputs:
            ctx, tree = build_mission(inputs, outputs.event)
            pacing, link = WallPacing(clock), None
            if fleet is not None:  # the station's outbox reports; the robot's own (server:) when out of its reach
                from mission.fleet.field_link import FleetPacing, join_fleet
                try:
                    link, transport = join_fleet(fleet, robot.name, odom_to_site=inputs.odom_to_site,
                                                 budget_s=robot.mission.params.time_budget_s,
                                                 fallback=session.reporter if session is not None else None)
                except (ImportError, ConnectionError) as exc:
                    print(f"error: {fleet.path}: {exc}", file=sys.stderr)
                    return 2
                link.attach(ctx)
                pacing = FleetPacing(pacing, link)
            outcome = run_loop(ctx, tree, pacing, steppers=opened.steppers(), observers=outputs.observers,
                               limit_s=robot.mission.params.time_budget_s + 120.0, stop=stop, budget_s=TICK_S / scale)
            ctx.journal({"t": round(clock.now(), 3), "event": "tick_stats", **outcome.stats.summary()})
            if link is not None:
                link.after_tick(finished=True)
                transport.close()
            result = mission_result(ctx, outcome, opened.truth(), robot.mission.site.origin)
            if session is not None:
                counts, lines = session.finish()
                for line in lines:
                    print(line, file=sys.stderr if line.startswith(("error", "the undelivered")) else sys.stdout)
                delivered = counts["queued"] + counts["sending"] + counts["rejected"] == 0
        written = outputs.finish(result)
        return 0 if written and not verdict(result) and delivered else 1
    finally:
        opened.close()


def _fleet_file(args: argparse.Namespace, robot_name: str):
    """The ``--fleet`` station file (None without one), or False after its error (bad file, bad robot name)."""
    if args.fleet is None:
        return None
    from mission.fleet.keys import check_name
    from mission.fleet.station_file import load_or_explain

    station = load_or_explain(args.fleet, sys.stderr)
    if station is None:
        return False
    try:
        check_name("robot", robot_name)
    except ValueError as exc:
        print(f"error: --fleet: the robot file's {exc}", file=sys.stderr)
        return False
    return station
