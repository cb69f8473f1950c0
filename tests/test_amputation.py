"""The amputation pipeline on skeletons with a known answer (project simulator), the Fig. 2.16 case, and the
window skill. The decision's own properties and the out-of-family known answers are in test_limb_decision.py."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hardware.geometry import look_at
from hardware.frames import CameraFrame, Intrinsics
from hardware.sim.body import KP, skeleton
from hardware.sim.keypoint_model import SimKeypointModel
from hardware.sim.world import LIMBS, Amputation, Casualty, Injuries
from skills.physiology.amputation_config import AmputationConfig
from skills.physiology.amputation import AmputationSkill, assess_amputations
from skills.physiology.triangulation import Camera, reproject

INTR = Intrinsics(fx=520.0, fy=520.0, cx=320.0, cy=240.0, width=640, height=480)
IMAGE = np.zeros((INTR.height, INTR.width, 3), dtype=np.uint8)


def arc_poses(casualty: Casualty, n: int, *, start: float = 0.0, arc: float = 2 * np.pi) -> list[np.ndarray]:
    """Camera poses on an arc of radius 3 m at 1.3 m height around the casualty's hips."""
    hip = skeleton(casualty).hip_centre
    end = arc if arc < 2 * np.pi else arc * (n - 1) / n
    return [
        look_at(np.array([hip[0] + 3 * np.cos(a), hip[1] + 3 * np.sin(a), 1.3]), hip)
        for a in start + np.linspace(0.0, end, n)
    ]


def projected_views(casualty: Casualty, n: int = 16, noise_px: float = 1.5, seed: int = 0):
    """Cameras and keypoints a well-behaved detector would give: every joint (a missing one at the stump)."""
    body = skeleton(casualty)
    rng = np.random.default_rng(seed)
    cams, kps = [], []
    for pose in arc_poses(casualty, n):
        cam = Camera.from_pose(INTR.matrix(), pose)
        uv = np.array([reproject(cam.projection[None], p)[0][0] for p in body.points])
        kps.append(np.column_stack([uv + rng.normal(0, noise_px, uv.shape), np.full(17, 0.9)]))
        cams.append(cam)
    return cams, np.array(kps)


def casualty(posture: str, *amputations: tuple[str, str], heading: float = 0.4) -> Casualty:
    return Casualty(
        "c", 6.0, -3.0, heading=heading, posture=posture,  # type: ignore[arg-type]
        injuries=Injuries(amputations=tuple(Amputation(limb, level) for limb, level in amputations)),  # type: ignore[arg-type]
    )


CASES = [
    (),
    (("right_arm", "below"),),
    (("left_arm", "above"),),
    (("left_leg", "below"),),
    (("right_leg", "above"),),
    (("left_leg", "below"), ("right_leg", "below")),
    (("left_arm", "above"), ("right_arm", "above")),
    (("right_arm", "below"), ("left_leg", "above")),
]


@pytest.mark.parametrize("posture", ["supine", "seated", "standing"])
@pytest.mark.parametrize("amputations", CASES, ids=lambda a: "+".join(f"{l}-{v}" for l, v in a) or "intact")
def test_known_skeletons_flag_exactly_the_amputated_limbs(posture: str, amputations) -> None:
    c = casualty(posture, *amputations)
    cams, kps = projected_views(c)
    result = assess_amputations(cams, kps)
    expected = {limb: "amputation" if c.injuries.amputated(limb) else "normal" for limb in LIMBS}
    assert {name: a.status for name, a in result.limbs.items()} == expected
    truth = skeleton(c).points
    assert np.max(np.linalg.norm(result.skeleton.points - truth, axis=1)) < 0.02
    for name, limb in result.limbs.items():
        if expected[name] == "normal":  # true forearm/upper arm 0.78, shank/thigh 1.0
            assert limb.intra_ratio == pytest.approx(0.785 if name.endswith("arm") else 1.004, abs=0.1)


def test_below_knee_numbers_match_the_built_stump() -> None:
    c = casualty("supine", ("left_leg", "below"))
    result = assess_amputations(*projected_views(c))
    leg = result.limbs["left_leg"]
    # body.py leaves 30 % of the shank (0.246 h) below the knee; the thigh is 0.245 h.
    assert leg.upper_m == pytest.approx(0.245 * 1.75, abs=0.02)
    assert leg.lower_m == pytest.approx(0.3 * 0.246 * 1.75, abs=0.02)
    assert leg.intra_ratio == pytest.approx(0.3, abs=0.06)
    assert leg.left_right_lower_ratio == pytest.approx(0.3, abs=0.06)
    assert leg.llr > 20.0 and "a stump explains the lengths" in leg.reason
    assert result.stature_m == pytest.approx(1.75, abs=0.1)  # from the torso
    assert result.segments["left_shank"]["normalised"] == pytest.approx(0.3 * 0.246 / 0.294, abs=0.05)


