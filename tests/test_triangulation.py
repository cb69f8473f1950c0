"""Triangulation: DLT exactness, agreement with OpenCV, RANSAC against confident outliers, conventions."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.geometry import look_at
from hardware.sim.body import skeleton
from hardware.sim.world import Casualty
from skills.physiology.triangulation import (
    Camera,
    RansacConfig,
    ransac_triangulate,
    ray_distances,
    reproject,
    to_opencv_pose,
    triangulate_dlt,
    triangulate_skeleton,
)

K = np.array([[600.0, 0.0, 320.0], [0.0, 610.0, 240.0], [0.0, 0.0, 1.0]])
ARKIT_FROM_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])
Z_UP_TO_Y_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, -1.0, 0, 0], [0, 0, 0, 1.0]])


def ring(target: np.ndarray, n: int, radius: float = 3.0, height: float = 1.2) -> list[Camera]:
    """n cameras on a circle around ``target``, all looking at it."""
    cams = []
    for a in np.linspace(0, 2 * np.pi, n, endpoint=False):
        eye = target + np.array([radius * np.cos(a), radius * np.sin(a), height])
        cams.append(Camera.from_pose(K, look_at(eye, target)))
    return cams


directions = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.2, 1)).filter(lambda v: np.linalg.norm(v) > 0.3)


@settings(max_examples=60, deadline=None)
@given(
    point=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(0, 2)),
    views=st.lists(st.tuples(directions, st.floats(1.5, 8.0)), min_size=2, max_size=8),
)
def test_dlt_recovers_points_exactly_from_noiseless_views(point, views) -> None:
    target = np.array(point)
    eyes = [target + np.asarray(d) / np.linalg.norm(d) * r for d, r in views]
    pairwise = [np.degrees(np.arccos(np.clip(np.dot(a - target, b - target) / (np.linalg.norm(a - target) * np.linalg.norm(b - target)), -1, 1))) for a in eyes for b in eyes]
    if max(pairwise) < 5.0:  # no baseline: depth is undetermined, nothing to check
        return
    cams = [Camera.from_pose(K, look_at(eye, target + 0.3 * np.array([0.1, -0.2, 0.1]))) for eye in eyes]
    projections = np.stack([c.projection for c in cams])
    pixels = np.stack([reproject(c.projection[None], target)[0][0] for c in cams])
    assert np.allclose(triangulate_dlt(projections, pixels), target, atol=1e-6)


@pytest.mark.parametrize("noise_px, tolerance_m", [(0.0, 1e-6), (0.5, 5e-3)])
def test_dlt_agrees_with_cv2_triangulate_points_for_two_views(noise_px: float, tolerance_m: float) -> None:
    rng = np.random.default_rng(3)
    target = np.array([1.0, -2.0, 0.5])
    cams = ring(target, 5)[:2]
    p1, p2 = cams[0].projection, cams[1].projection
    for _ in range(20):
        x = target + rng.normal(0, 0.3, 3)
        u1 = reproject(p1[None], x)[0][0] + rng.normal(0, noise_px, 2)
        u2 = reproject(p2[None], x)[0][0] + rng.normal(0, noise_px, 2)
        ours = triangulate_dlt(np.stack([p1, p2]), np.stack([u1, u2]))
        h = cv2.triangulatePoints(p1, p2, u1.reshape(2, 1), u2.reshape(2, 1)).ravel()
        # Same linear system; OpenCV leaves the rows in pixel units, we scale them to unit length, so
        # with noise the two least-squares answers differ by a few millimetres.
        assert np.linalg.norm(ours - h[:3] / h[3]) < tolerance_m


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    joints=st.integers(1, 4),
    hypotheses=st.integers(1, 5),
    views=st.integers(1, 6),
    shared=st.booleans(),
)
def test_ray_distances_are_the_perpendicular_distances_in_front_of_each_camera(
    seed: int, joints: int, hypotheses: int, views: int, shared: bool
) -> None:
    """The expanded, in-place form equals |(X - C) x d| for points in front and inf behind, also with one
    set of points shared by every joint's rays (a leading axis of 1)."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-3, 3, (1 if shared else joints, hypotheses, 3))
    centres = rng.uniform(-3, 3, (views, 3))
    dirs = rng.normal(size=(views, joints, 3))
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    got = ray_distances(points, centres, dirs)
    assert got.shape == (joints, hypotheses, views)
    for j, h, v in np.ndindex(got.shape):
        w = points[0 if shared else j, h] - centres[v]
        d = dirs[v, j]
        expected = np.linalg.norm(np.cross(w, d)) if w @ d > 0 else np.inf
        assert got[j, h, v] == pytest.approx(expected, abs=1e-6)


