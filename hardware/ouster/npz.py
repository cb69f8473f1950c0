"""The saved-frame format: one destaggered panorama in an ``.npz``, readable without the Ouster SDK.

Arrays (all float32, row 0 the highest beam): ``range`` (H x W metres, 0 = no return), ``signal``,
``near_ir``, ``reflectivity`` (H x W) and ``xyz`` (H x W x 3 metres, sensor frame x forward, y left, z up).
Optional extras written by :func:`save_npz`: ``stamp`` (s), ``sensor_to_world`` (4 x 4) and ``missing``
(names of channels the sensor profile lacked), so a saved frame reloads as the same ``LidarFrame``.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from hardware.frames import LidarFrame
from hardware.geometry import is_proper_rotation

CHANNELS: tuple[str, ...] = ("range", "signal", "near_ir", "reflectivity")


def save_npz(frame: LidarFrame, path: str | Path) -> Path:
    """Write ``frame`` in the saved-frame format (compressed); returns the path written."""
    path = Path(path)
    np.savez_compressed(
        path,
        range=np.asarray(frame.range_m, dtype=np.float32),
        signal=np.asarray(frame.signal, dtype=np.float32),
        near_ir=np.asarray(frame.near_ir, dtype=np.float32),
        reflectivity=np.asarray(frame.reflectivity, dtype=np.float32),
        xyz=np.asarray(frame.xyz, dtype=np.float32),
        stamp=np.float64(frame.stamp),
        sensor_to_world=np.asarray(frame.sensor_to_world, dtype=np.float64),
        missing=np.array(frame.missing, dtype=str),
    )
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def _check_real(path: Path, name: str, array: np.ndarray) -> None:
    """Refuse an array that is not real numbers a float32 holds finitely (what the frame stores them as)."""
    if not np.issubdtype(array.dtype, np.number) or np.issubdtype(array.dtype, np.complexfloating):
        raise ValueError(f"{path}: '{name}' is not real-valued numbers (dtype {array.dtype})")
    values = array.astype(np.float64)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{path}: '{name}' contains NaN or infinite values")
    if np.any(np.abs(values) > np.finfo(np.float32).max):
        raise ValueError(f"{path}: '{name}' has values too large for float32")


def load_npz(path: str | Path) -> LidarFrame:
    """Read a saved frame, checking names, shapes and values; ValueError says what is wrong and where."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{path}: not a readable .npz file ({exc})") from None
    absent = [name for name in (*CHANNELS, "xyz") if name not in arrays]
    if absent:
        raise ValueError(f"{path}: missing array(s) {', '.join(absent)} (a saved frame needs {', '.join((*CHANNELS, 'xyz'))})")
    shape = arrays["range"].shape
    if len(shape) != 2 or min(shape) < 2:
        raise ValueError(f"{path}: 'range' must be H x W, got shape {shape}")
    for name in CHANNELS[1:]:
        if arrays[name].shape != shape:
            raise ValueError(f"{path}: '{name}' has shape {arrays[name].shape}, expected {shape} like 'range'")
    if arrays["xyz"].shape != (*shape, 3):
        raise ValueError(f"{path}: 'xyz' has shape {arrays['xyz'].shape}, expected {(*shape, 3)}")
    for name in (*CHANNELS, "xyz"):
        _check_real(path, name, arrays[name])
    if np.any(arrays["range"] < 0):
        raise ValueError(f"{path}: 'range' has negative values (metres, 0 = no return)")
    pose = arrays.get("sensor_to_world", np.eye(4))
    if pose.shape != (4, 4):
        raise ValueError(f"{path}: 'sensor_to_world' must be 4 x 4, got {pose.shape}")
    _check_real(path, "sensor_to_world", pose)
    if not is_proper_rotation(pose[:3, :3]) or not np.allclose(pose[3], (0.0, 0.0, 0.0, 1.0)):
        raise ValueError(f"{path}: 'sensor_to_world' is not a rigid transform (a rotation, a translation, last row 0 0 0 1)")
    stamp = arrays.get("stamp", np.float64(0.0))
    if stamp.shape != ():
        raise ValueError(f"{path}: 'stamp' must be one number of seconds, got shape {stamp.shape}")
    _check_real(path, "stamp", stamp)
    missing = tuple(str(m) for m in arrays.get("missing", np.array([], dtype=str)).tolist())
    return LidarFrame(
        stamp=float(stamp),
        range_m=arrays["range"].astype(np.float32),
        signal=arrays["signal"].astype(np.float32),
        near_ir=arrays["near_ir"].astype(np.float32),
        reflectivity=arrays["reflectivity"].astype(np.float32),
        xyz=arrays["xyz"].astype(np.float32),
        sensor_to_world=pose.astype(np.float64),
        missing=missing,
    )
