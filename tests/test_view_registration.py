"""A view whose camera pose is off is fitted back to the skeleton the other views agree on (known answers from
the out-of-family generator, bench/offfamily/multiview.py, which shares no code with the pipeline)."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from skills.physiology import amputation
from skills.physiology.amputation import assess_amputations
from skills.physiology.amputation_config import AmputationConfig
from skills.physiology.keypoints import COCO_LIMB_MIRROR
from skills.physiology.triangulation import Camera, triangulate_skeleton
from skills.physiology.view_registration import misregistered, refit_pose

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from offfamily.multiview import body_of, render, sample_spec  # noqa: E402

LEFT_SHANK_STUMP = {"left_arm": "normal", "right_arm": "normal", "left_leg": "amputation", "right_leg": "normal"}


def shot_spec(seed: int, views: int, off: list[int]):
    """Gentle errors (pixel noise, a little drift), a stump keeping 0.4 of the left shank, and the views in
    ``off`` misregistered (2-8 degrees and 5-30 cm, as the generator draws them)."""
    return replace(sample_spec(seed), posture="supine", amputations=[["left_leg", "below", 0.4]], views=views,
                   full_circle=True, arc_deg=360.0, radius_m=2.5, height_m=1.4, noise_floor_px=1.0,
                   noise_share=0.004, mirror_view_rate=0.0, mirror_joint_rate=0.0, snap_rate=0.0, missing_rate=0.0,
                   confident_hidden_rate=0.0, misregistered=off, drift_deg=0.1, drift_m=0.005)


def capture(seed: int, views: int, off: list[int]):
    """The case :func:`shot_spec` draws, rendered, and the cameras the pipeline is told."""
    shot = render(shot_spec(seed, views, off))
    return shot, [Camera.from_pose(shot.intrinsics, pose) for pose in shot.told_poses]


def rays_miss(camera: Camera, pixels: np.ndarray, points: np.ndarray) -> np.ndarray:
    """How far (metres) each pixel's ray through ``camera`` passes from its point."""
    k_inv_p = np.linalg.solve(camera.projection[:, :3], np.column_stack([pixels, np.ones(len(pixels))]).T).T
    dirs = k_inv_p / np.linalg.norm(k_inv_p, axis=1, keepdims=True)
    w = points - camera.centre
    return np.linalg.norm(w - np.einsum("md,md->m", w, dirs)[:, None] * dirs, axis=1)


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_a_misregistered_view_is_found_and_its_rays_fitted_back_onto_the_body(seed: int) -> None:
    """The view told a pose degrees and decimetres off: its rays miss the true joints by over 5 cm, and once
    fitted to the other views' skeleton by no more than twice what a rightly registered view's miss (its
    detections' noise and the drift, under 1.5 cm)."""
    shot, cameras = capture(seed, 6, [2])
    skeleton = triangulate_skeleton(cameras, shot.keypoints, mirror=COCO_LIMB_MIRROR)
    assert misregistered(skeleton, shot.keypoints, 0.5) == [2]
    use = np.all(np.isfinite(skeleton.points), axis=1) & (shot.keypoints[2, :, 2] >= 0.5)
    fitted = refit_pose(cameras[2], shot.keypoints[2, use, :2], skeleton.points[use], 0.08)
    truth = body_of(shot_spec(seed, 6, [2])).points
    honest = max(np.median(rays_miss(cameras[v], shot.keypoints[v, :, :2], truth)) for v in (0, 1, 3, 4, 5))
    assert honest < 0.015
    assert np.median(rays_miss(cameras[2], shot.keypoints[2, use, :2], truth[use])) > 0.05
    assert np.median(rays_miss(fitted, shot.keypoints[2, use, :2], truth[use])) < 2.0 * honest


@pytest.mark.parametrize("seed", [11, 13])
def test_with_the_view_fitted_a_three_view_capture_is_decided(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Three views, one misregistered: every joint has three agreeing views only once that view is fitted;
    asking for three (``min_views=3``), no limb is testable without the fit, and each is right with it."""
    shot, cameras = capture(seed, 3, [1])
    strict = AmputationConfig(min_views=3)
    result = assess_amputations(cameras, shot.keypoints, config=strict)
    assert result.reregistered == (1,)
    assert {name: a.status for name, a in result.limbs.items()} == LEFT_SHANK_STUMP
    assert all(q.inliers == 3 for a in result.limbs.values() for q in a.joints)
    monkeypatch.setattr(amputation, "misregistered", lambda *args: [])
    without = assess_amputations(cameras, shot.keypoints, config=strict)
    assert {a.status for a in without.limbs.values()} == {"not_testable"}


def test_a_view_of_garbage_is_not_fitted_to_the_skeleton() -> None:
    """A view whose detections are another body's joints (labels shuffled) fits no pose: it stays as told,
    and the other views decide as they would without it."""
    shot, cameras = capture(11, 6, [])
    keypoints = shot.keypoints.copy()
    keypoints[3] = keypoints[3][np.random.default_rng(0).permutation(17)]
    result = assess_amputations(cameras, keypoints)
    assert result.reregistered == ()
    assert {name: a.status for name, a in result.limbs.items()} == LEFT_SHANK_STUMP
