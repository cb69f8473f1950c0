"""The mission configuration every backend shares: the site (geofence, geodetic origin) and the mission's parameters.

A scenario file and a robot's mission file hold the same ``site:`` and ``mission:`` sections, read here once,
with every default declared once in the dataclasses below and every error naming file, line and field.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hardware.geodesy import GeoOrigin
from mission.scenario_schema import Node, optional, read_yaml


@dataclass(frozen=True)
class WindowTimes:
    """How long each timed step may take, in seconds, and how often frames are kept."""

    identify_s: float = 20.0
    settle_s: float = 3.0
    face_s: float = 15.0
    chest_s: float = 20.0
    capture_fps: float = 15.0
    multiview_fps: float = 1.0
    # Extra views of limbs the multi-view window left not testable (0: none). Off by default: on site_12, 20 s
    # per unsure casualty cost more in casualties left uninspected (score 176 to 160) than the limbs won back.
    extra_view_s: float = 0.0


@dataclass(frozen=True)
class MissionParams:
    """What the mission is asked to do and how."""

    radius_m: float = 2.5
    polygon_steps: int = 8
    direction: str = "ccw"
    time_budget_s: float = 1200.0
    standoff_clearance_m: float = 0.6
    exploration_spacing_m: float = 8.0
    windows: WindowTimes = field(default_factory=WindowTimes)
    team: str = "triage-mission"
    system: str = "sim-spot-1"
    report_not_testable: bool = False
    mapping: str = "lidar"  # "lidar": the map the robot builds from its scans; "truth": the simulator's footprints


@dataclass(frozen=True)
class SiteConfig:
    """The geofence (a rectangle in site metres, x east, y north) and the geodetic origin of the site frame."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float
    origin: GeoOrigin = GeoOrigin(39.0, -77.0)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max)."""
        return (self.x_min, self.y_min, self.x_max, self.y_max)

    @property
    def fence(self) -> list[tuple[float, float]]:
        """The geofence polygon, counter-clockwise."""
        return [(self.x_min, self.y_min), (self.x_max, self.y_min), (self.x_max, self.y_max), (self.x_min, self.y_max)]

    def contains(self, x: float, y: float) -> bool:
        """Whether a site point lies inside the fence."""
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max


@dataclass(frozen=True)
class MissionConfig:
    """A mission file: where the robot works and what it is asked to do."""

    name: str
    site: SiteConfig
    params: MissionParams = field(default_factory=MissionParams)


SITE_KEYS = ["bounds", "origin"]


def read_site(node: Node, extra_keys: tuple[str, ...] = ()) -> tuple[SiteConfig, dict[str, Node]]:
    """The ``site:`` section, and its entries so a backend can read keys of its own (``extra_keys``)."""
    e = node.mapping(SITE_KEYS + list(extra_keys), required=["bounds"])
    x0, y0, x1, y1 = e["bounds"].numbers(4)
    if x1 <= x0 or y1 <= y0:
        raise e["bounds"].error("expected [x_min, y_min, x_max, y_max] with max > min")
    origin = SiteConfig.__dataclass_fields__["origin"].default
    if "origin" in e:
        o = e["origin"].mapping(["latitude", "longitude"], required=["latitude", "longitude"])
        origin = GeoOrigin(o["latitude"].number(minimum=-90, maximum=90), o["longitude"].number(minimum=-180, maximum=180))
    return SiteConfig(x0, y0, x1, y1, origin), e


def read_windows(node: Node) -> WindowTimes:
    """The ``mission.windows`` section."""
    e = node.mapping(["identify_s", "settle_s", "face_s", "chest_s", "capture_fps", "multiview_fps", "extra_view_s"])
    d = WindowTimes()
    pos = lambda n: n.number(positive=True)  # noqa: E731
    return WindowTimes(identify_s=optional(e, "identify_s", pos, d.identify_s),
                       settle_s=optional(e, "settle_s", lambda n: n.number(minimum=0), d.settle_s),
                       face_s=optional(e, "face_s", pos, d.face_s), chest_s=optional(e, "chest_s", pos, d.chest_s),
                       capture_fps=optional(e, "capture_fps", lambda n: n.number(positive=True, maximum=60), d.capture_fps),
                       multiview_fps=optional(e, "multiview_fps", lambda n: n.number(positive=True, maximum=30), d.multiview_fps),
                       extra_view_s=optional(e, "extra_view_s", lambda n: n.number(minimum=0, maximum=300), d.extra_view_s))


def read_mission(node: Node) -> MissionParams:
    """The ``mission:`` section."""
    e = node.mapping(["radius_m", "polygon_steps", "direction", "time_budget_s", "standoff_clearance_m",
                      "exploration_spacing_m", "windows", "team", "system", "report_not_testable", "mapping"])
    d = MissionParams()
    return MissionParams(
        radius_m=optional(e, "radius_m", lambda n: n.number(positive=True, maximum=20), d.radius_m),
        polygon_steps=optional(e, "polygon_steps", lambda n: n.integer(minimum=3, maximum=72), d.polygon_steps),
        direction=optional(e, "direction", lambda n: n.choice(["ccw", "cw"]), d.direction),
        time_budget_s=optional(e, "time_budget_s", lambda n: n.number(positive=True, maximum=7200), d.time_budget_s),
        standoff_clearance_m=optional(e, "standoff_clearance_m", lambda n: n.number(minimum=0, maximum=3), d.standoff_clearance_m),
        exploration_spacing_m=optional(e, "exploration_spacing_m", lambda n: n.number(minimum=1), d.exploration_spacing_m),
        windows=optional(e, "windows", read_windows, d.windows),
        team=optional(e, "team", Node.string, d.team), system=optional(e, "system", Node.string, d.system),
        report_not_testable=optional(e, "report_not_testable", Node.boolean, d.report_not_testable),
        mapping=optional(e, "mapping", lambda n: n.choice(["lidar", "truth"]), d.mapping))


def load_mission_file(path: str) -> MissionConfig:
    """Read a mission file (``name``, ``site``, ``mission``); raises ScenarioError naming file, line and field."""
    e = read_yaml(path).mapping(["name", "site", "mission"], required=["name", "site"])
    site, _ = read_site(e["site"])
    return MissionConfig(name=e["name"].string(), site=site, params=optional(e, "mission", read_mission, MissionParams()))
