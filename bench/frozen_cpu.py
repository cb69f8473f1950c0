"""The CPU code paths the frozen sets were checksummed with, pinned before numpy loads: import this first.

On AVX-512 machines OpenBLAS's SkylakeX kernels round matrix products, and numpy's AVX-512 loops round sines
and cosines, differently from the Haswell/Zen paths the frozen sets were rendered with; a ray grazing an edge
then flips and a frozen scene no longer reproduces its checksum (set C scene 2700008 under the kernels, set D
scene 2800078 under the loops). Both are read once, when numpy loads; ``setdefault`` lets a user's own setting win.
"""

from __future__ import annotations

import os

PINNED = {"OPENBLAS_CORETYPE": "Haswell", "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_SKX AVX512_ICL"}

for _name, _value in PINNED.items():
    os.environ.setdefault(_name, _value)
