"""Fleet transport figures: message latency and bandwidth per robot, and the station's CPU per robot count.

    python bench/fleet.py [--n 400] [--seconds 8] [--robots 2,4,8]

1. Latency: a robot session publishes a ``State`` (as ``RobotLink`` does); the station session decodes and
   validates it and answers with a ``Claims``, which the robot decodes: the round trip, p50 and p99, against
   a bare Zenoh put/echo of the same bytes with no decoding, in the same run.
2. Bandwidth: the bytes one robot publishes per mission second at the link's rates (state and tree at 1 Hz,
   detections of 10 tracks when they change, about every 5 s, a result every 100 s), against the bare Zenoh
   throughput measured in the same run (what share of the link a robot uses).
3. Station CPU: N synthetic robots (a subprocess, publishing at those rates at 10x mission speed) and the
   station (fusion, allocation on site_24_two's 60 x 40 m grid with its 14 obstacles, every leg of every queue
   planned, claims) in this process: CPU seconds per mission second, against a bare subscriber that only
   counts the same messages; and the A* searches the station ran (a leg in plain sight or cached needs none).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from mission.fleet import keys  # noqa: E402
from mission.fleet.messages import Claims, Detections, Hold, Result, State, TrackSeen, Tree, decode  # noqa: E402
from mission.fleet.station import Station, StationConfig  # noqa: E402
from mission.fleet.transport import Endpoints, Transport, free_loopback_endpoint  # noqa: E402
from mission.fleet import travel as travel_module  # noqa: E402
from mission.fleet.travel import GridTravel, site_grid  # noqa: E402
from mission.runtime import MemoryReporter  # noqa: E402
from backends.sim import load_scenario  # noqa: E402

SPEEDUP = 10.0  # mission seconds per wall second for the synthetic robots


def _pair(team: str) -> tuple[Transport, Transport]:
    endpoint = free_loopback_endpoint()
    station = Transport(Endpoints(mode="peer", listen=(endpoint,)))
    robot = Transport(Endpoints(mode="client", connect=(endpoint,)))
    time.sleep(0.3)
    return station, robot


def latency(n: int) -> dict[str, list[float]]:
    team = f"bench-{uuid.uuid4().hex[:8]}"
    station, robot = _pair(team)
    state = State(team=team, robot="r0", seq=1, x=12.5, y=7.25, yaw=0.5, remaining_s=900.0, behaviour="Approach",
                  inspecting=3, queued_results=1)
    claims = Claims(team=team, robot="r0", version=4, holds=[Hold(3, 12.0, 7.0, [2]), Hold(5, 30.0, 12.0, [])],
                    acked=["r0-1"], settled=False).encode()
    got = threading.Event()
    out: dict[str, list[float]] = {"fleet": [], "bare": []}
    state_key, claims_key = keys.robot_key(team, "r0", "state"), keys.robot_key(team, "r0", "claims")
    bare_up, bare_down = f"bench/{team}/up", f"bench/{team}/down"

    def station_side(key: str, payload: bytes) -> None:
        decode(key, payload, team)
        station.put(claims_key, claims)

    def robot_side(key: str, payload: bytes) -> None:
        decode(key, payload, team)
        got.set()

    station.subscribe(state_key, station_side)
    robot.subscribe(claims_key, robot_side)
    station.subscribe(bare_up, lambda k, p: station.put(bare_down, p))
    robot.subscribe(bare_down, lambda k, p: got.set())
    payload = state.encode()
    time.sleep(0.3)
    for i in range(2 * n):  # interleaved, so both see the same machine load
        which = "fleet" if i % 2 == 0 else "bare"
        got.clear()
        t0 = time.perf_counter()
        if which == "fleet":
            robot.put(state_key, State(**{**state.__dict__, "seq": i + 1}).encode())
        else:
            robot.put(bare_up, payload)
        if got.wait(2.0):
            out[which].append(time.perf_counter() - t0)
    robot.close()
    station.close()
    return out


def _robot_messages(team: str, name: str, t: float, i: int) -> list[tuple[str, bytes]]:
    """What one synthetic robot publishes in mission second ``t`` (the link's rates)."""
    x, y = 5 + (i * 7 + t * 0.8) % 50, 5 + (i * 11) % 30
    out = [(keys.robot_key(team, name, "state"), State(team=team, robot=name, seq=int(t) * 4 + 1, t=t, x=x, y=y,
                                                       remaining_s=1200 - t, behaviour="Explore").encode()),
           (keys.robot_key(team, name, "tree"), Tree(team=team, robot=name, t=t, lines=[
               f"{'  ' * d}node {d}: RUNNING" for d in range(20)]).encode())]
    if int(t) % 5 == 0:
        tracks = [TrackSeen(k, 3.0 + 5 * k + i * 0.3, 4.0 + (k * 7) % 30, "pending") for k in range(1, 11)]
        out.append((keys.robot_key(team, name, "detections"),
                    Detections(team=team, robot=name, seq=int(t) * 4 + 2, t=t, tracks=tracks).encode()))
    if int(t) % 100 == 50:
        body = {"casualty_id": 100 + int(t) // 100, "team": "triage", "system": name, "location": {
            "latitude": 38.99, "longitude": -77.0, "time_ago": 1.0}, "hr": 80, "rr": 16}
        out.append((keys.robot_key(team, name, "results"), Result(
            team=team, robot=name, seq=int(t) * 4 + 3, t=t, result_id=f"{name}-{int(t)}", track=int(t) // 100 + 1,
            held=True, complete=True, body=body).encode()))
    return out


