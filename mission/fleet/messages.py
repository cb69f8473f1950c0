"""The fleet's messages: versioned dataclasses, JSON on the wire, validated on receipt.

Every message carries ``v`` (the schema version), ``kind`` (its topic), ``team`` and ``robot`` (the robot it
is from or, for ``claims``, to). ``decode`` checks all of it against the key it arrived on and every field's
type and range; anything else raises ``BadMessage`` with the reason, which the receiver counts and drops
(``DropCounter``): a malformed or foreign message never reaches the station's or a robot's state.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar

from mission.fleet import keys

VERSION = 1
MAX_BYTES = 256 * 1024  # a report body with its fields is ~2 KB; an image never travels on the fleet's keys
MAX_ITEMS = 512


class BadMessage(ValueError):
    """A message that is not one of ours: malformed, of another version or team, or on the wrong key."""


# --- field checkers: value -> value, or BadMessage naming what is wrong ------------------------------------
Check = Callable[[Any], Any]


def _int(lo: int = 0, hi: int = 2**53) -> Check:
    def check(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise BadMessage(f"expected a whole number in [{lo}, {hi}], got {v!r:.40}")
        return v
    return check


def _num(lo: float = -1e7, hi: float = 1e7) -> Check:
    def check(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
            raise BadMessage(f"expected a finite number in [{lo:g}, {hi:g}], got {v!r:.40}")
        return float(v)
    return check


def _str(max_len: int = 200) -> Check:
    def check(v: Any) -> str:
        if not isinstance(v, str) or len(v) > max_len:
            raise BadMessage(f"expected text of at most {max_len} characters, got {type(v).__name__}")
        return v
    return check


def _bool(v: Any) -> bool:
    if not isinstance(v, bool):
        raise BadMessage(f"expected true or false, got {v!r:.40}")
    return v


def _optional(inner: Check) -> Check:
    return lambda v: None if v is None else inner(v)


def _list(inner: Check) -> Check:
    def check(v: Any) -> list:
        if not isinstance(v, list) or len(v) > MAX_ITEMS:
            raise BadMessage(f"expected a list of at most {MAX_ITEMS} items")
        return [inner(x) for x in v]
    return check


def _record(cls: type) -> Check:
    return lambda v: _build(cls, v)


def _body(v: Any) -> dict[str, Any]:
    if not isinstance(v, dict) or not isinstance(v.get("casualty_id"), int) or isinstance(v.get("casualty_id"), bool):
        raise BadMessage("a result's body must be a DTC report with an integer casualty_id")
    return v


def _build(cls: type, raw: Any) -> Any:
    """An instance of the dataclass ``cls`` from a JSON object, checking each field with ``cls.CHECKS``."""
    if not isinstance(raw, dict):
        raise BadMessage(f"expected an object for {cls.__name__}, got {type(raw).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    extra = set(raw) - names - {"v", "kind"}
    if extra:
        raise BadMessage(f"unknown field {sorted(extra)[0]!r:.40} in {cls.__name__}")
    values = {}
    for f in dataclasses.fields(cls):
        if f.name not in raw:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise BadMessage(f"{cls.__name__} lacks {f.name!r}")
            continue
        try:
            values[f.name] = cls.CHECKS[f.name](raw[f.name])
        except BadMessage as exc:
            raise BadMessage(f"{cls.__name__}.{f.name}: {exc}") from None
    return cls(**values)


# --- the records inside messages ----------------------------------------------------------------------------
@dataclass(frozen=True)
class TrackSeen:
    """One of a robot's confirmed people tracks, in the site frame, and where its mission is with it."""

    track: int
    x: float
    y: float
    state: str
    CHECKS: ClassVar[dict[str, Check]] = {"track": _int(-2**31, 2**31), "x": _num(), "y": _num(),
                                          "state": _str(20)}


