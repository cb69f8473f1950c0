"""The simulator backend: a simulated world, its devices and sensors, the skills wired to truth, and scoring.

Everything that knows the truth lives here (the simulated keypoint model, the modelled people sensor, scoring
against the scenario's casualties), named as simulation, so the mission itself only ever sees devices.
"""

from backends.sim.backend import SimBackend
from backends.sim.run import run_mission
from backends.sim.scenario import Scenario, load_or_explain, load_scenario
from backends.sim.skills import simulated_skills
from backends.sim import sweep



def fleet_command(*args, **kwargs) -> int:
    """``triage run`` of a ``robots:`` scenario (``backends.sim.fleet``, imported only for a fleet)."""
    from backends.sim.fleet import fleet_command as command

    return command(*args, **kwargs)


__all__ = ["SimBackend", "fleet_command", "Scenario", "load_scenario", "load_or_explain", "run_mission", "simulated_skills", "sweep"]


# ---- what a robot file may ask of the simulator (``mission.robot_file``) ----------------------------------
#: Devices the simulator builds, and the fields each takes in a robot file (none: the world says it all).
DEVICES: dict[str, tuple[str, ...]] = {kind: () for kind in (
    "base", "arm", "gimbal", "gimbal_camera", "hand_camera", "arkit", "speaker", "lidar", "people_sensor")}
#: The robot file's ``backends.sim`` section: the scenario whose world the simulated devices observe.
SECTION = ("world", "seed")
REQUIRED_SECTION = ("world",)


def open_backend(section: dict, clock) -> SimBackend:
    """The simulator for a robot file: the world of ``section['world']`` (a scenario), on ``clock``."""
    import dataclasses

    scenario = load_scenario(section["world"])
    if "seed" in section:
        scenario = dataclasses.replace(scenario, seed=section["seed"])
    return SimBackend(scenario, clock)
