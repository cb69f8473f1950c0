"""Scenario files: a simulated world (obstacles, casualties, the simulated robot, faults) plus the mission parts.

A scenario is what the simulator backend runs: its ``site:`` and ``mission:`` sections are the same mission
configuration a robot's mission file holds (``mission.mission_config``); the rest is the world the simulated
devices observe, and what a correct run should achieve. The schema is documented in ``docs/scenarios.md``.
``load_scenario`` validates everything up front and raises ``ScenarioError`` naming the file, line and field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

from hardware.geodesy import GeoOrigin
from hardware.geometry import SE2
from hardware.sim.actuators import GimbalLimits
from hardware.sim.base import BaseLimits
from hardware.sim.people_sensor import SensorModel
from hardware.sim.robot import Fault, RobotConfig
from hardware.sim.world import LIMBS, POSTURES, Amputation, Box, Casualty, Injuries, Site, Vitals, World
from mission.mission_config import MissionConfig, MissionParams, SiteConfig, read_mission, read_site
from mission.overrides import OverrideError, apply_override, under
from mission.scenario_schema import Node, ScenarioError, optional, read_yaml

MAX_TAG_ID = 586  # tag36h11 has 587 codes


@dataclass(frozen=True)
class Expected:
    """What a correct run should achieve (checked by ``triage run`` when given)."""

    reported: int | None = None
    min_score: float | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario."""

    name: str
    path: str
    seed: int
    world: World
    robot: RobotConfig
    mission: MissionParams
    faults: tuple[Fault, ...] = ()
    occluded_tags: frozenset[str] = frozenset()
    expected: Expected = field(default_factory=Expected)
    golden_windows: Mapping[str, tuple[float, float]] = field(default_factory=dict)  # casualty name -> [start, end] s
    robots: tuple[tuple[str, RobotConfig], ...] = ()  # a fleet (``robots:``): name and robot each; ``robot`` is the first

    def for_robot(self, name: str) -> "Scenario":
        """The scenario one robot of the fleet runs: its own start, and a seed of its own for its sensors' noise."""
        index = next((i for i, (n, _) in enumerate(self.robots) if n == name), None)
        if index is None:
            raise KeyError(f"no robot {name!r} in {self.path} (robots: {', '.join(n for n, _ in self.robots)})")
        return dataclasses.replace(self, robot=self.robots[index][1], seed=self.seed + 1000 * index, robots=())

    def mission_config(self) -> MissionConfig:
        """The parts every backend shares: the site's fence and origin, and the mission's parameters."""
        site = self.world.site
        return MissionConfig(name=self.name, site=SiteConfig(site.x_min, site.y_min, site.x_max, site.y_max,
                                                             self.world.origin), params=self.mission)


def _site(node: Node) -> tuple[Site, GeoOrigin, bool]:
    site, e = read_site(node, extra_keys=("night",))
    return Site(*site.bounds), site.origin, optional(e, "night", Node.boolean, World.__dataclass_fields__["night"].default)


def _obstacle(node: Node) -> Box:
    e = node.mapping(["x", "y", "size", "height", "yaw_deg", "material"], required=["x", "y", "size"])
    sx, sy = e["size"].numbers(2)
    if sx <= 0 or sy <= 0:
        raise e["size"].error("sizes must be positive")
    return Box(e["x"].number(), e["y"].number(), sx, sy, optional(e, "height", lambda n: n.number(positive=True), 1.0),
               math.radians(optional(e, "yaw_deg", Node.number, 0.0)), optional(e, "material", Node.string, "concrete"))


def _vitals(node: Node) -> Vitals:
    e = node.mapping(["heart_rate_bpm", "respiration_rate_bpm", "breathing", "body_motion", "temperature_c"])
    d = Vitals()
    return Vitals(
        heart_rate_bpm=optional(e, "heart_rate_bpm", lambda n: n.number(minimum=20, maximum=250), d.heart_rate_bpm),
        respiration_rate_bpm=optional(e, "respiration_rate_bpm", lambda n: n.number(minimum=0, maximum=70),
                                      d.respiration_rate_bpm),
        breathing=optional(e, "breathing", lambda n: n.choice(["regular", "irregular", "apnoea"]), d.breathing),
        body_motion=optional(e, "body_motion", lambda n: n.choice(["still", "rocking", "shift"]), d.body_motion),
        temperature_c=optional(e, "temperature_c", lambda n: n.number(minimum=25, maximum=45), d.temperature_c))