def test_ransac_recovers_a_joint_with_30_percent_confident_outliers() -> None:
    rng = np.random.default_rng(7)
    target = np.array([4.0, 2.0, 0.3])
    cams = ring(target, 20)
    projections = np.stack([c.projection for c in cams])
    pixels = np.stack([reproject(c.projection[None], target)[0][0] for c in cams]) + rng.normal(0, 1.0, (20, 2))
    confidences = rng.uniform(0.6, 0.9, 20)
    bad = rng.choice(20, 6, replace=False)
    for i in bad:  # a confident prediction on the wrong limb, 40-80 px (20-40 cm) away
        angle = rng.uniform(0, 2 * np.pi)
        pixels[i] += rng.uniform(40, 80) * np.array([np.cos(angle), np.sin(angle)])
        confidences[i] = 0.95
    fit = ransac_triangulate(projections, pixels, confidences, rng=np.random.default_rng(0))
    assert fit.point is not None
    assert np.linalg.norm(fit.point - target) < 0.01
    assert not fit.inliers[bad].any()
    plain = triangulate_dlt(projections, pixels)
    assert np.linalg.norm(plain - target) > 0.03  # without RANSAC the outliers pull the point off


def test_thesis_only_ransac_still_discards_far_outliers() -> None:
    rng = np.random.default_rng(11)
    target = np.array([0.0, 0.0, 1.0])
    cams = ring(target, 16)
    projections = np.stack([c.projection for c in cams])
    pixels = np.stack([reproject(c.projection[None], target)[0][0] for c in cams]) + rng.normal(0, 0.5, (16, 2))
    confidences = np.full(16, 0.8)
    for i in (2, 9):
        pixels[i] += (150.0, -90.0)
        confidences[i] = 0.95
    thesis = RansacConfig(method="thesis")
    fit = ransac_triangulate(projections, pixels, confidences, config=thesis, rng=np.random.default_rng(1))
    assert not fit.inliers[[2, 9]].any()
    assert np.linalg.norm(fit.point - target) < 0.01


def test_joint_seen_confidently_in_fewer_than_two_views_has_no_point() -> None:
    cams = ring(np.zeros(3), 4)
    projections = np.stack([c.projection for c in cams])
    fit = ransac_triangulate(projections, np.full((4, 2), 100.0), np.array([0.9, 0.1, 0.2, 0.0]))
    assert fit.point is None and "1 confident view" in fit.reason
    nan_fit = ransac_triangulate(projections, np.full((4, 2), np.nan), np.full(4, 0.9))
    assert nan_fit.point is None


def test_arkit_and_opencv_poses_give_the_same_skeleton() -> None:
    body = skeleton(Casualty("c", 12.0, -4.0, heading=0.6, posture="seated"))
    target = body.hip_centre
    poses = [look_at(target + np.array([3 * np.cos(a), 3 * np.sin(a), 1.1]), target) for a in np.linspace(0, 6, 10)]
    rng = np.random.default_rng(2)
    cams_cv = [Camera.from_pose(K, p) for p in poses]
    keypoints = np.zeros((10, 17, 3))
    for v, cam in enumerate(cams_cv):
        pixels = np.array([reproject(cam.projection[None], x)[0][0] for x in body.points])
        keypoints[v, :, :2] = pixels + rng.normal(0, 1.0, (17, 2))
        keypoints[v, :, 2] = 0.9
    # The same cameras as ARKit reports them: y-up world, camera looking down its -z.
    cams_ar = [Camera.from_pose(K, Z_UP_TO_Y_UP @ p @ ARKIT_FROM_OPENCV, convention="arkit") for p in poses]
    fit_cv = triangulate_skeleton(cams_cv, keypoints)
    fit_ar = triangulate_skeleton(cams_ar, keypoints)
    back = fit_ar.points @ Z_UP_TO_Y_UP[:3, :3]  # y-up world back to z-up
    assert np.allclose(back, fit_cv.points, atol=1e-6)
    assert np.max(np.linalg.norm(fit_cv.points - body.points, axis=1)) < 0.02


