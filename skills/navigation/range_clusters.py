"""Connected components on the range image: objects are runs of neighbouring pixels at similar 3D points.

Working on the 2D panorama instead of a 3D neighbour search keeps clustering linear in the pixel count:
each pixel is linked to its right and lower neighbours (and the ones two steps away, which bridges single
dropouts) when their points are closer than a range-dependent distance, the azimuth wrapping around at
the panorama seam. ``scipy.sparse.csgraph`` labels the resulting graph.

The range-dependent part is the beams' spread, so it is scaled by the sensor's own angular spacing: a
32-beam sensor over 90 degrees has rows eight times further apart than a 128-beam one over 45, and a
standing body seen by it would fall apart into slices under the denser sensor's link distance. Rows and
columns are scaled apart (``row_scale``, ``column_scale``: the spacing over the reference sensor's).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from typing import Sequence

# right and lower neighbours, and the ones two steps away (bridging single dropouts)
OFFSETS: tuple[tuple[int, int], ...] = ((0, 1), (0, 2), (1, 0), (2, 0), (1, 1), (1, -1))


def cluster_range_image(xyz: np.ndarray, range_m: np.ndarray, candidate: np.ndarray, *, link_m: float = 0.3,
                        link_per_m: float = 0.02) -> np.ndarray:
    """Label candidate pixels into objects; returns H x W int32 labels, -1 outside ``candidate``.

    Two neighbouring candidates join when their distance is below ``link_m + link_per_m * range``, which
    grows with range because beams spread apart.
    """
    return cluster_range_image_levels(xyz, range_m, candidate, ((link_m, link_per_m),))[0]


def cluster_range_image_levels(xyz: np.ndarray, range_m: np.ndarray, candidate: np.ndarray,
                               links: Sequence[tuple[float, float]], *, row_scale: float | np.ndarray = 1.0,
                               column_scale: float = 1.0) -> list[np.ndarray]:
    """Labels at several link distances ``(link_m, link_per_m)`` at once, measuring neighbour gaps only once:
    a loose level finds whole objects, a tight one the parts of an object (a person and the barrel half a
    metre away). ``link_per_m`` is multiplied by ``row_scale`` (one value, or one per row: a gradient beam
    table spaces its rows unevenly) on links between rows and by ``column_scale`` on links within a row (see
    the module docstring)."""
    h, w = candidate.shape
    idx = np.flatnonzero(candidate)
    if idx.size == 0:
        return [np.full((h, w), -1, dtype=np.int32) for _ in links]
    n = idx.size
    node = np.full(h * w, -1, dtype=np.int32)
    node[idx] = np.arange(n, dtype=np.int32)
    rows, cols = np.divmod(idx, w)
    flat = xyz.reshape(-1, 3)
    x, y, z = (flat[:, k][idx] for k in range(3))  # one coordinate at a time: a 1-D gather is cheap, an N x 3 one is not
    rng = range_m.reshape(-1)[idx]
    per_row = np.broadcast_to(np.asarray(row_scale, dtype=np.float32), (h,))
    scaled = bool(np.any(per_row != 1.0)) or column_scale != 1.0
    # One row per candidate, one column per neighbour offset: each candidate's links come out in node order,
    # which is the compressed sparse row layout the component labelling reads (no sort of the edge list).
    nb = np.full((n, len(OFFSETS)), -1, dtype=np.int32)
    gap2 = np.full((n, len(OFFSETS)), np.inf, dtype=x.dtype)
    across_r, along_r = (rng * per_row[rows], rng * np.float32(column_scale)) if scaled else (rng, rng)
    r_src = np.empty((n, len(OFFSETS)), dtype=across_r.dtype)
    for k, (dv, du) in enumerate(OFFSETS):
        inside = np.flatnonzero(rows < h - dv)
        found = node[(rows[inside] + dv) * w + (cols[inside] + du) % w]
        has = inside[found >= 0]
        other = found[found >= 0]
        nb[has, k] = other
        dx, dy, dz = x[has] - x[other], y[has] - y[other], z[has] - z[other]
        gap2[has, k] = dx * dx + dy * dy + dz * dz  # squared: no square root per edge
        r_src[:, k] = across_r if dv > 0 else along_r
    out = []
    for link_m, link_per_m in links:
        limit = np.float32(link_m) + np.float32(link_per_m) * r_src
        linked = gap2 < limit * limit
        indptr = np.zeros(n + 1, dtype=np.int32)
        indptr[1:] = np.cumsum(linked.reshape(-1), dtype=np.int32)[len(OFFSETS) - 1::len(OFFSETS)]
        graph = csr_matrix((np.ones(int(indptr[-1])), nb[linked], indptr), shape=(n, n))
        _, comp = connected_components(graph, directed=False)
        labels = np.full((h, w), -1, dtype=np.int32)
        labels.reshape(-1)[idx] = comp
        out.append(labels)
    return out
