"""The detector's windows of a file fed in blocks equal the ring's, hop by hop."""

from types import SimpleNamespace

import numpy as np
import pytest

from diag.core.features import FeatureSettings
from diag.online.detect import FrameRing
from diag.online.hop_windows import hop_batches
from tests.diag.online.signals import flight_like


def detector_like(settings, n_frames, every, backend):
    return SimpleNamespace(features=settings, n_frames=n_frames, every_n_hops=every,
                           ring=FrameRing(settings, n_frames, backend),
                           loaded=SimpleNamespace(backend=backend))


def ring_windows(detector, x, hop):
    """What the online ring judges after each hop: {hop number: window}."""
    ring, seen, out = detector.ring, 0, {}
    ring.reset()
    for number, end in enumerate(range(hop, len(x) + 1, hop), start=1):
        ring.push(x[end - hop:end])
        if ring.full:
            seen += 1
            if (seen - 1) % detector.every_n_hops == 0:
                out[number] = np.asarray(ring.spectrogram())
    return out


def blocked_windows(detector, x, hop, block, batch):
    out, number = {}, 0
    blocks = (x[i:i + block] for i in range(0, len(x), block))
    for b in hop_batches(detector, blocks, hop, batch):
        assert np.array_equal(b.ends, hop * np.arange(number + 1, number + 1 + len(b.ends)))
        windows = iter([] if b.windows is None else np.asarray(b.windows))
        assert b.judged.sum() <= batch
        for judged in b.judged:
            number += 1
            if judged:
                out[number] = next(windows)
    assert number == len(x) // hop
    return out


@pytest.mark.parametrize("backend", ["torch", "numpy"])
@pytest.mark.parametrize("hop, every, block, batch", [
    (1600, 1, 7000, 32),  # the default hop, blocks shorter than a window
    (320, 1, 50_000, 5),  # hops shorter than a frame: some add no frame
    (1777, 3, 4096, 2),  # every third hop judged, counted from the first full window
])
def test_windows_equal_the_rings_hop_by_hop(backend, hop, every, block, batch):
    settings = FeatureSettings()
    detector = detector_like(settings, settings.frames_for_seconds(1.0), every, backend)
    x = flight_like(3.3)
    online, blocked = ring_windows(detector, x, hop), blocked_windows(detector, x, hop, block,
                                                                       batch)
    assert sorted(blocked) == sorted(online) and len(online) >= 6
    for number, window in online.items():
        np.testing.assert_allclose(blocked[number], window, atol=2e-5, rtol=0)


def test_a_file_shorter_than_the_window_gives_hops_but_no_window():
    settings = FeatureSettings()
    detector = detector_like(settings, 28, 1, "torch")
    batches = list(hop_batches(detector, [flight_like(0.5)], 1600))
    assert sum(len(b.ends) for b in batches) == 5
    assert all(b.windows is None and not b.judged.any() for b in batches)
