"""Window skills in a worker process, so their Python work never holds the GIL the simulation ticks with.

On a thread, a skill (optical flow, rPPG, triangulation, the keypoint model) and the simulator (LiDAR ray
casting, rendering, the tree) take turns on one GIL, so two cores do the work of one. A process has its own
GIL. The frames travel through shared memory (:mod:`mission.shared_arrays`): one copy of the images, a few
kilobytes through the pipe, and frames no one has looked at travel as their recipe and render over there.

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
from typing import Any, Callable, Sequence

from mission.shared_arrays import Packed, pack, unpack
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
    still files what the worker computes), so the worker leaves SIGINT to its parent; and it dies with the
    mission process (see :func:`_exit_with_parent`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_with_parent, name="parent-watch", daemon=True).start()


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
    (fn, args), block = unpack(packed)
    try:
        return fn(*args)
    finally:
        del fn, args
        if block is not None:
            try:
                block.close()
            except BufferError:  # the result still holds a view of a frame: the block closes with the process
                pass


def render_all(recipes: list[Callable[[], Any]]) -> list[Any]:
    """In the worker: render each frame of a batch (what :meth:`ProcessSkillExecutor.render_ahead` sends)."""
    return [render() for render in recipes]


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
        self._thread: ThreadPoolExecutor | None = None
        # Sends the jobs that waited for a render-ahead batch: the batch's done-callback runs on the pool's manager
        # thread, which must not pack shared memory or submit to its own pool (it could rebuild a broken one).
        self._sender = ThreadPoolExecutor(max_workers=1, thread_name_prefix="skill-send")
        self._ahead: list[Any] = []
        self._rendering: dict[int, Future] = {}  # id of a frame in a render-ahead batch not yet back -> the batch
        self._no_shared_memory = False

    def render_ahead(self, frames: Sequence[Any]) -> None:
        """Have the process render these frames' images (those marked ``render_ahead`` and not yet rendered),
        a batch at a time; each frame keeps its image when it comes back. A frame a job takes before then
        travels as its recipe and renders in that job: the same bytes either way."""
        if self._no_shared_memory:
            return
        self._ahead.extend(f for f in frames if getattr(f, "render_ahead", False) and f.recipe is not None)
        if len(self._ahead) < RENDER_BATCH:
            return
        pairs = [(f, f.recipe) for f in self._ahead if f.recipe is not None]  # not rendered meanwhile (read here)
        self._ahead = []
        batch = [f for f, _ in pairs]
        try:
            packed, block = pack((render_all, ([r for _, r in pairs],)))
        except (pickle.PicklingError, TypeError, AttributeError):
            return  # a render that cannot travel: the frame renders where it is read
        except OSError:
            self._no_shared_memory = True
            return
        future = _submit(packed, block)
        self._futures.append(future)
        for frame in batch:
            self._rendering[id(frame)] = future

        def keep(done: Future) -> None:
            if not done.cancelled() and done.exception() is None:
                for frame, image in zip(batch, done.result()):
                    frame.provide(image)
            for frame in batch:  # the ids are the batch's frames' while it holds them, so this drops only its own
                if self._rendering.get(id(frame)) is done:
                    del self._rendering[id(frame)]
        future.add_done_callback(keep)

    def submit(self, fn: Callable[..., Any], *args: Any) -> SkillJob:
        """Start ``fn(*args)`` in the process; on a thread when the job cannot be pickled, or when shared memory
        cannot be had (a full /dev/shm, a file size limit: it is a file), which is then not tried again. A job
        with frames in a render-ahead batch still out is sent when every such batch is back (see the class)."""
        batches = self._batches_holding(args)
        if not batches:
            return SkillJob(self._start(fn, *args))
        job: Future = Future()
        self._futures.append(job)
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
        self._futures.append(future)
        return future

    def _on_thread(self, fn: Callable[..., Any], *args: Any) -> Future:
        if self._thread is None:
            self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="skill")
        future = self._thread.submit(fn, *args)
        self._futures.append(future)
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
    """``packed`` to the process (a new one if the last died: killed, out of memory); its block freed after."""
    try:
        future = _shared_pool().submit(run_packed, packed)
    except BrokenProcessPool:
        future = _shared_pool().submit(run_packed, packed)
    if block is not None:
        future.add_done_callback(lambda _: _release(block))
    return future


def _release(block: Any) -> None:
    """The sender's end of a job's shared block: gone once the worker has answered."""
    block.close()
    block.unlink()
