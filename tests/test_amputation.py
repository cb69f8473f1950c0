"""Amputation checks on skeletons with a known answer, the Fig. 2.16 guard, and the window skill."""

from __future__ import annotations

import json
from dataclasses import replace as dc_replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.geometry import look_at
from hardware.frames import CameraFrame, Intrinsics
from hardware.sim.body import KP, skeleton
from hardware.sim.keypoint_model import SimKeypointModel
from hardware.sim.world import LIMBS, Amputation, Casualty, Injuries
from skills.physiology.amputation import AmputationSkill, assess_amputations
from skills.physiology.triangulation import Camera, reproject

DATA = Path(__file__).resolve().parent / "data"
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
    assert "shank" in leg.reason and "< 40 %" in leg.reason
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


def test_a_proportionate_short_limb_is_too_close_to_call() -> None:
    """Both arms rescaled with their proportions kept: 70 % of typical reach is neither a stump nor intact."""
    from skills.physiology.amputation import check_limbs
    from skills.physiology.body_proportions import TYPICAL_REACH, torso_length
    from skills.physiology.triangulation import triangulate_skeleton

    c = casualty("standing")
    cams, kps = projected_views(c, n=16)
    fit = triangulate_skeleton(cams, kps)
    points = fit.points.copy()
    for side, scale in (("right", 0.7), ("left", 1.2)):
        shoulder = points[KP[f"{side}_shoulder"]]
        for joint in (f"{side}_elbow", f"{side}_wrist"):
            points[KP[joint]] = shoulder + scale * (points[KP[joint]] - shoulder)
    verdicts = check_limbs(dc_replace(fit, points=points), cams)
    assert verdicts["left_arm"].status == "normal"
    right = verdicts["right_arm"]
    assert right.status == "not_testable" and "too close to call" in right.reason
    reach = (right.upper_m + right.lower_m) / (TYPICAL_REACH["arm"] * torso_length(points))
    assert reach == pytest.approx(0.7, abs=0.03) and f"{100 * reach:.0f} % of the typical" in right.reason
    assert right.intra_ratio == pytest.approx(0.785, abs=0.05)


def _wrist_views(c: Casualty, assignments: dict[int, np.ndarray], n: int = 16) -> tuple[list[Camera], np.ndarray]:
    """n clean views where only the views in ``assignments`` detect the left wrist (at the given point)."""
    cams, kps = projected_views(c, n=n)
    kps[:, KP["left_wrist"], 2] = 0.1  # below the confidence filter everywhere else
    for v, point in assignments.items():
        kps[v, KP["left_wrist"]] = (*reproject(cams[v].projection[None], point)[0][0], 0.9)
    return cams, kps


def test_three_views_must_span_60_degrees_and_amputation_needs_the_view_share() -> None:
    """Of 24 views, three 60 deg apart may call "normal" but not "amputation" (4 = 15 % of 24 are needed);
    three within 30 deg call nothing."""
    c = casualty("supine")
    body = skeleton(c)
    elbow, wrist = body.points[KP["left_elbow"]], body.points[KP["left_wrist"]]
    stump = elbow + 0.2 * (wrist - elbow)
    spread, bunched = (0, 4, 8), (0, 1, 2)  # 15 deg apart around the casualty
    intact = assess_amputations(*_wrist_views(c, {v: wrist for v in spread}, n=24)).limbs["left_arm"]
    assert intact.status == "normal" and "lenient guard" in intact.reason
    assert intact.lower_m == pytest.approx(np.linalg.norm(wrist - elbow), abs=0.02)
    short = assess_amputations(*_wrist_views(c, {v: stump for v in spread}, n=24)).limbs["left_arm"]
    assert short.status == "not_testable" and "3 of 24 views agree, need 4" in short.reason
    assert short.intra_ratio < 0.35 and "it looks amputated" in short.reason  # the guard, not the ratio, holds it
    for point in (wrist, stump):
        close = assess_amputations(*_wrist_views(c, {v: point for v in bunched}, n=24)).limbs["left_arm"]
        assert close.status == "not_testable" and "views span" in close.reason and "deg < 60" in close.reason


def test_three_well_spread_views_of_twelve_may_call_an_amputation() -> None:
    c = casualty("supine")
    body = skeleton(c)
    elbow, wrist = body.points[KP["left_elbow"]], body.points[KP["left_wrist"]]
    stump = elbow + 0.2 * (wrist - elbow)
    arm = assess_amputations(*_wrist_views(c, {v: stump for v in (0, 2, 4)}, n=12)).limbs["left_arm"]
    assert arm.status == "amputation" and arm.intra_ratio == pytest.approx(0.2 * 0.146 / 0.186, abs=0.02)


