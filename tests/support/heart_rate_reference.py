"""The heart-rate skill's skin masks and patch sums as they were before they were made faster (commit 94655cd),
frozen: per-channel numpy comparisons for the mask, and the patch sums reduced over both patch axes at once.

``tests/test_sim_render_equality.py`` runs ``skills.physiology.heart_rate`` and these on the same frames and asserts
equal values. Do not edit them to follow the skill.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from skills.physiology.heart_rate import MAX_EXPOSURE_JUMP, PatchTraces, _fill_gaps


def skin_mask(image_bgr: np.ndarray, gain: float = 1.0) -> np.ndarray:
    """Pixels that look like skin of any tone: the YCrCb box of Chai & Ngan, minus saturated pixels.

    Chrominance, not brightness, separates skin from hair, eyes, lips and most backgrounds, and it holds
    from light to dark skin; a saturated pixel cannot follow a 0.3 % pulse, so it goes (dark pixels stay:
    averaged over many pixels their quantisation dithers out, and the confidence judges what is left).
    YCrCb chrominance still scales with exposure, so the box is applied to the image times ``gain`` (the
    caller's exposure correction): otherwise a camera hunting for exposure makes skin blink in and out.
    """
    exposed = image_bgr if gain == 1.0 else cv2.convertScaleAbs(image_bgr, alpha=gain)
    ycrcb = cv2.cvtColor(exposed, cv2.COLOR_BGR2YCrCb)
    cr, cb = ycrcb[..., 1], ycrcb[..., 2]
    chroma = (cr >= 133) & (cr <= 173) & (cb >= 77) & (cb <= 127)
    brightest = np.maximum(np.maximum(image_bgr[..., 0], image_bgr[..., 1]), image_bgr[..., 2])  # max(axis=2), faster
    unclipped = (brightest < 250) & (brightest > 4)
    mask = (chroma & unclipped).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    return cv2.erode(mask, np.ones((3, 3), np.uint8)).astype(bool)  # edges mix skin with what moves past


def patch_traces(frames: np.ndarray, *, patch_px: int, min_skin_fraction: float) -> PatchTraces:
    """Average each frame's own skin pixels in every cell of a grid (frames already registered).

    The skin mask is recomputed per frame (at the clip's median exposure), so hair, brows or an eye
    drifting through a patch are left out of it instead of adding their much larger intensity change to
    the trace. A frame exposed more than ``MAX_EXPOSURE_JUMP`` times brighter or darker than its
    neighbours (a flash, an exposure step) is left out and bridged. A cell counts as a patch when it is
    mostly skin on average and holds some skin in nearly every remaining frame.
    """
    n, h, w, _ = frames.shape
    rows, cols = h // patch_px, w // patch_px
    if rows == 0 or cols == 0 or n == 0:
        return PatchTraces(np.zeros((0, n, 3)), np.zeros((0, 2)), 0.0)
    hh, ww = rows * patch_px, cols * patch_px
    level = np.maximum(frames.reshape(n, -1).mean(axis=1), 1e-3)
    gains = ndimage.median_filter(level, size=31, mode="nearest") / level
    usable = np.abs(np.log(gains)) < np.log(MAX_EXPOSURE_JUMP)
    masks = np.zeros((n, hh, ww), dtype=bool)  # an unusable frame has no skin: its sums and counts are 0
    for k in np.flatnonzero(usable):
        masks[k] = skin_mask(frames[k], float(gains[k]))[:hh, :ww]
    # Whole-clip integer sums: a patch holds at most 256 x 256 pixels of at most 255, so every sum is exact
    # (as the float32 sums per frame were) and the values are the same, for far fewer numpy calls.
    skin = frames[:, :hh, :ww] * masks[..., None]
    sums = skin.reshape(n, rows, patch_px, cols, patch_px, 3).sum(axis=(2, 4), dtype=np.int64).astype(float)
    counts = masks.reshape(n, rows, patch_px, cols, patch_px).sum(axis=(2, 4)).astype(float)
    if usable.sum() < 2:
        return PatchTraces(np.zeros((0, n, 3)), np.zeros((0, 2)), 0.0)
    skin_fraction = float(counts[usable].sum(axis=(1, 2)).mean() / (h * w))
    present = counts[usable]
    keep = (present.mean(axis=0) >= min_skin_fraction * patch_px**2) & ((present > 0).mean(axis=0) >= 0.95)
    ri, ci = np.nonzero(keep)
    rgb = _fill_gaps(sums[:, keep].transpose(1, 0, 2), counts[:, keep].T)[..., ::-1]
    centres = np.stack([(ci + 0.5) * patch_px, (ri + 0.5) * patch_px], axis=1).astype(float)
    return PatchTraces(rgb=rgb, centres=centres, skin_fraction=skin_fraction)
