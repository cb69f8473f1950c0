"""Skills in a worker process (mission.skill_process): the frames get there through shared memory, unrendered
frames render there, and a mission gives the same journal, byte for byte, as with its skills on a thread."""

from __future__ import annotations

import concurrent.futures
import json
import multiprocessing
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from backends.sim import Scenario, run_mission, simulated_skills
from hardware.clock import SimClock
from hardware.frames import CameraFrame, Intrinsics
from hardware.geodesy import GeoOrigin
from hardware.geometry import SE2
from hardware.sim.cameras import CameraModel, CloseUpRender, SimCamera
from hardware.sim.face_view import FaceView, FaceViewConfig
from hardware.sim.lazy_frame import LazyCameraFrame
from hardware.sim.robot import RobotConfig
from hardware.sim.world import Casualty, Site, Vitals, World
from mission.mission_config import MissionParams, WindowTimes
from mission.shared_arrays import MIN_SHARED_BYTES, pack, unpack
from mission.skill_process import RENDER_BATCH, WORKERS, ProcessSkillExecutor

WORLD = World(site=Site(0, 0, 12, 10), origin=GeoOrigin(39.0, -77.0),
              casualties=(Casualty("A", 6.0, 5.0, heading=0.3, tag_id=7, vitals=Vitals(heart_rate_bpm=96.0)),))


def _frames(n: int) -> list[CameraFrame]:
    rng = np.random.default_rng(4)
    k = Intrinsics(100.0, 100.0, 60.0, 45.0, 120, 90)
    return [CameraFrame(stamp=0.1 * i, image=rng.integers(0, 256, (90, 120, 3), dtype=np.uint8), intrinsics=k,
                        camera_to_world=np.eye(4) * (i + 1)) for i in range(n)]


def _scene_frames() -> list[CameraFrame]:
    clock = SimClock()
    pose = np.eye(4)
    pose[:3, 3] = (2.0, 2.0, 1.0)
    camera = SimCamera(name="hand_camera", world=WORLD, clock=clock, model=CameraModel(width=160, height=90),
                       pose=lambda: (pose, pose), seed=3)
    clock.advance(0.5)
    return camera.read_new(consumer="test")


def test_large_arrays_go_through_shared_memory_and_come_back_equal_and_read_only() -> None:
    frames = _frames(5)
    packed, block = pack((frames, frames[2].image, {"small": np.arange(3)}))
    try:
        assert packed.block is not None and len(packed.places) == 5  # the same image twice is placed once
        assert len(packed.payload) < sum(f.image.nbytes for f in frames) / 10
        (got, again, extra), view = unpack(packed)
        for a, b in zip(got, frames):
            assert a.stamp == b.stamp and a.intrinsics == b.intrinsics
            np.testing.assert_array_equal(a.image, b.image)
            np.testing.assert_array_equal(a.camera_to_world, b.camera_to_world)
            assert not a.image.flags.writeable
        assert again is got[2].image
        np.testing.assert_array_equal(extra["small"], np.arange(3))
        del got, again, extra
        view.close()
    finally:
        block.close()
        block.unlink()
    assert frames[0].image.nbytes >= MIN_SHARED_BYTES


def test_nothing_large_needs_no_shared_block() -> None:
    packed, block = pack(("a", [1, 2.5], np.zeros(10)))
    assert block is None and packed.block is None
    value, view = unpack(packed)
    assert value[:2] == ("a", [1, 2.5]) and view is None


def test_an_unrendered_frame_renders_in_the_process_with_the_same_bytes() -> None:
    frames = _scene_frames()
    assert frames and all(isinstance(f, LazyCameraFrame) and not f.rendered for f in frames)
    executor = ProcessSkillExecutor(block=True)
    try:
        job = executor.submit(getattr, frames[-1], "image")
        image = job.result()
    finally:
        executor.shutdown()
    assert not frames[-1].rendered  # the sender never rendered it
    np.testing.assert_array_equal(image, frames[-1].image)
    plain = pickle.loads(pickle.dumps(frames[0]))  # plain pickling still renders: a file holds pixels
    assert type(plain) is CameraFrame


def test_close_ups_rendered_ahead_come_back_with_the_bytes_they_would_render_here() -> None:
    face = FaceView(FaceViewConfig(seed=3, width=64, height=48))
    k = Intrinsics(60.0, 60.0, 32.0, 24.0, 64, 48)
    frames = [LazyCameraFrame(stamp=i / 15, intrinsics=k, camera_to_world=np.eye(4), source="gimbal_camera:face:A",
                              render=CloseUpRender(face.frame, i / 15), render_ahead=True) for i in range(RENDER_BATCH + 3)]
    executor = ProcessSkillExecutor(block=True)
    try:
        executor.render_ahead(frames[:5])
        assert not any(f.rendered for f in frames)  # a batch waits until it is full
        executor.render_ahead(frames[5:])
        concurrent.futures.wait(list(executor._futures))  # the batch rendered (two processes: no order to lean on)
        executor.submit(len, [1]).result()  # its answer is handled after the batch's: the frames have their images
    finally:
        executor.shutdown()
    assert all(f.rendered for f in frames)  # what was waiting went with the batch that filled
    for f in frames[::7]:
        np.testing.assert_array_equal(f.image, face.frame(f.stamp))


def _unrendered(frames: list) -> int:
    """In a skill process: how many of the frames arrived as recipes (to render here) rather than as images."""
    return sum(isinstance(f, LazyCameraFrame) and not f.rendered for f in frames)


