"""Pickling that leaves large numpy arrays in shared memory: a window's frames reach a skill process in one copy.

A capture window holds a few hundred images (tens of megabytes). Pickled whole through a pipe they are
copied three times (into the pickle, through the pipe, out of it), with the sender's GIL held for the first;
here each large array is copied once into one shared-memory block and the pickle carries only its place
(offset, shape, dtype), so the pipe moves a few kilobytes. The receiver maps the block and sees the arrays
as read-only views (a skill reads its frames, it never writes them).

Objects may say how they travel through :meth:`SharedPickler.reducer_override`: one with a
``reduce_for_transport()`` method that returns a reduce tuple (not None) is pickled that way. A lazily
rendered frame uses it to travel as its recipe, so a frame nobody looks at is never rendered on the sender.
"""

from __future__ import annotations

import errno
import io
import os
import pickle
import resource
from dataclasses import dataclass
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
    """A pickled object: the pickle, and the block (None when nothing was large) its arrays lie in."""

    payload: bytes
    block: str | None
    places: tuple[ArrayPlace, ...]


class SharedPickler(pickle.Pickler):
    """Collects large arrays (in first-seen order) instead of pickling them; :func:`pack` places them."""

    def __init__(self, file: io.BytesIO) -> None:
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self.arrays: list[np.ndarray] = []
        self._seen: dict[int, int] = {}

    def persistent_id(self, obj: Any) -> Any:
        if type(obj) is np.ndarray and obj.nbytes >= MIN_SHARED_BYTES and not obj.dtype.hasobject:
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
    once the receiver is done with it. Raises what pickling raises (a lambda, a local class)."""
    buffer = io.BytesIO()
    pickler = SharedPickler(buffer)
    pickler.dump(obj)
    if not pickler.arrays:
        return Packed(buffer.getvalue(), None, ()), None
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
    return Packed(buffer.getvalue(), block.name, tuple(places)), block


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
    def __init__(self, payload: bytes, buf: memoryview | None, places: tuple[ArrayPlace, ...]) -> None:
        super().__init__(io.BytesIO(payload))
        self._buf, self._places = buf, places
        self._views: dict[int, np.ndarray] = {}

    def persistent_load(self, pid: Any) -> Any:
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


def unpack(packed: Packed) -> tuple[Any, shared_memory.SharedMemory | None]:
    """The object ``pack`` pickled, its large arrays read-only views of the block; keep the returned block open
    while they are in use, then close it (the sender unlinks it)."""
    if packed.block is None:
        return _SharedUnpickler(packed.payload, None, ()).load(), None
    block = shared_memory.SharedMemory(name=packed.block)
    return _SharedUnpickler(packed.payload, block.buf, packed.places).load(), block
