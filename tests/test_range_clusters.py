"""Range-image clustering: the labels equal a plain union-find over the same neighbour links.

The clustering builds its graph in bulk (one row per candidate, one column per neighbour offset); this
checks it against the definition, pixel pair by pixel pair, on small random panoramas with dropouts, the
seam and per-row scales, including the labels' numbering (components in the order of their first pixel).
"""

import numpy as np

from skills.navigation.range_clusters import OFFSETS, cluster_range_image_levels


def _reference(xyz, rng, cand, link_m, link_per_m, row_scale, column_scale):
    h, w = cand.shape
    parent = {}

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    pix = [(v, u) for v in range(h) for u in range(w) if cand[v, u]]
    for p in pix:
        parent[p] = p
    for v, u in pix:
        for dv, du in OFFSETS:
            q = (v + dv, (u + du) % w)
            if q[0] >= h or not cand[q]:
                continue
            scale = np.float32(row_scale[v]) if dv > 0 else np.float32(column_scale)
            limit = np.float32(link_m) + np.float32(link_per_m) * (rng[v, u] * scale)
            diff = xyz[v, u] - xyz[q]
            if float(np.sum(diff * diff)) < float(limit * limit):
                parent[find((v, u))] = find(q)
    labels = np.full((h, w), -1, dtype=np.int32)
    roots: dict = {}
    for p in pix:  # row-major order: components numbered by their first pixel
        labels[p] = roots.setdefault(find(p), len(roots))
    return labels


def test_labels_equal_a_union_find_over_the_same_links():
    gen = np.random.default_rng(5)
    for trial in range(12):
        h, w = int(gen.integers(3, 9)), int(gen.integers(4, 14))
        # a few surfaces at different ranges, so some neighbours link and some do not
        rng = gen.choice([3.0, 3.1, 5.0, 9.0], size=(h, w)).astype(np.float32) + gen.normal(0, 0.03, (h, w)).astype(np.float32)
        az = np.linspace(0, 2 * np.pi, w, endpoint=False)[None, :]
        el = np.linspace(-0.3, 0.1, h)[:, None]
        xyz = np.stack([rng * np.cos(el) * np.cos(az), rng * np.cos(el) * np.sin(az), rng * np.sin(el)], axis=-1).astype(np.float32)
        cand = gen.random((h, w)) < 0.7
        row_scale = gen.uniform(1.0, 3.0, h).astype(np.float32) if trial % 2 else np.ones(h, np.float32)
        column_scale = 1.0 if trial % 3 else 2.5
        links = ((0.3, 0.02), (0.1, 0.012))
        got = cluster_range_image_levels(xyz, rng, cand, links, row_scale=row_scale, column_scale=column_scale)
        for (link_m, link_per_m), labels in zip(links, got):
            want = _reference(xyz, rng, cand, link_m, link_per_m, row_scale, column_scale)
            assert np.array_equal(labels, want), (trial, link_m)
        assert got[0].max() <= got[1].max()  # the tight level splits, never joins


def test_no_candidates_gives_no_labels():
    out = cluster_range_image_levels(np.zeros((2, 3, 3), np.float32), np.zeros((2, 3), np.float32), np.zeros((2, 3), bool),
                                     ((0.3, 0.02),))
    assert np.array_equal(out[0], np.full((2, 3), -1))
