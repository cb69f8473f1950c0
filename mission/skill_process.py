"""Window skills in a worker process, so their Python work never holds the GIL the simulation ticks with.

On a thread, a skill (optical flow, rPPG, triangulation, the keypoint model) and the simulator (LiDAR ray
casting, rendering, the tree) take turns on one GIL, so two cores do the work of one. A process has its own
GIL. The frames travel through shared memory (:mod:`mission.shared_arrays`): at most one copy of the images
(none for close-ups a process rendered ahead, which it wrote into shared memory), a few kilobytes through the
pipe, and frames no one has looked at travel as their recipe and render over there.

Only for skills that keep no state the caller reads: the process works on a copy of the skill, so what
``analyse`` writes into ``self`` stays there. The composition root says which skills those are
(``skill_process`` in :class:`mission.runtime.MissionInputs`); a job that cannot be pickled (a lambda, a
local class) runs on a thread instead. Results are the same values as on a thread: the same code on the same
inputs, and the mission waits for them at the same simulated instants.

Two processes (:data:`WORKERS`) serve every mission of this interpreter (started on the first jobs, from a
forkserver that has imported numpy, OpenCV and SciPy once): a test session or a sweep pays the start-up once.
Two, because one was the bottleneck: a simulated mission waits for a window's analysis with its clock stopped,
and while one process worked through a respiration window the close-ups of the next window and the other
windows' skills queued behind it, with the mission's own core idle. Jobs are independent (each works on its
own copy of the skill and frames), so which process runs which, and in what order, changes no result; the
mission still waits for each at the same simulated instant. As with any multiprocessing, a script that runs a
mission does so under ``if __name__ == "__main__":``.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import threading
from concurrent.futures import CancelledError, Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import shared_memory
from typing import Any, Callable, Sequence

import numpy as np

from mission.shared_arrays import Packed, SharedBlock, pack, unpack
from mission.skill_executor import SkillJob

#: What the forkserver imports once, so a worker starts with the heavy libraries loaded. Only installed
#: libraries: Python 3.11's forkserver ignores the caller's sys.path, so this project's packages would come from
#: wherever the bare interpreter finds them (another checkout); the worker imports them itself, on the caller's
#: sys.path, with its first job.
PRELOAD = ("numpy", "cv2", "scipy.signal", "scipy.ndimage", "scipy.interpolate")

#: Skill processes: two, so a long job (a respiration window) does not hold up the rest; no more than the cores.
WORKERS = max(1, min(2, os.cpu_count() or 1))

#: Frames rendered ahead per message: enough that a message's cost (a close-up renderer's textures travel with
#: each) is small beside the rendering, few enough that the last batch of a window is rendered before it closes.
RENDER_BATCH = 24
_ALIGN = 64  # each image of a batch starts on a cache line, as in mission.shared_arrays

#: How much lower the skill processes' scheduling priority is than the mission's (``nice`` steps). The mission's
#: tick loop is the run's critical path: a simulated mission waits for a skill only when it files the analyses
#: (site_12 waited 0.2 % of its run), and a robot's tick must keep its 20 Hz, while a skill's answer has until
#: then. At equal priority two busy skill processes and the mission shared two cores three ways, and the mission
#: ran at two thirds of a core (43.7 CPU s in 60 s); one step below, the scheduler already keeps the mission on a
#: core of its own. Two, not more: the skills also compete with whatever else the machine runs, and on a machine
#: loaded ten times over, skill processes five steps down were starved and the mission waited for them.
WORKER_NICENESS = 2

_lock = threading.Lock()
_pool: ProcessPoolExecutor | None = None


def _shared_pool() -> ProcessPoolExecutor:
    """The interpreter's skill processes (:data:`WORKERS` of them), started on first use."""
    global _pool
    with _lock:
        if _pool is None or getattr(_pool, "_broken", False):
            context = multiprocessing.get_context("forkserver")
            context.set_forkserver_preload(list(PRELOAD))
            _pool = ProcessPoolExecutor(max_workers=WORKERS, mp_context=context, initializer=_start_worker)
        return _pool


def _start_worker() -> None:
    """In the worker: Ctrl-C reaches the whole process group, but stopping is the mission's call (a safe stop
    still files what the worker computes), so the worker leaves SIGINT to its parent; it yields the cores to the
    mission (:data:`WORKER_NICENESS`); and it dies with the mission process (see :func:`_exit_with_parent`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        os.nice(WORKER_NICENESS)
    except OSError:  # a platform without it: equal priority is slower, never wrong
        pass
    profile_dir = os.environ.get(PROFILE_ENV)
    if profile_dir:
        _profile_until_exit(profile_dir)
    threading.Thread(target=_exit_with_parent, name="parent-watch", daemon=True).start()


#: A directory here makes each skill process profile itself (cProfile) and write ``skill-PID.prof`` there when it
#: exits: where the skills' CPU goes (``python -m pstats``), which a profile of the mission's process cannot see.
PROFILE_ENV = "TRIAGE_SKILL_PROFILE"


def _profile_until_exit(directory: str) -> None:
    """Profile this worker from now on; the profile is written when the pool stops the worker."""
    import cProfile
    import time
    from multiprocessing import util

    profile = cProfile.Profile(time.process_time)  # this process' CPU, not wall time on a machine others load
    profile.enable()

    def dump() -> None:
        profile.disable()
        profile.dump_stats(os.path.join(directory, f"skill-{os.getpid()}.prof"))
    util.Finalize(None, dump, exitpriority=100)  # run by the worker's own exit, before it unmaps anything


def _exit_with_parent() -> None:
    """Exit when the process that started this worker is gone. A killed mission (SIGKILL, out of memory)
    closes no pipe the pool's workers read (each holds both ends of its call queue), so without this they would
    wait for work forever, holding their memory and the forkserver."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return
    multiprocessing.connection.wait([parent.sentinel])
    os._exit(1)


