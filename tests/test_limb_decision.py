"""The per-limb likelihood decision: its properties (hypothesis), and known answers from the out-of-family
generator (bench/offfamily/multiview.py, which shares no code or constants with the decision)."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skills.physiology.amputation import assess_amputations
from skills.physiology.amputation_config import AmputationConfig
from skills.physiology.body_proportions import KP, LIMBS, SEGMENT_OF_STATURE
from skills.physiology.joint_uncertainty import JointUncertainty
from skills.physiology.keypoints import COCO_KEYPOINTS, COCO_MIRROR
from skills.physiology.limb_decision import body_scale, decide_limbs, decide_pair
from skills.physiology.triangulation import Camera

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from offfamily.multiview import J, body_of, render, sample_spec  # noqa: E402

CONFIG = AmputationConfig()


def standing(stature: float, shank_share: dict[str, float]) -> np.ndarray:
    """A straight standing skeleton (17 x 3) with typical shares, each side's shank scaled by ``shank_share``."""
    p = np.zeros((17, 3))
    for side, sign in (("left", 1.0), ("right", -1.0)):
        hip = np.array([0.0, sign * 0.05 * stature, 0.53 * stature])
        shoulder = np.array([0.0, sign * 0.13 * stature, 0.818 * stature])
        p[KP[f"{side}_hip"]], p[KP[f"{side}_shoulder"]] = hip, shoulder
        p[KP[f"{side}_knee"]] = hip - [0, 0, SEGMENT_OF_STATURE["thigh"] * stature]
        p[KP[f"{side}_ankle"]] = p[KP[f"{side}_knee"]] - [0, 0, shank_share[side] * SEGMENT_OF_STATURE["shank"] * stature]
        p[KP[f"{side}_elbow"]] = shoulder - [0, 0, SEGMENT_OF_STATURE["upper_arm"] * stature]
        p[KP[f"{side}_wrist"]] = p[KP[f"{side}_elbow"]] - [0, 0, SEGMENT_OF_STATURE["forearm"] * stature]
    return p


def measured(sigmas: dict[str, float]) -> list[JointUncertainty]:
    """Joints seen in eight views with an isotropic covariance (metres, one SD) per joint."""
    return [JointUncertainty(name, 8, 0, 0, 120.0, 1.0, sigmas.get(name, 0.01) ** 2 * np.eye(3), "")
            for name in COCO_KEYPOINTS]


@pytest.mark.parametrize("stature", [0.9, 1.1, 2.5])
def test_a_torso_no_adult_has_makes_every_limb_untestable(stature: float) -> None:
    """Both torso sides measured in eight views, implying a stature outside 1.30-2.20 m: the points are not one
    adult body (six views of identical pixels triangulate to such a crumpled skeleton), so a stub-length
    shank must not be called an amputation on the population's stature; an adult torso still decides."""
    joints = measured({})
    stub = standing(stature, {"left": 0.1, "right": 1.0})
    decisions, scale = decide_limbs(stub, joints, CONFIG)
    assert scale.doubt is not None and "not one adult body" in scale.doubt
    assert {d.status for d in decisions.values()} == {"not_testable"}
    assert all(d.reason == scale.doubt for d in decisions.values())
    adult, adult_scale = decide_limbs(standing(1.7, {"left": 0.1, "right": 1.0}), joints, CONFIG)
    assert adult_scale.doubt is None and adult["left_leg"].status == "amputation" and adult["right_leg"].status == "normal"


def leg_llrs(points: np.ndarray, joints: list[JointUncertainty]) -> tuple[float, float]:
    scale = body_scale(points, joints, CONFIG)
    out = decide_pair(("left_leg", "right_leg"), points, joints, scale, CONFIG)
    return out["left_leg"].llr, out["right_leg"].llr


