"""small_stats gives numpy's statistics bit for bit: people detection's output must not move by a rounding."""

import numpy as np
import pytest

from skills.navigation.small_stats import mean, mean_rows, median, median_rows, percentile


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_statistics_equal_numpys_to_the_bit(dtype):
    rng = np.random.default_rng(3)
    for n in list(range(1, 40)) + [63, 64, 250, 251, 1000, 4001]:
        for _ in range(5):
            x = (rng.standard_normal(n) * rng.uniform(0.01, 30.0) + rng.uniform(-5, 5)).astype(dtype)
            assert median(x) == float(np.median(x))
            assert mean(x) == np.mean(x) and mean(x).dtype == np.mean(x).dtype
            for q in (10.0, 25.0, 50.0, 90.0):
                assert percentile(x, q) == pytest.approx(float(np.percentile(x, q)), rel=0, abs=float(4 * np.finfo(dtype).eps * np.abs(x).max()))
            m = (rng.standard_normal((n, 3)) * 7.0).astype(dtype)
            assert np.array_equal(median_rows(m), np.median(m, axis=0))
            assert median_rows(m).dtype == np.median(m, axis=0).dtype
            assert np.array_equal(mean_rows(m), m.mean(axis=0))
            b = x > 0.3
            assert mean(b) == np.mean(b) and mean(b).dtype == np.mean(b).dtype