def test_conversion_is_an_involution_on_the_camera_axes() -> None:
    pose = look_at(np.array([1.0, 2.0, 1.0]), np.zeros(3))
    arkit = pose @ ARKIT_FROM_OPENCV
    assert np.allclose(to_opencv_pose(arkit, "arkit"), pose)
    assert np.allclose(to_opencv_pose(pose, "opencv"), pose)
    with pytest.raises(ValueError, match="unknown camera convention"):
        to_opencv_pose(pose, "unity")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "k, pose, message",
    [
        (np.diag([0.0, 600.0, 1.0]), np.eye(4), "singular"),
        (K, np.zeros((4, 4)), "not a proper rotation"),
        (K, np.diag([1.0, 1.0, -1.0, 1.0]), "not a proper rotation"),
        (K, np.full((4, 4), np.nan), "finite"),
        (K, np.eye(3), "4x4"),
    ],
)
def test_bad_cameras_are_rejected_with_the_reason(k: np.ndarray, pose: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Camera.from_pose(k, pose)


def _two_joint_views(n: int, rng: np.random.Generator, gap: float = 0.3
                     ) -> tuple[list[Camera], np.ndarray, np.ndarray]:
    """A left and a right joint ``gap`` apart seen by n ring cameras: cameras, true points, keypoints n x 2 x 3."""
    truth = np.array([[0.0, gap / 2, 0.3], [0.0, -gap / 2, 0.3]])
    cams = ring(np.array([0.0, 0.0, 0.3]), n)
    kps = np.zeros((n, 2, 3))
    for v, cam in enumerate(cams):
        for j in range(2):
            kps[v, j, :2] = reproject(cam.projection[None], truth[j])[0][0] + rng.normal(0, 1.0, 2)
        kps[v, :, 2] = 0.85
    return cams, truth, kps


def test_mirror_predictions_are_taken_back_and_left_right_never_merge() -> None:
    rng = np.random.default_rng(5)
    cams, truth, kps = _two_joint_views(16, rng)
    swapped = [1, 4, 6, 9, 11, 14]  # the left joint predicted on the right one, confidently
    kps[swapped, 0, :2] = kps[swapped, 1, :2]
    kps[swapped, 0, 2] = 0.97
    fit = triangulate_skeleton(cams, kps, mirror=[1, 0])
    assert np.max(np.linalg.norm(fit.points - truth, axis=1)) < 0.01
    left = fit.joints[0]
    assert not left.inliers[swapped].any()  # those views' right detection is the right joint's own
    # Without the mirror map the six wrong views are still outvoted, but nothing is taken back.
    plain = triangulate_skeleton(cams, kps)
    assert np.linalg.norm(plain.points[0] - truth[0]) < 0.01 and plain.joints[0].swapped.sum() == 0


def test_a_pair_neither_of_whose_joints_two_views_agree_on_has_no_points() -> None:
    """Both joints of a left/right pair confident in one view each (say both ankles out of frame elsewhere):
    no points and the reason, not an exception, while the other joints of the skeleton still triangulate."""
    rng = np.random.default_rng(2)
    cams, truth, kps = _two_joint_views(8, rng)
    kps[1:, 0, 2] = 0.1
    kps[:, 1, 2] = 0.1
    kps[3, 1, 2] = 0.9
    fit = triangulate_skeleton(cams, kps, mirror=[1, 0])
    assert np.all(np.isnan(fit.points))
    assert [j.reason for j in fit.joints] == ["1 confident view(s), need 2"] * 2
    both = np.concatenate([kps, _two_joint_views(8, rng)[2]], axis=1)  # a second, well-seen pair
    fit = triangulate_skeleton(cams, both, mirror=[1, 0, 3, 2])
    assert np.all(np.isnan(fit.points[:2])) and np.max(np.linalg.norm(fit.points[2:] - truth, axis=1)) < 0.01


def test_a_view_whose_labels_are_flipped_lends_both_detections() -> None:
    rng = np.random.default_rng(8)
    cams, truth, kps = _two_joint_views(12, rng)
    flipped = [2, 7, 10]  # the whole view seen mirrored: left and right exchanged
    kps[flipped] = kps[flipped][:, ::-1]
    fit = triangulate_skeleton(cams, kps, mirror=[1, 0])
    for j in range(2):
        assert np.linalg.norm(fit.points[j] - truth[j]) < 0.01
        assert fit.joints[j].inliers.all() and fit.joints[j].swapped[flipped].all()


def test_when_most_left_labels_sit_on_the_right_joint_the_pair_is_separated() -> None:
    rng = np.random.default_rng(9)
    cams, truth, kps = _two_joint_views(18, rng)
    wrong = [0, 2, 4, 6, 8, 10, 12]  # more left labels on the right joint than on the left one
    kps[wrong, 0, :2] = kps[wrong, 1, :2]
    kps[[1, 3, 5, 7], 0, 2] = 0.2  # and a few honest left detections too unsure to use
    fit = triangulate_skeleton(cams, kps, mirror=[1, 0])
    assert np.linalg.norm(fit.points[1] - truth[1]) < 0.01
    assert np.linalg.norm(fit.points[0] - truth[0]) < 0.01  # re-picked away from the right joint
    assert np.linalg.norm(fit.points[0] - fit.points[1]) > 0.25


def test_close_pair_with_both_labels_on_one_joint_keeps_both_joints() -> None:
    """Knees 19 cm apart (a body lying straight): in a third of the views both labels sit on the left knee.

    Each view's two detections go to the two knees one each, so a double detection cannot support both
    points, and the right knee is still found from its own few views.
    """
    rng = np.random.default_rng(11)
    cams, truth, kps = _two_joint_views(12, rng, gap=0.19)
    double = [0, 3, 6, 9]  # the right knee's label on the left knee, as confident as the left's own
    kps[double, 1, :2] = kps[double, 0, :2] + rng.normal(0, 2.0, (4, 2))
    kps[double, 1, 2] = 0.9
    kps[[1, 4], 1, 2] = 0.3  # two honest right detections too unsure to use
    fit = triangulate_skeleton(cams, kps, mirror=[1, 0])
    for j in range(2):
        assert np.linalg.norm(fit.points[j] - truth[j]) < 0.02


def test_two_equal_clusters_report_a_rival() -> None:
    rng = np.random.default_rng(4)
    target, elsewhere = np.array([0.0, 0.0, 0.5]), np.array([0.4, 0.2, 0.5])
    cams = ring(target, 16)
    projections = np.stack([c.projection for c in cams])
    pixels = np.stack([reproject(c.projection[None], target if v % 2 else elsewhere)[0][0] for v, c in enumerate(cams)])
    fit = ransac_triangulate(projections, pixels + rng.normal(0, 0.5, (16, 2)), np.full(16, 0.8))
    assert fit.inlier_count == 8 and fit.rival == 8
    assert min(np.linalg.norm(fit.point - target), np.linalg.norm(fit.point - elsewhere)) < 0.01
    assert np.linalg.norm(fit.rival_point - (elsewhere if np.linalg.norm(fit.point - target) < 0.01 else target)) < 0.02


def test_mirror_map_must_be_an_involution() -> None:
    cams, _, kps = _two_joint_views(4, np.random.default_rng(0))
    with pytest.raises(ValueError, match="mirror"):
        triangulate_skeleton(cams, kps, mirror=[0, 0])
