"""Shape features of one range-image cluster that tell a body from person-sized things.

Size alone cannot tell a person from a barrel, a bag or a stack of boxes. What differs is shape and
material, and a LiDAR panorama shows both:

- ``fill``: the silhouette's share of its own per-row span. Made things are solid and convex in the image
  (a barrel, a box face, a bag), a body has gaps (between the legs, between an arm and the torso, around
  the neck).
- ``outline``: the silhouette's share of its pixel box; a body is far from rectangular.
- ``surface_rms_rel``: how far the visible surface departs from the best vertical plane or vertical cylinder
  fitted to it, in units of this scan's own range noise at the piece (``scan_reference``: measured on the
  ground, not assumed). Walls, boxes, barrels and posts are planes and cylinders; a body is neither.
- ``profile``: relief of the silhouette's top edge along its long axis, against the beam spacing
  (head above shoulders, torso above legs; a log, a mattress or a crate has a flat or one-humped top).
- ``parts``: how much the reflectivity of the parts along the body differs, against the texture within
  each part (skin, shirt, trousers, shoes against one plastic, metal or canvas).
- ``plane_share_rel``: the largest share of the points on one plane (any orientation), within 2.5 times the
  scan's own range noise: a box, a mattress or a wall is mostly planes, a body has none.
- ``log_area``: the visible area the piece's returns cover (log m^2: each return stands for the patch of
  range x row step by range x column step it samples). The bare count of returns would say how dense the
  sensor is as much as how big the piece is: a 32-beam sensor gives a standing body a quarter of the
  returns a 128-beam one does, at the same range.
- ``flat_top`` and ``top_relief`` (measured by the detector): the share of the top at the top height, and
  how far column tops provably differ beyond the beam spacing (a box has one top height, a body does not).

- ``refl_spread_rel``: the spread (interquartile range) of log reflectivity over the piece, in units of the
  interquartile range the scan's own ground texture gives one surface: skin, hair, cloth and shoes on one
  body against one plastic, metal or canvas surface.
- ``kinks_rel`` (``_kinks``): the share of the piece's pixels where the range bends sharply, beyond five times
  the scan's own range noise (self-occlusion inside a body).

Why scan-relative (detect9): each renderer, like each real sensor, has its own reflectivity scale and texture
and its own range noise; in absolute units these features told the trees which renderer drew a piece, and
left one generator out, the held-out renderer's bodies scored as look-alikes. The median reflectivity itself
(``refl``, metal dark, plastic bright) is no longer a feature: against the ground's it says as much about the
ground's material as about the piece, and the trees did as well without it (``bench/detection_fit.py``).
- ``range``, ``beam_gap`` and ``upright``: not evidence themselves, but every feature above is coarser far
  away and where the beams are further apart, and reads differently for a standing and a lying body, so the
  classifier is told all three. ``beam_gap`` is the gap between beams at the piece (range x row step,
  metres): a 32-beam sensor at 5 m samples a body as coarsely as a 128-beam one at 20 m. (Cross-validated in
  ``bench/detection_fit.py``: range and beam gap together miss or keep wrongly 335 pieces, range alone 336,
  the beam gap alone 371.) That was by scene, within the training generators; left one generator out, the
  trees do better without ``beam_gap``, which tells them which sensor drew a piece more than how coarsely
  (``bench/detection_fit.py --by-generator``), so they no longer split on it; it stays measured.
- ``top`` is the midpoint of what the beams bound: the highest return, plus half the beam gap to the next
  beam up, which missed the piece. The highest return alone is low by up to a beam gap, which is most of a
  lying body's height when two beams reach it at 15 m.

Features are scored by boosted trees (``body_classifier``), fitted by ``bench/detection_fit.py`` on its
own training scenes and shipped as data.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from skills.navigation.scan_reference import NOMINAL, ScanReference
from skills.navigation.small_stats import mean, mean_rows, median

COARSE_ROWS = 4  # below this many beams on a piece, its silhouette and surface are not measurable
# The silhouette's features: unmeasured (NaN) below COARSE_ROWS beams or cut by the top of the field of view. The
# surface's kinks_rel and plane_share_rel stay measured: two or three beams still show whether a piece's rows lie
# on one plane and bend (masked and refitted, the fit and the own renderer's bench got worse:
# bench/data/detection_detect11.txt).
SILHOUETTE: frozenset = frozenset({"fill", "outline", "profile", "head"})
TOP: frozenset = frozenset({"flat_top", "top_relief", "top"})
# With two or three beams on a piece its top edge is wherever the upper beam crosses it: the column tops are
# one beam's heights along a lying body as along a log or a box, so the top's shape says nothing there (a
# lying body at 15 m with two beams on it had flat_top 0.46, a look-alike's value, from that alone).
TOP_SHAPE: frozenset = frozenset({"flat_top", "top_relief"})
IQR_PER_SD = 1.349  # interquartile range of a normal distribution, in standard deviations
MAX_POINTS = 250  # surface statistics are measured on at most this many points of a cluster
FEATURES: tuple[str, ...] = ("fill", "outline", "profile", "parts", "head", "flat_top", "top_relief", "long", "top",
                             "short", "log_area", "range", "beam_gap", "upright", "refl_spread_rel",
                             "surface_rms_rel", "kinks_rel", "plane_share_rel")


@dataclass(frozen=True)
class ShapeFeatures:
    """The features of one cluster (see the module docstring)."""

    fill: float
    outline: float
    surface_rms_rel: float
    profile: float
    parts: float
    kinks_rel: float
    head: float
    flat_top: float = 0.0
    top_relief: float = 0.0
    long: float = 0.0
    top: float = 0.0
    short: float = 0.0
    plane_share_rel: float = 0.0
    log_area: float = 0.0
    refl_spread_rel: float = 0.0
    range: float = 0.0
    beam_gap: float = 0.0
    upright: float = 0.0
    unmeasured: frozenset = frozenset()  # features the sampling could not measure (NaN for the classifier)

    def vector(self) -> np.ndarray:
        """The features in ``FEATURES`` order, NaN where unmeasured."""
        return np.array([np.nan if n in self.unmeasured else getattr(self, n) for n in FEATURES], dtype=float)


def _silhouette(rows: np.ndarray, cols: np.ndarray) -> tuple[float, float]:
    """(fill, outline): pixels over per-row spans, and pixels over the pixel box."""
    r = rows - rows.min()
    c = cols - cols.min()
    n_rows = int(r.max()) + 1
    lo = np.full(n_rows, np.iinfo(np.int64).max)
    hi = np.full(n_rows, -1)
    np.minimum.at(lo, r, c)
    np.maximum.at(hi, r, c)
    occupied = hi >= 0
    span = float((hi[occupied] - lo[occupied] + 1).sum())
    box = float(n_rows * (int(c.max()) + 1))
    return rows.size / max(span, 1.0), rows.size / max(box, 1.0)


def _circle_rms(d: np.ndarray) -> float:
    """RMS radial residual of the best (Kasa) circle through 2D points, inf if its radius is not 3-80 cm."""
    a_mat = np.empty((len(d), 3))  # [d, 1] in float64, as np.column_stack gives it
    a_mat[:, :2] = d
    a_mat[:, 2] = 1.0
    rhs = -(d ** 2).sum(axis=1)
    try:  # normal equations: a 3 x 3 solve, much cheaper than an SVD for a few hundred points
        sol = np.linalg.solve(a_mat.T @ a_mat, a_mat.T @ rhs)
    except np.linalg.LinAlgError:
        return np.inf
    cx, cy = -sol[0] / 2.0, -sol[1] / 2.0
    radius = float(np.sqrt(max(cx * cx + cy * cy - sol[2], 0.0)))
    resid = np.hypot(d[:, 0] - cx, d[:, 1] - cy) - radius
    return float(np.sqrt(mean(resid ** 2))) if 0.03 < radius < 0.8 else np.inf


def _surface_rms(xy: np.ndarray, noise_m: float, section: np.ndarray | None = None) -> float:
    """RMS distance of the points to the best vertical plane or vertical cylinder, in noise units; with
    ``section`` (across, height) of a lying object, also to the best horizontal cylinder (a log, a roll)."""
    d = xy - mean_rows(xy)
    cov = d.T @ d / max(len(d), 1)
    evals = np.linalg.eigvalsh(cov)
    plane = float(np.sqrt(max(evals[0], 0.0)))
    circle = _circle_rms(d)
    if section is not None:
        circle = min(circle, _circle_rms(section - mean_rows(section)))
    return min(plane, circle) / noise_m


def _profile(along: np.ndarray, top: np.ndarray, step_m: float) -> float:
    """Relief of the top edge along the long axis: the spread of the bin tops about a smooth (quadratic) fit."""
    span = float(along.max() - along.min())
    n_bins = int(min(max(span / max(step_m, 0.05), 3), 12))
    if along.size < 2 * n_bins:
        return 0.0
    b = np.minimum(((along - along.min()) / max(span, 1e-6) * n_bins).astype(np.int64), n_bins - 1)
    tops = np.full(n_bins, -np.inf, dtype=top.dtype)  # the values' dtype: ufunc.at's fast path
    np.maximum.at(tops, b, top)
    ok = np.isfinite(tops)
    if np.count_nonzero(ok) < 3:
        return 0.0
    x = (np.arange(n_bins)[ok] + 0.5) / n_bins
    basis = np.empty((x.size, 3))  # [1, x, x^2]
    basis[:, 0] = 1.0
    basis[:, 1] = x
    basis[:, 2] = x * x
    try:
        fit = basis @ np.linalg.solve(basis.T @ basis + 1e-9 * np.eye(3), basis.T @ tops[ok])
    except np.linalg.LinAlgError:
        return 0.0
    return float(np.sqrt(mean((tops[ok] - fit) ** 2)) / max(step_m, 0.02))


def _parts(along: np.ndarray, refl: np.ndarray) -> float:
    """Between-part over within-part spread of log reflectivity, parts = four slices along the long axis."""
    lr = np.log(np.maximum(refl, 1.0))
    order = np.argsort(along, kind="stable")
    part = np.empty(along.size, dtype=np.int64)
    part[order] = np.arange(along.size) * 4 // max(along.size, 1)
    n = np.bincount(part, minlength=4).astype(float)
    if np.count_nonzero(n > 2) < 2:
        return 0.0
    means = np.bincount(part, lr, minlength=4) / np.maximum(n, 1.0)
    within = np.bincount(part, np.abs(lr - means[part]), minlength=4) / np.maximum(n, 1.0)
    ok = n > 2
    between = float(means[ok].max() - means[ok].min())
    return float(np.log1p(between / max(median(within[ok]), 0.02)))


def _kinks(rows: np.ndarray, cols: np.ndarray, rng: np.ndarray, noise_m: float, spacing_m: tuple[float, float] = (0.0, 0.0)) -> float:
    """Share of interior pixels where the range bends sharply (second difference) along a row or a column:
    self-occlusion inside a body (an arm before the torso, a head before the shoulders, one leg before the
    other), which a smooth made surface (plane, cylinder, bag) does not have. ``spacing_m`` (along a row,
    along a column) is the sample spacing on the piece: a smooth curved surface (a barrel, radius ~0.25 m)
    bends by spacing^2 / radius between samples, so a coarse sensor's bend threshold is raised by that."""
    r0, c0 = rows.min(), cols.min()
    img = np.zeros((int(rows.max() - r0) + 3, int(cols.max() - c0) + 3))
    img[rows - r0 + 1, cols - c0 + 1] = rng
    have = img > 0
    kinked = np.zeros_like(have)
    interior = np.zeros_like(have)
    for (a, b, c), step in zip(((img[:, :-2], img[:, 1:-1], img[:, 2:]), (img[:-2, :], img[1:-1, :], img[2:, :])), spacing_m):
        tol = max(0.05, 5.0 * noise_m, step * step / 0.25)
        ok = (a > 0) & (b > 0) & (c > 0)
        bend = np.abs(a - 2.0 * b + c) > tol
        if a.shape[1] != img.shape[1]:
            interior[:, 1:-1] |= ok
            kinked[:, 1:-1] |= ok & bend
        else:
            interior[1:-1, :] |= ok
            kinked[1:-1, :] |= ok & bend
    return float(kinked.sum() / max(interior.sum(), 1))