def sim_frames(c: Casualty, poses: list[np.ndarray]) -> list[CameraFrame]:
    return [CameraFrame(stamp=0.5 * i, image=IMAGE, intrinsics=INTR, camera_to_world=p) for i, p in enumerate(poses)]


def left_side_angle(c: Casualty) -> float:
    body = skeleton(c)
    lateral = body.points[KP["left_hip"]] - body.points[KP["right_hip"]]
    return float(np.arctan2(lateral[1], lateral[0]))


@pytest.mark.parametrize("posture", ["supine", "standing"])
def test_one_sided_arc_is_not_testable_rather_than_a_false_amputation(posture: str) -> None:
    """From the left only, the right arm of a body lying on its back is hidden; standing, the front views see it."""
    c = casualty(posture)
    centre = left_side_angle(c)
    poses = arc_poses(c, 14, start=centre - np.radians(50), arc=np.radians(100))
    model = SimKeypointModel([c], seed=5, outlier_rate=0.1)
    outcome = AmputationSkill(model).analyse(sim_frames(c, poses))
    limbs = outcome.diagnostics["limbs"]
    assert "amputation" not in limbs.values()
    assert outcome.fields.get("trauma_upper_ext") != 2 and outcome.fields.get("trauma_lower_ext") != 2
    right_arm = outcome.diagnostics["details"]["right_arm"]
    if posture == "supine":
        assert limbs["right_arm"] == "not_testable"
        assert any(key in right_arm["reason"] for key in ("views agree", "span", "reprojection"))
    else:  # a verdict on the far arm must come from at least three agreeing views spanning 60 deg
        assert limbs["right_arm"] in ("normal", "not_testable")
        if limbs["right_arm"] == "normal":
            assert all(q["inliers"] >= 3 and q["spread_deg"] >= 60 for q in right_arm["joints"])


def test_skill_reports_dtc_codes_for_a_full_walk() -> None:
    c = casualty("seated", ("right_leg", "below"), heading=1.1)
    model = SimKeypointModel([c], seed=2, outlier_rate=0.1)
    outcome = AmputationSkill(model).analyse(sim_frames(c, arc_poses(c, 20)))
    assert outcome.fields == {"trauma_upper_ext": 0, "trauma_lower_ext": 2}
    assert outcome.confidence == 1.0
    assert outcome.diagnostics["limbs"]["right_leg"] == "amputation"
    json.dumps(outcome.diagnostics)  # the report notes must serialise


def test_not_testable_field_is_left_out_with_a_reason_or_coded_3_on_request() -> None:
    c = casualty("supine")
    frames = sim_frames(c, arc_poses(c, 3, arc=np.radians(20)))
    model = SimKeypointModel([c], seed=1)
    outcome = AmputationSkill(model).analyse(frames)
    assert outcome.fields == {}
    assert "not testable" in outcome.reasons["trauma_upper_ext"]
    coded = AmputationSkill(model, not_testable_code=3).analyse(frames)
    assert coded.fields == {"trauma_upper_ext": 3, "trauma_lower_ext": 3}


def test_window_without_anyone_in_view_is_not_testable() -> None:
    c = casualty("supine")
    away = [look_at(np.array([50.0, 50.0, 1.0]), np.array([60.0, 60.0 + i, 1.0])) for i in range(6)]
    outcome = AmputationSkill(SimKeypointModel([c], seed=0)).analyse(sim_frames(c, away))
    assert outcome.fields == {} and outcome.confidence == 0.0
    assert outcome.diagnostics["frames_without_person"] == 6
    assert "0 views with a person" in outcome.reasons["trauma_lower_ext"]


def test_central_person_is_the_one_analysed() -> None:
    target = casualty("supine", ("left_arm", "below"))
    bystander = Casualty("b", target.x + 2.5, target.y + 2.5, posture="standing")
    model = SimKeypointModel([bystander, target], seed=4, outlier_rate=0.05)
    outcome = AmputationSkill(model).analyse(sim_frames(target, arc_poses(target, 18)))
    assert outcome.diagnostics["limbs"]["left_arm"] == "amputation"
    assert outcome.fields.get("trauma_lower_ext") == 0


