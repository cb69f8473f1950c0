"""A decimated record of every cell's flow velocity over the window, for the analyses that need a waveform.

Why: the spectral sums answer "which rate", but separating the body's rigid motion from the breath and
counting breaths need the cells' signals in time. Breathing lives below 1 Hz, so bins of ``bin_s`` (0.2 s:
a 2.5 Hz Nyquist, above the band and the fastest rocking) keep everything the analyses use at a few hundred
bytes per bin: a 120 s window at 20 x 15 cells holds about 1.4 MB, against the ~17 MB of spectral sums.
"""

from __future__ import annotations

import numpy as np


class CellStore:
    """Mean cell velocity (cells x 2, px/s) per time bin; bins with no frame pair stay empty (NaN)."""

    def __init__(self, n_cells: int, *, bin_s: float = 0.2) -> None:
        if bin_s <= 0.0:
            raise ValueError(f"bin_s must be positive, got {bin_s}")
        self.n_cells = n_cells
        self.bin_s = bin_s
        self._sums: list[np.ndarray] = []
        self._counts: list[int] = []

    def add(self, tau: float, cells: np.ndarray) -> None:
        """Fold one frame pair's cell velocities (cells x 2) at ``tau`` seconds into its bin."""
        index = int(tau // self.bin_s)
        while len(self._sums) <= index:
            self._sums.append(np.zeros((self.n_cells, 2), np.float32))
            self._counts.append(0)
        self._sums[index] += cells
        self._counts[index] += 1

    def signals(self, removed_taus: list[float]) -> tuple[np.ndarray, np.ndarray]:
        """(bin centre times (T,), velocities (T, cells, 2)) with removed or empty bins as NaN."""
        n = len(self._sums)
        if n == 0:
            return np.empty(0), np.empty((0, self.n_cells, 2))
        counts = np.asarray(self._counts, np.float32)
        values = np.stack(self._sums) / np.maximum(counts, 1.0)[:, None, None]  # float32: one copy, not four
        values[counts == 0] = np.nan
        for tau in removed_taus:
            index = int(tau // self.bin_s)
            if 0 <= index < n:
                values[index] = np.nan
        return (np.arange(n) + 0.5) * self.bin_s, values

    @property
    def nbytes(self) -> int:
        """Memory held by the bins."""
        return sum(s.nbytes for s in self._sums)
