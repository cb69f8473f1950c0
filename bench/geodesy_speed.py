"""Time the site <-> WGS84 conversion the scorer runs for every report x casualty pair, and print a table.

The baseline, measured in the same process, is the old flat equirectangular formula (pure Python, wrong
by metres at a kilometre). The rows are ``GeoOrigin`` with its cached PROJ pipeline and the same
conversion building a new pipeline per call (what the cache saves). Times are medians of ``--repeats``
runs of ``--points`` conversions each.

    python bench/geodesy_speed.py --points 2000 --repeats 7
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Callable

# ``python bench/geodesy_speed.py`` puts bench/ on the path, where a script named like a package would
# shadow it: drop this directory so the project's packages are found.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import numpy as np  # noqa: E402
from pyproj.enums import TransformDirection  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, not an installed copy

from hardware.geodesy import GeoOrigin, enu_transformer  # noqa: E402

A = 6_378_137.0


def flat(origin: GeoOrigin, x: float, y: float) -> tuple[float, float]:
    """The equirectangular formula GeoOrigin used before."""
    return (origin.latitude + math.degrees(y / A),
            origin.longitude + math.degrees(x / (A * math.cos(math.radians(origin.latitude)))))


def uncached(origin: GeoOrigin, x: float, y: float) -> tuple[float, float]:
    """The same PROJ conversion with a new pipeline per call (the cache bypassed)."""
    transformer = enu_transformer.__wrapped__(origin.latitude, origin.longitude, origin.height_m)
    lon, lat, _ = transformer.transform(x, y, 0.0, direction=TransformDirection.INVERSE)
    return lat, lon


def median_us(fn: Callable[[float, float], object], points: np.ndarray, repeats: int) -> float:
    """Median microseconds per conversion over ``repeats`` passes over ``points``."""
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        for x, y in points:
            fn(float(x), float(y))
        runs.append((time.perf_counter() - start) / len(points) * 1e6)
    return statistics.median(runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    origin = GeoOrigin(39.0, -77.0)
    points = np.random.default_rng(0).uniform(-1000.0, 1000.0, size=(args.points, 2))
    few = points[: max(1, args.points // 20)]  # the uncached path is slow: time it on fewer points
    base = median_us(lambda x, y: flat(origin, x, y), points, args.repeats)
    rows = [("flat formula (baseline, wrong by metres)", base),
            ("GeoOrigin.to_geodetic, cached pipeline", median_us(origin.to_geodetic, points, args.repeats)),
            ("GeoOrigin.to_local, cached pipeline",
             median_us(lambda x, y: origin.to_local(39.0 + y * 1e-5, -77.0 + x * 1e-5), points, args.repeats)),
            ("new pipeline per call", median_us(lambda x, y: uncached(origin, x, y), few, args.repeats))]
    print(f"{'conversion':<44}{'us/point':>10}{'x baseline':>12}")
    for name, us in rows:
        print(f"{name:<44}{us:>10.2f}{us / base:>12.1f}")


if __name__ == "__main__":
    main()
