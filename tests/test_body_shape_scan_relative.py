"""Scan-relative shape features: a renderer's reflectivity scale and contrast and its range noise cancel.

One scene (a flat board facing the sensor, a lying casualty) is rendered twice by the project's own renderer:
as it is, and with the range noise doubled and every reflectivity r turned into 3 r^1.5 (a different scale
and a 1.5 times stronger texture). Measured against the scan's own ground (``scan_reference``), the board's
features stay put; measured against fixed nominal scales (what the features were before), they move.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from lidar_scenes import pose, world  # noqa: E402

from hardware.sim.lidar import LidarModel, SimLidar  # noqa: E402
from hardware.sim.world import Box, Casualty  # noqa: E402
from skills.navigation import people_detection  # noqa: E402
from skills.navigation.body_classifier import BoostedTrees  # noqa: E402
from skills.navigation.body_shape import FEATURES  # noqa: E402
from skills.navigation.ground_plane import fit_ground_plane  # noqa: E402
from skills.navigation.scan_reference import NOMINAL, scan_reference  # noqa: E402

BOARD_XY = (5.0, -2.0)
SCENE = world(casualties=(Casualty("p", 6.0, 2.0, heading=0.4, posture="supine"),),
              obstacles=(Box(*BOARD_XY, 0.2, 1.2, 1.0, yaw=float(np.arctan2(BOARD_XY[1], BOARD_XY[0])), material="wood"),))


def _frames():
    """The scene as rendered, and with doubled range noise and reflectivity 3 r^1.5."""
    model = LidarModel()
    plain = SimLidar(SCENE, seed=3, model=model).scan(pose(), 0.0)
    noisy = SimLidar(SCENE, seed=3, model=dataclasses.replace(model, range_noise_m=2 * model.range_noise_m,
                                                              range_noise_per_m=2 * model.range_noise_per_m)).scan(pose(), 0.0)
    refl = noisy.reflectivity.astype(np.float64)
    return plain, dataclasses.replace(noisy, reflectivity=np.where(refl > 0, 3.0 * refl ** 1.5, 0.0).astype(np.float32))


def _reference(frame):
    xyz, r = np.asarray(frame.xyz), np.asarray(frame.range_m)
    valid = (r > 0.8) & (r < 20.0)
    plane = fit_ground_plane(xyz, valid, sample=1000)
    return scan_reference(r, np.asarray(frame.reflectivity), xyz @ plane.normal.astype(np.float32) + np.float32(plane.offset), valid)


def _board_features(frame) -> dict[str, float]:
    """The features of the piece nearest the board, as the detector measures them (every piece judged)."""
    constant = BoostedTrees(features=FEATURES, feature=np.zeros((0, 1), np.int64), threshold=np.zeros((0, 1)),
                            missing_left=np.zeros((0, 1), bool), left=np.zeros((0, 1), np.int64),
                            right=np.zeros((0, 1), np.int64), value=np.zeros((0, 1)), bias=0.0, depth=0)
    pieces = [c for c in people_detection.ClassicalPeopleDetector(classifier=constant).candidates(frame)[0] if c.features is not None]
    xy = [np.asarray(frame.xyz).reshape(-1, 3)[c.pixels, :2].mean(axis=0) for c in pieces]
    board = pieces[int(np.argmin([np.hypot(*(p - BOARD_XY)) for p in xy]))]
    assert np.hypot(*(xy[pieces.index(board)] - BOARD_XY)) < 0.3
    return dict(zip(FEATURES, board.features.vector()))


def test_the_scan_reference_measures_the_renderers_noise_and_texture() -> None:
    plain, changed = _frames()
    a, b = _reference(plain), _reference(changed)
    assert a.measured and b.measured
    assert a.texture == pytest.approx(0.06, rel=0.05)  # the own renderer textures each return by 6 %
    assert b.texture / a.texture == pytest.approx(1.5, rel=0.03)
    assert b.noise_scale / a.noise_scale == pytest.approx(2.0, rel=0.08)


def test_a_boards_scan_relative_features_do_not_move_with_the_renderer_while_absolute_ones_do(monkeypatch) -> None:
    plain, changed = _frames()
    rel_a, rel_b = _board_features(plain), _board_features(changed)
    monkeypatch.setattr(people_detection, "scan_reference", lambda *args, **kwargs: NOMINAL)
    abs_a, abs_b = _board_features(plain), _board_features(changed)
    # reflectivity spread in units of the scan's texture: the same to 5 %; against a fixed texture, 1.5 times
    assert rel_b["refl_spread_rel"] == pytest.approx(rel_a["refl_spread_rel"], rel=0.05)
    assert abs_b["refl_spread_rel"] / abs_a["refl_spread_rel"] == pytest.approx(1.5, rel=0.05)
    # a flat board's departure from a plane, log1p(rms / noise): within 0.1 in the scan's noise, up 0.25+ in nominal
    assert rel_b["surface_rms_rel"] == pytest.approx(rel_a["surface_rms_rel"], abs=0.1)
    assert abs_b["surface_rms_rel"] - abs_a["surface_rms_rel"] > 0.25
    # sharp bends of the range (kinks) over the board's pixels: noise makes none in the scan's units, 17 % nominally
    assert abs(rel_b["kinks_rel"] - rel_a["kinks_rel"]) < 0.01 and abs_b["kinks_rel"] - abs_a["kinks_rel"] > 0.1
    # the board's share on one plane: within 0.01 with the scan's tolerance; it falls with the nominal one
    assert rel_b["plane_share_rel"] == pytest.approx(rel_a["plane_share_rel"], abs=0.01)
    assert abs_a["plane_share_rel"] - abs_b["plane_share_rel"] > 0.025


def test_every_name_a_piece_can_leave_unmeasured_is_a_feature() -> None:
    """The unmeasured sets name features the vector holds (detect9's rename left two stale names there), and a
    piece with two beams on it has exactly those NaN: fill, outline, profile, head, flat_top and top_relief."""
    from skills.navigation.body_shape import SILHOUETTE, TOP, TOP_SHAPE, shape_features
    assert SILHOUETTE | TOP | TOP_SHAPE <= set(FEATURES)
    rows, cols = np.repeat([40, 41], 12), np.tile(np.arange(100, 112), 2)
    ground = np.column_stack([np.full(24, 8.0), np.linspace(-0.3, 0.3, 24), np.repeat([0.3, 0.35], 12)])
    f = shape_features(ground, rows, cols, np.full(24, 40.0), 8.0, False, 0.0062, np.full(24, 8.0))
    assert {n for n, v in zip(FEATURES, f.vector()) if np.isnan(v)} == {"fill", "outline", "profile", "head", "flat_top", "top_relief"}
