"""Pickling that leaves large numpy arrays in shared memory: a window's frames reach a skill process in one copy.

A capture window holds a few hundred images (tens of megabytes). Pickled whole through a pipe they are
copied three times (into the pickle, through the pipe, out of it), with the sender's GIL held for the first;
here each large array is copied once into one shared-memory block and the pickle carries only its place
(offset, shape, dtype), so the pipe moves a few kilobytes. The receiver maps the block and sees the arrays
as read-only views (a skill reads its frames, it never writes them).

Objects may say how they travel through :meth:`SharedPickler.reducer_override`: one with a
``reduce_for_transport()`` method that returns a reduce tuple (not None) is pickled that way. A lazily
rendered frame uses it to travel as its recipe, so a frame nobody looks at is never rendered on the sender.

Some arrays travel in many jobs: a close-up renderer's textures go with every batch of frames it renders, and
a window's images with its skill's job and its evidence's. Copying them into each job's block cost the
mission a copy (and fresh pages) each time, so an array that is already in a :class:`SharedBlock` (a batch's
images, rendered into one by a skill process) travels as its place there, and a read-only array (it cannot
change: a texture) is copied into a block of its own the first time and travels as that place after. Such a
block stays while an array here views it or a job in flight names it.
"""

from __future__ import annotations

import errno
import io
import os
import pickle
import resource
import threading
import weakref
from dataclasses import dataclass, field
from multiprocessing import shared_memory
from typing import Any

import numpy as np

#: Arrays at least this large go to shared memory; smaller ones are cheaper inline in the pickle.
MIN_SHARED_BYTES = 1 << 14
_SHM_DIR = "/dev/shm"  # where POSIX shared memory lives on Linux (elsewhere the check is the size limit only)
_ALIGN = 64  # every array starts on a cache line, so the receiver's views are as fast as the sender's arrays


@dataclass(frozen=True)
class ArrayPlace:
    """Where one array lies in the block, and what it is."""

    offset: int
    shape: tuple[int, ...]
    dtype: str


@dataclass
class Packed:
    """A pickled object: the pickle, the block (None when nothing new was large) its copied arrays lie in, and
    the kept blocks (:class:`SharedBlock`) it names. ``keep`` holds those blocks on the sender while the job is
    in flight; it does not travel."""

    payload: bytes
    block: str | None
    places: tuple[ArrayPlace, ...]
    kept: tuple[str, ...] = ()
    keep: tuple[Any, ...] = field(default=(), repr=False, compare=False)

    def __reduce__(self) -> tuple[Any, ...]:
        return (Packed, (self.payload, self.block, self.places, self.kept))


class _Span:
    """The memory of one view of a :class:`SharedBlock`, as numpy reads it; being the views' base, it keeps the
    block (and so its mapping) alive while any view of it lives."""

    def __init__(self, block: SharedBlock, offset: int, shape: tuple[int, ...], dtype: np.dtype, writeable: bool) -> None:
        self.block = block
        self.__array_interface__ = {"shape": shape, "typestr": dtype.str, "version": 3,
                                    "data": (block.address + offset, not writeable)}


class SharedBlock:
    """A shared-memory block this process keeps, so arrays in it travel to a skill process as their place.

    Views of it (:meth:`view`) keep it; a job packed with one of them keeps it until the job's answer (through
    ``Packed.keep``); when neither is left it is unlinked. Raises OSError when it does not fit (see
    :func:`_check_room`).
    """

    def __init__(self, size: int) -> None:
        _check_room(size)
        self._memory = shared_memory.SharedMemory(create=True, size=max(size, 1))
        self.name = self._memory.name
        self.size = size
        probe = np.frombuffer(self._memory.buf, np.uint8)
        self.address = int(probe.ctypes.data)
        del probe  # no export is left on the buffer, so the block can close when its views are gone
        weakref.finalize(self, _close_and_unlink, self._memory)

    def view(self, offset: int, shape: tuple[int, ...], dtype: Any, *, writeable: bool = False) -> np.ndarray:
        """The array of ``shape`` and ``dtype`` at ``offset`` (read-only unless asked), which keeps the block."""
        dtype = np.dtype(dtype)
        if offset < 0 or offset + int(np.prod(shape)) * dtype.itemsize > self.size:
            raise ValueError(f"a {shape} {dtype} array at {offset} does not fit the {self.size} byte block")
        return np.asarray(_Span(self, offset, tuple(shape), dtype, writeable))


