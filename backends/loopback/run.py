"""Run a scenario on the loopback backend: the field loop (wall clock, 20 Hz of mission time) over the fakes.

``start`` serves the fakes and builds the drivers, so a fake that cannot start is one message before any output
file is opened; ``run_mission`` ticks the mission on them and closes everything, whatever happens.
"""

from __future__ import annotations

import sys
from typing import Any, Callable, Sequence

from mission.backends import BackendError
from mission.context import Reporter
from mission.loop import TICK_S, Observer, StopRequest, WallPacing, run_loop
from mission.result import MissionResult, mission_result
from mission.runtime import MissionInputs, build_mission
from skills.outcome import WindowSkill

from backends.loopback.backend import DEFAULT_TIME_SCALE, LoopbackBackend
from backends.loopback.world_bridge import LoopbackError
from backends.sim.scenario import Scenario

#: How long a worker thread may hold the GIL before the tick loop gets it back (as ``triage field`` sets it).
GIL_SWITCH_S = 0.0005


def start(scenario: Scenario, *, time_scale: float = DEFAULT_TIME_SCALE, spot_port: int = 0,
          phone_port: int = 0) -> LoopbackBackend:
    """The scenario's world behind the fakes, with the drivers built on them; BackendError saying what failed.

    The fakes listen on 127.0.0.1, on ephemeral ports unless ``spot_port`` or ``phone_port`` name one.
    """
    if not time_scale > 0:
        raise BackendError(f"--time-scale must be positive, got {time_scale:g}")
    backend = LoopbackBackend(scenario, time_scale=time_scale, spot_port=spot_port, phone_port=phone_port)
    try:
        backend.start()
    except LoopbackError as exc:
        raise BackendError(f"loopback: {exc}") from None
    return backend


def run_mission(scenario: Scenario, *, backend: LoopbackBackend | None = None,
                time_scale: float = DEFAULT_TIME_SCALE, skills: dict[str, WindowSkill] | None = None,
                observers: Sequence[Observer] = (), journal: Callable[[dict[str, Any]], None] = lambda e: None,
                grace_s: float = 120.0, stop: StopRequest | None = None, reporter: Reporter | None = None,
                known_casualties: dict[int, tuple[float, float]] | None = None,
                keep_evidence: bool = True) -> MissionResult:
    """Tick the mission on the drivers over the fakes until it ends (or budget plus ``grace_s``); close it all.

    ``backend`` is one ``start`` made (started here otherwise); ``skills`` default to the simulated run's.
    ``keep_evidence`` False skips cutting window evidence for the debrief (nothing keeps it without a journal).
    Window skills run on workers and are polled, as on a robot.
    """
    backend = backend if backend is not None else start(scenario, time_scale=time_scale)
    clock = backend.clock
    assert clock is not None  # started
    switch = sys.getswitchinterval()
    sys.setswitchinterval(GIL_SWITCH_S)
    try:
        config = scenario.mission_config()
        inputs = MissionInputs(config=config, devices=backend.devices(), clock=clock, lockstep=False,
                               skills=dict(skills if skills is not None else backend.skills()),
                               people_detector=backend.people_detector(),
                               known_grid=backend.known_grid(config.params.standoff_clearance_m),
                               known_casualties=dict(known_casualties or {}), keep_evidence=keep_evidence)
        if reporter is not None:
            inputs.reporter = reporter
        ctx, tree = build_mission(inputs, journal)
        outcome = run_loop(ctx, tree, WallPacing(clock), steppers=backend.steppers(), observers=observers,
                           limit_s=config.params.time_budget_s + grace_s, stop=stop,
                           budget_s=TICK_S / clock.time_scale)
        ctx.journal({"t": round(clock.now(), 3), "event": "tick_stats", "time_scale": clock.time_scale,
                     **outcome.stats.summary()})
        return mission_result(ctx, outcome, backend.truth(), config.site.origin)
    finally:
        sys.setswitchinterval(switch)
        backend.close()
