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
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from typing import Sequence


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
    node = np.full(h * w, -1, dtype=np.int64)
    node[idx] = np.arange(idx.size)
    rows, cols = np.divmod(idx, w)
    pts = xyz.reshape(-1, 3)[idx]
    rng = range_m.reshape(-1)[idx]
    src, dst, gaps, across = [], [], [], []
    for dv, du in ((0, 1), (0, 2), (1, 0), (2, 0), (1, 1), (1, -1)):
        nv = rows + dv
        inside = nv < h
        nb = np.full(idx.size, -1, dtype=np.int64)
        nb[inside] = node[nv[inside] * w + (cols[inside] + du) % w]
        has = np.flatnonzero(nb >= 0)
        other = nb[has]
        src.append(has)
        dst.append(other)
        diff = pts[has] - pts[other]
        gaps.append(np.einsum("ij,ij->i", diff, diff))  # squared: no square root per edge
        across.append(np.full(has.size, dv > 0))
    s = np.concatenate(src)
    d = np.concatenate(dst)
    gap2 = np.concatenate(gaps)
    r_src = rng[s]
    per_row = np.broadcast_to(np.asarray(row_scale, dtype=np.float32), (h,))
    if np.any(per_row != 1.0) or column_scale != 1.0:
        r_src = r_src * np.where(np.concatenate(across), per_row[rows[s]], np.float32(column_scale))
    out = []
    for link_m, link_per_m in links:
        limit = np.float32(link_m) + np.float32(link_per_m) * r_src
        linked = gap2 < limit * limit
        graph = coo_matrix((np.ones(int(linked.sum()), dtype=np.int8), (s[linked], d[linked])), shape=(idx.size, idx.size))
        _, comp = connected_components(graph, directed=False)
        labels = np.full((h, w), -1, dtype=np.int32)
        labels.reshape(-1)[idx] = comp.astype(np.int32)
        out.append(labels)
    return out
