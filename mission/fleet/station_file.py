"""The station file (``triage station station.yaml``, ``triage field robot.yaml --fleet station.yaml``).

```yaml
team: site-a                      # the fleet's name: the key chunk after triage/
mode: peer                        # this participant's Zenoh mode (robots joining with --fleet are clients)
listen: [tcp/0.0.0.0:7447]        # where the station listens (peer mode)
connect: [tcp/192.168.1.10:7447]  # where a robot connects; the station may connect to routers too
silence_timeout_s: 30             # a robot silent this long loses its holds
fallback_after_s: 120             # a robot out of the station's reach this long reports through its own outbox
inspect_s: 100                    # what one inspection costs the allocation
speed_mps: 0.6                    # the robots' average pace for the allocation
bounds: [0, 0, 60, 40]            # the site (m, site frame): the allocation's planning grid
server: {url: http://127.0.0.1:8000, api: event2, outbox: station.db, token_env: DTC_TOKEN}  # optional
```
Every error names the file, the line and the field, as the scenario and robot files do.
"""

from __future__ import annotations

from dataclasses import dataclass

from mission.fleet.keys import check_name
from mission.reporting.session import ServerOptions, check_url
from mission.scenario_schema import Node, ScenarioError, optional, read_yaml


@dataclass(frozen=True)
class StationFile:
    """A validated station file."""

    path: str
    team: str
    mode: str = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    silence_timeout_s: float = 30.0
    fallback_after_s: float = 120.0
    inspect_s: float = 100.0
    speed_mps: float = 0.6
    bounds: tuple[float, float, float, float] | None = None
    server: ServerOptions | None = None


def _locators(node: Node) -> tuple[str, ...]:
    out = []
    for item in node.sequence():
        text = item.string()
        if "/" not in text:
            raise item.error(f"expected a Zenoh locator such as tcp/127.0.0.1:7447, got {text!r}")
        out.append(text)
    return tuple(out)


def _server(node: Node) -> ServerOptions:
    e = node.mapping(["url", "api", "outbox", "token_env", "token_file"], required=["url", "outbox"])
    try:
        url = check_url(e["url"].string())
    except ValueError as exc:
        raise e["url"].error(str(exc)) from None
    return ServerOptions(url=url, api=optional(e, "api", lambda n: n.choice(["event1", "event2"]), "event2"),
                         outbox=e["outbox"].string(), token_env=optional(e, "token_env", Node.string, None),
                         token_file=optional(e, "token_file", Node.string, None))


def read_station_file(path: str) -> StationFile:
    """Read and check a station file; ScenarioError naming the file, line and field."""
    root = read_yaml(path)
    e = root.mapping(["team", "mode", "listen", "connect", "silence_timeout_s", "fallback_after_s", "inspect_s",
                      "speed_mps", "bounds", "server"], required=["team"])
    team = e["team"].string()
    try:
        check_name("team", team)
    except ValueError as exc:
        raise e["team"].error(str(exc)) from None
    bounds = None
    if "bounds" in e:
        x0, y0, x1, y1 = e["bounds"].numbers(4)
        if x1 <= x0 or y1 <= y0:
            raise e["bounds"].error("expected [x_min, y_min, x_max, y_max] with max above min")
        bounds = (x0, y0, x1, y1)
    out = StationFile(path=path, team=team, mode=optional(e, "mode", lambda n: n.choice(["peer", "client"]), "peer"),
                      listen=optional(e, "listen", _locators, ()), connect=optional(e, "connect", _locators, ()),
                      silence_timeout_s=optional(e, "silence_timeout_s", lambda n: n.number(positive=True), 30.0),
                      fallback_after_s=optional(e, "fallback_after_s", lambda n: n.number(minimum=0), 120.0),
                      inspect_s=optional(e, "inspect_s", lambda n: n.number(minimum=0), 100.0),
                      speed_mps=optional(e, "speed_mps", lambda n: n.number(positive=True, maximum=3.0), 0.6),
                      bounds=bounds, server=optional(e, "server", _server, None))
    if out.mode == "client" and not out.connect:
        raise root.error("a client station needs connect: endpoints", field="connect")
    if out.mode == "peer" and not out.listen and not out.connect:
        raise root.error("a peer station needs listen: or connect: endpoints", field="listen")
    return out


def load_or_explain(path: str, stream) -> StationFile | None:
    """The station file, or None after its one-line error on ``stream``."""
    try:
        return read_station_file(path)
    except ScenarioError as exc:
        print(f"error: {exc}", file=stream)
        return None
