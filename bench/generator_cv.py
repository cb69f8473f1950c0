"""Leave-one-generator-out cross-validation of the body classifier: the proxy for a renderer never seen.

The classifier is fitted on three generators (the out-of-family training draw, its varied draw and the
project's own renderer) and judged on a fourth (frozen sets C and D) it must never be tuned on. Folds by
scene measure how well the trees fit the renderers they were trained on; they do not say how they do on a
renderer whose pieces look different. Training on two generators and scoring the third does: the held-out
hit and false-alarm rates at the detector's operating threshold are what a new renderer would see, without
looking at one. ``FitSettings`` holds what such a comparison chooses (tree capacity, which features the
trees may split on, monotonic directions, how the generators are weighted).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GENERATORS: tuple[str, ...] = ("ood", "variety", "own")
OPERATING_LOG_ODDS = 0.25  # ClassicalPeopleDetector's min_log_odds
POROUS_FROM = 950_000  # scene keys of the varied draw with porous plants (``bench/detection_fit.py``) start here


@dataclass(frozen=True)
class FitSettings:
    """How the trees are fitted: ``trees`` (HistGradientBoostingClassifier's capacity and regularisation),
    ``dropped`` (features the trees may not split on: they stay in the vector, unused), ``monotonic``
    (feature -> +1 if more of it can only make a body likelier, -1 if only less likely), and ``weighting``:
    "own_1.5" counts the own renderer's pieces 1.5 times, the others once; "balanced" gives every generator
    the same total weight, so none dominates by its number of pieces; ``porous_weight`` multiplies the
    weight of every piece of the varied draw with porous plants (keys from ``POROUS_FROM``)."""

    trees: dict
    dropped: frozenset = frozenset()
    monotonic: dict = field(default_factory=dict)
    weighting: str = "own_1.5"
    porous_weight: float = 1.0

    def describe(self) -> str:
        """One line for tables and the model file's ``about``."""
        mono = ", ".join(f"{k} {v:+d}" for k, v in sorted(self.monotonic.items())) or "none"
        porous = f"; porous draw x{self.porous_weight:g}" if self.porous_weight != 1.0 else ""
        return (f"trees {self.trees}; dropped {sorted(self.dropped) or 'none'}; monotonic {mono}; "
                f"weighting {self.weighting}{porous}")

    def weights(self, keys: np.ndarray) -> np.ndarray:
        """Per-piece training weights of the pieces with scene ``keys``."""
        keys = np.asarray(keys)
        return piece_weights(generator_of(keys), self.weighting) * np.where(keys >= POROUS_FROM, self.porous_weight, 1.0)


def generator_of(keys: np.ndarray) -> np.ndarray:
    """The generator of each piece from its scene key: own renderer scenes have negative keys, the
    out-of-family training draw seeds 300000+, its varied draws 920000+ and 950000+ (``bench/detection_fit.py``)."""
    keys = np.asarray(keys)
    return np.where(keys < 0, "own", np.where(keys >= 900_000, "variety", "ood"))


def piece_weights(generators: np.ndarray, weighting: str) -> np.ndarray:
    """Per-piece training weights (see ``FitSettings.weighting``), mean 1 over the pieces given."""
    if weighting == "own_1.5":
        return np.where(generators == "own", 1.5, 1.0)
    if weighting == "balanced":
        names, counts = np.unique(generators, return_counts=True)
        per = dict(zip(names, len(generators) / (len(names) * counts)))
        return np.array([per[g] for g in generators])
    raise ValueError(f"unknown weighting {weighting!r}: own_1.5 or balanced")


@dataclass(frozen=True)
class HeldOut:
    """One held-out generator's pieces scored by trees fitted on the other two."""

    generator: str
    bodies: int
    lookalikes: int
    hit: float  # share of bodies at or above the operating threshold
    false_alarm: float  # share of look-alikes at or above it

    @property
    def error(self) -> float:
        """Balanced error: the mean of the miss rate and the false-alarm rate."""
        return 0.5 * ((1.0 - self.hit) + self.false_alarm)


def leave_one_generator_out(fit, x: np.ndarray, y: np.ndarray, keys: np.ndarray, settings: FitSettings,
                            threshold: float = OPERATING_LOG_ODDS) -> list[HeldOut]:
    """For each generator, fit ``fit(x, y, weight, settings)`` (a model with ``log_odds``) on the other two
    and score it; weights are computed on the training pieces only."""
    gen = generator_of(keys)
    out = []
    for g in GENERATORS:
        test = gen == g
        weight = settings.weights(keys[~test])
        score = fit(x[~test], y[~test], weight, settings).log_odds(x[test])
        yt = y[test]
        out.append(HeldOut(g, int(yt.sum()), int((1 - yt).sum()), float(np.mean(score[yt == 1] >= threshold)),
                           float(np.mean(score[yt == 0] >= threshold))))
    return out


def summary(rows: list[HeldOut]) -> tuple[float, float]:
    """(mean, worst) balanced error over the held-out generators."""
    errors = [r.error for r in rows]
    return float(np.mean(errors)), float(np.max(errors))


def table(columns: dict[str, list[HeldOut]]) -> list[str]:
    """Held-out hit / false-alarm rates per generator, one column per named setting, then mean and worst error."""
    names = list(columns)
    lines = [f"{'held out':<10}{'pieces (bodies/look-alikes)':>28}" + "".join(f"{n + ' hit / FA / err':>30}" for n in names)]
    for i, g in enumerate(GENERATORS):
        first = columns[names[0]][i]
        lines.append(f"{g:<10}{f'{first.bodies}/{first.lookalikes}':>28}" +
                     "".join(f"{f'{c[i].hit:.3f} / {c[i].false_alarm:.3f} / {c[i].error:.3f}':>30}" for c in columns.values()))
    lines.append(f"{'mean err':<10}{'':>28}" + "".join(f"{summary(c)[0]:>30.3f}" for c in columns.values()))
    lines.append(f"{'worst err':<10}{'':>28}" + "".join(f"{summary(c)[1]:>30.3f}" for c in columns.values()))
    return lines
