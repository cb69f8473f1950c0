"""A simulated fleet: one process per robot plus the station, Zenoh on loopback, one lockstep simulated clock.

``run_fleet`` (what ``triage run`` calls for a scenario with ``robots:``) opens the station's Zenoh session
on a free loopback port, starts ``python -m backends.sim.fleet ROBOT`` for each robot, and drives the
lockstep (``mission.fleet.lockstep``). Each robot process runs the ordinary simulated mission over its own
copy of the world (the other robots are not bodies in it), with the fleet link as its registry gate and
reporter. The station scores its one list of reports against the truth.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from hardware.clock import SimClock
from mission.context import Reporter
from mission.fleet.robot_link import FALLBACK_AFTER_S
from mission.fleet.keys import alive_key, every_robot, robot_key, station_key
from mission.loop import StopRequest, run_loop
from mission.reporting.session import ServerOptions
from mission.runtime import MemoryReporter, MissionInputs, build_mission
from mission.scoring import score_run
from mission.snapshot import tree_nodes

from backends.sim.backend import SimBackend
from backends.sim.scenario import Scenario, load_scenario

GRACE_S = 120.0


@dataclass(frozen=True)
class RobotOutboxes:
    """Each robot's own outbox (``directory``/ROBOT.db) to the server at ``url``, used after ``after_s`` out of
    the station's reach."""

    url: str
    token_file: str
    directory: str
    after_s: float
    api: str = "event2"

    def arguments(self, robot: str) -> list[str]:
        """The robot process's command-line options."""
        return ["--server", self.url, "--token-file", self.token_file, "--api", self.api,
                "--outbox", str(Path(self.directory) / f"{robot}.db"), "--fallback-after", str(self.after_s)]


@dataclass
class FleetResult:
    """What a fleet run produced: the station's reports and score, each robot's account, the station's counts."""

    reports: list[dict[str, Any]]
    score: dict[str, Any]
    casualties: list[dict[str, Any]]
    robots: dict[str, dict[str, Any]]
    events: list[dict[str, Any]]
    dropped: int
    duplicates: dict[str, int]
    end_time_s: float
    ticks: int
    gone: list[str] = field(default_factory=list)

    def inspected(self) -> int:
        """Casualties reported from a whole inspection (not a location-only flush at the end)."""
        return sum(1 for c in self.casualties if c["reported_by"] and c["complete"])

    def inspected_by_two(self) -> list[int]:
        """Fused casualties more than one robot inspected."""
        return [c["casualty"] for c in self.casualties if len(c["inspected_by"]) > 1]

    def to_json(self) -> dict[str, Any]:
        """The ``--report`` file of a fleet run."""
        return {"reports": self.reports, "score": self.score, "casualties": self.casualties, "robots": self.robots,
                "events": self.events, "dropped": self.dropped, "duplicates": self.duplicates,
                "end_time_s": self.end_time_s}