def _injuries(node: Node) -> Injuries:
    e = node.mapping(["severe_hemorrhage", "trauma_head", "trauma_torso", "amputations", "alertness"])
    amputations = []
    seen = set()
    for item in optional(e, "amputations", Node.sequence, []):
        a = item.mapping(["limb", "level"], required=["limb"])
        limb = a["limb"].choice(LIMBS)
        if limb in seen:
            raise a["limb"].error(f"{limb} is amputated twice")
        seen.add(limb)
        amputations.append(Amputation(limb, optional(a, "level", lambda n: n.choice(["below", "above"]), "below")))
    ocular = verbal = motor = 0
    if "alertness" in e:
        al = e["alertness"].mapping(["ocular", "verbal", "motor"])
        ocular = optional(al, "ocular", lambda n: n.integer(minimum=0, maximum=1), 0)
        verbal = optional(al, "verbal", lambda n: n.integer(minimum=0, maximum=2), 0)
        motor = optional(al, "motor", lambda n: n.integer(minimum=0, maximum=2), 0)
    return Injuries(severe_hemorrhage=optional(e, "severe_hemorrhage", Node.boolean, False),
                    trauma_head=optional(e, "trauma_head", Node.boolean, False),
                    trauma_torso=optional(e, "trauma_torso", Node.boolean, False),
                    amputations=tuple(amputations), alertness_ocular=ocular, alertness_verbal=verbal,
                    alertness_motor=motor)


_CASUALTY_KEYS = ["name", "position", "heading_deg", "posture", "tag_id", "tag_occluded", "tag_offset", "height_m",
                  "skin_tone", "vitals", "injuries", "golden_window_s"]


def _golden_window(node: Node) -> tuple[float, float]:
    """[start, end] in mission seconds, start before end (scoring's golden window)."""
    start, end = node.numbers(2)
    if start < 0 or end <= start:
        raise node.error(f"[{start:g}, {end:g}] must be [start, end] with 0 <= start < end")
    return start, end


def _casualty(node: Node, site: Site) -> tuple[Casualty, bool]:
    e = node.mapping(_CASUALTY_KEYS, required=["name", "position"])
    x, y = e["position"].numbers(2)
    if not site.contains(x, y):
        raise e["position"].error(f"({x}, {y}) lies outside the site bounds "
                                  f"[{site.x_min}, {site.y_min}, {site.x_max}, {site.y_max}]")
    d = Casualty("", 0.0, 0.0)
    casualty = Casualty(
        name=e["name"].string(), x=x, y=y,
        heading=math.radians(optional(e, "heading_deg", Node.number, math.degrees(d.heading))),
        posture=optional(e, "posture", lambda n: n.choice(POSTURES), d.posture),
        tag_id=optional(e, "tag_id", lambda n: n.optional_integer(minimum=0, maximum=MAX_TAG_ID), d.tag_id),
        tag_offset=tuple(optional(e, "tag_offset", lambda n: n.numbers(2), d.tag_offset)),
        height_m=optional(e, "height_m", lambda n: n.number(minimum=0.5, maximum=2.3), d.height_m),
        skin_tone=optional(e, "skin_tone", lambda n: n.number(minimum=0.0, maximum=1.0), d.skin_tone),
        vitals=optional(e, "vitals", _vitals, d.vitals),
        injuries=optional(e, "injuries", _injuries, d.injuries))
    return casualty, optional(e, "tag_occluded", Node.boolean, False)


_ROBOT_KEYS = ["start", "max_speed_mps", "max_yaw_rate_dps", "odometry_drift", "gimbal_yaw_limit_deg"]


def _fleet(node: Node, site: Site) -> tuple[tuple[str, RobotConfig], ...]:
    """``robots:``: a name (a Zenoh key chunk, unique) and the ``robot:`` fields for each."""
    from mission.fleet.keys import check_name

    robots: list[tuple[str, RobotConfig]] = []
    for item in node.sequence():
        e = item.mapping(["name", *_ROBOT_KEYS], required=["name", "start"])
        name = e["name"].string()
        try:
            check_name("robot", name)
        except ValueError as exc:
            raise e["name"].error(str(exc)) from None
        if name in (n for n, _ in robots):
            raise e["name"].error(f"robot name {name!r} is used twice")
        robots.append((name, _robot(item, site, allow_name=True)))
    if not robots:
        raise node.error("a fleet needs at least one robot")
    return tuple(robots)


