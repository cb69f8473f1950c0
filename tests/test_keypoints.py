"""The YOLO-pose ONNX detector, checked exactly against tiny models with constant outputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper

from hardware.frames import CameraFrame, Intrinsics
from skills.physiology.keypoints import OnnxPoseDetector, PersonKeypoints, central_person, letterbox


def write_model(path: Path, output: np.ndarray, *, metadata: dict[str, str], input_hw=(64, 64)) -> Path:
    """A model whose output is ``output`` whatever the image: the detector's decoding is then exact."""
    h, w = input_hw
    image = helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, h, w])
    out = helper.make_tensor_value_info("output0", TensorProto.FLOAT, list(output.shape))
    const = helper.make_node(
        "Constant", [], ["output0"],
        value=helper.make_tensor("value", TensorProto.FLOAT, list(output.shape), output.astype(np.float32).ravel()),
    )
    graph = helper.make_graph([const], "pose", [image], [out])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    for key, value in metadata.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(model, str(path))
    return path


POSE_META = {"task": "pose", "imgsz": "[64, 64]", "kpt_shape": "[17, 3]"}


def anchor(cx: float, cy: float, w: float, h: float, score: float, kpts: np.ndarray) -> np.ndarray:
    return np.concatenate([[cx, cy, w, h, score], kpts.ravel()])


def frame(h: int, w: int) -> CameraFrame:
    intr = Intrinsics(fx=100.0, fy=100.0, cx=w / 2, cy=h / 2, width=w, height=h)
    return CameraFrame(stamp=0.0, image=np.zeros((h, w, 3), np.uint8), intrinsics=intr, camera_to_world=np.eye(4))


def test_boxes_and_keypoints_map_back_through_the_letterbox_exactly(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    kp_a = np.column_stack([rng.uniform(0, 64, 17), rng.uniform(16, 48, 17), rng.uniform(0, 1, 17)])
    kp_b = np.column_stack([rng.uniform(0, 64, 17), rng.uniform(16, 48, 17), rng.uniform(0, 1, 17)])
    anchors = [
        anchor(32, 32, 16, 20, 0.9, kp_a),
        anchor(33, 32, 16, 20, 0.8, kp_b),  # overlaps the first: NMS removes it
        anchor(8, 40, 8, 10, 0.6, kp_b),
        anchor(50, 30, 10, 10, 0.1, kp_b),  # under the score threshold
    ]
    output = np.stack(anchors, axis=1)[None]
    detector = OnnxPoseDetector(write_model(tmp_path / "pose.onnx", output, metadata=POSE_META))
    assert detector.input_size == (64, 64) and detector.kpt_shape == (17, 3)
    people = detector.detect(frame(100, 200))  # scale 0.32, 16 px of padding on top and bottom
    assert len(people) == 2
    first, second = people
    assert first.score == pytest.approx(0.9, abs=1e-6)
    assert first.box == pytest.approx((75.0, 18.75, 125.0, 81.25), abs=1e-4)
    expected = np.column_stack([kp_a[:, 0] / 0.32, (kp_a[:, 1] - 16) / 0.32, kp_a[:, 2]])
    assert np.allclose(first.keypoints, expected, atol=1e-4)
    assert second.box == pytest.approx((4 / 0.32, (35 - 16) / 0.32, 12 / 0.32, (45 - 16) / 0.32), abs=1e-4)


def test_letterbox_pads_with_114_centres_and_converts_bgr_to_rgb() -> None:
    image = np.zeros((100, 200, 3), np.uint8)
    image[..., 0] = 255  # blue in BGR
    tensor, lb = letterbox(image, (64, 64))
    assert tensor.shape == (1, 3, 64, 64) and tensor.dtype == np.float32
    assert (lb.scale, lb.pad_left, lb.pad_top) == (0.32, 0, 16)
    assert np.allclose(tensor[0, :, :16], 114 / 255)
    assert np.allclose(tensor[0, :, 48:], 114 / 255)
    assert np.allclose(tensor[0, 2, 16:48], 1.0) and np.allclose(tensor[0, :2, 16:48], 0.0)


def test_input_size_falls_back_to_a_static_input_shape(tmp_path: Path) -> None:
    output = np.zeros((1, 56, 3))
    path = write_model(tmp_path / "m.onnx", output, metadata={"kpt_shape": "[17, 3]"}, input_hw=(48, 80))
    detector = OnnxPoseDetector(path)
    assert detector.input_size == (48, 80)
    assert detector.detect(frame(30, 50)) == []


@pytest.mark.parametrize(
    "metadata, channels, message",
    [
        ({"task": "detect", "imgsz": "[64, 64]"}, 56, "task is 'detect'"),
        ({"task": "pose", "imgsz": "[64, 64]", "kpt_shape": "[5, 3]"}, 20, "not COCO-17"),
        ({"task": "pose", "imgsz": "sixty-four"}, 56, "expected two integers"),
    ],
)
def test_wrong_models_are_refused_with_the_reason(tmp_path: Path, metadata, channels, message) -> None:
    path = write_model(tmp_path / "m.onnx", np.zeros((1, channels, 2)), metadata=metadata)
    with pytest.raises(ValueError, match=message):
        OnnxPoseDetector(path)


def test_wrong_output_shape_is_an_error_naming_the_model(tmp_path: Path) -> None:
    path = write_model(tmp_path / "det.onnx", np.zeros((1, 84, 5)), metadata=POSE_META)
    detector = OnnxPoseDetector(path)
    with pytest.raises(ValueError, match=r"det.onnx: output shape \[1, 84, 5\], expected \[1, 56, N\]"):
        detector.detect(frame(64, 64))


def test_missing_or_garbage_model_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no such model file"):
        OnnxPoseDetector(tmp_path / "none.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not a loadable ONNX model"):
        OnnxPoseDetector(tmp_path / "junk.onnx")


def test_central_person_picks_the_box_nearest_the_image_centre() -> None:
    kp = np.zeros((17, 3))
    people = [PersonKeypoints((0, 0, 20, 20), 0.9, kp), PersonKeypoints((40, 30, 60, 50), 0.5, kp)]
    assert central_person(people, (100, 80)) is people[1]
    assert central_person([], (100, 80)) is None
