"""What the enrolment makes of its recordings: windows with a rotor heard, and one line when
the recordings cannot be one drone."""

import numpy as np
import soundfile as sf

from diag.enrolment.recordings import Recording, bpf_disagreement, read_recording

FS = 16000


def _recording(name, bpf):
    return Recording(name, np.zeros(FS, np.float32), (0,), FS, 0, bpf)


def test_recordings_of_two_drones_are_flagged_naming_both():
    one = [_recording(f"a{i}.wav", 200.0 + i) for i in range(5)]
    assert bpf_disagreement(one) is None
    line = bpf_disagreement(one + [_recording(f"b{i}.wav", 600.0) for i in range(5)])
    assert "Hz in a" in line and "600 Hz in b" in line and "one drone at a time" in line


def test_one_misheard_recording_in_ten_is_not_two_drones():
    many = [_recording(f"a{i}.wav", 200.0) for i in range(10)] + [_recording("odd.wav", 800.0)]
    assert bpf_disagreement(many) is None


def test_silence_between_flights_is_left_out_and_counted(tmp_path):
    t = np.arange(3 * FS) / FS
    tone = 0.1 * sum(np.sin(2 * np.pi * 200 * k * t) / k for k in range(1, 6))
    x = np.concatenate([tone, np.zeros(3 * FS), tone]).astype(np.float32)
    sf.write(tmp_path / "two_flights.wav", x, FS)
    r = read_recording(tmp_path / "two_flights.wav", FS)
    assert r.unheard_windows >= 15  # the silent 3 s, at the 0.1 s hop
    assert all(not (3 * FS <= a and a + FS <= 6 * FS) for a in r.starts)
    assert abs(r.bpf_hz - 200) < 5


def test_a_silence_of_five_seconds_or_more_starts_another_flight():
    from diag.enrolment.recordings import Recording

    rate, hop = 1000, 100
    starts = (*range(0, 3000, hop), *range(9000, 12000, hop), *range(15000, 16000, hop))
    r = Recording("f.wav", np.zeros(17000, np.float32), starts, rate, 0, 100.0)
    flights = r.flights(rate)
    assert flights[:30].tolist() == [0] * 30  # 0 to 3 s: one flight
    assert set(flights[30:60]) == {1}  # after 6 s unheard: the next
    assert set(flights[60:]) == {1}  # 3 s unheard: a gust, the same flight