def _robot(node: Node, site: Site, allow_name: bool = False) -> RobotConfig:
    e = node.mapping(_ROBOT_KEYS + (["name"] if allow_name else []))
    start = _default_start(site)
    if "start" in e:
        s = e["start"].mapping(["x", "y", "yaw_deg"], required=["x", "y"])
        start = SE2(s["x"].number(), s["y"].number(), math.radians(optional(s, "yaw_deg", Node.number, 0.0)))
        if not site.contains(start.x, start.y):
            raise e["start"].error("the robot starts outside the site bounds")
    b, g = BaseLimits(), GimbalLimits()
    drift = optional(e, "odometry_drift", lambda n: n.number(minimum=0, maximum=0.2), b.odometry_scale_error)
    yaw_rate_dps = optional(e, "max_yaw_rate_dps", lambda n: n.number(positive=True, maximum=360),
                            math.degrees(b.max_yaw_rate_rps))
    base = BaseLimits(max_speed_mps=optional(e, "max_speed_mps", lambda n: n.number(positive=True, maximum=3.0), b.max_speed_mps),
                      max_yaw_rate_rps=math.radians(yaw_rate_dps),
                      odometry_scale_error=drift, odometry_yaw_error=drift / 10.0)
    yaw_limit_deg = optional(e, "gimbal_yaw_limit_deg", lambda n: n.number(minimum=30, maximum=360), math.degrees(g.yaw_limit_rad))
    gimbal = GimbalLimits(yaw_limit_rad=math.radians(yaw_limit_deg))
    return RobotConfig(start=start, base=base, gimbal=gimbal)


def _people_sensor(node: Node) -> tuple[str, SensorModel]:
    e = node.mapping(["kind", "range_m", "miss_rate", "position_noise_m", "scan_period_s"])
    kind = optional(e, "kind", lambda n: n.choice(["lidar", "modelled"]), RobotConfig().people_source)
    d = SensorModel()
    return kind, SensorModel(range_m=optional(e, "range_m", lambda n: n.number(positive=True), d.range_m),
                             miss_rate=optional(e, "miss_rate", lambda n: n.number(minimum=0, maximum=0.95), d.miss_rate),
                             position_noise_m=optional(e, "position_noise_m", lambda n: n.number(minimum=0, maximum=2),
                                                       d.position_noise_m),
                             scan_period_s=optional(e, "scan_period_s", lambda n: n.number(positive=True), d.scan_period_s))


def _fault(node: Node) -> Fault:
    e = node.mapping(["at_s", "kind", "device", "duration_s"], required=["at_s", "kind"])
    return Fault(at_s=e["at_s"].number(minimum=0), kind=e["kind"].choice(["camera_dropout", "gimbal_stall", "estop"]),
                 device=optional(e, "device", Node.string, ""),
                 duration_s=optional(e, "duration_s", lambda n: n.number(minimum=0), 0.0))


def _expected(node: Node) -> Expected:
    e = node.mapping(["reported", "min_score"])
    return Expected(reported=optional(e, "reported", lambda n: n.integer(minimum=0), None),
                    min_score=optional(e, "min_score", lambda n: n.number(minimum=0), None))


TOP_LEVEL_KEYS = ["name", "seed", "site", "obstacles", "casualties", "robot", "robots", "people_sensor", "mission",
                  "faults", "expected"]


def load_scenario(path: str, overrides: Sequence[tuple[str, str]] = ()) -> Scenario:
    """Read and validate a scenario file; raises ScenarioError naming the file, line and field.

    ``overrides`` are ``(dotted key, YAML value)`` pairs (``--set``, ``--seed``) written into the file's node tree
    before it is read, so they pass the same checks; an error about an overridden value names its ``--set``.
    """
    root = read_yaml(path)
    try:
        for key, value in overrides:
            apply_override(root.node, key, value)
    except OverrideError as exc:
        raise ScenarioError(path, None, "", str(exc)) from None
    try:
        return _read(root, path)
    except ScenarioError as exc:
        if not overrides:
            raise
        given = ", ".join(_option(k, v) for k, v in overrides)
        mine = next(((k, v) for k, v in overrides if under(exc.field, k) or under(k, exc.field)), None)
        if mine is None:  # a check across fields that an override changed: the file's line still helps
            raise ScenarioError(exc.path, exc.line, exc.field, f"{exc.message} (with {given})") from None
        raise ScenarioError(exc.path, None, exc.field, f"{exc.message} (from {_option(*mine)})") from None