def run_packed(packed: Packed) -> Any:
    """In the worker: unpack ``(fn, args)`` and return ``fn(*args)`` (an error travels back in the future)."""
    (fn, args), blocks = unpack(packed)
    try:
        return fn(*args)
    finally:
        del fn, args
        if blocks is not None:
            try:
                blocks.close()
            except BufferError:  # the result still holds a view of a frame: the block closes with the process
                pass


def render_into(recipes: list[Callable[[], Any]], block: str, places: list[tuple[int, tuple[int, ...]]]) -> list[bool]:
    """In the worker: render each frame of a batch (what :meth:`ProcessSkillExecutor.render_ahead` sends) into
    its place in the batch's shared block (offset, shape of a uint8 image); False for an image of another shape,
    which then renders where it is read."""
    memory = shared_memory.SharedMemory(name=block)
    done = []
    try:
        for render, (offset, shape) in zip(recipes, places):
            image = np.asarray(render())
            fits = image.dtype == np.uint8 and image.shape == tuple(shape)
            if fits:
                np.copyto(np.ndarray(shape, np.uint8, buffer=memory.buf, offset=offset), image)
            done.append(fits)
    finally:
        memory.close()
    return done


class ProcessSkillExecutor:
    """A :class:`mission.skill_executor.SkillExecutor` whose jobs run in the shared skill process.

    ``render_ahead`` lets the process render a window's close-ups while the window still films, in batches of
    :data:`RENDER_BATCH`, instead of all at once when the window closes and the mission soon waits for it. A job
    whose frames are still in such a batch when it is submitted goes to the process once the batch is back: sent
    at once, it would carry those frames as recipes and render them a second time (a third of site_12's
    close-ups were), while the batch ahead of it in the queue renders them anyway.
    """

    def __init__(self, *, block: bool) -> None:
        self.block = block
        self._futures: list[Future] = []
        self._futures_lock = threading.Lock()
        self._thread: ThreadPoolExecutor | None = None
        # Sends the jobs that waited for a render-ahead batch: the batch's done-callback runs on the pool's manager
        # thread, which must not pack shared memory or submit to its own pool (it could rebuild a broken one).
        self._sender = ThreadPoolExecutor(max_workers=1, thread_name_prefix="skill-send")
        self._ahead: list[Any] = []
        self._rendering: dict[int, Future] = {}  # id of a frame in a render-ahead batch not yet back -> the batch
        self._no_shared_memory = False

    def render_ahead(self, frames: Sequence[Any]) -> None:
        """Have the process render these frames' images (those marked ``render_ahead`` and not yet rendered),
        a batch at a time, straight into one shared block per batch (a close-up's intrinsics give its image's
        size); each frame keeps a read-only view of its image there when the batch is back, and a later job
        names the block rather than copying the images (:mod:`mission.shared_arrays`), so the mission copies
        none of them. A frame a job takes before then travels as its recipe and renders in that job: the same
        bytes either way."""
        if self._no_shared_memory:
            return
        self._ahead.extend(f for f in frames if getattr(f, "render_ahead", False) and f.recipe is not None)
        if len(self._ahead) < RENDER_BATCH:
            return
        pairs = [(f, f.recipe) for f in self._ahead if f.recipe is not None]  # not rendered meanwhile (read here)
        self._ahead = []
        batch = [f for f, _ in pairs]
        shapes = [(f.intrinsics.height, f.intrinsics.width, 3) for f in batch]  # a close-up's lens is its image's
        offsets = np.cumsum([0] + [-(-int(np.prod(shape)) // _ALIGN) * _ALIGN for shape in shapes]).tolist()
        places = list(zip(offsets, shapes))
        try:
            block = SharedBlock(offsets[-1])
            packed, own = pack((render_into, ([r for _, r in pairs], block.name, places)))
        except (pickle.PicklingError, TypeError, AttributeError):
            return  # a render that cannot travel: the frame renders where it is read
        except OSError:
            self._no_shared_memory = True
            return
        future = _submit(packed, own)
        self._track(future)
        for frame in batch:
            self._rendering[id(frame)] = future
        held = [block]  # let go once the frames have their views: a done future keeps its callbacks

        def keep(done: Future) -> None:  # the images stay in the batch's block, which their frames now keep
            if not done.cancelled() and done.exception() is None:
                for frame, (offset, shape), fits in zip(batch, places, done.result()):
                    if fits:
                        frame.provide(held[0].view(offset, shape, np.uint8))
            for frame in batch:  # the ids are the batch's frames' while it holds them, so this drops only its own
                if self._rendering.get(id(frame)) is done:
                    del self._rendering[id(frame)]
            held.clear()
            batch.clear()
        future.add_done_callback(keep)

    def submit(self, fn: Callable[..., Any], *args: Any) -> SkillJob:
        """Start ``fn(*args)`` in the process; on a thread when the job cannot be pickled, or when shared memory
        cannot be had (a full /dev/shm, a file size limit: it is a file), which is then not tried again. A job
        with frames in a render-ahead batch still out is sent when every such batch is back (see the class)."""
        batches = self._batches_holding(args)
        if not batches:
            return SkillJob(self._start(fn, *args))
        job: Future = Future()
        self._track(job)
        waiting = [len(batches)]
        lock = threading.Lock()

        def batch_back(_: Future) -> None:  # on the pool's manager thread, after the batch's frames got their images
            with lock:
                waiting[0] -= 1
                if waiting[0]:
                    return
            try:
                self._sender.submit(send)
            except RuntimeError:  # the mission shut down meanwhile
                job.cancel()

        def send() -> None:
            if not job.set_running_or_notify_cancel():
                return  # the mission shut down meanwhile
            try:
                started = self._start(fn, *args)
            except BaseException as exc:  # the pool itself failed: the job says so when read
                job.set_exception(exc)
                return
            started.add_done_callback(lambda done: _settle(job, done))
        for batch in batches:
            batch.add_done_callback(batch_back)
        return SkillJob(job)

    def _batches_holding(self, args: tuple[Any, ...]) -> list[Future]:
        """The render-ahead batches still out that hold a frame of ``args`` (directly or in a list or tuple)."""
        if not self._rendering:
            return []
        found: dict[int, Future] = {}
        for arg in args:
            for item in arg if isinstance(arg, (list, tuple)) else (arg,):
                batch = self._rendering.get(id(item))
                if batch is not None and not batch.done():
                    found[id(batch)] = batch
        return list(found.values())

    def _start(self, fn: Callable[..., Any], *args: Any) -> Future:
        """``fn(*args)`` to the process now (or to a thread, as :meth:`submit` says): its future."""
        if self._no_shared_memory:
            return self._on_thread(fn, *args)
        try:
            packed, block = pack((fn, args))
        except (pickle.PicklingError, TypeError, AttributeError):  # what pickle raises for an unpicklable part
            return self._on_thread(fn, *args)
        except OSError:
            self._no_shared_memory = True
            return self._on_thread(fn, *args)
        future = _submit(packed, block)
        self._track(future)
        return future

    def _track(self, future: Future) -> None:
        """Keep ``future`` for :meth:`shutdown` to cancel, dropping those done: a done future keeps what its
        callbacks hold (a batch's block, a job's kept blocks), which would otherwise stay for the whole mission."""
        with self._futures_lock:  # the mission's thread and the sender's both start jobs
            self._futures = [f for f in self._futures if not f.done()]
            self._futures.append(future)

    def _on_thread(self, fn: Callable[..., Any], *args: Any) -> Future:
        if self._thread is None:
            self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="skill")
        future = self._thread.submit(fn, *args)
        self._track(future)
        return future

    def shutdown(self) -> None:
        """Drop this mission's jobs not started; the process stays for the interpreter's next mission."""
        for future in self._futures:
            future.cancel()
        self._futures.clear()
        if self._thread is not None:
            self._thread.shutdown(wait=False, cancel_futures=True)
        self._sender.shutdown(wait=False, cancel_futures=True)


def _settle(job: Future, done: Future) -> None:
    """Give ``job`` the outcome of ``done`` (the job it was waiting to start)."""
    if done.cancelled():  # the mission shut down: a reader (there should be none) is not left waiting
        job.set_exception(CancelledError())
    elif done.exception() is not None:
        job.set_exception(done.exception())
    else:
        job.set_result(done.result())


def _submit(packed: Packed, block: Any) -> Future:
    """``packed`` to the process (a new one if the last died: killed, out of memory); its block freed after,
    and the kept blocks it names held until then."""
    try:
        future = _shared_pool().submit(run_packed, packed)
    except BrokenProcessPool:
        future = _shared_pool().submit(run_packed, packed)
    held = [block, packed.keep]  # let go when done: a done future keeps its callbacks
    future.add_done_callback(lambda _: _release(*held) or held.clear())
    return future


def _release(block: Any, keep: tuple[Any, ...]) -> None:
    """The sender's end of a job's shared block: gone once the worker has answered (and the kept blocks it
    named are no longer held for it: ``keep`` goes with this call)."""
    if block is not None:
        block.close()
        block.unlink()
