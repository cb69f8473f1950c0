"""The ``hardrock`` dev family (resp18): dev's rocking motion under hard imaging, with its own seeds."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

from respiration_dev.clips import FAMILIES, HARD_ROCK_SEED_BASE, DevScene, dev_set  # noqa: E402


def test_hardrock_is_appended_with_its_own_seeds_and_sizes() -> None:
    assert FAMILIES[-2:] == ("hardstill", "hardrock")
    clips = dev_set(8)
    rock = [c for c in clips if c.family == "hardrock"]
    assert [c.seed for c in rock] == list(range(HARD_ROCK_SEED_BASE, HARD_ROCK_SEED_BASE + 8))
    assert clips[-8:] == rock  # the other families' clips come first, as before it was added
    assert all(160 <= c.width <= 720 and 12.0 <= c.fps <= 60.0 and 10.0 <= c.duration_s <= 60.0 for c in rock)
    assert (rock[0].width, rock[0].height, rock[0].fps) == (593, 420, 15.0)
    assert rock[0].duration_s == pytest.approx(36.2, abs=0.05)


def test_hardrock_rocks_under_hard_imaging_without_mains_flicker() -> None:
    scenes = [DevScene(c) for c in dev_set(8)[-8:]]  # mains flicker is resp17's: none of the 8 has it
    assert all("flicker" not in s.conditions and s.camera.flicker == 0.0 for s in scenes)
    assert sum(len(s.conditions) for s in scenes) == 28  # 2-4 conditions each (3, 4, 4, 4, 4, 3, 3, 3)
    scene = scenes[0]  # 593 x 420, dark, JPEG, a plain shirt
    assert scene.conditions == {"dark", "jpeg", "plain"} and scene.camera.flicker == 0.0
    assert scene.motion["kind"] == "rocking" and 60.0 * scene.motion["f"] == pytest.approx(52.5, abs=0.1)
    assert 7.0 <= scene.rate_bpm <= 38.0 and scene.observer_snr == pytest.approx(958.0, rel=0.01)
    dx, _, _ = scene.rigid(1.0)
    assert abs(dx) > 1.0  # the body is displaced by the rocking (4-10 px at 160 px width, x 3.7 here)
