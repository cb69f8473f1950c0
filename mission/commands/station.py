"""``triage station STATION.yaml``: the operator station, with every robot, one casualty table and the one outbox.

It listens on the station file's endpoints, fuses what the robots send, allocates, and sends each casualty's
report once through the outbox (``server:``) or keeps it (no server). Four steps a second on the wall clock;
the rich view (``mission.fleet.station_view``) or, ``--headless``, a line per event. Ctrl-C ends it.
"""

from __future__ import annotations

import argparse
import json
import sys

from hardware.clock import WallClock
from mission.loop import StopRequest
from mission.signals import stop_on_signals

STEP_S = 0.25


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``station`` subcommand."""
    p = sub.add_parser("station", help="the fleet's operator station: every robot, one casualty table, the outbox")
    p.add_argument("station", help="station YAML file (docs/fleet.md)")
    p.add_argument("--headless", action="store_true", help="a line per event instead of the live view")
    p.add_argument("--for", dest="for_s", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--report", metavar="FILE", help="write the reports and the casualty table as JSON at the end")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Exit 0 when stopped with every report delivered, 2 on a bad file or missing extra, 1 otherwise."""
    from mission.fleet.station_file import load_or_explain

    sf = load_or_explain(args.station, sys.stderr)
    if sf is None:
        return 2
    try:
        from mission.fleet import keys
        from mission.fleet.station import Station, StationConfig
        from mission.fleet.transport import Endpoints, Transport
        from mission.fleet.travel import GridTravel, site_grid
    except ImportError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from mission.runtime import MemoryReporter

    clock = WallClock()
    session = None
    if sf.server is not None:
        from mission.reporting.session import ReportSession, SessionError
        try:
            session = ReportSession.open(sf.server, {"station": sf.team}, clock, journal=lambda e: None,
                                         say=lambda line: print(line, file=sys.stderr))
        except SessionError as exc:
            print(f"error: {sf.path}: server: {exc}", file=sys.stderr)
            return 2
        session.start()
    travel = GridTravel(site_grid(sf.bounds) if sf.bounds else None)
    station = Station(StationConfig(team=sf.team, silence_timeout_s=sf.silence_timeout_s, speed_mps=sf.speed_mps,
                                    inspect_s=sf.inspect_s), session.reporter if session else MemoryReporter(), travel)
    try:
        transport = Transport(Endpoints(mode=sf.mode, connect=sf.connect, listen=sf.listen))
    except ConnectionError as exc:
        print(f"error: {sf.path}: {exc}", file=sys.stderr)
        return 2
    stop = StopRequest()
    try:
        for topic in ("detections", "state", "results", "tree"):
            transport.subscribe(keys.every_robot(sf.team, topic), station.receive)
        transport.watch_presence(keys.alive_key(sf.team, "*"), station.presence)
        transport.announce(keys.alive_key(sf.team, keys.STATION))
        transport.answer(keys.station_key(sf.team, "casualties"), lambda: json.dumps(station.table()).encode())
        with stop_on_signals(stop):
            _loop(station, transport, clock, stop, args)
    finally:
        transport.close()
    station.step(clock.now())  # what arrived after the last step (a result, a robot's finish) is not dropped by a stop
    delivered = True
    if session is not None:
        counts, lines = session.finish()
        for line in lines:
            print(line)
        delivered = counts["queued"] + counts["sending"] + counts["rejected"] == 0
    if args.report:
        from mission.files import write_json_atomic
        write_json_atomic(args.report, {"reports": station.reports, "casualties": station.table(),
                                        "events": station.events, "dropped": station.drops.total})
    print(f"station {sf.team}: {len(station.robots)} robots, {len(station.reports)} reports, "
          f"{station.drops.total} messages dropped")
    return 0 if delivered else 1


def _loop(station, transport, clock: WallClock, stop: StopRequest, args: argparse.Namespace) -> None:
    """Step, publish the claims, show; until stopped or ``--for`` seconds pass."""
    from mission.fleet import keys

    live = None
    if not args.headless:
        from rich.live import Live
        from mission.fleet.station_view import render
        live = Live(render(station), refresh_per_second=4)
        live.__enter__()
    shown = 0
    try:
        t = clock.now()
        while not stop.reason and (args.for_s is None or clock.now() < args.for_s):
            for claims in station.step(clock.now()):
                transport.put(keys.robot_key(station.config.team, claims.robot, "claims"), claims.encode())
            if live is not None:
                live.update(render(station))
            for event in station.events[shown:]:
                if live is None:
                    print(json.dumps(event), flush=True)
            shown = len(station.events)
            t += STEP_S
            clock.sleep_until(t)
    finally:
        if live is not None:
            live.__exit__(None, None, None)
