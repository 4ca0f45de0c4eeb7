"""The chunked Welch spectrum is scipy's, to float rounding, on any length and segment."""

import numpy as np
import pytest
from scipy.signal import welch

from propsim.listening.welch import segment_power, welch_density

FS = 16000


@pytest.mark.parametrize("n, nperseg", [(20000, 2048), (20001, 2048), (3000, 2048), (2048, 2048),
                                        (9999, 1001), (200_000, 2048)])
def test_segment_power_is_scipys_welch(n, nperseg):
    x = np.random.default_rng(n).standard_normal(n) + 0.3
    nperseg = min(n, nperseg)
    total, count = segment_power(x, nperseg)
    freqs, density = welch_density(total / count, nperseg, FS)
    want_f, want = welch(x, FS, nperseg=nperseg)
    np.testing.assert_array_equal(freqs, want_f)
    np.testing.assert_allclose(density, want, rtol=1e-12)


def test_sums_over_spans_add_up_to_the_whole():
    """A file read in blocks: segments on the whole's grid, summed span by span."""
    x = np.random.default_rng(1).standard_normal(50_000)
    nperseg, step = 2048, 1024
    whole, n = segment_power(x, nperseg)
    first, a = segment_power(x[:nperseg + 9 * step], nperseg)
    rest, b = segment_power(x[10 * step:], nperseg)
    assert a + b == n
    np.testing.assert_allclose(first + rest, whole, rtol=1e-12)