def test_an_intact_rival_cluster_of_four_views_blocks_an_amputation_and_one_of_three_does_not() -> None:
    """Five views put the wrist at a stump: four more at the true wrist make it ambiguous (the joint guard's
    rival test), three do not. Three rays meeting by chance are common among outliers: on 128 000
    generated cases such a three-view rival at an intact wrist's place stood against 45 true amputations
    and no intact limb, so the amputation stands (the rival's lengths are still reported as intact)."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_evidence import rival_lengths

    c = casualty("supine")
    body = skeleton(c)
    elbow, wrist = body.points[KP["left_elbow"]], body.points[KP["left_wrist"]]
    stump = elbow + 0.2 * (wrist - elbow)
    at_stump = {v: stump for v in (0, 3, 6, 9, 12)}
    four = assess_amputations(*_wrist_views(c, {**at_stump, **{v: wrist for v in (2, 5, 7, 13)}})).limbs["left_arm"]
    assert four.status == "not_testable" and "4 other views agree on a point elsewhere (ambiguous)" in four.reason
    result = assess_amputations(*_wrist_views(c, {**at_stump, **{v: wrist for v in (2, 7, 13)}}))
    arm = result.limbs["left_arm"]
    assert arm.status == "amputation" and arm.intra_ratio < 0.35
    q = next(q for q in arm.joints if q.joint == "left_wrist")
    assert (q.inliers, q.rival) == (5, 3) and q.trusted
    (upper, lower), = rival_lengths("left_arm", result.skeleton, AmputationConfig())
    assert lower == pytest.approx(np.linalg.norm(wrist - elbow), abs=0.02)


def test_an_amputation_that_needs_each_of_its_views_is_not_called() -> None:
    """Eight views of a supine casualty with both arms whole, from the bench's generator (seed 867, case
    202). The right wrist rests on four views: three detections near the true wrist and one on the elbow.
    Their consensus lies 12 cm from both, and the arm looks amputated. Without any one of the four views,
    the wrist moves to where an intact arm has it. So the arm is not testable, and the other limbs keep
    their verdicts. A stump that all views agree on survives leaving any of them out."""
    from mission.commands.amputation import parse_views

    cams, kps = parse_views(json.loads((DATA / "intact_arm_on_four_views.json").read_text()))
    result = assess_amputations(cams, kps)
    arm = result.limbs["right_arm"]
    assert arm.status == "not_testable"
    assert arm.reason.startswith("the limb looks intact without any one of 4 of the 4 views the right_wrist rests on")
    assert "; with all of them: forearm" in arm.reason and arm.intra_ratio < 0.40  # what all the views say
    assert {name: a.status for name, a in result.limbs.items() if name != "right_arm"} == {
        "left_arm": "normal", "left_leg": "normal", "right_leg": "normal"}
    c = casualty("supine", ("right_arm", "below"))
    assert assess_amputations(*projected_views(c, n=8)).limbs["right_arm"].status == "amputation"


def test_a_stump_seen_from_one_side_must_survive_losing_a_view() -> None:
    """Ten views from the right of a supine casualty with both legs whole, from the bench's generator (seed
    899, case 149). The right ankle rests on five views, and their point makes a 15 cm shank: an amputation.
    Without any one of them no run calls it so again, and from one side that holds the leg back. With the
    rule off it is the false amputation it was. A clean stump seen from one side survives losing any view."""
    from mission.commands.amputation import parse_views
    from skills.physiology.amputation_config import AmputationConfig

    cams, kps = parse_views(json.loads((DATA / "intact_leg_from_one_side.json").read_text()))
    leg = assess_amputations(cams, kps).limbs["right_leg"]
    assert leg.status == "not_testable"
    assert leg.reason.startswith("the views cover one side of the casualty only, and 0 of the 5 runs without one of "
                                 "the views the right_ankle rests on call the limb amputated again, need 1")
    assert "; with all of them: shank" in leg.reason and leg.intra_ratio < 0.40
    off = dc_replace(AmputationConfig(), one_side_survivors=0)
    assert assess_amputations(cams, kps, config=off).limbs["right_leg"].status == "amputation"
    c = casualty("supine", ("left_leg", "below"))
    body, rng = skeleton(c).points, np.random.default_rng(0)
    arc = [Camera.from_pose(INTR.matrix(), pose)
           for pose in arc_poses(c, 10, start=left_side_angle(c) - np.radians(60), arc=np.radians(120))]
    seen = np.array([np.column_stack([[reproject(cam.projection[None], p)[0][0] for p in body]
                                      + rng.normal(0, 1.5, (17, 2)), np.full(17, 0.9)]) for cam in arc])
    assert assess_amputations(arc, seen).limbs["left_leg"].status == "amputation"


def test_wrists_labelled_the_other_way_round_are_exchanged_back() -> None:
    """Both wrists triangulated on the other arm make two half-metre forearms; exchanging them is the fix."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.skeleton_repair import untangle_sides
    from skills.physiology.triangulation import triangulate_skeleton

    c = casualty("supine", ("left_arm", "below"))
    cams, kps = projected_views(c, n=16)
    fit = triangulate_skeleton(cams, kps)
    crossed = fit.points.copy()
    crossed[[KP["left_wrist"], KP["right_wrist"]]] = crossed[[KP["right_wrist"], KP["left_wrist"]]]
    untangled, exchanged = untangle_sides(dc_replace(fit, points=crossed), cams, AmputationConfig())
    assert exchanged == ["left_wrist <-> right_wrist"]
    assert np.allclose(untangled.points, fit.points)
    # A skeleton already in order is left alone, amputation and all.
    same, none = untangle_sides(fit, cams, AmputationConfig())
    assert none == [] and np.array_equal(same.points, fit.points)


def _swap(points: np.ndarray, *pairs: tuple[str, str]) -> np.ndarray:
    out = points.copy()
    for a, b in pairs:
        out[[KP[a], KP[b]]] = out[[KP[b], KP[a]]]
    return out


