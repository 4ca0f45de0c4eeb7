"""Is a rotor heard: silence and toneless noise flagged, every drone heard."""

import numpy as np
import pytest
import soundfile as sf

from propsim.datasets.airframe import AIRFRAMES, load_airframe
from propsim.datasets.recipe import sample_recipe
from propsim.listening.heard import TONE_DB, rotor_heard, rotor_heard_in_blocks
from propsim.physics.synth import render

FS = 16000


def test_silence_is_not_a_rotor():
    for samples in (np.zeros(FS), np.full(FS, 0.3), 1e-7 * np.ones(FS)):  # DC offset too
        heard = rotor_heard(samples, FS)
        assert not heard.heard and heard.reason.startswith("silent")


def test_white_pink_and_brown_noise_have_no_rotor():
    rng = np.random.default_rng(3)
    white = rng.standard_normal(FS)
    pink = np.cumsum(rng.standard_normal(2 * FS)) * 1e-3  # steep slopes must not read as tones
    brown = np.cumsum(np.cumsum(rng.standard_normal(2 * FS))) * 1e-6
    for samples in (white, pink, brown):
        heard = rotor_heard(samples, FS)
        assert not heard.heard and heard.tone_db < TONE_DB and "no tone" in heard.reason


@pytest.mark.slow
def test_every_shipped_airframe_is_heard_in_a_second_of_noise():
    for path in sorted(AIRFRAMES.glob("*.yaml")):
        frame = load_airframe(path)
        for condition in ("healthy", "prop_b"):
            clip = render(sample_recipe(frame, condition, "low", 1))
            heard = rotor_heard(clip[: frame.sample_rate], frame.sample_rate)
            assert heard.heard and heard.tone_db > TONE_DB + 5, (path.stem, condition, heard)


def test_real_drone_recordings_are_heard(realdata):
    clips = sorted(p for p in (realdata / "alemadi" / "bebop").glob("*.wav")
                   if not p.name.startswith("mixed_"))[:40]
    for path in clips:
        samples, rate = sf.read(path)
        assert rotor_heard(samples, rate).heard, path.name


def test_heard_in_blocks_is_the_whole_files_measure():
    rng = np.random.default_rng(0)
    t = np.arange(int(9.3 * 16000)) / 16000
    drone = 0.1 * np.sin(2 * np.pi * 160 * t) + 0.05 * rng.standard_normal(len(t))
    noise = 0.05 * rng.standard_normal(len(t))
    for x in (drone, noise):
        whole = rotor_heard(x, 16000)
        for block in (5000, 70_000, len(x)):
            blocked = rotor_heard_in_blocks((x[i:i + block] for i in range(0, len(x), block)),
                                            16000)
            assert blocked.heard == whole.heard
            assert abs(blocked.tone_db - whole.tone_db) < 1e-6
