"""How well GNSS fixes along a walk give the odometry-to-site transform, over many seeds; prints a table.

The walk is the test's: 40 m L-shaped (25 m then 15 m) at one fix per metre, each fix with a sigma drawn in
[1, 2] m and Gaussian noise of that sigma; ``--outliers`` of them replaced by multipath jumps of 15-60 m.
Columns: heading error (degrees) and the worst position error along the walk (metres) at p50 / p95 / max,
the RMS of heading error over its reported sigma (1.0 means the reported uncertainty is honest), outliers
that got through, good fixes rejected, and milliseconds per fit against a plain unweighted Kabsch fit of
all fixes in the same process (the baseline, which outliers drag).

    python bench/georeference_eval.py --seeds 300
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

# ``python bench/georeference_eval.py`` puts bench/ on the path, where a script named like a package would
# shadow it: drop this directory so the project's packages are found.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, not an installed copy

from hardware.geometry import SE2, wrap_angle  # noqa: E402
from skills.navigation.georeference import FixPair, fit_georeference  # noqa: E402

TRUE = SE2(120.0, -35.0, 0.7)


def walk() -> np.ndarray:
    """The 40 m L-shaped walk, one odometry point per fix."""
    return np.array([(float(d), 0.0) for d in range(26)] + [(25.0, float(d)) for d in range(1, 16)])


def pairs(seed: int, outlier_rate: float) -> tuple[list[FixPair], set[int]]:
    """Noisy fixes along the walk and the indices of the outliers among them."""
    rng = np.random.default_rng(seed)
    points = walk()
    n_out = int(round(outlier_rate * len(points)))
    outliers = set(rng.choice(len(points), n_out, replace=False).tolist()) if n_out else set()
    out = []
    for k, (x, y) in enumerate(points):
        e, n = TRUE.to_world(x, y)
        sigma = rng.uniform(1.0, 2.0)
        if k in outliers:
            a, r = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(15.0, 60.0)
            e, n = e + r * math.cos(a), n + r * math.sin(a)
        else:
            e, n = e + rng.normal(0.0, sigma), n + rng.normal(0.0, sigma)
        out.append(FixPair(float(x), float(y), e, n, sigma, float(k)))
    return out, outliers


def kabsch(fixes: list[FixPair]) -> SE2:
    """The baseline: an unweighted least-squares rigid fit of every fix, no gating."""
    p = np.array([(f.odom_x, f.odom_y) for f in fixes])
    q = np.array([(f.east, f.north) for f in fixes])
    pc, qc = p - p.mean(axis=0), q - q.mean(axis=0)
    h = pc.T @ qc
    theta = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, s = math.cos(theta), math.sin(theta)
    t = q.mean(axis=0) - np.array([[c, -s], [s, c]]) @ p.mean(axis=0)
    return SE2(float(t[0]), float(t[1]), theta)


def worst_position(transform: SE2) -> float:
    return max(math.dist(transform.to_world(x, y), TRUE.to_world(x, y)) for x, y in walk())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=300)
    parser.add_argument("--outliers", type=float, nargs="+", default=[0.0, 0.2])
    args = parser.parse_args()
    print(f"{'method':<10}{'outliers':>9}{'heading p50/p95/max deg':>26}{'position p50/p95/max m':>25}"
          f"{'z rms':>7}{'missed':>8}{'dropped':>9}{'ms/fit':>8}{'x base':>8}")
    for rate in args.outliers:
        rows: dict[str, dict[str, list[float]]] = {m: {"h": [], "p": [], "z": [], "t": []} for m in ("kabsch", "fit")}
        missed = dropped = 0
        for seed in range(args.seeds):
            fixes, outliers = pairs(seed, rate)
            start = time.perf_counter()
            base = kabsch(fixes)
            rows["kabsch"]["t"].append(time.perf_counter() - start)
            start = time.perf_counter()
            result = fit_georeference(fixes)
            rows["fit"]["t"].append(time.perf_counter() - start)
            for name, transform in (("kabsch", base), ("fit", result.site_from_odom)):
                rows[name]["h"].append(abs(math.degrees(wrap_angle(transform.yaw - TRUE.yaw))))
                rows[name]["p"].append(worst_position(transform))
            rows["fit"]["z"].append(math.radians(rows["fit"]["h"][-1]) / math.radians(result.heading_sigma_deg))
            rejected = {i for i, keep in enumerate(result.inliers) if not keep}
            missed += len(outliers - rejected)
            dropped += len(rejected - outliers)
        base_ms = 1e3 * float(np.median(rows["kabsch"]["t"]))
        for name, r in rows.items():
            h, p = np.array(r["h"]), np.array(r["p"])
            ms = 1e3 * float(np.median(r["t"]))
            z = f"{math.sqrt(np.mean(np.square(r['z']))):.2f}" if r["z"] else "-"
            counts = (str(missed), str(dropped)) if name == "fit" else ("-", "-")
            print(f"{name:<10}{rate:>9.0%}{np.median(h):>10.2f}/{np.percentile(h, 95):.2f}/{h.max():.2f}"
                  f"{np.median(p):>11.2f}/{np.percentile(p, 95):.2f}/{p.max():.2f}{z:>7}{counts[0]:>8}{counts[1]:>9}"
                  f"{ms:>8.2f}{ms / base_ms:>8.1f}")


if __name__ == "__main__":
    main()