def run_fleet(scenario: Scenario, overrides: Sequence[tuple[str, str]] = (), *, skills: bool = True,
              reporter: Reporter | None = None, team: str | None = None, silence_timeout_s: float = 30.0,
              cuts: dict[str, list[tuple[float, float]]] | None = None,
              on_tick: Callable[[int, float, dict[str, subprocess.Popen]], None] = lambda k, t, procs: None,
              endpoint_out: list[str] | None = None, view: Callable[[Any], None] | None = None,
              robot_outboxes: RobotOutboxes | None = None) -> FleetResult:
    """Run the scenario's fleet to its end; ``cuts`` maps a robot to simulated link outages (start, seconds).

    ``on_tick(k, t, processes)`` runs at each lockstep tick (a bench kills a robot from it); ``endpoint_out``
    receives the station's endpoint and team (a test publishes foreign messages there); ``view(station)`` is
    called every simulated second (the live station view). ``robot_outboxes`` gives each robot its own
    outbox to a server, its fallback when the station stays out of reach (docs/fleet.md).
    """
    from mission.fleet.lockstep import StationLockstep
    from mission.fleet.station import Station, StationConfig
    from mission.fleet.transport import Endpoints, Transport, free_loopback_endpoint
    from mission.fleet.travel import GridTravel, site_grid

    if not scenario.robots:
        raise ValueError(f"{scenario.path}: no robots: list, not a fleet")
    team = team or f"sim-{uuid.uuid4().hex[:10]}"
    endpoint = free_loopback_endpoint()
    if endpoint_out is not None:
        endpoint_out.extend([endpoint, team])
    clearance = scenario.mission.standoff_clearance_m
    site = scenario.world.site
    grid = site_grid((site.x_min, site.y_min, site.x_max, site.y_max),
                     [b.corners() for b in scenario.world.obstacles], clearance_m=clearance)
    speed = min(r.base.max_speed_mps for _, r in scenario.robots) * 0.6  # walks stop and turn: an average pace
    station = Station(StationConfig(team=team, silence_timeout_s=silence_timeout_s, speed_mps=speed),
                      reporter or MemoryReporter(), GridTravel(grid))
    names = [n for n, _ in scenario.robots]
    transport = Transport(Endpoints(mode="peer", listen=(endpoint,)))
    procs: dict[str, subprocess.Popen] = {}
    try:
        driver = StationLockstep(station, transport.put, names, limit_s=scenario.mission.time_budget_s + GRACE_S,
                                 on_tick=lambda k, t: (on_tick(k, t, procs), view and k % 4 == 0 and view(station)),
                                 running=lambda name: name in procs and procs[name].poll() is None)
        for topic in ("detections", "state", "results", "tree", "stepped"):
            transport.subscribe(every_robot(team, topic), driver.receive)
        transport.watch_presence(alive_key(team, "*"), driver.presence)
        transport.announce(alive_key(team, "station"))
        transport.answer(station_key(team, "casualties"), lambda: json.dumps(station.table()).encode())
        for name in names:
            cmd = [sys.executable, "-m", "backends.sim.fleet", scenario.path, name, "--team", team,
                   "--connect", endpoint, *(["--no-skills"] if not skills else [])]
            for key, value in overrides:
                cmd += ["--set", f"{key}={value}"]
            for start, seconds in (cuts or {}).get(name, []):
                cmd += ["--cut", f"{start}:{seconds}"]
            if robot_outboxes is not None:
                cmd += robot_outboxes.arguments(name)
            procs[name] = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                           cwd=str(Path(__file__).resolve().parents[2]), env=_child_env())
        driver.run()
        accounts: dict[str, dict[str, Any]] = {}
        for name, proc in procs.items():
            try:
                out, err = proc.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, err = proc.communicate()
            lines = [line for line in out.splitlines() if line.startswith("{")]
            accounts[name] = json.loads(lines[-1]) if lines else {"exit": proc.returncode, "stderr": err[-2000:]}
            accounts[name]["exit"] = proc.returncode
        station.step(driver.ticks * driver.sync_s)  # whatever arrived after the last tick (final results)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        transport.close()
    truth = SimBackend(scenario, SimClock()).truth()
    return FleetResult(reports=list(station.reports), score=score_run(station.reports, truth, scenario.world.origin),
                       casualties=station.table(), robots=accounts, events=station.events, dropped=station.drops.total,
                       duplicates=dict(station.duplicates), end_time_s=driver.ticks * driver.sync_s, ticks=driver.ticks,
                       gone=sorted(driver.gone))


def _child_env() -> dict[str, str]:
    """The robots import this checkout (its root first on the path), one BLAS thread each."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def run_robot(scenario: Scenario, name: str, *, team: str, connect: str, skills: bool = True,
              cuts: Sequence[tuple[float, float]] = (), outbox: ServerOptions | None = None,
              fallback_after_s: float = FALLBACK_AFTER_S) -> dict[str, Any]:
    """One robot of the fleet: the simulated mission, paced by the station's ticks; its account at the end.

    ``outbox``: the robot's own outbox to a server, its fallback reporter (sent on the wall clock by the
    outbox's sender thread, as a real robot's would be).
    """
    from mission.fleet.lockstep import LockstepPacing
    from mission.fleet.robot_link import INCOMPLETE, RobotLink
    from mission.fleet.transport import Endpoints, Transport

    from backends.sim.skills import simulated_skills

    mine = scenario.for_robot(name)
    clock = SimClock()
    backend = SimBackend(mine, clock)
    config = mine.mission_config()
    session = None
    if outbox is not None:
        from hardware.clock import WallClock
        from mission.reporting.session import ReportSession
        session = ReportSession.open(outbox, {"robot": name, "scenario": scenario.name}, WallClock())
        session.start()
    transport = Transport(Endpoints(mode="client", connect=(connect,)))
    try:
        link = RobotLink(team, name, transport.put, budget_s=config.params.time_budget_s, cuts=cuts,
                         fallback=session.reporter if session else None, fallback_after_s=fallback_after_s)
        transport.subscribe(robot_key(team, name, "claims"), link.receive)
        transport.subscribe(station_key(team, "tick"), link.receive)
        transport.announce(alive_key(team, name))
        inputs = MissionInputs(config=config, devices=backend.devices(), clock=clock, lockstep=True,
                               skills=simulated_skills(mine.world.casualties, mine.seed) if skills else {},
                               people_detector=backend.people_detector(),
                               known_grid=backend.known_grid(config.params.standoff_clearance_m))
        ctx, tree = build_mission(inputs)
        link.attach(ctx)
        link.tree_lines = lambda: [f"{'  ' * d}{n}: {s}" for d, n, s, _ in tree_nodes(tree.root) if s == "RUNNING"]
        link.behaviour = lambda: (tree.tip().name if tree.tip() is not None else "")
        stop = StopRequest()
        pacing = LockstepPacing(clock, link, stop)
        outcome = run_loop(ctx, tree, pacing, steppers=[backend.step], stop=stop,
                           limit_s=config.params.time_budget_s + GRACE_S)
        link.after_tick(finished=True)
        link.stepped(pacing.k, done=True)
        waits = 5 if pacing.ended else 60  # the station that ended the run acknowledges after the processes exit
        for _ in range(waits):  # the acknowledgements of the last results; a wall-clock bound on a gone station
            link.apply()
            if not link.unacked:
                break
            link.arrived.clear()
            link.arrived.wait(0.5)
        link.apply()
        inspected = [t.track_id for t in ctx.registry.tracks if t.record is not None and t.state == "reported"
                     and not any(f.startswith(INCOMPLETE) for f in t.record.failures)]
        own = {}
        if session is not None:
            counts, _ = session.finish()
            session = None
            own = {"outbox": counts, "self_reported": sorted(r for r, e in link.self_reported.items() if e is None)}
        return {"robot": name, "status": outcome.status, "stopped": outcome.stopped, "t": round(clock.now(), 3),
                "reports": len(ctx.registry.reports), "results_sent": link.results, "unacked": sorted(link.unacked),
                "inspected_tracks": inspected, "dropped": link.drops.total, "link_log": link.link_log, **own}
    finally:
        transport.close()
        if session is not None:
            session.finish()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m backends.sim.fleet SCENARIO ROBOT --team T --connect LOCATOR``: one robot process."""
    p = argparse.ArgumentParser(prog="python -m backends.sim.fleet", description=main.__doc__)
    p.add_argument("scenario")
    p.add_argument("robot")
    p.add_argument("--team", required=True)
    p.add_argument("--connect", required=True)
    p.add_argument("--set", dest="overrides", action="append", default=[])
    p.add_argument("--cut", action="append", default=[], help="START:SECONDS, a simulated link outage")
    p.add_argument("--no-skills", action="store_true", help="no window skills (a cheap run, for tests)")
    p.add_argument("--server", help="the robot's own outbox sends here when the station is out of reach")
    p.add_argument("--api", default="event2")
    p.add_argument("--token-file")
    p.add_argument("--outbox", help="the robot's own outbox file (with --server)")
    p.add_argument("--fallback-after", type=float, default=FALLBACK_AFTER_S, metavar="S",
                   help="seconds out of the station's reach before the robot reports through its own outbox")
    args = p.parse_args(argv)
    overrides = [tuple(text.split("=", 1)) for text in args.overrides]
    scenario = load_scenario(args.scenario, overrides)
    cuts = [tuple(float(v) for v in text.split(":", 1)) for text in args.cut]
    outbox = None
    if args.server:
        if not args.outbox:
            p.error("--server needs --outbox FILE")
        outbox = ServerOptions(url=args.server, api=args.api, outbox=args.outbox, token_file=args.token_file,
                               drain_s=10.0)
    account = run_robot(scenario, args.robot, team=args.team, connect=args.connect, skills=not args.no_skills,
                        cuts=cuts, outbox=outbox, fallback_after_s=args.fallback_after)
    print(json.dumps(account), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())


