"""A field robot joining a fleet (``triage field robot.yaml --fleet station.yaml``): the link on the wall clock.

The robot opens a Zenoh client session to the station file's endpoints, declares its liveliness token and
wraps the loop's pacing, so the link publishes and takes its claims once a tick, on the mission's thread.
The station's liveliness token tells the link whether the station is reachable: out of reach for the
station file's ``fallback_after_s``, the robot reports through its own outbox (the robot file's ``server:``).
"""

from __future__ import annotations

from hardware.geometry import SE2
from mission.context import Reporter
from mission.fleet import keys
from mission.fleet.robot_link import RobotLink
from mission.fleet.station_file import StationFile
from mission.loop import Pacing


class FleetPacing:
    """The field loop's pacing with the fleet link's publish and apply before each tick."""

    def __init__(self, inner: Pacing, link: RobotLink) -> None:
        self.inner, self.link = inner, link

    def next_tick(self) -> float:
        """Publish what the last tick changed, take new claims, then wait for the tick as before."""
        self.link.after_tick()
        self.link.apply()
        return self.inner.next_tick()


def join_fleet(station: StationFile, robot: str, *, odom_to_site: SE2, budget_s: float,
               fallback: Reporter | None = None):
    """(link, transport) for ``robot`` in the station file's fleet; ImportError without zenoh, ConnectionError.

    ``fallback``: the robot's own reporter (its outbox), for when the station stays out of reach.
    """
    from mission.fleet.transport import Endpoints, Transport

    transport = Transport(Endpoints(mode="client", connect=station.connect or station.listen))
    link = RobotLink(station.team, robot, transport.put, odom_to_site=odom_to_site, budget_s=budget_s,
                     fallback=fallback, fallback_after_s=station.fallback_after_s)
    link.station_present = False  # until its liveliness token is seen
    transport.watch_presence(keys.alive_key(station.team, keys.STATION), link.presence)
    transport.subscribe(keys.robot_key(station.team, robot, "claims"), link.receive)
    transport.announce(keys.alive_key(station.team, robot))
    return link, transport
