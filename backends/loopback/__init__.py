"""The loopback backend: fakes of the real devices' wire protocols, driven by one simulated world.

``triage run SCENARIO --backend loopback`` runs the scenario's world behind a fake Spot (gRPC over TLS), a fake
SimpleBGC board (a pseudo-terminal) and a fake phone (ARKit frames over a WebSocket), and the mission talks to
them through the real drivers (``docs/loopback.md``). The fakes' modules are imported only when used, so the
ARKit sender (``triage arkit-play``) needs only its own extra.
"""

from __future__ import annotations

from typing import Any

#: A robot file cannot name this backend's devices: it brings a whole simulated robot (``triage run --backend``).
DEVICES: dict[str, tuple[str, ...]] = {}
SECTION: tuple[str, ...] = ()


def start(*args: Any, **kwargs: Any) -> Any:
    """Serve the fakes for a scenario and build the drivers on them (``backends.loopback.run.start``)."""
    from backends.loopback.run import start as start_backend

    return start_backend(*args, **kwargs)


def run_mission(*args: Any, **kwargs: Any) -> Any:
    """Run a scenario on the drivers over the fakes (``backends.loopback.run.run_mission``)."""
    from backends.loopback.run import run_mission as run

    return run(*args, **kwargs)


def default_time_scale() -> float:
    """Mission seconds per wall second when ``--time-scale`` is not given."""
    from backends.loopback.backend import DEFAULT_TIME_SCALE

    return DEFAULT_TIME_SCALE