@pytest.mark.parametrize("pairs", [
    (("left_shoulder", "right_shoulder"),),
    (("left_hip", "right_hip"),),
    (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip")),
    (("left_elbow", "right_elbow"), ("left_wrist", "right_wrist")),
], ids=["shoulders", "hips", "mirrored-torso", "elbows-and-wrists"])
def test_crossed_left_right_labels_are_exchanged_back(pairs) -> None:
    """Crossed shoulders or hips twist the torso, both crossed mirror it (the nose ends up behind the chest),
    crossed elbows lie on the far side of the body: each is put back, and the verdicts are right again."""
    from skills.physiology.amputation import check_limbs
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import torso_plausible
    from skills.physiology.skeleton_repair import untangle_sides
    from skills.physiology.triangulation import triangulate_skeleton

    c = casualty("supine", ("left_arm", "below"))
    cams, kps = projected_views(c, n=16)
    fit = triangulate_skeleton(cams, kps)
    tangled = _swap(fit.points, *pairs)
    if pairs[0][0].endswith(("shoulder", "hip")):
        assert torso_plausible(fit.points, AmputationConfig()) and not torso_plausible(tangled, AmputationConfig())
    untangled, exchanged = untangle_sides(dc_replace(fit, points=tangled), cams, AmputationConfig())
    assert sorted(exchanged) == sorted(f"{a} <-> {b}" for a, b in pairs)
    assert np.allclose(untangled.points, fit.points)
    verdicts = {name: a.status for name, a in check_limbs(untangled, cams, keypoints=kps).items()}
    assert verdicts == {"left_arm": "amputation", "right_arm": "normal", "left_leg": "normal", "right_leg": "normal"}


def test_a_nose_off_the_face_is_dropped_rather_than_the_torso_mirrored() -> None:
    """A nose triangulated behind the chest makes a sound torso look like its mirror image, but exchanging
    the shoulders and the hips would leave both arms crossed: the nose alone is the joint misplaced, and
    it is dropped instead (a casualty on its side had its stump reported on the other arm, generated case
    550:148). A torso truly mirrored is still exchanged back (the test above)."""
    from skills.physiology.amputation import check_limbs
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import torso_plausible
    from skills.physiology.skeleton_repair import untangle_sides
    from skills.physiology.triangulation import triangulate_skeleton

    c = casualty("side", ("left_arm", "above"))
    cams, kps = projected_views(c, n=16)
    fit = triangulate_skeleton(cams, kps)
    points = fit.points.copy()
    shoulders = (points[KP["left_shoulder"]] + points[KP["right_shoulder"]]) / 2
    hips = (points[KP["left_hip"]] + points[KP["right_hip"]]) / 2
    across = points[KP["left_shoulder"]] - points[KP["right_shoulder"]]
    chest = np.cross(across, shoulders - hips)
    chest /= np.linalg.norm(chest)
    points[KP["nose"]] -= 2 * float((points[KP["nose"]] - shoulders) @ chest) * chest  # behind the chest
    config = AmputationConfig()
    assert not torso_plausible(points, config)
    assert torso_plausible(_swap(points, ("left_shoulder", "right_shoulder"), ("left_hip", "right_hip")), config)
    untangled, exchanged = untangle_sides(dc_replace(fit, points=points), cams, config)
    assert exchanged == [] and np.all(np.isnan(untangled.points[KP["nose"]]))
    assert np.allclose(untangled.points[KP["left_shoulder"]:], fit.points[KP["left_shoulder"]:])
    verdicts = {name: a.status for name, a in check_limbs(untangled, cams, keypoints=kps).items()}
    assert verdicts == {"left_arm": "amputation", "right_arm": "normal", "left_leg": "normal", "right_leg": "normal"}


def test_a_limb_with_its_middle_joint_unseen_is_intact_by_its_chord() -> None:
    """With no elbow at all, the wrist 98 % of a typical reach from the shoulder still proves the arm whole;
    an arm cut below the elbow with its elbow unseen keeps its wrist near the shoulder and stays untested."""
    for amputation, expected in ((None, "normal"), (("left_arm", "below"), "not_testable")):
        c = casualty("supine", *([amputation] if amputation else []))
        cams, kps = projected_views(c, n=16)
        kps[:, KP["left_elbow"], 2] = 0.0
        limb = assess_amputations(cams, kps).limbs["left_arm"]
        assert limb.status == expected, limb.reason
        if expected == "normal":
            assert "typical reach from the left_shoulder" in limb.reason


def _right_shoulder_out(c: Casualty) -> np.ndarray:
    """The casualty's joints with the right shoulder 40 cm further out from the body."""
    body = skeleton(c).points.copy()
    lateral = body[KP["right_shoulder"]] - body[KP["left_shoulder"]]
    body[KP["right_shoulder"]] += 0.4 * lateral / np.linalg.norm(lateral)
    return body


def test_the_legs_scale_an_arm_whose_shoulder_is_off_the_body() -> None:
    """A right shoulder triangulated 40 cm out from the body leaves no torso and no shoulder width to scale
    by, and the arm, against the other side, too close to call; the intact legs' reach still says the
    forearm is whole (normal). A forearm stump stays untested, and from a one-sided arc the legs scale nothing."""
    for amputation, expected in ((None, "normal"), (("right_arm", "below"), "not_testable")):
        c = casualty("supine", *([amputation] if amputation else []))
        cams, kps = projected_views(c, n=16)
        out = _right_shoulder_out(c)[KP["right_shoulder"]]
        kps[:, KP["right_shoulder"], :2] = [reproject(cam.projection[None], out)[0][0] for cam in cams]
        result = assess_amputations(cams, kps)
        limb = result.limbs["right_arm"]
        assert limb.status == expected, limb.reason
        assert result.limbs["left_leg"].status == result.limbs["right_leg"].status == "normal"
        if expected == "normal":
            assert "typical forearm from the right_elbow" in limb.reason
    c = casualty("supine")
    cams = [Camera.from_pose(INTR.matrix(), pose)
            for pose in arc_poses(c, 10, start=left_side_angle(c) - np.pi, arc=np.radians(120))]
    body = _right_shoulder_out(c)
    kps = np.array([np.column_stack([[reproject(cam.projection[None], p)[0][0] for p in body], np.full(17, 0.9)])
                    for cam in cams])
    assert assess_amputations(cams, kps).limbs["right_arm"].status == "not_testable"


def test_intact_alternative_tells_a_stump_from_a_wrist_misplaced_along_the_forearm() -> None:
    """Rays that run along the forearm back a wrist anywhere on it. For an intact arm whose wrist was put at
    a stump's place, the views that tell the two apart all back the intact wrist; for a real stump, they
    back the stump."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_evidence import intact_alternative
    from skills.physiology.triangulation import triangulate_skeleton

    config = AmputationConfig()
    intact = casualty("supine")
    cams, kps = projected_views(intact, n=16)
    fit = triangulate_skeleton(cams, kps)
    points = fit.points.copy()
    elbow, wrist = points[KP["right_elbow"]], points[KP["right_wrist"]]
    points[KP["right_wrist"]] = elbow + 0.3 * (wrist - elbow)  # where a below-elbow stump would end
    only_stump, only_intact = intact_alternative("right_arm", dc_replace(fit, points=points), cams, kps, config)
    assert only_stump == 0 and only_intact >= 8

    stump = casualty("supine", ("right_arm", "below"))
    cams, kps = projected_views(stump, n=16)
    fit = triangulate_skeleton(cams, kps)
    only_stump, only_intact = intact_alternative("right_arm", fit, cams, kps, config)
    assert only_stump >= 8 and only_intact <= 2


def test_end_joint_views_explained_by_other_joints_do_not_count() -> None:
    """A wrist whose every detection sits on the hip is the hip's evidence, not the wrist's. (A supine arm
    lies by the hip, so even the true wrist shares a few of its 12 views with the hip.)"""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_evidence import views_of_its_own
    from skills.physiology.triangulation import triangulate_skeleton

    c = casualty("supine")
    cams, kps = projected_views(c, n=12)
    fit = triangulate_skeleton(cams, kps)
    assert views_of_its_own("right_arm", fit, cams, kps, AmputationConfig()) >= 8
    assert views_of_its_own("right_arm", fit, cams, kps, AmputationConfig(), 1) >= 8  # the elbow
    kps[:, KP["right_wrist"]] = kps[:, KP["right_hip"]]
    kps[:, KP["right_elbow"]] = kps[:, KP["right_knee"]]
    fit = triangulate_skeleton(cams, kps)
    assert views_of_its_own("right_arm", fit, cams, kps, AmputationConfig()) == 0
    assert views_of_its_own("right_arm", fit, cams, kps, AmputationConfig(), 1) == 0


def test_a_wrist_won_by_labels_on_a_far_limb_is_triangulated_again_within_reach() -> None:
    """Seven of 16 views put the left wrist label on the right knee, outvoting the five that see the wrist:
    the wrist lands 0.8 m from its elbow, where no forearm reaches. Triangulated again from the views
    within an adult's forearm of the elbow, it is back on the wrist and the arm is normal."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.skeleton_repair import reseat_out_of_reach
    from skills.physiology.keypoints import COCO_LIMB_MIRROR
    from skills.physiology.triangulation import triangulate_skeleton

    c = casualty("supine")
    body = skeleton(c)
    wrist, knee = body.points[KP["left_wrist"]], body.points[KP["right_knee"]]
    cams, kps = _wrist_views(c, {**{v: wrist for v in (0, 3, 6, 9, 12)}, **{v: knee for v in (1, 2, 4, 5, 7, 8, 10)}})
    fit = triangulate_skeleton(cams, kps, mirror=COCO_LIMB_MIRROR)
    elbow = fit.points[KP["left_elbow"]]
    assert np.linalg.norm(fit.points[KP["left_wrist"]] - knee) < 0.05
    assert np.linalg.norm(fit.points[KP["left_wrist"]] - elbow) > 0.399  # 130 % of a 2.1 m adult's forearm
    reseated, moved = reseat_out_of_reach(fit, cams, kps, AmputationConfig())
    assert moved == ["left_wrist"]
    assert np.linalg.norm(reseated.points[KP["left_wrist"]] - wrist) < 0.02
    assert reseated.joints[KP["left_wrist"]].inlier_count == 5
    result = assess_amputations(cams, kps)
    assert result.reseated == ("left_wrist",)
    assert result.limbs["left_arm"].status == "normal", result.limbs["left_arm"].reason
    assert result.limbs["left_arm"].lower_m == pytest.approx(np.linalg.norm(wrist - body.points[KP["left_elbow"]]), abs=0.02)


def test_above_the_joint_two_stubs_are_an_amputation_whatever_their_ratio() -> None:
    """Above the elbow both segments are stubs a few centimetres long: a 9 cm forearm on a 5 cm upper arm is
    180 % of it, no intact proportion, but the 0.14 m reach (25 % of a typical one) is an amputation. A whole
    forearm on the same stub is still a triangulation failure."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import judge_lengths

    config = AmputationConfig()
    stubs = judge_lengths("left_arm", 0.05, 0.09, 0.5, None, config)
    assert stubs.kind == "amputation" and stubs.share == pytest.approx(0.14 / (0.5 * 0.332 / 0.288), abs=1e-3)
    assert judge_lengths("left_arm", 0.05, 0.25, 0.5, None, config).kind == "implausible"
    assert judge_lengths("left_arm", 0.05, 0.09, float("nan"), None, config).kind == "amputation"  # under any adult's reach


def test_without_a_scale_a_short_shank_on_a_full_length_leg_is_no_amputation() -> None:
    """With no torso or other side, the intra-limb check speaks only for a leg shorter than any stump of a
    2.1 m adult leaves (0.82 m): a 0.64 m thigh with a 0.22 m shank is a knee misplaced down the shank."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import judge_lengths

    config = AmputationConfig()
    assert judge_lengths("left_leg", 0.643, 0.217, float("nan"), None, config).kind == "doubt"
    assert judge_lengths("left_leg", 0.45, 0.13, float("nan"), None, config).kind == "amputation"  # a below-knee stump


def test_a_nose_below_or_level_with_the_shoulders_does_not_mirror_the_torso() -> None:
    """The mirror test reads the nose: one behind the chest marks a mirrored torso, but one below the
    shoulders (a nose triangulated onto an elbow or the chest) or level with them (on a shoulder) is
    misplaced and must not turn a sound torso round."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import torso_plausible

    c = casualty("standing")
    points = skeleton(c).points.copy()
    config = AmputationConfig()
    assert torso_plausible(points, config)
    shoulders = (points[KP["left_shoulder"]] + points[KP["right_shoulder"]]) / 2
    hips = (points[KP["left_hip"]] + points[KP["right_hip"]]) / 2
    across = points[KP["left_shoulder"]] - points[KP["right_shoulder"]] + points[KP["left_hip"]] - points[KP["right_hip"]]
    chest = np.cross(across, shoulders - hips)
    chest /= np.linalg.norm(chest)
    nose = points[KP["nose"]]
    points[KP["nose"]] = nose - 2 * float((nose - shoulders) @ chest) * chest  # behind the chest: the mirror image
    assert not torso_plausible(points, config)
    points[KP["nose"]] = shoulders - 0.15 * (shoulders - hips) / np.linalg.norm(shoulders - hips) - 0.1 * chest
    assert torso_plausible(points, config)  # 10 cm behind the chest but 15 cm below the shoulders: misplaced
    points[KP["nose"]] = points[KP["right_shoulder"]] - 0.06 * chest
    assert torso_plausible(points, config)  # behind the chest, but on a shoulder rather than above the line


def test_one_shoulder_in_front_of_the_chest_does_not_mirror_the_torso() -> None:
    """A shoulder triangulated 20 cm in front of the chest (and 10 cm in) turns the shoulder line, and the
    chest it sets, until the nose looks behind it; the hip line still has the torso facing the nose. Read
    as a mirror image, that torso had its hips exchanged and both arms with them, and a true stump was
    reported on the other side (found in generated case 510:318). Both lines turned round is still the
    mirror image. (With one shoulder misplaced, the mirror image also has one line facing the nose: the
    labels as triangulated then stand, since only an implausible torso has its labels exchanged.)"""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import torso_plausible

    points = skeleton(casualty("standing")).points.copy()
    config = AmputationConfig()
    left, right = points[KP["left_shoulder"]], points[KP["right_shoulder"]]
    across = (left - right) / np.linalg.norm(left - right)
    hips = (points[KP["left_hip"]] + points[KP["right_hip"]]) / 2
    spine = (left + right) / 2 - hips
    chest = np.cross(across, spine / np.linalg.norm(spine))
    assert float((points[KP["nose"]] - (left + right) / 2) @ chest) > 0.05  # the nose in front of the chest
    mirrored = points.copy()
    for a, b in (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip")):
        mirrored[[KP[a], KP[b]]] = mirrored[[KP[b], KP[a]]]
    assert not torso_plausible(mirrored, config)
    points[KP["right_shoulder"]] = right + 0.2 * chest + 0.1 * across
    assert torso_plausible(points, config)


def test_an_arm_without_a_scale_and_an_upper_arm_no_adult_has_is_no_stump() -> None:
    """With no torso or other side to scale it, a forearm 31 % of the upper arm is an amputation only if the
    upper arm is one a stump leaves whole: 0.42 m is longer than a 2.1 m adult's (0.39 m), an elbow
    misplaced towards the wrist (found as a false amputation in generated case 489:239). A 0.36 m upper
    arm, a 1.95 m adult's, keeps the call."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import judge_lengths

    config = AmputationConfig()
    misplaced = judge_lengths("right_arm", 0.421, 0.130, float("nan"), None, config)
    assert misplaced.kind == "doubt" and "elbow is misplaced" in misplaced.findings
    assert judge_lengths("right_arm", 0.36, 0.11, float("nan"), None, config).kind == "amputation"
    assert judge_lengths("right_leg", 0.60, 0.18, float("nan"), None, config).kind == "amputation"  # legs: no such bound


def test_a_stump_end_on_its_elbow_told_apart_by_one_view_needs_three_views_of_its_own() -> None:
    """An arm whose wrist is triangulated within the rays' tolerance (8 cm) of its elbow looks like a stump
    below the elbow, but the wrist's detections there are the elbow's as much as a stump's. With one view
    alone telling that place from an intact wrist's, it needs three views that see it apart from other
    joints; two left a prone casualty's arm falsely amputated (generated cases 523:368 and 529:179). A
    reach under 60 % on a whole upper arm (86 % of the typical) rests on the wrist's place just as much; a
    reach that short on an upper arm cut to 45 % (a stump above the elbow) rests on both segments."""
    from skills.physiology.amputation import _amputation_blocked
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_evidence import JointQuality
    from skills.physiology.limb_proportions import LengthVerdict

    config = AmputationConfig()

    def seen(joint: str, views: int) -> JointQuality:
        return JointQuality(joint, views, 0, 0, 10, 150.0, 2.0, 0.03, True, "")

    joints = (seen("left_shoulder", 6), seen("left_elbow", 6), seen("left_wrist", 4))
    below = LengthVerdict("amputation", "forearm 11 % of the upper arm", 0.64, upper_share=1.02)

    def blocked(verdict: LengthVerdict, quality: tuple[JointQuality, ...], own: tuple[int, int], at_elbow: bool) -> str:
        return _amputation_blocked("left_arm", verdict, quality, True, 0.54, (1, 1), own, config,
                                   end_at_middle=at_elbow)

    assert "within the views' tolerance of the left_elbow" in blocked(below, joints, (2, 5), True)
    assert blocked(below, joints, (3, 5), True) == ""  # three views see the wrist on its own
    assert blocked(below, joints, (2, 5), False) == ""  # a stump end clear of the elbow
    whole_upper = LengthVerdict("amputation", "reach 55 % of the typical", 0.55, upper_share=0.86)
    cut_upper = LengthVerdict("amputation", "reach 25 % of the typical", 0.25, upper_share=0.45)
    assert "within the views' tolerance of the left_elbow" in blocked(whole_upper, joints, (2, 5), True)
    assert blocked(cut_upper, joints, (2, 5), True) == ""


def test_crossed_hips_are_exchanged_rather_than_the_shoulders_and_both_arms() -> None:
    """Without a nose to tell a torso from its mirror image, exchanging either the shoulders or the hips
    makes crossed hips plausible again; the shoulders would leave both arms crossed (two more exchanges),
    so the hips are the exchange taken."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import torso_plausible
    from skills.physiology.skeleton_repair import untangle_sides
    from skills.physiology.triangulation import triangulate_skeleton

    config = AmputationConfig()
    cams, kps = projected_views(casualty("supine", ("left_arm", "below")), n=16)
    fit = triangulate_skeleton(cams, kps)
    tangled = _swap(fit.points, ("left_hip", "right_hip"))
    tangled[KP["nose"]] = np.nan
    assert torso_plausible(_swap(tangled, ("left_shoulder", "right_shoulder")), config)
    assert torso_plausible(_swap(tangled, ("left_hip", "right_hip")), config)
    untangled, exchanged = untangle_sides(dc_replace(fit, points=tangled), cams, config)
    assert exchanged == ["left_hip <-> right_hip"]
    body = [KP[j] for j in ("left_shoulder", "right_shoulder", "left_hip", "right_hip", "left_wrist", "right_wrist")]
    assert np.allclose(untangled.points[body], fit.points[body])


def test_a_long_upper_arm_says_the_elbow_is_misplaced_not_that_the_forearm_is_a_stump() -> None:
    """Below the elbow a stump leaves the upper arm whole: a 0.46 m upper arm (130 % of the typical for a
    0.55 m torso) with an 11 cm forearm is an elbow misplaced towards the wrist, too close to call; the same
    forearm on a 0.35 m upper arm is a stump. Thighs are exempt: a long one is a hip inside the body."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import judge_lengths

    config = AmputationConfig()
    long_upper = judge_lengths("left_arm", 0.46, 0.11, 0.55, None, config)
    assert long_upper.kind == "doubt" and "left_elbow is misplaced" in long_upper.findings
    assert judge_lengths("left_arm", 0.35, 0.11, 0.55, None, config).kind == "amputation"
    assert judge_lengths("left_leg", 0.61, 0.12, 0.55, None, config).kind == "amputation"


def test_a_short_shank_under_a_long_thigh_is_a_stump_whatever_the_reach() -> None:
    """A hip triangulated inside the body lengthens the thigh and leaves the shank as it is. On a 0.5 m
    torso's scale (typical shank 0.427 m) a 0.60 m thigh over a 0.19 m shank reaches 93 % of the typical, yet
    the shank is 32 % of the thigh and 44 % of the typical: a stump below the knee, on either scale. A 0.23 m
    shank (54 %) stays too close to call, and so does an arm so shaped: a long upper arm is its elbow
    misplaced towards the wrist, which shortens the forearm too."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import judge_lengths

    config = AmputationConfig()
    stump = judge_lengths("left_leg", 0.60, 0.19, 0.5, None, config)
    assert stump.kind == "amputation" and not stump.marginal
    assert "44 % of the typical (< 50 %)" in stump.findings and abs(stump.share - 0.927) < 0.001
    assert "of the other side's" in judge_lengths("left_leg", 0.60, 0.19, float("nan"), (0.42, 0.43), config).findings
    assert judge_lengths("left_leg", 0.60, 0.23, 0.5, None, config).kind == "doubt"
    assert judge_lengths("left_arm", 0.40, 0.11, 0.5, None, config).kind == "doubt"


def test_two_well_spread_views_may_call_a_wrist_normal_but_never_a_stump() -> None:
    """A stump's end is detected, near the joint above it, in most views; a wrist the body hides is seen in
    few. Two views 120 deg apart agreeing on an intact wrist call the arm normal (lenient guard), unless
    its elbow too rests on two views; two on a stump leave it untested, and two 15 deg apart call nothing."""
    c = casualty("supine")
    body = skeleton(c)
    elbow, wrist = body.points[KP["left_elbow"]], body.points[KP["left_wrist"]]
    stump = elbow + 0.2 * (wrist - elbow)
    intact = assess_amputations(*_wrist_views(c, {0: wrist, 8: wrist}, n=24)).limbs["left_arm"]
    assert intact.status == "normal" and "lenient guard" in intact.reason and "2 of 24 views agree" in intact.reason
    assert intact.lower_m == pytest.approx(np.linalg.norm(wrist - elbow), abs=0.02)
    cams, kps = _wrist_views(c, {0: wrist, 8: wrist}, n=24)
    kps[:, KP["left_elbow"], 2] = 0.1
    kps[[4, 12], KP["left_elbow"], 2] = 0.9
    flimsy = assess_amputations(cams, kps).limbs["left_arm"]
    assert flimsy.status == "not_testable" and "left_elbow: 2 of 24 views agree" in flimsy.reason
    short = assess_amputations(*_wrist_views(c, {0: stump, 8: stump}, n=24)).limbs["left_arm"]
    assert short.status == "not_testable" and short.intra_ratio < 0.35
    close = assess_amputations(*_wrist_views(c, {0: wrist, 1: wrist}, n=24)).limbs["left_arm"]
    assert close.status == "not_testable" and "views span" in close.reason


def test_a_shank_three_quarters_of_the_typical_proves_a_leg_whole_whatever_its_hip() -> None:
    """A hip triangulated a fifth of the way down the thigh (which lengthens the torso too) and an ankle
    pulled 15 % towards the knee leave a leg at 75 % of the typical reach: too close to call by its reach,
    but no stump leaves 78 % of a shank."""
    from skills.physiology.amputation import check_limbs
    from skills.physiology.body_proportions import SEGMENT_OF_STATURE, TORSO_OF_STATURE, torso_length
    from skills.physiology.triangulation import triangulate_skeleton

    c = casualty("supine")
    cams, kps = projected_views(c, n=16)
    fit = triangulate_skeleton(cams, kps)
    points = fit.points.copy()
    hip, knee, ankle = (points[KP[f"left_{j}"]] for j in ("hip", "knee", "ankle"))
    points[KP["left_hip"]] = hip + 0.2 * (knee - hip)
    points[KP["left_ankle"]] = knee + 0.85 * (ankle - knee)
    leg = check_limbs(dc_replace(fit, points=points), cams)["left_leg"]
    typical = SEGMENT_OF_STATURE["shank"] / TORSO_OF_STATURE * torso_length(points)
    assert leg.lower_m / typical == pytest.approx(0.78, abs=0.02)
    assert leg.status == "normal" and "typical shank from the left_knee" in leg.reason
    assert "too close to call" in leg.reason


def test_shoulders_no_adult_has_give_no_scale() -> None:
    """Without a trusted torso the shoulder width sets the spans' scale, unless it implies a torso no adult
    of 1.45-2.1 m has (30 % either way): a shoulder triangulated onto the head."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import shoulder_scale

    config = AmputationConfig()
    points = skeleton(casualty("standing")).points.copy()
    width = np.linalg.norm(points[KP["left_shoulder"]] - points[KP["right_shoulder"]])
    assert shoulder_scale(points, config) == pytest.approx(width / 0.83)
    right = points[KP["right_shoulder"]]
    points[KP["left_shoulder"]] = right + 0.18 * (points[KP["left_shoulder"]] - right) / width
    assert np.isnan(shoulder_scale(points, config))


def test_the_left_right_check_speaks_on_the_lower_segment_only() -> None:
    """Every amputation shortens the lower segment; a thigh at 49 % of the other side's above a whole shank is
    a hip triangulated inside the body (too close to call), while a shank at 49 % of the other side's is
    a stump."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import judge_lengths

    config = AmputationConfig()
    other = (0.43, 0.43)
    short_thigh = judge_lengths("left_leg", 0.21, 0.33, float("nan"), other, config)
    assert short_thigh.kind == "doubt" and "other side's (<" not in short_thigh.findings
    short_shank = judge_lengths("left_leg", 0.40, 0.21, float("nan"), other, config)
    assert short_shank.kind == "amputation" and "shank is 49 % of the other side's (< 50 %)" in short_shank.findings


def test_a_whole_lower_segment_says_the_root_is_misplaced_not_that_the_limb_is_a_stump() -> None:
    """Every amputation shortens the lower segment: an arm at 56 % of the other side's reach whose forearm is
    79 % of the other's (a shoulder triangulated 32 cm towards the elbow, case 585:399) is too close to call,
    as is one at 57 % of the torso's typical reach with a forearm at 79 % of the typical; the same reach
    with the forearm nearly gone is an amputation above the elbow."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import judge_lengths

    config = AmputationConfig()
    other = (0.352, 0.265)
    short_upper = judge_lengths("right_arm", 0.134, 0.210, float("nan"), other, config)
    assert short_upper.kind == "doubt" and "forearm is 79 % of the other side's: the right_shoulder is misplaced" in (
        short_upper.findings)
    on_torso = judge_lengths("left_arm", 0.13, 0.20, 0.5, None, config)
    assert on_torso.kind == "doubt" and "forearm is 79 % of the typical" in on_torso.findings
    assert judge_lengths("right_arm", 0.29, 0.054, float("nan"), other, config).kind == "amputation"
    assert judge_lengths("left_arm", 0.27, 0.05, 0.5, None, config).kind == "amputation"


def test_a_reach_as_short_as_a_stumps_is_one_though_its_end_joint_lies_past_the_stump() -> None:
    """A stump below the elbow keeps some 70 % of the reach. On a 0.5 m torso's scale an arm at 73 % with its
    forearm at 56 % of the upper arm (the wrist predicted past the stump's end) is a (marginal) amputation;
    at 78 %, or on the other side's scale alone, it stays too close to call."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import judge_lengths

    config = AmputationConfig()
    stump = judge_lengths("left_arm", 0.27, 0.15, 0.5, None, config)
    assert stump.kind == "amputation" and stump.marginal and "a stump's below the left_elbow" in stump.findings
    assert abs(stump.share - 0.729) < 0.001
    assert judge_lengths("left_arm", 0.29, 0.16, 0.5, None, config).kind == "doubt"
    assert judge_lengths("left_arm", 0.27, 0.15, float("nan"), (0.32, 0.256), config).kind == "doubt"


def test_a_thinly_told_forearm_stump_yields_to_views_agreeing_on_an_intact_wrist() -> None:
    """Two views for the stump against one for the intact wrist decide nothing when other views agree on a
    point where an intact forearm would end (the wrist's rival at 65-135 % of its length from the elbow) and
    fewer than four views see the wrist on its own; a rival elsewhere, or on a leg, or four such views leave
    the amputation standing."""
    from skills.physiology.amputation import _amputation_blocked
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_evidence import end_rival_intact
    from skills.physiology.limb_proportions import LengthVerdict
    from skills.physiology.triangulation import triangulate_skeleton

    c = casualty("supine")
    cams, kps = projected_views(c, n=12)
    fit = triangulate_skeleton(cams, kps)
    config = AmputationConfig()
    elbow, wrist, knee = (fit.points[KP[j]] for j in ("left_elbow", "left_wrist", "left_knee"))

    def with_rival(joint: str, point: np.ndarray):
        joints = list(fit.joints)
        joints[KP[joint]] = dc_replace(joints[KP[joint]], rival=1, rival_point=point)
        return dc_replace(fit, joints=tuple(joints))

    assert end_rival_intact("left_arm", with_rival("left_wrist", wrist), config)
    assert not end_rival_intact("left_arm", with_rival("left_wrist", elbow + 0.3 * (wrist - elbow)), config)
    assert not end_rival_intact("left_arm", fit, config)  # no rival at all
    assert not end_rival_intact("left_leg", with_rival("left_ankle", knee + (fit.points[KP["left_ankle"]] - knee)),
                                config)
    stump = LengthVerdict("amputation", "forearm 20 % of the upper_arm, reach 70 %", share=0.70)
    quality = assess_amputations(cams, kps).limbs["left_arm"].joints
    told = dict(strict=True, torso=0.5, own=(3, 3), config=config)
    reason = _amputation_blocked("left_arm", stump, quality, intact=(2, 1), intact_rival=True, **told)
    assert "2 views tell the left_wrist at the stump" in reason and "only 3 see the left_wrist apart" in reason
    seen_alone = dict(told, own=(4, 3))  # four views see the wrist at the stump with no other joint on their rays
    assert _amputation_blocked("left_arm", stump, quality, intact=(2, 1), intact_rival=True, **seen_alone) == ""
    assert _amputation_blocked("left_arm", stump, quality, intact=(2, 1), intact_rival=False, **told) == ""
    assert _amputation_blocked("left_arm", stump, quality, intact=(3, 1), intact_rival=True, **told) == ""
    assert _amputation_blocked("left_arm", stump, quality, intact=(2, 0), intact_rival=True, **told) == ""


def test_a_short_forearm_on_an_arm_of_nearly_full_reach_is_a_misplaced_joint() -> None:
    """A stump below the elbow keeps at most the upper arm and half the forearm, under 80 % of the typical
    reach: a 12 cm forearm on a 0.37 m upper arm (33 %) with the reach at 87 % or 82 % of the typical is an
    elbow and a wrist each a few centimetres off, too close to call; at 79 % it is a stump."""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.body_proportions import TYPICAL_REACH
    from skills.physiology.limb_proportions import judge_lengths

    config = AmputationConfig()
    for share, kind in ((0.87, "doubt"), (0.82, "doubt"), (0.79, "amputation")):
        torso = (0.369 + 0.123) / (share * TYPICAL_REACH["arm"])
        verdict = judge_lengths("right_arm", 0.369, 0.123, torso, None, config)
        assert verdict.kind == kind and verdict.share == pytest.approx(share)


def test_a_wrist_seen_whole_in_two_views_is_reseated_for_a_normal_verdict_only() -> None:
    """Seven views put the left wrist label on the right knee and only two (120 deg apart) see the wrist:
    triangulated again within reach from those two, the arm may be called normal; the same two views on a
    stump's place would never make it an amputation (two views are too few for one)."""
    c = casualty("supine")
    body = skeleton(c)
    elbow, wrist, knee = (body.points[KP[j]] for j in ("left_elbow", "left_wrist", "right_knee"))
    far = {v: knee for v in (1, 2, 4, 5, 7, 10, 11)}
    intact = assess_amputations(*_wrist_views(c, {0: wrist, 8: wrist, **far})).limbs["left_arm"]
    assert intact.status == "normal" and "lenient guard" in intact.reason
    assert intact.lower_m == pytest.approx(np.linalg.norm(wrist - elbow), abs=0.03)
    stump = elbow + 0.2 * (wrist - elbow)
    short = assess_amputations(*_wrist_views(c, {0: stump, 8: stump, **far}))
    assert short.limbs["left_arm"].status == "not_testable"


@pytest.mark.parametrize("stature, plausible", [(1.45, True), (1.75, True), (2.1, True), (1.2, False), (2.5, False)])
def test_a_torso_no_adult_has_cannot_scale_the_limbs(stature: float, plausible: bool) -> None:
    """Both hips misplaced alike keep the torso's sides equal and can keep its shape, but make it longer
    or shorter than any adult's between 1.45 and 2.1 m (within 10 %): such a torso scales nothing. (Found
    as a 0.73 m torso whose short upper arm then looked like a stump.)"""
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import torso_plausible

    c = casualty("supine")
    points = skeleton(c).points
    centre = points.mean(axis=0)
    scaled = centre + (points - centre) * stature / c.height_m
    assert torso_plausible(scaled, AmputationConfig()) is plausible


def test_an_other_side_longer_than_any_adults_is_no_scale() -> None:
    """Without a trusted torso the other side scales a limb, but not an arm reaching further than a 2.1 m
    adult's (10 % over): that is a misplaced joint, and against it an arm at 55 % of typical looked like
    a stump above the elbow. It is then too short to call, never an amputation."""
    from skills.physiology.amputation import check_limbs
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import longest_reach
    from skills.physiology.triangulation import triangulate_skeleton

    c = casualty("standing")
    cams, kps = projected_views(c, n=16)
    fit = triangulate_skeleton(cams, kps)
    points = fit.points.copy()
    shoulders = (points[KP["left_shoulder"]] + points[KP["right_shoulder"]]) / 2
    for hip in ("left_hip", "right_hip"):  # a torso no adult has: the limbs must find another scale
        points[KP[hip]] += 0.3 * (points[KP[hip]] - shoulders) / np.linalg.norm(points[KP[hip]] - shoulders)
    for side, scale in (("left", 1.4), ("right", 0.55)):
        shoulder = points[KP[f"{side}_shoulder"]]
        for joint in (f"{side}_elbow", f"{side}_wrist"):
            points[KP[joint]] = shoulder + scale * (points[KP[joint]] - shoulder)
    verdicts = check_limbs(dc_replace(fit, points=points), cams)
    left = verdicts["left_arm"]
    assert left.status == "normal" and left.upper_m + left.lower_m > longest_reach("left_arm", AmputationConfig())
    right = verdicts["right_arm"]
    assert right.status == "not_testable" and "no torso or other side" in right.reason
    assert np.isnan(right.left_right_lower_ratio)


@settings(max_examples=100, deadline=None)
@given(
    arc_deg=st.floats(30.0, 170.0), views=st.integers(3, 24), radius=st.floats(1.5, 4.0),
    start=st.floats(0.0, 2 * np.pi), tilt=st.floats(0.0, 0.3), seed=st.integers(0, 10_000),
)
def test_views_on_an_arc_under_a_half_turn_are_one_sided_and_a_ring_is_not(
    arc_deg: float, views: int, radius: float, start: float, tilt: float, seed: int
) -> None:
    """The cameras' side coverage depends on where they stand around the body, not on the world frame: any
    arc under 180 deg is one side, views all round are not, whatever the rotation, the radius or the
    camera heights."""
    from skills.physiology.limb_evidence import one_sided_views

    rng = np.random.default_rng(seed)
    rotation = cv2.Rodrigues(rng.normal(size=3))[0]  # an arbitrary world frame
    body = rng.normal(size=(17, 3)) * np.array([0.2, 0.2, 0.8]) + np.array([0.0, 0.0, 0.3])

    def cameras(angles: np.ndarray) -> list[Camera]:
        eyes = np.column_stack([radius * np.cos(angles), radius * np.sin(angles),
                                1.2 + tilt * np.sin(angles) + rng.normal(0, 0.05, angles.size)])
        return [Camera.from_pose(INTR.matrix(), pose) for pose in
                (_rotated(look_at(eye, np.zeros(3)), rotation) for eye in eyes)]

    arc = start + np.radians(arc_deg) * np.linspace(0.0, 1.0, views)
    ring = start + 2 * np.pi * np.arange(max(views, 4)) / max(views, 4)
    assert one_sided_views(cameras(arc), (rotation @ body.T).T)
    assert not one_sided_views(cameras(ring), (rotation @ body.T).T)


def _rotated(pose: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation @ pose[:3, :3], rotation @ pose[:3, 3]
    return out


def _with_lent_views(fit, joint: str, lent: int):
    """``fit`` with the first ``lent`` inliers of ``joint`` marked as lent from its mirror joint."""
    from skills.physiology.triangulation import SkeletonFit

    joints = list(fit.joints)
    one = joints[KP[joint]]
    swapped = np.zeros_like(one.inliers)
    swapped[np.flatnonzero(one.inliers)[:lent]] = True
    joints[KP[joint]] = dc_replace(one, swapped=swapped)
    return SkeletonFit(fit.points, tuple(joints))


def test_from_one_side_a_normal_limb_needs_its_joints_seen_as_an_amputation_would() -> None:
    """From one side, the far limb's joints are the near limb's detections under the mirror label: an elbow
    with only two views of its own label leaves the arm not testable; from all round it stays normal."""
    from skills.physiology.amputation import check_limbs

    c = casualty("standing")
    start = left_side_angle(c) - np.radians(60)
    arc = [Camera.from_pose(INTR.matrix(), p) for p in arc_poses(c, 10, start=start, arc=np.radians(120))]
    body = skeleton(c).points
    for cams in (arc, projected_views(c, n=10)[0]):
        kp = np.array([np.column_stack([[reproject(cam.projection[None], p)[0][0] for p in body], np.full(17, 0.9)])
                       for cam in cams])
        fit = assess_amputations(cams, kp).skeleton
        assert check_limbs(fit, cams, keypoints=kp)["left_arm"].status == "normal"
        elbow_inliers = fit.joints[KP["left_elbow"]].inlier_count
        lent = check_limbs(_with_lent_views(fit, "left_elbow", elbow_inliers - 2), cams, keypoints=kp)["left_arm"]
        if cams is arc:
            assert lent.status == "not_testable"
            assert f"one side of the casualty only and {elbow_inliers} see the left_elbow, 2 under its own" in lent.reason
        else:
            assert lent.status == "normal"


def test_from_one_side_an_amputation_needs_the_middle_joint_under_its_own_label() -> None:
    """Seen from one side, an elbow that rests on two views of its own label and two lent from the other
    elbow's cannot make a stump (the thesis' Fig. 2.16: the far arm seen through the near one); three of
    its own can, so can a single lent view, and from all round the lent views count as before."""
    from skills.physiology.amputation import _amputation_blocked
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import LengthVerdict

    config = AmputationConfig()
    stump = LengthVerdict("amputation", "forearm 13 % of the upper_arm, reach 72 %", share=0.72)
    joints = assess_amputations(*projected_views(casualty("supine"), n=12)).limbs["left_arm"].joints
    told = dict(strict=True, torso=0.5, intact=(3, 0), own=(3, 3), config=config)

    def elbow(inliers: int, swapped: int):
        return (joints[0], dc_replace(joints[1], inliers=inliers, swapped=swapped), joints[2])

    reason = _amputation_blocked("left_arm", stump, elbow(4, 2), one_side=True, **told)
    assert "one side" in reason and "2 lend the left_elbow the other side's label and 2 see it" in reason
    assert _amputation_blocked("left_arm", stump, elbow(5, 2), one_side=True, **told) == ""  # three of its own
    assert _amputation_blocked("left_arm", stump, elbow(3, 1), one_side=True, **told) == ""  # a single view lent
    assert _amputation_blocked("left_arm", stump, elbow(4, 2), one_side=False, **told) == ""


@settings(max_examples=100, deadline=None)
@given(
    bearing=st.floats(0.0, 2 * np.pi), arc_deg=st.floats(30.0, 150.0), views=st.integers(3, 24),
    radius=st.floats(1.5, 4.0), height=st.floats(-0.5, 0.5), seed=st.integers(0, 10_000),
)
def test_the_far_side_is_the_one_facing_away_from_cameras_beside_the_body(
    bearing: float, arc_deg: float, views: int, radius: float, height: float, seed: int
) -> None:
    """Cameras on an arc centred within 45 deg of the body's left-right axis put the other side behind the
    body, whatever the world frame; centred within 70 deg of its front or back, they leave no far side."""
    from skills.physiology.limb_evidence import far_side

    rng = np.random.default_rng(seed)
    rotation = cv2.Rodrigues(rng.normal(size=3))[0]
    offset = rng.normal(size=3) * 5.0
    body = rng.normal(size=(17, 3)) * np.array([0.2, 0.2, 0.8])
    for side, x in (("left", 0.2), ("right", -0.2)):  # the body's left along +x
        body[KP[f"{side}_shoulder"]] = [x, 0.0, 0.5]
        body[KP[f"{side}_hip"]] = [x, 0.0, 0.0]
    body -= body.mean(axis=0)
    angles = bearing + np.radians(arc_deg) * np.linspace(-0.5, 0.5, views)
    eyes = np.column_stack([radius * np.cos(angles), radius * np.sin(angles), np.full(views, height)])
    world = lambda p: p @ rotation.T + offset  # noqa: E731
    cams = [Camera.from_pose(INTR.matrix(), look_at(world(eye), world(np.zeros(3)))) for eye in eyes]
    lateral = np.cos(bearing)
    far = far_side(cams, world(body))
    if abs(lateral) > np.cos(np.radians(45)):
        assert far == ("right" if lateral > 0 else "left")
    elif abs(lateral) < np.cos(np.radians(70)):
        assert far is None


def test_from_one_side_a_far_limbs_stump_needs_its_end_joint_in_five_views() -> None:
    """On the far side of the body a wrist is mostly seen through it, and the detector's guesses at a hidden
    wrist fall by the elbow: a stump there that the wrist's place alone decides needs five views of the
    wrist. Four do on the near side, or all round, and a reach too short for any forearm does anywhere."""
    from skills.physiology.amputation import _amputation_blocked
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.limb_proportions import LengthVerdict

    config = AmputationConfig()
    below = LengthVerdict("amputation", "forearm 20 % of the upper_arm, reach 71 %", share=0.71)
    above = LengthVerdict("amputation", "reach 38 % of the typical", share=0.38, upper_share=0.5)
    joints = assess_amputations(*projected_views(casualty("supine"), n=12)).limbs["right_arm"].joints
    told = dict(strict=True, torso=0.5, intact=(3, 0), own=(4, 4), config=config, one_side=True)

    def wrist(inliers: int):
        return (joints[0], joints[1], dc_replace(joints[2], inliers=inliers))

    reason = _amputation_blocked("right_arm", below, wrist(4), far=True, **told)
    assert "the right_arm is on the far side" in reason and "right_wrist" in reason and "in 4 views, need 5" in reason
    assert _amputation_blocked("right_arm", below, wrist(5), far=True, **told) == ""
    assert _amputation_blocked("right_arm", below, wrist(4), far=False, **told) == ""
    assert _amputation_blocked("right_arm", above, wrist(4), far=True, **told) == ""
