"""The one module that imports zenoh: a session opened from a fleet's endpoints, publishers, subscribers,
liveliness tokens and the station's queryable, each a thin wrapper that hands bytes to a callback.

Callbacks run on Zenoh's own threads: receivers only decode and queue (``mission.fleet.inbox``), so nothing
the mission owns is touched from them. Multicast scouting is off: a fleet is exactly the endpoints its
configuration names, so two fleets on one machine (or two engineers' tests) never find each other.
"""

from __future__ import annotations

import json
import socket
from dataclasses import dataclass
from typing import Any, Callable

try:
    import zenoh
except ImportError as exc:  # the fleet extra is missing: say how to get it, where the fleet is first used
    raise ImportError("the fleet needs eclipse-zenoh: pip install 'triage-mission[fleet]'") from exc

Receive = Callable[[str, bytes], None]
Presence = Callable[[str, bool], None]


@dataclass(frozen=True)
class Endpoints:
    """How a participant joins: ``mode`` peer or client, Zenoh locators to connect to and to listen on."""

    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()

    def config(self) -> "zenoh.Config":
        """The Zenoh configuration (JSON5 values), with multicast scouting disabled."""
        if self.mode not in ("peer", "client"):
            raise ValueError(f"mode must be peer or client, got {self.mode!r}")
        cfg = zenoh.Config()
        cfg.insert_json5("mode", json.dumps(self.mode))
        cfg.insert_json5("scouting/multicast/enabled", "false")
        cfg.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        if self.mode == "peer":
            cfg.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        return cfg


def free_loopback_endpoint() -> str:
    """A tcp locator on 127.0.0.1 with a port the kernel just handed out (Zenoh does not report the port it got
    for ``:0``, so the station takes one this way and tells the robots)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class Transport:
    """One Zenoh session and what it declared; ``close`` undeclares all of it."""

    def __init__(self, endpoints: Endpoints) -> None:
        try:
            self.session = zenoh.open(endpoints.config())
        except zenoh.ZError as exc:
            raise ConnectionError(f"cannot open the fleet's Zenoh session ({exc})") from None
        self._publishers: dict[str, Any] = {}
        self._held: list[Any] = []

    def put(self, key: str, payload: bytes) -> None:
        """Publish ``payload`` on ``key`` (reliable, in order with this session's other puts)."""
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._publishers[key] = self.session.declare_publisher(key)
        pub.put(payload)

    def subscribe(self, key_expr: str, receive: Receive) -> None:
        """Call ``receive(key, payload)`` for every sample on ``key_expr``."""
        def on_sample(sample: "zenoh.Sample") -> None:
            receive(str(sample.key_expr), sample.payload.to_bytes())
        self._held.append(self.session.declare_subscriber(key_expr, on_sample))

    def announce(self, key: str) -> None:
        """Declare the liveliness token ``key``: present while this session lives, gone when it dies."""
        self._held.append(self.session.liveliness().declare_token(key))

    def watch_presence(self, key_expr: str, presence: Presence) -> None:
        """Call ``presence(key, alive)`` as liveliness tokens on ``key_expr`` appear and vanish (and for those
        already there)."""
        def on_sample(sample: "zenoh.Sample") -> None:
            presence(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
        self._held.append(self.session.liveliness().declare_subscriber(key_expr, on_sample, history=True))

    def answer(self, key: str, reply: Callable[[], bytes]) -> None:
        """A queryable on ``key`` that replies with ``reply()``: the station's state for one who (re)joins."""
        def on_query(query: "zenoh.Query") -> None:
            query.reply(key, reply())
        self._held.append(self.session.declare_queryable(key, on_query))

    def ask(self, key: str, timeout_s: float = 2.0) -> list[bytes]:
        """Every reply to a query on ``key`` (Zenoh's own timeout bounds the wait)."""
        return [r.ok.payload.to_bytes() for r in self.session.get(key, timeout=timeout_s) if r.ok is not None]

    def close(self) -> None:
        """Undeclare everything and close the session."""
        for entity in reversed(self._held):
            try:
                entity.undeclare()
            except Exception:  # already gone with a dying session: nothing left to release
                pass
        self._held.clear()
        self.session.close()
