"""The ONNX panorama detector, with tiny YOLO-layout models built by onnx.helper around a known box."""

from __future__ import annotations

import math

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper

from hardware.frames import LidarFrame
from hardware.sim.body import skeleton
from hardware.sim.lidar import SimLidar
from hardware.sim.world import Casualty
from skills.navigation.people_detection_onnx import OnnxPeopleDetector
from lidar_scenes import pose, world


def yolo_model(boxes: np.ndarray, scores: np.ndarray, channels: int = 1, size: tuple[int, int] = (128, 1024)) -> bytes:
    """A model whose output is [1, 4 + 1, N]: fixed boxes (cx, cy, w, h) and scores gated by the input
    (a frame with no signal anywhere gives zero scores)."""
    n = boxes.shape[0]
    b = helper.make_tensor("b", TensorProto.FLOAT, [1, 4, n], boxes.T.astype(np.float32).ravel())
    s = helper.make_tensor("s", TensorProto.FLOAT, [1, 1, n], scores.astype(np.float32).ravel())
    k = helper.make_tensor("k", TensorProto.FLOAT, [], [1000.0])
    one = helper.make_tensor("one", TensorProto.FLOAT, [], [1.0])
    nodes = [
        helper.make_node("ReduceMax", ["x"], ["m"], keepdims=0),
        helper.make_node("Mul", ["m", "k"], ["mk"]),
        helper.make_node("Min", ["mk", "one"], ["gate"]),
        helper.make_node("Mul", ["s", "gate"], ["sg"]),
        helper.make_node("Concat", ["b", "sg"], ["y"], axis=1),
    ]
    graph = helper.make_graph(nodes, "tiny_yolo", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, channels, *size])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 5, n])], initializer=[b, s, k, one])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model.SerializeToString()


@pytest.fixture(scope="module")
def scene() -> tuple[LidarFrame, Casualty, tuple[float, float, float, float]]:
    """A seated casualty 7 m away and its true panorama box (cx, cy, w, h) from its own pixels."""
    c = Casualty("s", 5.0, 5.0, heading=2.0, posture="seated")
    p = pose()
    with_person = SimLidar(world((c,)), seed=1).scan(p, 0.0)
    empty = SimLidar(world(()), seed=1).scan(p, 0.0)
    rows, cols = np.nonzero(np.abs(with_person.range_m - empty.range_m) > 0.2)
    u0, u1, v0, v1 = cols.min(), cols.max() + 1, rows.min(), rows.max() + 1
    return with_person, c, ((u0 + u1) / 2, (v0 + v1) / 2, u1 - u0, v1 - v0)


def _hip_error(det, c: Casualty) -> float:
    hip = skeleton(c).hip_centre
    return math.hypot(det.position_world[0] - hip[0], det.position_world[1] - hip[1])


def test_box_maps_to_mask_and_position_with_nms_and_threshold(scene) -> None:
    frame, c, (cx, cy, w, h) = scene
    boxes = np.array([[cx, cy, w + 4, h + 4], [cx + 1, cy, w + 2, h], [100.0, 100.0, 20.0, 10.0]])
    detector = OnnxPeopleDetector(yolo_model(boxes, np.array([0.9, 0.8, 0.2])))
    result = detector.detect(frame)
    assert result.diagnostics["boxes_above_threshold"] == 2 and result.diagnostics["after_nms"] == 1
    assert len(result) == 1
    person = result.people[0]
    assert _hip_error(person, c) < 0.3 and person.posture == "seated" and person.score == pytest.approx(0.9)
    pts = frame.xyz[person.mask]
    assert person.points == pts.shape[0] > 50
    assert np.all(np.hypot(pts[:, 0] - 5.0, pts[:, 1] - 5.0) < 1.0)  # the mask is the body, not ground or background


def test_four_channel_model_at_half_resolution(scene) -> None:
    frame, c, (cx, cy, w, h) = scene
    boxes = np.array([[cx / 2, cy / 2, (w + 4) / 2, (h + 4) / 2]])
    detector = OnnxPeopleDetector(yolo_model(boxes, np.array([0.7]), channels=4, size=(64, 512)))
    assert detector.channels == 4 and detector.size == (64, 512)
    result = detector.detect(frame)
    assert len(result) == 1 and _hip_error(result.people[0], c) < 0.3


def test_box_on_empty_sky_gives_nothing_and_zero_frame_gives_reason(scene) -> None:
    frame, _, _ = scene
    sky = OnnxPeopleDetector(yolo_model(np.array([[300.0, 10.0, 20.0, 8.0]]), np.array([0.95])))
    result = sky.detect(frame)
    assert len(result) == 0 and result.diagnostics["dropped_without_points"] == 1
    z = np.zeros((128, 1024), np.float32)
    zeros = LidarFrame(stamp=0.0, range_m=z, signal=z, near_ir=z, reflectivity=z, xyz=np.zeros((128, 1024, 3), np.float32))
    assert "no returns" in sky.detect(zeros).reason


def test_bad_model_is_a_clear_error(tmp_path) -> None:
    with pytest.raises(ValueError, match="not found"):
        OnnxPeopleDetector(tmp_path / "missing.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not a loadable ONNX model"):
        OnnxPeopleDetector(junk)
