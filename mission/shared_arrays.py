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

import io
import pickle
from dataclasses import dataclass
from multiprocessing import shared_memory
from typing import Any

import numpy as np

#: Arrays at least this large go to shared memory; smaller ones are cheaper inline in the pickle.
MIN_SHARED_BYTES = 1 << 14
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
