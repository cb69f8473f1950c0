"""Evaluate the amputation pipeline on generated multi-view captures and print a table.

Each case draws a casualty (posture, heading, stature, none / one / two amputations above or below the
elbow or knee), a capture (8-24 views on a circle of 2-3 m (the mission's polygon) at 0.6-1.6 m height (a Spot arm or gimbal), or a one-sided arc of
90-150 deg centred on the casualty's left or right), a simulated keypoint model with 10-30 % confident
outliers, camera-pose noise (up to 0.5 deg, 2 cm per view, ARKit-like), and a convention: OpenCV poses through
``AmputationSkill.analyse`` or ARKit poses (y-up world) through the CLI's VIEWS.json parser.

Scoring: a full-circle case is exact when all four limbs match the truth; a one-sided case is exact when
no limb gets a wrong verdict (``not_testable`` is right for a side the robot never saw). A false amputation
is an intact limb called ``amputation``. Targets: >= 98 % exact, zero false amputations.

``unseen`` counts the full-circle cases where some joint of a limb is truly seen (a confident detection
whose ray passes within 8 cm of it) in fewer than three views: no estimator can test that limb, so
``exact if seen`` also takes ``not_testable`` as right for it. The gap between the two columns is what the
views could not show; the gap to 100 % in the second is the estimator's own.

``--views``, ``--radius``, ``--height``, ``--outliers`` and ``--pose-noise`` move the capture away from the
mission's (:class:`Capture`); the default draws are unchanged, so a seed gives the same cases as before.

The last line says what the sample can tell: a 95 % interval for the exact share and a 95 % upper bound on
the false-amputation rate.

``--sets A,B`` (the default) then prints the same figures for these cases and for the frozen out-of-family
sets (``bench/offfamily/multiview_sets.py``: a generator written apart from the simulator) side by side;
``--sets none`` skips them, and the thesis' literal ratios (``method=thesis``) are run on the same cases
for columns of their own (``--no-thesis`` leaves them out). ``--jobs 0`` spreads the cases over every core; the table is the same for any
number of jobs. ``--set NAME=VALUE`` runs with one of :class:`AmputationConfig`'s parameters changed
(``method=thesis`` for the thesis' literal ratios), to measure what it costs.

    /work/venv/bin/python bench/amputation_eval.py --cases 400 --seed 1
    /work/venv/bin/python bench/amputation_eval.py --cases 400 --seed 201-220 --jobs 0   # 8000 cases
    /work/venv/bin/python bench/amputation_eval.py --height 0.3-0.6             # your own capture geometry
    /work/venv/bin/python bench/amputation_eval.py --set llr_normal=3           # a parameter's cost
    /work/venv/bin/python bench/amputation_eval.py --set method=thesis          # the thesis' ratios, all sets
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
from collections import defaultdict
from contextlib import nullcontext
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, fields, replace
from functools import partial
from pathlib import Path

import cv2
import numpy as np
from scipy.stats import binomtest, chi2

# ``python bench/amputation_eval.py`` puts bench/ on the path, where a script named like a package
# (bench/mission.py) would shadow it: drop this directory so the project's packages are found.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.append(str(_HERE))  # after the project's packages: the out-of-family sets (offfamily/)

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, not an installed copy

from hardware.geometry import look_at  # noqa: E402
from hardware.frames import CameraFrame, Intrinsics  # noqa: E402
from hardware.sim.body import KP, LIMB_CHAINS, skeleton  # noqa: E402
from hardware.sim.keypoint_model import SimKeypointModel, SimPersonKeypoints  # noqa: E402
from hardware.sim.world import LIMBS, POSTURES, Amputation, Casualty, Injuries  # noqa: E402
from mission.commands.amputation import parse_views  # noqa: E402
from skills.physiology.amputation import AmputationSkill, assess_amputations  # noqa: E402
from skills.physiology.amputation_config import AmputationConfig  # noqa: E402

INTRINSICS = Intrinsics(fx=520.0, fy=520.0, cx=320.0, cy=240.0, width=640, height=480)
_IMAGE = np.zeros((INTRINSICS.height, INTRINSICS.width, 3), dtype=np.uint8)
_SITE_TO_ARKIT = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, -1.0, 0, 0], [0, 0, 0, 1.0]])
_OPENCV_TO_ARKIT_CAMERA = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class Capture:
    """The capture distribution the cases are drawn from; the defaults are the mission's (see the module
    docstring). A team whose robot films from elsewhere (a Spot's body cameras at 0.5 m, a farther
    standoff, a drifting phone) sets these to measure the pipeline on its own geometry."""

    views: tuple[int, int] = (8, 24)
    radius_m: tuple[float, float] = (2.0, 3.0)
    height_m: tuple[float, float] = (0.6, 1.6)
    outlier_rate: tuple[float, float] = (0.10, 0.30)
    max_rotation_noise_deg: float = 0.5
    max_translation_noise_m: float = 0.02

    def differs(self) -> str:
        """The fields set away from the defaults, as ``name=value`` (empty for the mission's capture)."""
        default = Capture()
        return ", ".join(f"{f}={getattr(self, f)}" for f in self.__dataclass_fields__ if getattr(self, f) != getattr(default, f))


@dataclass(frozen=True)
class Case:
    """One generated capture and its truth."""

    casualty: Casualty
    true_poses: tuple[np.ndarray, ...]
    noisy_poses: tuple[np.ndarray, ...]
    one_sided: bool
    convention: str
    outlier_rate: float
    seed: int


def generate_case(seed: int, capture: Capture = Capture()) -> Case:
    """Draw one case from ``seed`` (see the module docstring for the distribution)."""
    rng = np.random.default_rng(seed)
    posture = str(rng.choice(POSTURES))
    kind = rng.choice(["none", "single", "double"], p=[0.4, 0.35, 0.25])
    limbs = list(rng.choice(LIMBS, size={"none": 0, "single": 1, "double": 2}[kind], replace=False))
    amputations = tuple(Amputation(limb, str(rng.choice(["below", "above"]))) for limb in limbs)
    casualty = Casualty(
        name=f"case{seed}", x=float(rng.uniform(-30, 30)), y=float(rng.uniform(-30, 30)),
        heading=float(rng.uniform(0, 2 * np.pi)), posture=posture,  # type: ignore[arg-type]
        height_m=float(rng.uniform(1.55, 1.95)), injuries=Injuries(amputations=amputations),
    )
    body = skeleton(casualty)
    hip = body.hip_centre
    views = int(rng.integers(capture.views[0], capture.views[1] + 1))
    radius = float(rng.uniform(*capture.radius_m))
    height = float(rng.uniform(*capture.height_m))
    one_sided = bool(rng.random() < 0.25)
    lateral = body.points[KP["left_hip"]] - body.points[KP["right_hip"]]
    if one_sided:
        side = lateral if rng.random() < 0.5 else -lateral
        centre = float(np.arctan2(side[1], side[0]))
        if np.hypot(side[0], side[1]) < 1e-6:  # lying on the side: lateral is vertical, pick front or back
            front = body.points[KP["nose"]] - hip
            centre = float(np.arctan2(front[1], front[0])) + float(rng.choice([0.0, np.pi]))
        arc = np.radians(rng.uniform(90, 150))
        angles = centre + np.linspace(-arc / 2, arc / 2, views)
    else:
        angles = rng.uniform(0, 2 * np.pi) + np.linspace(0, 2 * np.pi, views, endpoint=False)
        angles = angles + rng.normal(0, 0.05, views)
    true_poses, noisy_poses = [], []
    rot_sigma = np.radians(rng.uniform(0, capture.max_rotation_noise_deg))
    trans_sigma = rng.uniform(0, capture.max_translation_noise_m)
    for a in angles:
        r = radius + rng.normal(0, 0.1)
        eye = np.array([hip[0] + r * np.cos(a), hip[1] + r * np.sin(a), height + rng.normal(0, 0.05)])
        target = hip + rng.normal(0, 0.08, 3)
        pose = look_at(eye, target, roll=float(rng.normal(0, 0.03)))
        noisy = pose.copy()
        noisy[:3, :3] = cv2.Rodrigues(rng.normal(0, rot_sigma, 3))[0] @ pose[:3, :3]
        noisy[:3, 3] += rng.normal(0, trans_sigma, 3)
        true_poses.append(pose)
        noisy_poses.append(noisy)
    return Case(
        casualty=casualty, true_poses=tuple(true_poses), noisy_poses=tuple(noisy_poses), one_sided=one_sided,
        convention=str(rng.choice(["opencv", "arkit"])), outlier_rate=float(rng.uniform(*capture.outlier_rate)), seed=seed,
    )


#: Seconds between a capture's frames (the stamps the simulated detector draws its noise from).
_FRAME_INTERVAL_S = 0.4


def detect_views(case: Case) -> dict[float, list[SimPersonKeypoints]]:
    """The simulated detector's people in each frame, by stamp, from the true camera pose: detected once a case,
    for the pipeline and for the truth of which views see each joint."""
    model = SimKeypointModel([case.casualty], seed=case.seed, outlier_rate=case.outlier_rate)
    stamps = [_FRAME_INTERVAL_S * i for i in range(len(case.true_poses))]
    return {t: model.detect(CameraFrame(t, _IMAGE, INTRINSICS, pose)) for t, pose in zip(stamps, case.true_poses)}


class _Detected:
    """Hands the skill the detections made from the true pose while it sees the noisy one (as with ARKit drift)."""

    def __init__(self, detections: dict[float, list[SimPersonKeypoints]]) -> None:
        self._detections = detections

    def detect(self, frame: CameraFrame) -> list[SimPersonKeypoints]:
        return self._detections[frame.stamp]


def run_case(case: Case, detections: dict[float, list[SimPersonKeypoints]],
             config: AmputationConfig = AmputationConfig()) -> dict[str, str]:
    """Limb verdicts for one case, through the skill (OpenCV) or the VIEWS.json path (ARKit)."""
    if case.convention == "opencv":
        frames = [CameraFrame(t, _IMAGE, INTRINSICS, p) for t, p in zip(detections, case.noisy_poses)]
        return AmputationSkill(_Detected(detections), config=config).analyse(frames).diagnostics["limbs"]
    views = [{
        "intrinsics": {"fx": INTRINSICS.fx, "fy": INTRINSICS.fy, "cx": INTRINSICS.cx, "cy": INTRINSICS.cy},
        "camera_to_world": (_SITE_TO_ARKIT @ noisy @ _OPENCV_TO_ARKIT_CAMERA).tolist(),
        "keypoints": people[0].keypoints.tolist(),
        "image_size": [INTRINSICS.width, INTRINSICS.height],
    } for people, noisy in zip(detections.values(), case.noisy_poses) if people]
    cameras, keypoints = parse_views({"keypoint_format": "coco17", "camera_convention": "arkit", "views": views})
    return {name: a.status for name, a in assess_amputations(cameras, keypoints, config=config).limbs.items()}


def good_views_per_limb(case: Case, detections: dict[float, list[SimPersonKeypoints]],
                        tolerance_m: float = 0.08) -> dict[str, int]:
    """For each limb, the fewest views any of its three joints is truly seen in: a confident detection
    (0.5 or more) whose ray, from the pose the skill is given, passes within ``tolerance_m`` of the true
    joint. A joint seen in fewer than three such views cannot be tested by any estimator; the table counts
    those cases separately so the estimator's own misses show."""
    truth = skeleton(case.casualty).points
    counts = np.zeros(17, dtype=int)
    k_inv = np.linalg.inv(INTRINSICS.matrix())
    for people, noisy in zip(detections.values(), case.noisy_poses):
        if not people:
            continue
        kp = people[0].keypoints
        rays = (noisy[:3, :3] @ (k_inv @ np.column_stack([kp[:, :2], np.ones(17)]).T)).T
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        offset = truth - noisy[:3, 3]
        along = np.einsum("jd,jd->j", offset, rays)
        miss = np.linalg.norm(offset - along[:, None] * rays, axis=1)
        counts += (kp[:, 2] >= 0.5) & (along > 0) & (miss < tolerance_m)
    return {limb: int(min(counts[KP[j]] for j in LIMB_CHAINS[limb][:3])) for limb in LIMBS}


def _capture(parser: argparse.ArgumentParser, args: argparse.Namespace) -> Capture:
    """The capture the options ask for, or a parser error naming the option that does not parse."""
    fields: dict[str, object] = {}
    ranges = (("views", "views", int), ("radius", "radius_m", float), ("height", "height_m", float),
              ("outliers", "outlier_rate", float))
    for option, name, kind in ranges:
        text = getattr(args, option)
        if text is None:
            continue
        low, _, high = text.partition("-")
        try:
            bounds = (kind(low), kind(high or low))
        except ValueError:
            parser.error(f"--{option} takes a number or a range A-B, got {text!r}")
        if not 0 <= bounds[0] <= bounds[1] or (option == "views" and bounds[0] < 2) or (option == "outliers" and bounds[1] > 1):
            parser.error(f"--{option} {text!r} is out of range")
        fields[name] = bounds
    if args.pose_noise is not None:
        try:
            degrees, metres = (float(v) for v in args.pose_noise.split(","))
        except ValueError:
            parser.error(f"--pose-noise takes DEG,METRES, got {args.pose_noise!r}")
        if degrees < 0 or metres < 0:
            parser.error(f"--pose-noise {args.pose_noise!r} is out of range")
        fields.update(max_rotation_noise_deg=degrees, max_translation_noise_m=metres)
    return Capture(**fields)  # type: ignore[arg-type]


def _thresholds(parser: argparse.ArgumentParser, settings: list[str]) -> AmputationConfig:
    """The parameters ``--set NAME=VALUE`` asks for, or a parser error naming the one that does not parse:
    what a parameter costs in false amputations and exact cases is measured here."""
    defaults = AmputationConfig()
    names = sorted(f.name for f in fields(AmputationConfig) if f.name != "ransac")
    values: dict[str, object] = {}
    for setting in settings:
        name, _, text = setting.partition("=")
        if name not in names:
            parser.error(f"--set {setting!r}: takes NAME=VALUE, NAME one of {', '.join(names)}")
        default = getattr(defaults, name)
        try:
            value = type(default)(text) if name != "method" else text
        except ValueError:
            parser.error(f"--set {setting!r}: {name} takes {type(default).__name__}")
        if name == "method" and value not in ("likelihood", "thesis"):
            parser.error(f"--set {setting!r}: method takes likelihood or thesis")
        values[name] = value
    return replace(defaults, **values)  # type: ignore[arg-type]


@dataclass(frozen=True)
class CaseResult:
    """What the table needs of one case: its set, the truth, the verdicts and the views that truly see each limb."""

    posture: str
    one_sided: bool
    truth: dict[str, str]
    verdict: dict[str, str]
    seen: dict[str, int]


def evaluate_case(case_seed: int, capture: Capture = Capture(), config: AmputationConfig = AmputationConfig()) -> CaseResult:
    """Generate case ``case_seed`` and run the pipeline on it (one process's share of the work)."""
    case = generate_case(case_seed, capture)
    truth = {limb: "amputation" if case.casualty.injuries.amputated(limb) else "normal" for limb in LIMBS}
    detections = detect_views(case)
    return CaseResult(case.casualty.posture, case.one_sided, truth, run_case(case, detections, config),
                      good_views_per_limb(case, detections))


def tally(rows: dict[str, dict[str, int]], result: CaseResult) -> None:
    """Add one case to its posture's row, its arc's row and the total."""
    truth, verdict = result.truth, result.verdict
    wrong = [l for l in LIMBS if verdict[l] not in (truth[l], "not_testable")]
    untested = [l for l in LIMBS if verdict[l] == "not_testable"]
    unseen = [l for l in LIMBS if result.seen[l] < 3]
    arc = "one-sided" if result.one_sided else "full"
    for key in (f"{result.posture:<8} {arc}", f"all      {arc}", "all"):
        row = rows[key]
        row["cases"] += 1
        row["exact"] += not wrong and (result.one_sided or not untested)
        row["exact_seen"] += not wrong and (result.one_sided or all(l in unseen for l in untested))
        row["unseen"] += bool(unseen) and not result.one_sided
        row["false_amp"] += sum(truth[l] == "normal" and verdict[l] == "amputation" for l in LIMBS)
        row["missed_amp"] += sum(truth[l] == "amputation" and verdict[l] == "normal" for l in LIMBS)
        row["amp_limbs"] += sum(truth[l] == "amputation" for l in LIMBS)
        row["amp_found"] += sum(truth[l] == "amputation" and verdict[l] == "amputation" for l in LIMBS)
        row["not_testable"] += len(untested)


def uncertainty(row: dict[str, int]) -> str:
    """What the sample can say: a 95 % (Wilson) interval for the exact share and a 95 % upper bound on the
    false-amputation rate (exact Poisson), so that zero false amputations in a few hundred cases reads as
    what it is."""
    n, k, fa = row["cases"], row["exact"], row["false_amp"]
    interval = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    bound = chi2.ppf(0.95, 2 * fa + 2) / 2 / n
    return (f"exact {100 * k / n:.1f} % (95 % interval {100 * interval.low:.1f}-{100 * interval.high:.1f}); "
            f"false amputations {fa} in {n} cases (95 % upper bound {10_000 * bound:.0f} per 10 000 cases)")


def main() -> None:
    """Generate, run and tabulate."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=400)
    parser.add_argument("--seed", default="1", help="base seed, or a range A-B of them; case i of seed s "
                        "uses s * 100000 + i")
    parser.add_argument("--views", default=None, help="views per capture, A-B (default 8-24)")
    parser.add_argument("--radius", default=None, help="circle radius in metres, A-B (default 2-3)")
    parser.add_argument("--height", default=None, help="camera height in metres, A-B (default 0.6-1.6)")
    parser.add_argument("--outliers", default=None, help="confident wrong-limb rate, A-B (default 0.1-0.3)")
    parser.add_argument("--pose-noise", default=None, help="largest camera-pose noise as DEG,METRES (default 0.5,0.02)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (0: one per core); the table is the same")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="an AmputationConfig parameter for this run (repeatable), e.g. llr_normal=3")
    parser.add_argument("--sets", default="A,B", help="frozen out-of-family sets to print beside these cases "
                        "(comma-separated, or none)")
    parser.add_argument("--no-thesis", dest="thesis", action="store_false",
                        help="leave out the columns of the thesis' literal ratios (method=thesis) on the same cases")
    args = parser.parse_args()
    if args.cases < 1:
        parser.error(f"--cases takes 1 or more, got {args.cases}")
    if args.jobs < 0:
        parser.error(f"--jobs takes 0 (one per core) or more, got {args.jobs}")
    first, _, last = args.seed.partition("-")
    try:
        seeds = range(int(first), int(last or first) + 1)
    except ValueError:
        parser.error(f"--seed takes a number or a range A-B, got {args.seed!r}")
    if not seeds:
        parser.error(f"--seed {args.seed!r} is an empty range")
    capture = _capture(parser, args)
    config = _thresholds(parser, args.set)
    rows: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    case_seeds = [seed * 100_000 + i for seed, i in itertools.product(seeds, range(args.cases))]
    run = partial(evaluate_case, capture=capture, config=config)
    start = time.perf_counter()
    with nullcontext() if args.jobs == 1 else ProcessPoolExecutor(args.jobs or os.cpu_count()) as pool:
        results = map(run, case_seeds) if pool is None else pool.map(run, case_seeds, chunksize=16)
        results_kept = list(results)
        for result in results_kept:  # in case order whatever the jobs, so the table does not depend on them
            tally(rows, result)
    elapsed = time.perf_counter() - start
    total = len(case_seeds)
    shifted = capture.differs()
    thresholds = f", thresholds {' '.join(args.set)}" if args.set else ""
    print(f"amputation_eval: {total} cases, seed {args.seed}{', capture ' + shifted if shifted else ''}{thresholds}, "
          f"{1000 * elapsed / total:.1f} ms per case")
    print(f"{'set':<19}{'cases':>6}{'exact %':>9}{'false amp':>10}{'missed':>8}{'amp found':>11}{'not testable':>14}"
          f"{'unseen':>8}{'exact if seen %':>17}")
    for key in sorted(rows, key=lambda k: (k == "all", k.startswith("all"), k)):
        r = rows[key]
        found = f"{r['amp_found']}/{r['amp_limbs']}"
        print(f"{key:<19}{r['cases']:>6}{100 * r['exact'] / r['cases']:>9.1f}{r['false_amp']:>10}"
              f"{r['missed_amp']:>8}{found:>11}{r['not_testable']:>14}{r['unseen']:>8}"
              f"{100 * r['exact_seen'] / r['cases']:>17.1f}")
    print(uncertainty(rows["all"]))
    sets = [] if args.sets.lower() == "none" else [name.strip().upper() for name in args.sets.split(",")]
    if sets:
        thesis = None
        if args.thesis and config.method != "thesis":  # the thesis' literal ratios on the same cases, beside
            thesis = replace(config, method="thesis")
            with nullcontext() if args.jobs == 1 else ProcessPoolExecutor(args.jobs or os.cpu_count()) as pool:
                again = partial(evaluate_case, capture=capture, config=thesis)
                thesis_own = list(map(again, case_seeds) if pool is None else pool.map(again, case_seeds, chunksize=16))
        side_by_side(results_kept, sets, config, args.jobs, None if thesis is None else (thesis, thesis_own))


def _own_rows(own: list[CaseResult]) -> list[dict[str, object]]:
    """The simulator's cases as the out-of-family table's rows."""
    return [{"seed": i, "posture": r.posture, "full": not r.one_sided, "views": 0, "truth": r.truth,
             "verdict": r.verdict, "seen": r.seen} for i, r in enumerate(own)]


def side_by_side(own: list[CaseResult], sets: list[str], config: AmputationConfig, jobs: int,
                 thesis: tuple[AmputationConfig, list[CaseResult]] | None = None) -> None:
    """The simulator's cases and the frozen out-of-family sets, the same figures for each, side by side;
    with ``thesis`` (its configuration and the simulator's cases under it) the thesis' ratios beside them."""
    from offfamily import multiview_sets

    rows = {"own sim": _own_rows(own)}
    verdicts = partial(multiview_sets.pipeline_verdicts, config=config)
    for name in sets:
        rows[f"set {name}"] = multiview_sets.evaluate_set(name, verdicts, jobs=jobs)
    if thesis is not None:
        rows["own, thesis"] = _own_rows(thesis[1])
        for name in sets:
            rows[f"{name}, thesis"] = multiview_sets.evaluate_set(
                name, partial(multiview_sets.pipeline_verdicts, config=thesis[0]), jobs=jobs)
    print()
    multiview_sets.print_table(rows)


if __name__ == "__main__":
    main()