def test_sim_keypoint_model_is_deterministic_and_behaves_like_the_thesis_detector() -> None:
    c = casualty("supine", ("right_leg", "below"))
    frames = sim_frames(c, arc_poses(c, 12))
    model = SimKeypointModel([c], seed=9, outlier_rate=0.0)
    assert np.array_equal(model.detect(frames[1])[0].keypoints, model.detect(frames[1])[0].keypoints)
    kps = np.array([model.detect(f)[0].keypoints for f in frames])
    right = np.linalg.norm(kps[:, KP["right_ankle"], :2] - kps[:, KP["right_knee"], :2], axis=1)
    left = np.linalg.norm(kps[:, KP["left_ankle"], :2] - kps[:, KP["left_knee"], :2], axis=1)
    # The missing ankle is still predicted, confidently, near its knee: a shank a third of the other's.
    assert np.median(kps[:, KP["right_ankle"], 2]) > 0.6
    assert np.median(right / left) < 0.5
    body = skeleton(c)
    away = look_at(body.hip_centre + np.array([3.0, 0.0, 1.0]), body.hip_centre + np.array([6.0, 0.0, 1.0]))
    assert model.detect(CameraFrame(0.0, IMAGE, INTR, away)) == []


def test_a_rival_cluster_makes_the_joint_untrusted_not_an_amputation() -> None:
    """Half the views put the left wrist at the elbow (an apparent stump), half at the true wrist."""
    c = casualty("supine")
    cams, kps = projected_views(c, n=16)
    body = skeleton(c)
    elbow = body.points[KP["left_elbow"]]
    for v in range(0, 16, 2):
        kps[v, KP["left_wrist"], :2] = reproject(cams[v].projection[None], elbow)[0][0]
    result = assess_amputations(cams, kps)
    arm = result.limbs["left_arm"]
    assert arm.status == "not_testable" and "ambiguous" in arm.reason
    wrist = next(q for q in arm.joints if q.joint == "left_wrist")
    assert wrist.inliers + wrist.rival == 16 and min(wrist.inliers, wrist.rival) >= 7
    assert result.limbs["right_arm"].status == "normal"


def _wrist_views(c: Casualty, assignments: dict[int, np.ndarray], n: int = 16) -> tuple[list[Camera], np.ndarray]:
    """n clean views where only the views in ``assignments`` detect the left wrist (at the given point)."""
    cams, kps = projected_views(c, n=n)
    kps[:, KP["left_wrist"], 2] = 0.1  # below the confidence filter everywhere else
    for v, point in assignments.items():
        kps[v, KP["left_wrist"]] = (*reproject(cams[v].projection[None], point)[0][0], 0.9)
    return cams, kps


def test_a_joint_needs_two_agreeing_views_before_its_limb_is_tested() -> None:
    """Of 24 views only one sees the left wrist: the arm cannot be tested; two well spread views decide it,
    a stump and a whole forearm alike, each within 2 cm of its length; ``min_views=3`` asks for a third."""
    c = casualty("supine")
    body = skeleton(c)
    elbow, wrist = body.points[KP["left_elbow"]], body.points[KP["left_wrist"]]
    stump = elbow + 0.2 * (wrist - elbow)
    one = assess_amputations(*_wrist_views(c, {0: stump}, n=24)).limbs["left_arm"]
    assert one.status == "not_testable" and "left_wrist: 1 confident view(s), need 2" in one.reason
    two = assess_amputations(*_wrist_views(c, {v: stump for v in (0, 8)}, n=24)).limbs["left_arm"]
    assert two.status == "amputation" and two.lower_m == pytest.approx(0.2 * np.linalg.norm(wrist - elbow), abs=0.02)
    whole = assess_amputations(*_wrist_views(c, {v: wrist for v in (0, 8)}, n=24)).limbs["left_arm"]
    assert whole.status == "normal" and whole.lower_m == pytest.approx(np.linalg.norm(wrist - elbow), abs=0.02)
    strict = AmputationConfig(min_views=3)
    three = assess_amputations(*_wrist_views(c, {v: stump for v in (0, 8)}, n=24), config=strict).limbs["left_arm"]
    assert three.status == "not_testable" and "left_wrist: 2 views agree, need 3" in three.reason


def test_three_well_spread_views_of_twelve_may_call_an_amputation() -> None:
    c = casualty("supine")
    body = skeleton(c)
    elbow, wrist = body.points[KP["left_elbow"]], body.points[KP["left_wrist"]]
    stump = elbow + 0.2 * (wrist - elbow)
    arm = assess_amputations(*_wrist_views(c, {v: stump for v in (0, 2, 4)}, n=12)).limbs["left_arm"]
    assert arm.status == "amputation" and arm.intra_ratio == pytest.approx(0.2 * 0.146 / 0.186, abs=0.02)