def bandwidth(seconds: int = 1200) -> float:
    """Bytes per mission second one robot publishes."""
    return sum(len(p) for t in range(seconds) for _, p in _robot_messages("team", "r0", float(t), 0)) / seconds


def bare_throughput(seconds: float = 2.0) -> float:
    """Bytes per wall second a bare Zenoh put stream delivers over loopback."""
    team = f"bench-{uuid.uuid4().hex[:8]}"
    station, robot = _pair(team)
    received = [0]
    station.subscribe(f"bench/{team}/bulk", lambda k, p: received.__setitem__(0, received[0] + len(p)))
    payload = b"x" * 1024
    time.sleep(0.3)
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        for _ in range(100):
            robot.put(f"bench/{team}/bulk", payload)
    time.sleep(0.5)
    robot.close()
    station.close()
    return received[0] / seconds


def emit(endpoint: str, team: str, robots: int, seconds: float) -> None:
    """The synthetic robots' process: publish every robot's messages at SPEEDUP x mission time."""
    transport = Transport(Endpoints(mode="client", connect=(endpoint,)))
    time.sleep(0.5)
    start = time.perf_counter()
    t = 0
    while t < seconds * SPEEDUP:
        for i in range(robots):
            for key, payload in _robot_messages(team, f"r{i}", float(t), i):
                transport.put(key, payload)
        t += 1
        delay = start + t / SPEEDUP - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    time.sleep(0.5)
    transport.close()


def _site_grid():
    """site_24_two's grid as the simulated fleet's station plans on it (its obstacles, the mission's clearance)."""
    scenario = load_scenario(str(ROOT / "scenarios" / "site_24_two.yaml"))
    return site_grid((0, 0, 60, 40), [b.corners() for b in scenario.world.obstacles],
                     clearance_m=scenario.mission.standoff_clearance_m)


def station_cpu(robots: int, seconds: float, bare: bool) -> tuple[float, int]:
    """CPU seconds per mission second of the station (or of a bare counting subscriber) with ``robots``, and the
    A* searches the station's travel ran."""
    team = f"bench-{uuid.uuid4().hex[:8]}"
    endpoint = free_loopback_endpoint()
    transport = Transport(Endpoints(mode="peer", listen=(endpoint,)))
    searches = [0]
    search = travel_module.astar

    def counted(*args, **kwargs):
        searches[0] += 1
        return search(*args, **kwargs)

    travel_module.astar = counted  # counts the station's A* runs (the same way whatever the version of travel)
    station = Station(StationConfig(team=team), MemoryReporter(), GridTravel(_site_grid()))
    count = [0]
    receive = (lambda k, p: count.__setitem__(0, count[0] + len(p))) if bare else station.receive
    for topic in ("detections", "state", "results", "tree"):
        transport.subscribe(keys.every_robot(team, topic), receive)
    proc = subprocess.Popen([sys.executable, __file__, "--emit", endpoint, team, str(robots), str(seconds)])
    time.sleep(0.5)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    while proc.poll() is None:
        mission_t = (time.perf_counter() - wall0) * SPEEDUP
        if not bare:
            for claims in station.step(mission_t):
                transport.put(keys.robot_key(team, claims.robot, "claims"), claims.encode())
        time.sleep(0.25 / SPEEDUP)  # the field station steps four times a mission second
    cpu = time.process_time() - cpu0
    mission_s = (time.perf_counter() - wall0) * SPEEDUP
    transport.close()
    travel_module.astar = search
    return cpu / mission_s, searches[0]


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--emit":
        emit(sys.argv[2], sys.argv[3], int(sys.argv[4]), float(sys.argv[5]))
        return 0
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=400)
    p.add_argument("--seconds", type=float, default=8.0)
    p.add_argument("--robots", default="2,4,8")
    args = p.parse_args()
    lat = latency(args.n)
    f, b = np.array(lat["fleet"]) * 1e3, np.array(lat["bare"]) * 1e3
    print("round trip (ms)        p50      p99   samples")
    print(f"bare zenoh put/echo {np.percentile(b, 50):7.3f}  {np.percentile(b, 99):7.3f}   {len(b)}")
    print(f"fleet state->claims {np.percentile(f, 50):7.3f}  {np.percentile(f, 99):7.3f}   {len(f)}")
    print(f"ratio               {np.percentile(f, 50) / np.percentile(b, 50):7.2f}  "
          f"{np.percentile(f, 99) / np.percentile(b, 99):7.2f}")
    bw, bare_bw = bandwidth(), bare_throughput()
    print(f"\nbandwidth per robot: {bw:,.0f} B per mission second; bare zenoh loopback {bare_bw / 1e6:,.1f} MB/s "
          f"(a robot uses {bw / bare_bw:.2e} of it)")
    print(f"\nstation CPU (s per mission second)  robots   station   bare   ratio  A* searches")
    for n in [int(x) for x in args.robots.split(",")]:
        bare, _ = station_cpu(n, args.seconds, bare=True)
        full, searches = station_cpu(n, args.seconds, bare=False)
        print(f"{'':36}{n:6d}  {full:8.4f}  {bare:6.4f}  {full / bare if bare else math.inf:6.2f}  {searches:11d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
