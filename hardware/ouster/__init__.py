"""The real Ouster LiDAR backend: recordings and live sensors through ``ouster-sdk``, and saved frames.

``ouster-sdk`` is imported only when a recording or sensor is opened, so everything else (saved frames,
the simulator) works without it.
"""

from hardware.ouster.driver import OusterError, OusterSource, open_ouster, read_frames
from hardware.ouster.npz import load_npz, save_npz

__all__ = ["OusterError", "OusterSource", "open_ouster", "read_frames", "load_npz", "save_npz"]
