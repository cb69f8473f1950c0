"""Frozen out-of-family multi-view sets for the amputation pipeline: manifests, drift checks and the table.

A manifest lists per case the spec :func:`~offfamily.multiview.sample_spec` drew from its seed, the truth
and a SHA-256 of what the pipeline is given (intrinsics, poses, keypoints). Evaluating re-draws each spec
and re-renders each case, and refuses to go on when either differs: figures are only printed for the set
that was frozen. Set A was frozen (and today's pipeline measured on it) before the decision was changed;
set B, drawn from other seeds, is for afterwards and was never looked at while tuning.

Scoring, per limb: ``wrong`` is a verdict that is neither the truth nor ``not_testable``. A case is
``right`` when no limb is wrong, and ``all decided`` when moreover every limb got a verdict. A false
amputation is an intact limb called ``amputation``, a missed one an amputated limb called ``normal``.
``not testable`` is the share of limbs without a verdict, for full-circle and partial-arc captures apart;
``unseen`` counts the limbs some joint of which no more than two views show (in the image, not behind the
torso): there ``not_testable`` is all any method can honestly say.

Measured (``PYTHONPATH=$PWD python bench/amputation_eval.py --cases 200 --seed 1 --jobs 2``):

    figure                          rule list, set A   likelihood, set A   likelihood, set B
    right % (no limb wrong)                     95.4               100.0               100.0
    false amputations                              0                   0                   0
    missed amputations                            11                   0                   0
    amputations found                        177/219             192/219             155/195
    not testable % full circle                   6.2                10.4                13.1
    not testable % full, seen                    4.0                 7.7                 8.3

With misregistered views fitted back (skills/physiology/view_registration.py) and joints on two views
(``min_views`` 2), both found on generator seeds outside the two sets (50000-50799), and the thesis' literal
ratios (``method=thesis``) on the same cases for comparison:

    figure                          likelihood, A   likelihood, B   thesis, A   thesis, B
    right % (no limb wrong)                 100.0           100.0        84.2        83.3
    false amputations                           0               0           2           2
    missed amputations                          0               0          39          40
    amputations found                     197/219         164/195     178/219     152/195
    not testable % full circle                6.3             9.2         1.8         4.0
    not testable % full, seen                 4.9             5.8         0.5         0.5

(The rule list on set B, measured by mistake before the change and never used to tune: 90.8 % right,
0 false and 22 missed amputations, 8.1 % not testable on full circles.)

    python bench/offfamily/multiview_sets.py freeze            # (re)write both manifests: only when told to
    python bench/offfamily/multiview_sets.py eval A --jobs 2   # today's pipeline on set A
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != HERE.parent]  # bench/mission.py must not shadow
if str(HERE.parent.parent) not in sys.path:
    sys.path.insert(0, str(HERE.parent.parent))
if str(HERE.parent) not in sys.path:
    sys.path.append(str(HERE.parent))

from offfamily.multiview import LIMB_NAMES, Capture, CaseSpec, render, sample_spec, seen_views, truth_of  # noqa: E402

SET_SIZE = 240
SET_SEEDS = {"A": 30_000, "B": 40_000}
GENERATOR = "bench/offfamily/multiview.py"


class DriftError(Exception):
    """The generator no longer draws or renders what the manifest froze."""


def manifest_path(name: str) -> Path:
    """Where set ``name``'s manifest lives."""
    return HERE / f"multiview_set_{name.lower()}.json"


def freeze(name: str) -> Path:
    """Draw and render every case of set ``name`` and write its manifest."""
    cases = []
    for seed in range(SET_SEEDS[name], SET_SEEDS[name] + SET_SIZE):
        spec = sample_spec(seed)
        cases.append({"seed": seed, "spec": spec.to_json(), "truth": truth_of(spec), "sha256": render(spec).digest()})
    path = manifest_path(name)
    path.write_text(json.dumps({"set": name, "generator": GENERATOR, "cases": cases}, indent=None) + "\n")
    return path


def load(name: str) -> list[dict[str, Any]]:
    """The frozen cases of set ``name``, after checking every spec against the generator's draw."""
    path = manifest_path(name)
    if not path.is_file():
        raise DriftError(f"{path}: no manifest for set {name}; freeze it first (multiview_sets.py freeze)")
    cases = json.loads(path.read_text())["cases"]
    for case in cases:
        drawn = sample_spec(case["seed"]).to_json()
        if drawn != case["spec"]:
            changed = sorted(k for k in drawn if drawn[k] != case["spec"].get(k))
            raise DriftError(f"{path}: case seed {case['seed']}: the generator now draws other "
                             f"{', '.join(changed)}; the set has drifted and is not evaluated")
    return cases


def verified_capture(case: dict[str, Any]) -> tuple[CaseSpec, Capture]:
    """Render a frozen case; raise DriftError when it no longer hashes to the frozen digest."""
    spec = sample_spec(case["seed"])
    capture = render(spec)
    if capture.digest() != case["sha256"]:
        raise DriftError(f"case seed {case['seed']}: rendered capture differs from the frozen set "
                         f"(digest {capture.digest()[:12]} vs {case['sha256'][:12]})")
    return spec, capture


Verdicts = Callable[[np.ndarray, np.ndarray, np.ndarray], dict[str, str]]