def _close_and_unlink(memory: shared_memory.SharedMemory) -> None:
    memory.close()
    try:
        memory.unlink()
    except FileNotFoundError:  # already gone (a cleanup at exit)
        pass


def _block_of(array: np.ndarray) -> tuple[SharedBlock, int] | None:
    """The kept block a C-contiguous array lies in, and its offset there; None for any other array."""
    span = array.base
    if not isinstance(span, _Span) or not array.flags.c_contiguous:
        return None
    return span.block, int(array.ctypes.data) - span.block.address


def _immutable(array: np.ndarray) -> bool:
    """Whether nothing can write the array: read-only, and so is every array it views (bytes cannot change)."""
    while isinstance(array, np.ndarray):
        if array.flags.writeable:
            return False
        array = array.base
    return array is None or isinstance(array, bytes)


_copies_lock = threading.Lock()
_copies: dict[int, np.ndarray] = {}  # id of a read-only array -> its copy in a kept block, while the array lives


def _kept_copy(array: np.ndarray) -> np.ndarray:
    """The array's copy in a kept block of its own (made on first use, dropped with the array)."""
    key = id(array)
    with _copies_lock:
        copy = _copies.get(key)
        if copy is None:
            block = SharedBlock(array.nbytes)
            copy = block.view(0, array.shape, array.dtype, writeable=True)
            np.copyto(copy, array, casting="no")
            copy.flags.writeable = False
            _copies[key] = copy
            weakref.finalize(array, _copies.pop, key, None)
        return copy


class SharedPickler(pickle.Pickler):
    """Collects large arrays (in first-seen order) instead of pickling them; :func:`pack` places them."""

    def __init__(self, file: io.BytesIO) -> None:
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self.arrays: list[np.ndarray] = []
        self.kept: dict[str, SharedBlock] = {}  # kept blocks named, in first-seen order
        self._seen: dict[int, int] = {}

    def persistent_id(self, obj: Any) -> Any:
        if type(obj) is np.ndarray and obj.nbytes >= MIN_SHARED_BYTES and not obj.dtype.hasobject:
            where = _block_of(obj)
            if where is None and _immutable(obj):
                where = _block_of(_kept_copy(obj))
            if where is not None:
                block, offset = where
                self.kept.setdefault(block.name, block)
                return ("kept", list(self.kept).index(block.name), offset, tuple(obj.shape), obj.dtype.str)
            index = self._seen.get(id(obj))
            if index is None:
                index = self._seen[id(obj)] = len(self.arrays)
                self.arrays.append(obj)
            return ("shared", index)
        return None

    def reducer_override(self, obj: Any) -> Any:
        reduce = getattr(obj, "reduce_for_transport", None)
        if callable(reduce) and not isinstance(obj, type):
            value = reduce()
            if value is not None:
                return value
        return NotImplemented


