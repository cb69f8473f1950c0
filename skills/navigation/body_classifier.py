"""Boosted decision trees that score a range-image piece as a body or a look-alike, from its shape features.

A Gaussian likelihood over the features (what the detector used before) assumes each class is one
ellipsoid in feature space; look-alikes are not one class (a mattress, a rubble heap and a barrel differ
more among themselves than from a body), and the Gaussian extrapolates to confident scores on pieces
unlike anything it saw (a 9-point sliver). Shallow trees cut the feature space where the training data
says and stay flat beyond it. A feature the piece could not show (``ShapeFeatures.unmeasured``) is NaN
and each split sends it the way the training data with that feature missing went.

The trees are fitted by ``bench/detection_fit.py`` (scikit-learn's histogram gradient boosting, only at
fit time) and shipped as data, ``body_trees.json``; evaluating them here needs numpy alone.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DEFAULT_TREES = Path(__file__).resolve().with_name("body_trees.json")


@dataclass(frozen=True)
class BoostedTrees:
    """An additive model of binary trees on a feature vector: log-odds = ``bias`` + one leaf value per tree.

    Node arrays are trees x nodes: ``feature`` (-1 at a leaf), ``threshold`` (go left when the feature is
    at most this), ``missing_left`` (where NaN goes), ``left``/``right`` (child node ids) and ``value``
    (the leaf's contribution).
    """

    features: tuple[str, ...]
    feature: np.ndarray
    threshold: np.ndarray
    missing_left: np.ndarray
    left: np.ndarray
    right: np.ndarray
    value: np.ndarray
    bias: float
    depth: int

    def __post_init__(self) -> None:
        n_trees, n_nodes = self.feature.shape
        base = np.arange(n_trees)[:, None] * n_nodes
        object.__setattr__(self, "_flat", (self.feature.ravel(), self.threshold.ravel(), self.missing_left.ravel(),
                                           self.value.ravel(), (self.left + base).ravel(), (self.right + base).ravel()))

    def log_odds(self, x: np.ndarray) -> np.ndarray:
        """Log-odds of body against look-alike for each row of ``x`` (n x features, NaN where unmeasured)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.shape[1] != len(self.features):
            raise ValueError(f"expected {len(self.features)} features ({', '.join(self.features)}), got {x.shape[1]}")
        n_trees, n_nodes = self.feature.shape
        # flat node ids (tree * n_nodes + node): one gather per step instead of two-dimensional indexing
        at = np.broadcast_to(np.arange(n_trees) * n_nodes, (x.shape[0], n_trees)).copy()
        feature, threshold, missing_left, value, left, right = self._flat
        xf = x.ravel()
        offset = (np.arange(x.shape[0]) * x.shape[1])[:, None]
        for _ in range(self.depth):
            f = feature[at]
            v = xf[offset + np.maximum(f, 0)]
            go_left = np.where(np.isnan(v), missing_left[at], v <= threshold[at])
            at = np.where(f >= 0, np.where(go_left, left[at], right[at]), at)
        return self.bias + value[at].sum(axis=1)

    def to_json(self) -> dict:
        """The JSON form (``load`` reads it back)."""
        return {"features": list(self.features), "bias": self.bias, "depth": self.depth,
                "feature": self.feature.tolist(), "threshold": np.round(self.threshold, 7).tolist(),
                "missing_left": self.missing_left.astype(int).tolist(), "left": self.left.tolist(),
                "right": self.right.tolist(), "value": np.round(self.value, 7).tolist()}

    @staticmethod
    def from_json(d: dict) -> "BoostedTrees":
        """A model from its JSON form."""
        return BoostedTrees(features=tuple(d["features"]), feature=np.asarray(d["feature"], dtype=np.int64),
                            threshold=np.asarray(d["threshold"], dtype=float),
                            missing_left=np.asarray(d["missing_left"], dtype=bool), left=np.asarray(d["left"], dtype=np.int64),
                            right=np.asarray(d["right"], dtype=np.int64), value=np.asarray(d["value"], dtype=float),
                            bias=float(d["bias"]), depth=int(d["depth"]))

    @staticmethod
    def load(path: Path = DEFAULT_TREES) -> "BoostedTrees":
        """Read a model written by ``bench/detection_fit.py``; a clear error if the file is missing or wrong."""
        try:
            doc = json.loads(Path(path).read_text())
            return BoostedTrees.from_json(doc)
        except FileNotFoundError:
            raise FileNotFoundError(f"body classifier {path} is missing: run python bench/detection_fit.py --write") from None
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"body classifier {path} is not a model written by bench/detection_fit.py: {exc}") from None
