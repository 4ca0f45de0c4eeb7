"""propsim.physics.distractor: sounds that are not the drone, drawn into a dict and added purely."""

import json

import numpy as np
import pytest
from spectrum import band_db, power_spectrum

from propsim.physics.distractor import add, draw_distractor

FS = 16000


def _drone_like(seconds=1.0):
    t = np.arange(int(seconds * FS)) / FS
    return (0.05 * np.sin(2 * np.pi * 300 * t) + 0.01 * np.random.default_rng(0).normal(
        size=len(t))).astype(np.float32)


def test_same_draw_gives_the_same_samples_and_survives_json():
    clip = _drone_like()
    drawn = draw_distractor(np.random.default_rng(1), 1.0)
    assert np.array_equal(add(clip, FS, drawn), add(clip, FS, json.loads(json.dumps(drawn))))


def test_level_is_relative_to_the_clip():
    clip = _drone_like()
    for seed in range(20):
        drawn = draw_distractor(np.random.default_rng(seed), 1.0)
        added = add(clip, FS, drawn).astype(np.float64) - clip
        on = slice(int(drawn["start_s"] * FS) + 400, int(drawn["stop_s"] * FS) - 400)
        ratio_db = 20 * np.log10(np.std(added[on]) / np.std(clip))
        assert ratio_db == pytest.approx(drawn["level_db"], abs=2.0)
        assert np.all(np.abs(added[: max(0, int(drawn["start_s"] * FS) - 400)]) < 1e-9)


def test_a_harmonic_distractor_puts_its_partials_on_its_own_pitch():
    clip = _drone_like(2.0)
    seed = next(s for s in range(100) if draw_distractor(np.random.default_rng(s), 2.0)["kind"]
                == "harmonic" and draw_distractor(np.random.default_rng(s), 2.0)["partials"] >= 2)
    drawn = {**draw_distractor(np.random.default_rng(seed), 2.0), "vibrato_pct": 0.0,
             "level_db": 0.0}
    freqs, before = power_spectrum(clip, FS)
    _, after = power_spectrum(add(clip, FS, drawn), FS)
    f0 = drawn["f0_hz"]
    assert band_db(freqs, after, f0) > band_db(freqs, before, f0) + 10