@settings(max_examples=25, deadline=None)
@given(stature=st.floats(1.5, 1.95), other=st.floats(0.2, 1.1), sigma=st.floats(0.005, 0.04))
def test_the_likelihood_ratio_falls_as_the_measured_lower_segment_grows(stature: float, other: float, sigma: float) -> None:
    """From a stub to a quarter longer than typical, every longer shank is less of a stump, whatever the
    body's size, the other leg and the joints' uncertainty."""
    joints = measured({"left_ankle": sigma, "left_knee": sigma})
    shares = np.linspace(0.02, 1.25, 20)
    llrs = [leg_llrs(standing(stature, {"left": k, "right": other}), joints)[0] for k in shares]
    assert np.all(np.diff(llrs) <= 1e-9), np.round(llrs, 2)
    assert llrs[0] > CONFIG.llr_amputation and np.interp(1.0, shares, llrs) < 0.0  # a stub; a typical shank


@settings(max_examples=25, deadline=None)
@given(stature=st.floats(1.5, 1.95), left=st.floats(0.1, 1.2), right=st.floats(0.1, 1.2),
       sigma_left=st.floats(0.005, 0.04), sigma_right=st.floats(0.005, 0.04))
def test_the_decision_is_symmetric_in_left_and_right(stature: float, left: float, right: float,
                                                     sigma_left: float, sigma_right: float) -> None:
    """The body mirrored (left and right labels and covariances exchanged) gives each leg the other's ratio."""
    points = standing(stature, {"left": left, "right": right})
    joints = measured({"left_ankle": sigma_left, "right_ankle": sigma_right})
    mirrored_points = points[list(COCO_MIRROR)] * [1.0, -1.0, 1.0]
    mirrored = [replace(joints[m], joint=COCO_KEYPOINTS[j]) for j, m in enumerate(COCO_MIRROR)]
    llr_left, llr_right = leg_llrs(points, joints)
    m_left, m_right = leg_llrs(mirrored_points, mirrored)
    assert m_left == pytest.approx(llr_right, abs=1e-6) and m_right == pytest.approx(llr_left, abs=1e-6)


def clean_capture(seed: int, amputations: list[list[object]], views: int = 8):
    """An out-of-family case with gentle errors: Gaussian pixel noise and a little pose drift only."""
    spec = replace(sample_spec(seed), posture="supine", amputations=amputations, views=views, full_circle=True,
                   arc_deg=360.0, radius_m=2.5, height_m=1.4, noise_floor_px=1.0, noise_share=0.004,
                   mirror_view_rate=0.0, mirror_joint_rate=0.0, snap_rate=0.0, missing_rate=0.0,
                   confident_hidden_rate=0.0, misregistered=[], drift_deg=0.1, drift_m=0.005)
    capture = render(spec)
    cameras = [Camera.from_pose(capture.intrinsics, pose) for pose in capture.told_poses]
    return spec, assess_amputations(cameras, capture.keypoints)


@pytest.mark.parametrize("seed", [11, 12])
@pytest.mark.parametrize("kept", [None, 0.3, 0.6])
def test_known_answers_from_the_out_of_family_generator(seed: int, kept: float | None) -> None:
    """An intact body, and a stump keeping 0.3 or 0.6 of the left shank, from eight views: the verdicts, and
    every segment within 2.5 cm of the generator's truth."""
    amputations = [] if kept is None else [["left_leg", "below", kept]]
    spec, result = clean_capture(seed, amputations)
    truth = body_of(spec).points
    expected = {limb: "amputation" if kept is not None and limb == "left_leg" else "normal" for limb in LIMBS}
    assert {name: a.status for name, a in result.limbs.items()} == expected
    for name, a in result.limbs.items():
        root, middle, end = (J[j] for j in LIMBS[name])
        assert a.upper_m == pytest.approx(np.linalg.norm(truth[middle] - truth[root]), abs=0.025)
        assert a.lower_m == pytest.approx(np.linalg.norm(truth[end] - truth[middle]), abs=0.025)
    if kept is not None:
        shank = spec.shares["left_shank"] * spec.stature_m
        assert result.limbs["left_leg"].lower_m == pytest.approx(kept * shank, abs=0.025)