@lru_cache(maxsize=4096)
def _triples(n: int, trials: int) -> np.ndarray:
    """The deterministic RANSAC sample of ``trials`` point triples out of ``n`` (a generator per call is slow)."""
    return np.random.default_rng(0).integers(0, n, size=(trials, 3))


def _plane_share(points: np.ndarray, tol_m: float, trials: int = 24) -> float:
    """Largest share of ``points`` (N x 3) within ``tol_m`` of one plane through three of them (RANSAC,
    deterministic sample)."""
    n = points.shape[0]
    if n < 6:
        return 1.0
    pick = _triples(n, trials)
    a, b, c = points[pick[:, 0]], points[pick[:, 1]], points[pick[:, 2]]
    u, v = b - a, c - a
    normal = np.column_stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1], u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                              u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]])
    norm = np.sqrt((normal * normal).sum(axis=1))  # np.linalg.norm's sum, without its dispatch
    ok = norm > 1e-6
    if not ok.any():
        return 1.0
    normal = normal[ok] / norm[ok, None]
    offset = np.einsum("ij,ij->i", normal, a[ok])
    sub = points[:: max(1, n // 400)]
    inliers = np.abs(sub @ normal.T - offset) < tol_m
    return float(inliers.sum(axis=0).max() / inliers.shape[0])


def _head(height: np.ndarray, lateral: np.ndarray, top: float, step_m: float) -> float:
    """Width of the top tenth of an upright object over its widest band below (a head over shoulders)."""
    if top < 0.4:
        return 1.0
    band = np.minimum((height / top * 10.0).astype(np.int64), 9)
    hi = np.full(10, -np.inf)
    lo = np.full(10, np.inf)
    np.maximum.at(hi, band, lateral)
    np.minimum.at(lo, band, lateral)
    widths = np.where(np.isfinite(hi), hi - lo, 0.0)
    return float((widths[9] + step_m) / (widths[4:9].max() + step_m))


def shape_features(ground: np.ndarray, rows: np.ndarray, cols: np.ndarray, refl: np.ndarray, range_m: float,
                   upright: bool, beam_step_rad: float, ranges: np.ndarray | None = None,
                   row_step_rad: float | None = None, flat_top: float = 0.0, top_relief: float = 0.0,
                   reference: ScanReference = NOMINAL) -> ShapeFeatures:
    """Features of one cluster: ``ground`` is N x 3 (x, y in the ground plane, height), ``rows``/``cols`` its
    pixels, ``refl`` their reflectivity; ``upright`` says whether the body axis is vertical (standing or
    seated) or horizontal (lying), ``beam_step_rad`` the angular spacing of columns and ``row_step_rad``
    that of the beams at the piece's rows (the column spacing when not given), ``ranges`` the pixels' ranges;
    ``flat_top`` and ``top_relief`` are the detector's (passed through); ``reference`` is the scan's own texture
    and range noise (``scan_reference``), the nominal scales without it."""
    fill, outline = _silhouette(rows, cols)
    row_step = beam_step_rad if row_step_rad is None else row_step_rad
    r_pix = ranges if ranges is not None else np.full(rows.size, range_m)
    log_area = float(np.log(max(float(np.sum(r_pix.astype(np.float64) ** 2)) * beam_step_rad * row_step, 1e-4)))
    unmeasured = frozenset()
    if int(rows.max()) - int(rows.min()) + 1 < COARSE_ROWS:  # two or three beams: no silhouette, nor a top shape, to speak of
        unmeasured |= SILHOUETTE | TOP_SHAPE
    if int(rows.min()) <= 1:  # cut by the top of the field of view: neither its head nor its top is seen
        unmeasured |= SILHOUETTE | TOP
    noise = reference.noise_m(range_m)  # this scan's own range noise at the piece
    kinks = _kinks(rows, cols, ranges, noise, (range_m * beam_step_rad, range_m * row_step)) if ranges is not None else 0.0
    gap_m = float(range_m * row_step)
    top_bounded = float(ground[:, 2].max()) + 0.5 * gap_m
    stride = max(1, ground.shape[0] // MAX_POINTS)  # statistics of the surface: a subsample keeps them
    ground, refl = ground[::stride], refl[::stride]
    xy = ground[:, :2]
    d = xy - mean_rows(xy)
    _, vecs = np.linalg.eigh(d.T @ d)
    a, b = d @ vecs[:, 1], d @ vecs[:, 0]
    long_m, short_m = float(a.max() - a.min()), float(b.max() - b.min())
    section = None if upright else np.column_stack([b, ground[:, 2]])
    surface = _surface_rms(xy, noise, section)
    step = max(range_m * beam_step_rad, 0.03)
    lateral = _lateral(xy) if upright else None
    if upright:
        along = ground[:, 2]
        profile = _profile(along, np.abs(lateral - median(lateral)), step)
    else:
        along = a
        profile = _profile(along, ground[:, 2], step)
    parts = _parts(along, refl)
    top_m = float(ground[:, 2].max())
    head = _head(ground[:, 2], lateral, top_m, step) if upright else 1.0
    plane_share = _plane_share(ground, max(0.025, 2.5 * noise))
    lr = np.sort(np.log(np.maximum(refl, 1.0)))
    q25, q75 = (float(lr[min(int(q * lr.size), lr.size - 1)]) for q in (0.25, 0.75))
    return ShapeFeatures(fill=fill, outline=outline, surface_rms_rel=float(np.log1p(min(surface, 1e3))), profile=profile,
                         parts=parts, kinks_rel=kinks, head=head, long=long_m,
                         top=top_bounded, short=short_m, plane_share_rel=plane_share, log_area=log_area,
                         refl_spread_rel=float(q75 - q25) / (IQR_PER_SD * reference.texture), range=float(range_m),
                         beam_gap=gap_m, upright=float(upright), flat_top=flat_top, top_relief=top_relief,
                         unmeasured=unmeasured)


def _lateral(xy: np.ndarray) -> np.ndarray:
    """Coordinate across the line of sight (perpendicular to the direction from the sensor to the centre)."""
    c = mean_rows(xy)
    n = np.linalg.norm(c)
    u = np.array([-c[1], c[0]]) / max(float(n), 1e-6)
    return xy @ u