@dataclass(frozen=True)
class Hold:
    """A casualty the station gives a robot: the fused id, where it is, and the robot's own tracks of it."""

    casualty: int
    x: float
    y: float
    tracks: list[int] = field(default_factory=list)
    CHECKS: ClassVar[dict[str, Check]] = {"casualty": _int(1), "x": _num(), "y": _num(),
                                          "tracks": _list(_int(-2**31, 2**31))}


# --- messages -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Message:
    """What every message carries: the team and the robot it is from (or to, for claims)."""

    team: str
    robot: str
    KIND: ClassVar[str] = ""
    CHECKS: ClassVar[dict[str, Check]] = {}

    def encode(self) -> bytes:
        """The JSON bytes that go on the wire."""
        body = {"v": VERSION, "kind": self.KIND}
        body.update(dataclasses.asdict(self))
        return json.dumps(body, separators=(",", ":"), sort_keys=True).encode()


_BASE: dict[str, Check] = {"team": _str(64), "robot": _str(64)}


@dataclass(frozen=True)
class Detections(Message):
    """A robot's confirmed tracks (site frame), sent when they change."""

    seq: int = 0
    t: float = 0.0
    tracks: list[TrackSeen] = field(default_factory=list)
    KIND: ClassVar[str] = "detections"
    CHECKS: ClassVar[dict[str, Check]] = {**_BASE, "seq": _int(), "t": _num(0), "tracks": _list(_record(TrackSeen))}


@dataclass(frozen=True)
class State(Message):
    """A robot's pose (site frame), what it is doing, and its link's view of things; about once a second."""

    seq: int = 0
    t: float = 0.0
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    remaining_s: float = 0.0
    behaviour: str = ""
    window: str = ""
    window_left_s: float | None = None
    gimbal_yaw: float = 0.0
    inspecting: int | None = None  # the fused casualty under inspection
    exploration_done: bool = False
    finished: bool = False
    queued_results: int = 0
    reconnected: bool = False  # back from a link cut: the station re-sends its claims
    dropped: int = 0
    KIND: ClassVar[str] = "state"
    CHECKS: ClassVar[dict[str, Check]] = {
        **_BASE, "seq": _int(), "t": _num(0), "x": _num(), "y": _num(), "yaw": _num(-10, 10),
        "remaining_s": _num(-1e7), "behaviour": _str(), "window": _str(40), "window_left_s": _optional(_num()),
        "gimbal_yaw": _num(-10, 10), "inspecting": _optional(_int(1)), "exploration_done": _bool,
        "finished": _bool, "queued_results": _int(), "reconnected": _bool, "dropped": _int()}


@dataclass(frozen=True)
class Result(Message):
    """One casualty report a robot made: sent until the station acknowledges its ``result_id``."""

    seq: int = 0
    t: float = 0.0
    result_id: str = ""
    track: int = 0
    casualty: int | None = None  # the fused casualty, when the robot held it
    held: bool = False  # inspected as a hold (a report flushed at the end for a casualty it never held is not)
    complete: bool = False  # the inspection ran to its report (not a location-only flush)
    body: dict[str, Any] = field(default_factory=dict)
    reported: bool = False  # the robot sent it through its own outbox while the station was out of reach
    KIND: ClassVar[str] = "results"
    CHECKS: ClassVar[dict[str, Check]] = {**_BASE, "seq": _int(), "t": _num(0), "result_id": _str(80),
                                          "track": _int(-2**31, 2**31), "casualty": _optional(_int(1)),
                                          "held": _bool, "complete": _bool, "body": _body, "reported": _bool}


@dataclass(frozen=True)
class Claims(Message):
    """The station to one robot: what it holds now, which results it has, whether anything is left for it."""

    version: int = 0
    t: float = 0.0
    holds: list[Hold] = field(default_factory=list)
    acked: list[str] = field(default_factory=list)
    settled: bool = False  # nothing unreported is left unheld: a robot done with its holds may finish
    KIND: ClassVar[str] = "claims"
    CHECKS: ClassVar[dict[str, Check]] = {**_BASE, "version": _int(), "t": _num(0), "holds": _list(_record(Hold)),
                                          "acked": _list(_str(80)), "settled": _bool}