def pack(obj: Any) -> tuple[Packed, shared_memory.SharedMemory | None]:
    """``obj`` pickled, its large arrays copied into a new shared block; the caller unlinks the block (returned)
    once the receiver is done with it, and keeps the Packed (whose ``keep`` holds the kept blocks it names) until
    then. An array in a :class:`SharedBlock`, or read-only, is not copied (see the module). Raises what pickling
    raises (a lambda, a local class), and OSError when shared memory has no room."""
    buffer = io.BytesIO()
    pickler = SharedPickler(buffer)
    pickler.dump(obj)
    kept = tuple(pickler.kept.values())
    names = tuple(pickler.kept)
    if not pickler.arrays:
        return Packed(buffer.getvalue(), None, (), names, kept), None
    places, offset = [], 0
    for array in pickler.arrays:
        places.append(ArrayPlace(offset, tuple(array.shape), array.dtype.str))
        offset += -(-array.nbytes // _ALIGN) * _ALIGN
    _check_room(offset)
    block = shared_memory.SharedMemory(create=True, size=max(offset, 1))
    try:
        for array, place in zip(pickler.arrays, places):
            view = np.ndarray(place.shape, dtype=np.dtype(place.dtype), buffer=block.buf, offset=place.offset)
            np.copyto(view, array, casting="no")
            del view
    except BaseException:
        block.close()
        block.unlink()
        raise
    return Packed(buffer.getvalue(), block.name, tuple(places), names, kept), block


def _check_room(size: int) -> None:
    """OSError unless a block of ``size`` bytes fits: shared memory is a file (in /dev/shm on Linux), so a file
    size limit (``ulimit -f``) refuses it, and a tmpfs that fills up kills the writer with SIGBUS instead of an
    error, so the free space is asked first (with room to spare for the blocks of jobs still in flight)."""
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    if soft != resource.RLIM_INFINITY and size > soft:
        raise OSError(errno.EFBIG, f"a {size} byte shared block is over the file size limit ({soft} bytes)")
    if os.path.isdir(_SHM_DIR):
        stats = os.statvfs(_SHM_DIR)
        if size * 2 > stats.f_bavail * stats.f_frsize:
            raise OSError(errno.ENOSPC, f"{_SHM_DIR} has no room for a {size} byte shared block")


class _SharedUnpickler(pickle.Unpickler):
    def __init__(self, payload: bytes, buf: memoryview | None, places: tuple[ArrayPlace, ...],
                 kept: tuple[memoryview, ...] = ()) -> None:
        super().__init__(io.BytesIO(payload))
        self._buf, self._places, self._kept = buf, places, kept
        self._views: dict[int, np.ndarray] = {}
        self._kept_views: dict[tuple, np.ndarray] = {}

    def persistent_load(self, pid: Any) -> Any:
        if pid[0] == "kept":
            _, index, offset, shape, dtype = pid
            if not 0 <= index < len(self._kept):
                raise pickle.UnpicklingError(f"unknown kept block in {pid!r}")
            view = self._kept_views.get(pid)
            if view is None:  # as below: one array twice is one view
                view = np.ndarray(shape, dtype=np.dtype(dtype), buffer=self._kept[index], offset=offset)
                view.flags.writeable = False
                self._kept_views[pid] = view
            return view
        kind, index = pid
        if kind != "shared" or self._buf is None or not 0 <= index < len(self._places):
            raise pickle.UnpicklingError(f"unknown shared array reference {pid!r}")
        view = self._views.get(index)
        if view is None:  # one array referenced twice is one view, as it was one array
            place = self._places[index]
            view = np.ndarray(place.shape, dtype=np.dtype(place.dtype), buffer=self._buf, offset=place.offset)
            view.flags.writeable = False
            self._views[index] = view
        return view


class Attached:
    """The blocks a receiver mapped for one unpacked object: close them when its arrays are no longer in use."""

    def __init__(self, blocks: list[shared_memory.SharedMemory]) -> None:
        self.blocks = blocks

    def close(self) -> None:
        """Unmap every block; BufferError (after trying all) when an array still views one."""
        busy = False
        for block in self.blocks:
            try:
                block.close()
            except BufferError:
                busy = True
        if busy:
            raise BufferError("an unpacked array still views its shared block")


def unpack(packed: Packed) -> tuple[Any, Attached | None]:
    """The object ``pack`` pickled, its large arrays read-only views of the blocks; keep the returned blocks
    open while they are in use, then close them (the sender unlinks them); None when there were none."""
    blocks = [shared_memory.SharedMemory(name=name) for name in packed.kept]
    kept = tuple(block.buf for block in blocks)
    own = None
    if packed.block is not None:
        own = shared_memory.SharedMemory(name=packed.block)
        blocks.append(own)
    try:
        value = _SharedUnpickler(packed.payload, own.buf if own is not None else None, packed.places, kept).load()
    finally:
        del kept
    return value, (Attached(blocks) if blocks else None)