def pipeline_verdicts(intrinsics: np.ndarray, poses: np.ndarray, keypoints: np.ndarray, config: Any = None
                      ) -> dict[str, str]:
    """The project's pipeline (``assess_amputations``, default configuration unless ``config``) on one capture."""
    from skills.physiology.amputation import assess_amputations
    from skills.physiology.amputation_config import AmputationConfig
    from skills.physiology.triangulation import Camera

    cameras = [Camera.from_pose(intrinsics, pose, convention="opencv") for pose in poses]
    result = assess_amputations(cameras, keypoints, config=config or AmputationConfig())
    return {limb: a.status for limb, a in result.limbs.items()}


def run_case(case: dict[str, Any], verdicts: Verdicts = pipeline_verdicts) -> dict[str, Any]:
    """One frozen case through ``verdicts``: a result row."""
    spec, capture = verified_capture(case)
    return {"seed": case["seed"], "posture": spec.posture, "full": spec.full_circle, "views": spec.views,
            "truth": case["truth"], "verdict": verdicts(capture.intrinsics, capture.told_poses, capture.keypoints),
            "seen": seen_views(capture)}


def evaluate_set(name: str, verdicts: Verdicts = pipeline_verdicts, jobs: int = 1) -> list[dict[str, Any]]:
    """Rows for every case of frozen set ``name`` (in case order whatever ``jobs``)."""
    cases = load(name)
    if jobs == 1:
        return [run_case(c, verdicts) for c in cases]
    with ProcessPoolExecutor(max_workers=jobs or os.cpu_count()) as pool:
        return list(pool.map(run_case, cases, [verdicts] * len(cases), chunksize=8))


def figures(rows: list[dict[str, Any]]) -> dict[str, str]:
    """Label -> figure (as printed) for one set."""
    out: dict[str, str] = {}
    wrong = [[l for l in LIMB_NAMES if r["verdict"][l] not in (r["truth"][l], "not_testable")] for r in rows]
    untested = [[l for l in LIMB_NAMES if r["verdict"][l] == "not_testable"] for r in rows]
    n = len(rows)
    out["cases"] = str(n)
    out["right % (no limb wrong)"] = f"{100 * sum(not w for w in wrong) / n:.1f}"
    out["all decided right %"] = f"{100 * sum(not w and not u for w, u in zip(wrong, untested)) / n:.1f}"
    full = [r for r in rows if r["full"]]
    out["right % full circle"] = f"{100 * sum(not w for w, r in zip(wrong, rows) if r['full']) / max(len(full), 1):.1f}"
    out["false amputations"] = str(sum(r["truth"][l] == "normal" and r["verdict"][l] == "amputation"
                                       for r in rows for l in LIMB_NAMES))
    out["missed amputations"] = str(sum(r["truth"][l] == "amputation" and r["verdict"][l] == "normal"
                                        for r in rows for l in LIMB_NAMES))
    amputated = [(r, l) for r in rows for l in LIMB_NAMES if r["truth"][l] == "amputation"]
    out["amputations found"] = f"{sum(r['verdict'][l] == 'amputation' for r, l in amputated)}/{len(amputated)}"
    for label, sel in (("full circle", full), ("partial arc", [r for r in rows if not r["full"]])):
        limbs = 4 * max(len(sel), 1)
        out[f"not testable % {label}"] = f"{100 * sum(r['verdict'][l] == 'not_testable' for r in sel for l in LIMB_NAMES) / limbs:.1f}"
    out["not testable % full, seen"] = f"{100 * sum(r['verdict'][l] == 'not_testable' and r['seen'][l] >= 3 for r in full for l in LIMB_NAMES) / (4 * max(len(full), 1)):.1f}"
    out["unseen limbs"] = str(sum(r["seen"][l] < 3 for r in rows for l in LIMB_NAMES))
    return out


def print_table(results: dict[str, list[dict[str, Any]]]) -> None:
    """The sets' figures side by side."""
    tables = {name: figures(rows) for name, rows in results.items()}
    labels = list(next(iter(tables.values())))
    print(f"{'figure':30s}" + "".join(f"{name:>14s}" for name in tables))
    for label in labels:
        print(f"{label:30s}" + "".join(f"{tables[name][label]:>14s}" for name in tables))


def print_misses(results: dict[str, list[dict[str, Any]]]) -> None:
    """One line per case with a wrong limb."""
    for name, rows in results.items():
        for r in rows:
            bad = {l: f"{r['truth'][l]}->{r['verdict'][l]}" for l in LIMB_NAMES
                   if r["verdict"][l] not in (r["truth"][l], "not_testable")}
            if bad:
                print(f"{name} seed={r['seed']} {r['posture']} views={r['views']} full={r['full']} {bad}")


def main() -> None:
    """``freeze [A B]`` writes the manifests; ``eval [A B]`` prints the project pipeline's table on them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=["freeze", "eval"])
    parser.add_argument("sets", nargs="*", default=["A", "B"])
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--misses", action="store_true", help="list the cases with a wrong limb")
    args = parser.parse_args()
    if args.command == "freeze":
        for name in args.sets:
            print(f"wrote {freeze(name)}")
        return
    results = {f"set {name}": evaluate_set(name, jobs=args.jobs) for name in args.sets}
    print_table(results)
    if args.misses:
        print_misses(results)


if __name__ == "__main__":
    main()