@dataclass(frozen=True)
class Tree(Message):
    """A robot's behaviour tree, one line per running node: for the operator's view only."""

    t: float = 0.0
    lines: list[str] = field(default_factory=list)
    KIND: ClassVar[str] = "tree"
    CHECKS: ClassVar[dict[str, Check]] = {**_BASE, "t": _num(0), "lines": _list(_str(200))}


@dataclass(frozen=True)
class Stepped(Message):
    """Lockstep simulation: a robot has run every tick up to tick ``k``'s horizon; ``seq`` is its last message."""

    k: int = 0
    seq: int = 0
    done: bool = False
    KIND: ClassVar[str] = "stepped"
    CHECKS: ClassVar[dict[str, Check]] = {**_BASE, "k": _int(), "seq": _int(), "done": _bool}


@dataclass(frozen=True)
class Tick(Message):
    """Lockstep simulation: run until mission time ``t``; first hold claims of version ``plans[robot]``."""

    k: int = 0
    t: float = 0.0
    plans: dict[str, int] = field(default_factory=dict)
    end: bool = False
    KIND: ClassVar[str] = "tick"
    CHECKS: ClassVar[dict[str, Check]] = {**_BASE, "k": _int(), "t": _num(0), "end": _bool,
                                          "plans": lambda v: _plans(v)}


def _plans(v: Any) -> dict[str, int]:
    if not isinstance(v, dict) or len(v) > MAX_ITEMS:
        raise BadMessage("expected an object of robot -> claims version")
    return {_str(64)(k): _int()(n) for k, n in v.items()}


BY_TOPIC: dict[str, type] = {c.KIND: c for c in (Detections, State, Result, Claims, Tree, Stepped, Tick)}


def decode(key: str, payload: bytes, team: str) -> Message:
    """The message on ``key``, checked against the key and ``team``; BadMessage saying why it is refused."""
    where = keys.split(key)
    if where is None:
        raise BadMessage(f"key {key!r:.80} is not a fleet key")
    key_team, who, topic = where
    if key_team != team:
        raise BadMessage(f"foreign team {key_team!r}")
    cls = BY_TOPIC.get(topic)
    if cls is None:
        raise BadMessage(f"unknown topic {topic!r}")
    if len(payload) > MAX_BYTES:
        raise BadMessage(f"{len(payload)} bytes is over the {MAX_BYTES}-byte limit")
    try:
        raw = json.loads(payload)
    except (UnicodeDecodeError, ValueError) as exc:
        raise BadMessage(f"not JSON ({type(exc).__name__})") from None
    if not isinstance(raw, dict):
        raise BadMessage("not a JSON object")
    if raw.get("v") != VERSION:
        raise BadMessage(f"schema version {raw.get('v')!r:.20} (this build reads {VERSION})")
    if raw.get("kind") != topic:
        raise BadMessage(f"a {str(raw.get('kind'))[:20]!r} message on the {topic!r} key")
    msg = _build(cls, raw)
    if msg.team != team:
        raise BadMessage(f"foreign team {msg.team!r} in the message")
    if who != msg.robot and not (who == keys.STATION and cls is Tick):
        raise BadMessage(f"robot {msg.robot!r} in a message on robot {who!r}'s key")
    return msg


class DropCounter:
    """Counts refused messages by reason's first words and by key: what the operator view and the tests read."""

    def __init__(self) -> None:
        self.total = 0
        self.by_key: Counter[str] = Counter()
        self.last_reason = ""

    def drop(self, key: str, reason: str) -> None:
        """Count one refused message."""
        self.total += 1
        self.by_key[key[:120]] += 1
        self.last_reason = reason[:200]