def _read(root: Node, path: str) -> Scenario:
    e = root.mapping(TOP_LEVEL_KEYS, required=["name", "site", "casualties"])
    site, origin, night = _site(e["site"])
    obstacles = tuple(_obstacle(n) for n in optional(e, "obstacles", Node.sequence, []))
    casualties, occluded, tags, names = [], set(), {}, set()
    windows: dict[str, tuple[float, float]] = {}
    for item in e["casualties"].sequence():
        casualty, tag_occluded = _casualty(item, site)
        fields = item.mapping(_CASUALTY_KEYS)
        inside = next((i for i, box in enumerate(obstacles) if box.contains(casualty.x, casualty.y)), None)
        if inside is not None:
            raise fields["position"].error(f"({casualty.x:g}, {casualty.y:g}) lies inside obstacles[{inside}]")
        if casualty.name in names:
            raise fields["name"].error(f"casualty name {casualty.name!r} is used twice")
        names.add(casualty.name)
        if casualty.tag_id is not None:
            if casualty.tag_id in tags:
                raise fields["tag_id"].error(f"tag id {casualty.tag_id} is already used by casualty {tags[casualty.tag_id]!r}")
            tags[casualty.tag_id] = casualty.name
        if tag_occluded:
            occluded.add(casualty.name)
        if "golden_window_s" in fields:
            windows[casualty.name] = _golden_window(fields["golden_window_s"])
        casualties.append(casualty)
    if not casualties:
        raise e["casualties"].error("a scenario needs at least one casualty")
    if "robot" in e and "robots" in e:
        raise e["robots"].error("give either robot: (one robot) or robots: (a fleet), not both")
    fleet = _fleet(e["robots"], site) if "robots" in e else ()
    robot = fleet[0][1] if fleet else optional(e, "robot", lambda n: _robot(n, site), None) or _robot_default(site)
    if "people_sensor" in e:
        kind, model = _people_sensor(e["people_sensor"])
        robot = dataclasses.replace(robot, people_sensor=model, people_source=kind)
        fleet = tuple((n, dataclasses.replace(r, people_sensor=model, people_source=kind)) for n, r in fleet)
    for box in obstacles:
        for i, (_, r) in enumerate(fleet):
            if box.contains(r.start.x, r.start.y, r.base.body_radius_m):
                raise e["robots"].sequence()[i].error("the robot starts inside an obstacle")
        if box.contains(robot.start.x, robot.start.y, robot.base.body_radius_m):
            raise e["robot"].error("the robot starts inside an obstacle") if "robot" in e else root.error(
                "the default robot start (site corner + 1 m) lies inside an obstacle; set robot.start")
    world = World(site=site, origin=origin, obstacles=obstacles, casualties=tuple(casualties), night=night)
    return Scenario(name=e["name"].string(), path=path, seed=optional(e, "seed", lambda n: n.integer(minimum=0), 0),
                    world=world, robot=robot, mission=optional(e, "mission", read_mission, MissionParams()),
                    faults=tuple(_fault(n) for n in optional(e, "faults", Node.sequence, [])),
                    occluded_tags=frozenset(occluded), expected=optional(e, "expected", _expected, Expected()),
                    golden_windows=windows, robots=fleet)


def load_or_explain(path: str, stream, overrides: Sequence[tuple[str, str]] = ()) -> Scenario | None:
    """The scenario, or None after printing its one-line error to ``stream`` (the CLI's exit-2 path)."""
    try:
        return load_scenario(path, overrides)
    except ScenarioError as exc:
        print(f"error: {exc}", file=stream)
        return None


def _option(key: str, value: str) -> str:
    """An override as the user gave it on the command line."""
    return f"--seed {value}" if key == "seed" else f"--set {key}={value}"


def _default_start(site: Site) -> SE2:
    """Where the robot starts when the scenario does not say: 1 m in from the site's south-west corner."""
    return SE2(site.x_min + 1.0, site.y_min + 1.0, 0.0)


def _robot_default(site: Site) -> RobotConfig:
    return RobotConfig(start=_default_start(site))


__all__ = ["Scenario", "ScenarioError", "Expected", "load_scenario", "load_or_explain"]
