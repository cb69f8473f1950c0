"""Fit the body classifier of the classical people detector and write ``skills/navigation/body_trees.json``.

Training data, and nothing else: a TRAINING draw of the out-of-family generator (``hardware.sim.ood_lidar``),
320 scenes with seeds from 300000 (people out to 18 m, beyond the 15 m evaluated; half of them at night; the last 80 seen by a sensor mounted 1.1-2.0 m up,
as on the real OS-1 recording, the others at the generator's default 0.45-1.1 m); 320 scenes of its varied
draw (``ood_lidar.variety``: a sensor of its own per scene, 32-128 beams, 512-2048 columns, 22-90 degree
field, 0.4-2.0 m mount, tilt, slopes and mounds, vegetation, furniture, fences, containers) with seeds from
920000, apart from the dev set of ``bench/detection_dev.py`` (910000+); 240 more of the varied draw with porous
plants (``ood_lidar.foliage``: shrubs, tall grass, hedges, saplings a beam may pass through) in 70 % of them,
seeds from 950000 (the other draws' vegetation is closed solids, so see-through foliage was never a look-alike
in training; detect13); plus 240 scenes of the project's own
renderer drawn from seeds its evaluation bench does not use. Frozen sets A ("before") and B
("after") and the dev set are never fitted on, neither is anything chosen by looking at them: the script reads only their
seeds from the manifest and refuses to run if any training seed is one of them.
A piece is a body if most of its pixels are one person's and it holds at least half of that person's pixels;
a look-alike if most of its pixels are not a person's; fragments of a person are left out (``piece_label``). The
same rule labels all three generators: the own renderer's pixel owners are found by drawing its scan again without
each casualty (``own_owner``). Before detect11 its pieces were labelled by distance instead (a body if the piece's
centre was within 0.6 m of a hip): 26 fragments of bodies were labelled bodies and 12 look-alikes (1 of 1381 pieces
was a whole body labelled a look-alike), and the trees learnt the own renderer's bodies from its fragments too. The model is
gradient-boosted trees (scikit-learn's ``HistGradientBoostingClassifier``, needed only here: ``pip install
".[fit]"``) on the features of ``body_shape``, NaN where a piece could not show one. Prints 5-fold (by scene)
cross-validated hit and false-alarm rates at a few log-odds thresholds, then writes the model. With
``--by-generator``, first the leave-one-generator-out table (``generator_cv``: fitted on two generators, scored
on the third, main's settings beside ``SETTINGS``), the proxy for a renderer never seen by which ``SETTINGS``
were chosen; ``--main-settings`` fits and writes with main's settings instead (a refit to compare against).
Run: ``python bench/detection_fit.py [--write] [--by-generator] [--main-settings] [--jobs 2] [--dump FILE | --load FILE]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from detection_eval import MANIFEST, random_scene  # noqa: E402
from generator_cv import OPERATING_LOG_ODDS, POROUS_FROM, FitSettings, leave_one_generator_out, table  # noqa: E402
from hardware.frames import LidarFrame  # noqa: E402
from hardware.sim.lidar import SimLidar  # noqa: E402
from hardware.sim.ood_lidar.frozen import read_manifest  # noqa: E402
from hardware.sim.ood_lidar.scenes import OodScene, SceneSpec, render_scene  # noqa: E402
from hardware.sim.ood_lidar.variety import VariedSpec, render_varied  # noqa: E402
from hardware.sim.world import World  # noqa: E402
from skills.navigation.body_classifier import DEFAULT_TREES, BoostedTrees  # noqa: E402
from skills.navigation.body_shape import FEATURES  # noqa: E402
from skills.navigation.people_detection import ClassicalPeopleDetector  # noqa: E402

OUT = DEFAULT_TREES
# 240 own-renderer scenes (main weighted them 1.5, the same total weight as 120 at 3.0, the earlier draw): with
# 120, only three lying bodies of the own renderer were measured at 14-15 m with two or three beams on them,
# against 13 look-alikes, and a lying body at 15 m scored below the threshold; 240 draw twice as many such bodies.
OWN_SCENES, OWN_SEED = 240, 4242
TRAIN_SCENES, TRAIN_SEED, TRAIN_HIGH = 320, 300_000, 80
VARIED_SCENES, VARIED_SEED = 320, 920_000
POROUS_SCENES, POROUS_SEED, POROUS_SHARE = 240, POROUS_FROM, 0.7
DEV_SEEDS = range(910_000, 920_000)  # bench/detection_dev.py's dev set lives here
# main's settings until detect8: chosen by 5-fold by-scene cross-validation (fewer, shallower, more regularised
# trees, 150 x 6 leaves, 40 a leaf, did worse there: 376 against 341 pieces missed or kept wrongly).
MAIN_SETTINGS = FitSettings(trees={"max_iter": 200, "learning_rate": 0.08, "max_leaf_nodes": 8, "min_samples_leaf": 15,
                                   "l2_regularization": 1.0})
# Chosen by leave-one-generator-out cross-validation (``--by-generator``: mean balanced error over the three
# held-out generators 0.230 -> 0.208, worst 0.441 -> 0.436): beam_gap names the sensor more than it measures the
# piece (the plain out-of-family draw has one 128-beam sensor, so trees that learnt it there misjudged the varied
# draw's coarse sensors: that draw's held-out false alarms 0.355 -> 0.126), and the other features are already
# measured against the sensor's own beam spacing; range stays (dropping it did not help). Tried and not kept, as
# they moved the held-out error by under 0.006 or cost the dev set more than refit noise: dropping refl_spread
# (held out 0.220, but dev precision 0.859 -> 0.820), monotonic directions on plane_share, flat_top, outline,
# profile and top_relief, every generator weighted alike, and capacity (100-400 trees, 4-16 leaves, 15-150 a
# leaf, l2 1-10).
# detect9: refl_spread, surface_rms, kinks and plane_share replaced by scan-relative versions (``scan_reference``:
# the spread in units of the ground's own texture, the surface statistics in units of the scan's own range noise)
# and refl dropped; on the same pieces, left one generator out, mean / worst balanced error 0.208 / 0.436 ->
# 0.195 / 0.397. Tried on those pieces: refl against the ground's (0.195 / 0.398 with it; dev recall 0.841, precision
# 0.864 against 0.847 / 0.889 without), the absolute features kept beside the relative ones or only some replaced
# (0.185-0.208 mean, 0.397-0.435 worst: where two training generators share a texture the trees cannot tell the
# absolute from the relative one, so keeping both tests nothing), a noise-corrected residual in metres for
# surface_rms (0.197 / 0.398). With the relative features, 400 trees rather than 200: 0.195 / 0.397 -> 0.191 / 0.393.
# detect13: the varied draw with porous plants counts a quarter (its 240 scenes weigh as 60). At full weight its
# 2920 look-alikes (2.8 times as many bodies, against 2.3 in the other draws) pulled every body's score down:
# dev-porous recall 0.883 -> 0.860 with main's settings, 0.868 at half weight, 0.879 at a quarter (precision 0.654
# -> 0.841, 0.816, 0.793); the old dev set's recall 0.862, 0.873, 0.868 against main's 0.873.
SETTINGS = FitSettings(trees={**MAIN_SETTINGS.trees, "max_iter": 400}, dropped=frozenset({"beam_gap"}), porous_weight=0.25)
HIGH_MOUNT_M = (1.1, 2.0)
# People are placed out to 18 m in every training draw, beyond the 2-15 m the benches evaluate: drawn only to
# 15 m, no body piece measured further than ~14.9 m while look-alikes went on to 18, so the trees learnt that
# range alone means look-alike near 15 m (a lying body at 15 m, two beams on it, scored -0.9).
PERSON_RANGE_M = (2.0, 18.0)


def training_specs() -> list[SceneSpec]:
    """The out-of-family training draw: seeds TRAIN_SEED.., alternate day and night, the last TRAIN_HIGH high-mounted."""
    return [SceneSpec(seed=TRAIN_SEED + i, night=bool(i % 2), person_range_m=PERSON_RANGE_M,
                      **({"sensor_height_m": HIGH_MOUNT_M} if i >= TRAIN_SCENES - TRAIN_HIGH else {}))
            for i in range(TRAIN_SCENES)]


def varied_specs() -> list[VariedSpec]:
    """The varied training draw: seeds VARIED_SEED.., alternate day and night."""
    return [VariedSpec(seed=VARIED_SEED + i, night=bool(i % 2), person_range_m=PERSON_RANGE_M) for i in range(VARIED_SCENES)]


def porous_specs() -> list[VariedSpec]:
    """The varied draw with porous plants: seeds POROUS_SEED.., alternate day and night."""
    return [VariedSpec(seed=POROUS_SEED + i, night=bool(i % 2), person_range_m=PERSON_RANGE_M, porous_share=POROUS_SHARE)
            for i in range(POROUS_SCENES)]


def refuse_frozen_seeds(specs: list[SceneSpec]) -> None:
    """Exit with a clear message if any training seed belongs to a frozen evaluation set."""
    frozen = {name: {s.seed for s in fs.specs} for name, fs in read_manifest(MANIFEST).items()}
    frozen["dev"] = set(DEV_SEEDS)
    for name, seeds in frozen.items():
        clash = sorted(seeds & {s.seed for s in specs})
        if clash:
            raise SystemExit(f"detection_fit: training seeds {clash[:5]}{'...' if len(clash) > 5 else ''} are in frozen "
                             f"set {name}; frozen sets are never fitted on")


def _pieces(detector: ClassicalPeopleDetector, frame):
    found = detector.candidates(frame)
    if isinstance(found, str):
        return [], None
    candidates, plane, _ = found
    return [c for c in candidates if c.envelope is not None and c.features is not None], plane


def _detector() -> ClassicalPeopleDetector:
    """A detector whose verdicts do not matter (features only): a constant model, so every part is judged."""
    constant = BoostedTrees(features=FEATURES, feature=np.zeros((0, 1), np.int64), threshold=np.zeros((0, 1)),
                            missing_left=np.zeros((0, 1), bool), left=np.zeros((0, 1), np.int64),
                            right=np.zeros((0, 1), np.int64), value=np.zeros((0, 1)), bias=0.0, depth=0)
    return ClassicalPeopleDetector(classifier=constant)


def _ood_rows(spec: SceneSpec | VariedSpec) -> list[tuple[int, np.ndarray, int]]:
    """Labelled pieces of one out-of-family training scene (of the plain or the varied draw)."""
    scene: OodScene = render_varied(spec) if isinstance(spec, VariedSpec) else render_scene(spec)
    owner, n_people = scene.owner.reshape(-1), len(scene.people)
    return [(spec.seed, c.features.vector(), label) for c in _pieces(_detector(), scene.frame)[0]
            if (label := piece_label(owner, n_people, c.pixels)) is not None]


def piece_label(owner: np.ndarray, n_people: int, pixels: np.ndarray) -> int | None:
    """1 if the piece's ``pixels`` are mostly one person's (``owner``: each pixel's owner, people 0 to
    ``n_people`` - 1) and it holds at least half of that person's pixels; 0 if its commonest owner is no person;
    None for a fragment of a person (left out)."""
    ids, counts = np.unique(owner[pixels], return_counts=True)
    top = ids[np.argmax(counts)]
    if not 0 <= top < n_people:
        return 0
    if counts.max() < 0.5 * np.sum(owner == top) or counts.max() < 0.6 * pixels.size:
        return None
    return 1


def own_owner(world: World, pose: np.ndarray, seed: int, stamp: float, frame: LidarFrame) -> np.ndarray:
    """Each pixel's casualty in an own-renderer ``frame`` (-1 for none): the scan drawn again without that
    casualty (same seed and stamp, so the same noise draws) differs from the frame exactly where its body was."""
    r = np.asarray(frame.range_m).reshape(-1)
    owner = np.full(r.size, -1)
    for k in range(len(world.casualties)):
        rest = replace(world, casualties=world.casualties[:k] + world.casualties[k + 1:])
        owner[np.abs(SimLidar(rest, seed=seed).scan(pose, stamp).range_m.reshape(-1) - r) > 1e-4] = k
    return owner


def _own_rows(job: tuple) -> list[tuple[int, np.ndarray, int]]:
    """Labelled pieces of one scene of the project's own renderer, by the out-of-family draws' rule (``piece_label``)."""
    i, world, pose = job
    frame = SimLidar(world, seed=5000 + i).scan(pose, float(i))
    owner = own_owner(world, pose, 5000 + i, float(i), frame)
    return [(-1 - i, c.features.vector(), label) for c in _pieces(_detector(), frame)[0]
            if (label := piece_label(owner, len(world.casualties), c.pixels)) is not None]


def collect(jobs: int = 1) -> list[tuple[int, np.ndarray, int]]:
    """(scene key, feature vector, label) for every labelled piece; ``jobs`` worker processes (same rows)."""
    specs = training_specs() + varied_specs() + porous_specs()
    refuse_frozen_seeds(specs)
    rng = np.random.default_rng(OWN_SEED)
    own = [(i, *random_scene(rng, night=bool(i % 2), max_range_m=PERSON_RANGE_M[1])) for i in range(OWN_SCENES)]
    if jobs <= 1:
        per_scene = list(map(_ood_rows, specs)) + list(map(_own_rows, own))
    else:
        import multiprocessing
        with multiprocessing.get_context("fork").Pool(jobs) as pool:
            per_scene = pool.map(_ood_rows, specs, chunksize=4) + pool.map(_own_rows, own, chunksize=4)
    return [row for rows in per_scene for row in rows]


def fit_trees(x: np.ndarray, y: np.ndarray, weight: np.ndarray | None = None,
              settings: FitSettings = SETTINGS) -> BoostedTrees:
    """Boosted trees on features ``x`` (n x d, NaN = unmeasured) labelled ``y`` (1 body, 0 look-alike), rows
    weighted by ``weight``, fitted as ``settings`` say; the trees read the whole ``FEATURES`` vector (a dropped
    feature is never split on)."""
    from sklearn.ensemble import HistGradientBoostingClassifier
    unknown = (set(settings.dropped) | set(settings.monotonic)) - set(FEATURES)
    if unknown:
        raise ValueError(f"settings name features body_shape does not measure: {sorted(unknown)}")
    kept = np.array([i for i, n in enumerate(FEATURES) if n not in settings.dropped])
    mono = [settings.monotonic.get(FEATURES[i], 0) for i in kept]
    model = HistGradientBoostingClassifier(random_state=0, early_stopping=False, monotonic_cst=mono if any(mono) else None,
                                           **settings.trees).fit(x[:, kept], y, sample_weight=weight)
    trees = [p[0].nodes for p in model._predictors]
    n = max(t.shape[0] for t in trees)

    def pad(field: str, fill, dtype) -> np.ndarray:
        out = np.full((len(trees), n), fill, dtype=dtype)
        for i, t in enumerate(trees):
            out[i, :t.shape[0]] = t[field]
        return out
    leaf = pad("is_leaf", 1, np.int64).astype(bool)
    feature = np.where(leaf, -1, kept[pad("feature_idx", 0, np.int64)])
    return BoostedTrees(features=FEATURES, feature=feature, threshold=np.where(leaf, 0.0, pad("num_threshold", 0.0, float)),
                        missing_left=pad("missing_go_to_left", 0, np.int64).astype(bool) & ~leaf,
                        left=np.where(leaf, 0, pad("left", 0, np.int64)), right=np.where(leaf, 0, pad("right", 0, np.int64)),
                        value=np.where(leaf, pad("value", 0.0, float), 0.0), bias=float(np.ravel(model._baseline_prediction)[0]),
                        depth=int(max(t["depth"].max() for t in trees)) + 1)


def _rows(args) -> list[tuple[int, np.ndarray, int]]:
    if args.load:
        import pickle
        return pickle.loads(Path(args.load).read_bytes())
    rows = collect(args.jobs)
    if args.dump:
        import pickle
        Path(args.dump).write_bytes(pickle.dumps(rows))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"write {OUT.name}")
    parser.add_argument("--dump", help="also save the labelled features (pickle) to this file")
    parser.add_argument("--load", help="fit on labelled features saved by --dump instead of collecting them")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes for rendering and measuring the scenes")
    parser.add_argument("--main-settings", action="store_true", help="fit (and write) with main's settings, not SETTINGS")
    parser.add_argument("--by-generator", action="store_true",
                        help="print leave-one-generator-out hit / false-alarm rates, main's settings beside SETTINGS")
    args = parser.parse_args(argv)
    rows = _rows(args)
    keys = np.array([r[0] for r in rows])
    x = np.array([r[1] for r in rows])
    y = np.array([r[2] for r in rows])
    settings = MAIN_SETTINGS if args.main_settings else SETTINGS
    print(f"settings: {settings.describe()}")
    if args.by_generator:
        print(f"leave one generator out: fitted on the other two, at log-odds >= {OPERATING_LOG_ODDS:+.2f}; "
              f"err = (miss rate + false-alarm rate) / 2")
        columns = {"main": leave_one_generator_out(fit_trees, x, y, keys, MAIN_SETTINGS)}
        if SETTINGS != MAIN_SETTINGS:
            columns["chosen"] = leave_one_generator_out(fit_trees, x, y, keys, SETTINGS)
        print("\n".join(table(columns)))
    weight = settings.weights(keys)
    folds = np.array_split(np.random.default_rng(0).permutation(np.unique(keys)), 5)
    score = np.zeros(len(y))
    for f in folds:
        test = np.isin(keys, f)
        score[test] = fit_trees(x[~test], y[~test], weight[~test], settings).log_odds(x[test])
    print(f"{int(y.sum())} bodies, {int((1 - y).sum())} look-alikes; cross-validated by scene")
    for t in (-1.0, 0.0, 1.0, 2.0):
        print(f"  log-odds >= {t:+.0f}: bodies kept {np.mean(score[y == 1] >= t):.3f}, look-alikes kept {np.mean(score[y == 0] >= t):.3f}")
    grid = np.arange(-2.0, 2.01, 0.25)
    cost = [int(np.sum(score[y == 1] < t) + np.sum(score[y == 0] >= t)) for t in grid]
    print(f"  fewest missed bodies + kept look-alikes (cross-validated): log-odds >= {grid[int(np.argmin(cost))]:+.2f} "
          f"({min(cost)} pieces); the detector's min_log_odds is set from this")
    blind = np.isnan(x[:, list(FEATURES).index("fill")])
    cost = [int(np.sum(score[blind & (y == 1)] < t) + np.sum(score[blind & (y == 0)] >= t)) for t in grid]
    print(f"  the same over the {int(blind.sum())} pieces whose silhouette was not measured: log-odds >= "
          f"{grid[int(np.argmin(cost))]:+.2f} ({min(cost)} pieces); min_log_odds_unmeasured is set from this")
    print(f"  look-alike pieces at log-odds >= 2 (the detector's confident_log_odds): {np.mean(score[y == 0] >= 2.0):.4f}")
    model = fit_trees(x, y, weight, settings)
    if args.write:
        doc = {"about": f"written by python bench/detection_fit.py --write: boosted trees ({settings.describe()}) on "
                        f"{TRAIN_SCENES} out-of-family training scenes (seeds {TRAIN_SEED}+, {TRAIN_HIGH} with the sensor "
                        f"{HIGH_MOUNT_M[0]}-{HIGH_MOUNT_M[1]} m up), {VARIED_SCENES} of its varied draw (seeds {VARIED_SEED}+), "
                        f"{POROUS_SCENES} of it with porous plants (seeds {POROUS_SEED}+) "
                        f"and {OWN_SCENES} scenes of the project's own renderer; "
                        f"never frozen set A or B nor the dev set", **model.to_json()}
        OUT.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
        print(f"wrote {OUT} ({OUT.stat().st_size // 1024} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