def _hold(event) -> None:
    """In a skill process: keep it busy until the test lets go."""
    event.wait(timeout=60)


def test_a_job_whose_frames_are_being_rendered_ahead_waits_for_them_instead_of_rendering_them_again() -> None:
    """Both processes busy, a batch of close-ups queued, then a job over those frames: sent at once it would take
    them as recipes (rendered twice); it is sent when the batch is back, with the images, and answers the same."""
    face = FaceView(FaceViewConfig(seed=4, width=64, height=48))
    k = Intrinsics(60.0, 60.0, 32.0, 24.0, 64, 48)
    frames = [LazyCameraFrame(stamp=i / 15, intrinsics=k, camera_to_world=np.eye(4), source="gimbal_camera:face:A",
                              render=CloseUpRender(face.frame, i / 15), render_ahead=True) for i in range(RENDER_BATCH)]
    executor = ProcessSkillExecutor(block=True)
    with multiprocessing.Manager() as manager:
        release = manager.Event()
        try:
            holds = [executor.submit(_hold, release) for _ in range(WORKERS)]
            executor.render_ahead(frames)
            job = executor.submit(_unrendered, frames)
            assert not job.done and not any(f.rendered for f in frames)  # the batch is still out: the job waits
            release.set()
            assert job.result() == 0  # every frame went to the job as its rendered image
            for hold in holds:
                hold.result()
        finally:
            release.set()
            executor.shutdown()
    assert all(f.rendered for f in frames)
    np.testing.assert_array_equal(frames[5].image, face.frame(5 / 15))


def _meet(barrier) -> int:
    """In a skill process: wait until another job waits too (a job alone times out), then say which process."""
    barrier.wait(timeout=60)
    return os.getpid()


def test_two_jobs_run_at_once_in_two_processes() -> None:
    """A long job (a respiration window) does not hold up the next: the two meet at a barrier only if both run
    at the same time, which one process cannot do."""
    assert WORKERS == 2
    executor = ProcessSkillExecutor(block=True)
    with multiprocessing.Manager() as manager:
        barrier = manager.Barrier(2)
        try:
            jobs = [executor.submit(_meet, barrier) for _ in range(2)]
            pids = {job.result() for job in jobs}
        finally:
            executor.shutdown()
    assert len(pids) == 2 and os.getpid() not in pids


def test_a_job_that_cannot_be_pickled_runs_on_a_thread() -> None:
    executor = ProcessSkillExecutor(block=True)
    try:
        seen = []
        job = executor.submit(lambda x: seen.append(x) or x * 2, 21)
        assert job.result() == 42 and seen == [21]  # ran here: the lambda's side effect is visible
    finally:
        executor.shutdown()


def test_without_shared_memory_the_jobs_run_on_a_thread(monkeypatch) -> None:
    """A full /dev/shm or a file size limit (``ulimit -f``) makes the block fail: the mission goes on, on a thread."""
    import mission.skill_process as skill_process

    def no_room(obj):
        raise OSError(27, "File too large")

    monkeypatch.setattr(skill_process, "pack", no_room)
    executor = ProcessSkillExecutor(block=True)
    try:
        seen: list[int] = []
        assert executor.submit(seen.append, 1).result() is None and seen == [1]  # ran here
        assert executor.submit(seen.append, 2).result() is None and seen == [1, 2]
    finally:
        executor.shutdown()


@pytest.fixture(scope="module")
def short_mission() -> Scenario:
    params = MissionParams(time_budget_s=150.0, polygon_steps=4, mapping="truth",
                           windows=WindowTimes(identify_s=5, settle_s=0.5, face_s=9, chest_s=4))
    return Scenario(name="process", path="<test>", seed=5, world=WORLD, robot=RobotConfig(start=SE2(1.5, 1.5, 0.0)),
                    mission=params)


def test_a_mission_with_its_skills_in_a_process_journals_the_same_bytes_as_on_a_thread(short_mission) -> None:
    journals = []
    for in_process in (False, True):
        events: list[dict] = []
        result = run_mission(short_mission, skills=simulated_skills(WORLD.casualties, short_mission.seed),
                             journal=events.append, skill_process=in_process)
        journals.append(json.dumps(events, sort_keys=True, default=str))
    assert journals[0] == journals[1]
    windows = result.casualties[0]["windows"]
    assert {"face", "chest", "multiview"} <= set(windows) and windows["face"]["frames"] > 100
    assert "hr" in result.reports[0] or "hr" in result.casualties[0]["reasons"]


def test_the_skill_processes_exit_when_the_mission_process_is_killed(tmp_path) -> None:
    """A SIGKILLed mission (the safe-stop test kills one) must not leave its workers waiting for work forever."""
    script = ("import os, sys\n"
              "from mission.skill_process import _shared_pool\n"
              "if __name__ == '__main__':\n"
              "    print(_shared_pool().submit(os.getpid).result(timeout=60), flush=True)\n"
              "    sys.stdin.read()\n")
    child = subprocess.Popen([sys.executable, "-c", script], cwd=Path(__file__).resolve().parents[1],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    worker = int(child.stdout.readline())
    assert Path(f"/proc/{worker}").exists()
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=10)
    deadline = time.monotonic() + 10.0
    while Path(f"/proc/{worker}").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not Path(f"/proc/{worker}").exists(), f"worker {worker} outlived its mission process"
