"""Leave-one-generator-out cross-validation of the body classifier (bench/generator_cv.py) and the fit's
feature drops (bench/detection_fit.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"
sys.path.insert(0, str(BENCH))

from generator_cv import (FitSettings, generator_of, leave_one_generator_out, piece_weights,  # noqa: E402
                          summary, table)

from bench import detection_fit as fit  # noqa: E402


def test_scene_keys_name_their_generator() -> None:
    """Own-renderer keys are negative, the training draw's seeds 300000+, the varied draw's 920000+."""
    assert list(generator_of(np.array([-1, -240, 300_000, 300_319, 920_000, 920_319]))) == \
        ["own", "own", "ood", "ood", "variety", "variety"]


def test_balanced_weights_give_every_generator_the_same_total() -> None:
    """Balanced: each generator's pieces sum to a third of the pieces (to 1e-9) whatever their counts; main's
    weighting counts the own renderer 1.5 times."""
    gen = np.array(["ood"] * 10 + ["variety"] * 60 + ["own"] * 5)
    w = piece_weights(gen, "balanced")
    for g in ("ood", "variety", "own"):
        assert w[gen == g].sum() == pytest.approx(len(gen) / 3, abs=1e-9)
    assert set(piece_weights(gen, "own_1.5")[gen == "own"]) == {1.5}
    assert set(piece_weights(gen, "own_1.5")[gen != "own"]) == {1.0}
    with pytest.raises(ValueError, match="unknown weighting"):
        piece_weights(gen, "equal")


def test_porous_draw_is_weighted_on_top_of_its_generator() -> None:
    """The porous varied draw (keys 950000+) is the variety generator's, its pieces weighted by porous_weight
    times their generator weight; main's settings weigh it like the rest."""
    keys = np.array([-1, 300_000, 920_000, 950_000, 950_239])
    assert list(generator_of(keys)) == ["own", "ood", "variety", "variety", "variety"]
    quarter = FitSettings(trees={}, porous_weight=0.25)
    assert list(quarter.weights(keys)) == [1.5, 1.0, 1.0, 0.25, 0.25]
    assert list(FitSettings(trees={}).weights(keys)) == [1.5, 1.0, 1.0, 1.0, 1.0]
    assert "porous draw x0.25" in quarter.describe() and "porous" not in FitSettings(trees={}).describe()
    assert fit.SETTINGS.porous_weight == 0.25 and fit.MAIN_SETTINGS.porous_weight == 1.0


class _Threshold:
    """A fitted 'model' that scores feature 0 against the midpoint of the training bodies and look-alikes."""

    def __init__(self, x, y):
        self.cut = 0.5 * (x[y == 1, 0].mean() + x[y == 0, 0].mean())

    def log_odds(self, x):
        return x[:, 0] - self.cut


def test_each_generator_is_scored_by_a_model_that_never_saw_it() -> None:
    """Bodies at +2 and look-alikes at -2 on a feature, the own renderer's shifted up by 3: held out, it is
    judged by a cut learnt on the other two (0), so every look-alike of it passes (false-alarm rate 1.0) and
    every body; the other two, each judged by a cut of 1.5 learnt with the shifted generator, keep all
    bodies (2 - 1.5 >= 0.25) and no look-alike."""
    keys = np.repeat([300_000, 920_000, -1], 40)
    y = np.tile(np.repeat([1, 0], 20), 3)
    x = np.where(y == 1, 2.0, -2.0)[:, None] + np.where(keys == -1, 3.0, 0.0)[:, None]
    seen = []

    def fit(xt, yt, weight, settings):
        seen.append(len(yt))
        return _Threshold(xt, yt)

    rows = leave_one_generator_out(fit, x, y, keys, FitSettings(trees={}))
    assert seen == [80, 80, 80]
    by = {r.generator: r for r in rows}
    assert (by["own"].hit, by["own"].false_alarm, by["own"].error) == (1.0, 1.0, 0.5)
    for g in ("ood", "variety"):
        assert (by[g].hit, by[g].false_alarm, by[g].error) == (1.0, 0.0, 0.0)
    assert summary(rows) == pytest.approx((1 / 6, 0.5), abs=1e-12)
    lines = table({"a": rows, "b": rows})
    assert len(lines) == 6 and lines[3].split()[:2] == ["own", "20/20"] and "1.000 / 1.000 / 0.500" in lines[3]


def test_a_dropped_feature_is_never_split_on_and_the_trees_read_the_whole_vector() -> None:
    """Trees fitted with beam_gap dropped, on pieces whose label is beam_gap alone plus a weak second feature,
    have no node on beam_gap; the kept features keep their FEATURES index, so the model scores full vectors."""
    pytest.importorskip("sklearn")
    from skills.navigation.body_shape import FEATURES
    rng = np.random.default_rng(1)
    n = 400
    x = rng.normal(size=(n, len(FEATURES)))
    j, k = FEATURES.index("beam_gap"), FEATURES.index("profile")
    y = (x[:, j] + 0.3 * x[:, k] > 0).astype(int)
    trees = {"max_iter": 20, "learning_rate": 0.1, "max_leaf_nodes": 4, "min_samples_leaf": 10}
    full = fit.fit_trees(x, y, None, FitSettings(trees=trees))
    dropped = fit.fit_trees(x, y, None, FitSettings(trees=trees, dropped=frozenset({"beam_gap"})))
    assert j in set(full.feature.ravel()) and j not in set(dropped.feature.ravel())
    assert k in set(dropped.feature.ravel())
    assert dropped.log_odds(x).shape == (n,)
    # the dropped model can only follow profile: it separates the classes far worse than the full one
    acc_full = np.mean((full.log_odds(x) > 0) == y)
    acc_dropped = np.mean((dropped.log_odds(x) > 0) == y)
    assert acc_full > 0.9 and acc_dropped < 0.8
    with pytest.raises(ValueError, match="does not measure"):
        fit.fit_trees(x, y, None, FitSettings(trees=trees, dropped=frozenset({"colour"})))