def fleet_command(scenario: Scenario, overrides: Sequence[tuple[str, str]], args: argparse.Namespace,
                  options: Any) -> int:
    """``triage run`` of a ``robots:`` scenario: the fleet run, one line per robot and the station's totals.

    ``--server`` sends the station's reports through the outbox (``mission.reporting``); ``--report FILE``
    writes the station's reports, score and casualty table. Exit 0 when every robot process ended well and
    the scenario's ``expected`` figures (if any) were met.
    """
    from hardware.clock import WallClock
    from mission.files import write_json_atomic
    from mission.reporting.session import ReportSession, SessionError

    session = None
    if options is not None:
        try:
            session = ReportSession.open(options, {"scenario": scenario.name, "seed": scenario.seed}, WallClock(),
                                         journal=lambda e: None, say=lambda line: print(line, file=sys.stderr))
        except SessionError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        session.start()
    live = None
    if not args.headless and sys.stdout.isatty():  # the station's view, refreshed every simulated second
        from rich.live import Live
        from mission.fleet.station_view import render
        live = Live(refresh_per_second=4)
        live.__enter__()
    try:
        result = run_fleet(scenario, overrides, reporter=session.reporter if session else None,
                           view=(lambda station: live.update(render(station))) if live else None)
    except (ConnectionError, ImportError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        if live is not None:
            live.__exit__(None, None, None)
    delivered = True
    if session is not None:
        counts, lines = session.finish()
        for line in lines:
            print(line)
        delivered = counts["queued"] + counts["sending"] + counts["rejected"] == 0
    for name, account in sorted(result.robots.items()):
        print(f"{name}: {account.get('status', '?')} at {account.get('t', '?')} s, {account.get('results_sent', 0)} "
              f"results, exit {account.get('exit')}")
    score = result.score
    print(f"station: {len(result.reports)} reports, {score['matched']} casualties matched, score {score['total']}, "
          f"{result.dropped} messages dropped, duplicates {result.duplicates}")
    if args.report:
        write_json_atomic(args.report, result.to_json())
    ok = all(a.get("exit") == 0 for a in result.robots.values()) and delivered
    if scenario.expected.reported is not None and score["matched"] < scenario.expected.reported:
        print(f"expected {scenario.expected.reported} casualties reported, got {score['matched']}", file=sys.stderr)
        ok = False
    return 0 if ok else 1
