import numpy as np
import pytest

from diag.core.feature_settings import FeatureSettings
from diag.core.features import bin_frequencies, clip_spectrogram, spectrogram
from diag.core.order_tracking import order_resample
from propsim.io.audio import write_wav
from propsim.io.errors import UserError

RATE = 16000
REFERENCE = 128.0
ORDER = FeatureSettings(order_bpf_hz=REFERENCE)


def _rotor(rpm_start, rpm_end=None, seconds=1.0, blades=2, seed=0):
    """A B-blade rotor's blade-pass comb, a weak 3rd shaft order (what an unbalanced blade
    adds), and a little noise; the rpm sweeps linearly from start to end."""
    t = np.arange(int(seconds * RATE)) / RATE
    rpm_end = rpm_start if rpm_end is None else rpm_end
    shaft_hz = (rpm_start + (rpm_end - rpm_start) * t / seconds) / 60
    turns = np.cumsum(shaft_hz) / RATE
    x = sum(np.exp(-h / 10) * np.sin(2 * np.pi * h * blades * turns + h) for h in range(1, 12))
    x = x + 0.05 * np.sin(2 * np.pi * 3 * turns)
    return (x + 0.01 * np.random.default_rng(seed).standard_normal(len(t))).astype(np.float32)


def _peak_order(samples, lo, hi):
    """The blade-pass order (frequency / REFERENCE) of the FFT peak between orders lo and hi."""
    power = np.abs(np.fft.rfft(samples * np.hanning(len(samples)))) ** 2
    orders = np.fft.rfftfreq(len(samples), 1 / RATE) / REFERENCE
    band = (orders > lo) & (orders < hi)
    return orders[band][np.argmax(power[band])]


@pytest.mark.parametrize("rpm", [3000.0, 4800.0])
def test_shaft_order_3_of_a_two_blade_rotor_sits_at_blade_pass_order_1_5(rpm):
    tracked = order_resample(_rotor(rpm), RATE, REFERENCE)
    assert abs(_peak_order(tracked, 1.3, 1.7) - 1.5) < 0.01  # shaft order 3 = 3 / 2 blade-pass
    assert abs(_peak_order(tracked, 0.8, 1.2) - 1.0) < 0.01  # the blade-pass tone itself


def test_a_shaft_order_lands_on_the_same_spectrogram_row_whatever_the_rpm():
    orders = bin_frequencies(ORDER) / REFERENCE
    band = (orders > 1.3) & (orders < 1.7)
    rows = [np.flatnonzero(band)[np.argmax(spectrogram(_rotor(rpm), ORDER).numpy()[band].mean(1))]
            for rpm in (3000.0, 4800.0)]
    assert rows[0] == rows[1] and abs(orders[rows[0]] - 1.5) < 0.04
    plain = FeatureSettings()
    plain_rows = [np.argmax(spectrogram(_rotor(rpm), plain).numpy().mean(1))
                  for rpm in (3000.0, 4800.0)]
    assert plain_rows[0] != plain_rows[1]  # on the time axis the tone moves with the rpm


def test_a_speed_ramp_stays_on_one_order():
    ramp = _rotor(3000.0, 3900.0, seconds=2.0)  # +30% in 2 s: the blade-pass sweeps 100-130 Hz

    def share_at_order_one(samples, reference):
        power = np.abs(np.fft.rfft(samples * np.hanning(len(samples)))) ** 2
        orders = np.fft.rfftfreq(len(samples), 1 / RATE) / reference
        near, wide = np.abs(orders - 1) < 0.01, np.abs(orders - 1) < 0.3
        return power[near].sum() / power[wide].sum()

    assert share_at_order_one(order_resample(ramp, RATE, REFERENCE), REFERENCE) > 0.8
    assert share_at_order_one(ramp, 115.0) < 0.3  # the plain clip smears over the sweep


def test_toneless_noise_is_left_on_its_time_axis():
    noise = np.random.default_rng(1).standard_normal(RATE).astype(np.float32) * 0.1
    assert np.array_equal(order_resample(noise, RATE, REFERENCE), noise)
    np.testing.assert_array_equal(spectrogram(noise, ORDER).numpy(),
                                  spectrogram(noise, FeatureSettings()).numpy())


def test_a_silent_file_is_refused_in_one_line_naming_it(tmp_path):
    path = tmp_path / "silent.wav"
    write_wav(path, np.zeros(RATE, np.float32), RATE)
    with pytest.raises(UserError, match="silent.wav") as info:
        clip_spectrogram(path, ORDER)
    assert "\n" not in str(info.value)


def test_order_tracking_is_deterministic():
    x = _rotor(4100.0, 4400.0, seed=3)
    first, second = order_resample(x, RATE, REFERENCE), order_resample(x.copy(), RATE, REFERENCE)
    assert first.dtype == np.float32 and first.tobytes() == second.tobytes()


def test_the_clip_length_follows_the_blade_passes_it_holds():
    # 1 s at a blade-pass of 100 Hz is 100 passes: 100 / 128 s at the reference.
    tracked = order_resample(_rotor(3000.0), RATE, REFERENCE)
    assert abs(len(tracked) - 100 / 128 * RATE) < 0.01 * RATE
