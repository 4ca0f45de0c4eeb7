"""propsim.listening.rpm hears the mean shaft rpm of the rotors, not the loudest one's, and `diag
rpm`."""

import json

import numpy as np
import pytest
import soundfile as sf

from diag.cli import main
from propsim.datasets.airframe import AIRFRAMES, THRUST_LEVELS, load_airframe, parse_airframe
from propsim.datasets.dataset import render_clip
from propsim.io.audio import read_audio
from propsim.io.schema import load_yaml_file
from propsim.listening import rpm
from propsim.listening.rpm import estimate_bpf, track_rpm


# quad_b in the fast tier, every other shipped airframe in the slow one
@pytest.mark.parametrize("path", [
    p if p.stem == "quad_b" else pytest.param(p, marks=pytest.mark.slow)
    for p in sorted(AIRFRAMES.glob("*.yaml"))], ids=lambda p: p.stem)
def test_within_one_percent_on_every_airframe(path):
    # Seed 3 draws rotors about 5% apart, the case that pulled the old centroid 1.7% off.
    frame = load_airframe(path)
    for thrust in THRUST_LEVELS:
        samples, sidecar = render_clip(frame, "healthy", thrust, 3, 6.0)
        truth = np.mean(sidecar["rotor_rpm"])
        track = track_rpm(samples, frame.sample_rate, frame.propeller.blades)
        assert track.median_rpm == pytest.approx(truth, rel=0.01), thrust
        assert len(track.rpm) == 11 and np.all(np.abs(track.rpm / truth - 1) < 0.03)


def _unbalanced(name, residual_db, seed=0, seconds=3.0):
    """A healthy clip whose props are so unbalanced that every shaft order is heard."""
    data = load_yaml_file(AIRFRAMES / f"{name}.yaml")
    data["variation"]["residual_imbalance_db"] = [residual_db, residual_db]
    frame = parse_airframe(data, name)
    samples, sidecar = render_clip(frame, "healthy", "medium", seed, seconds)
    return samples, frame.propeller.blades, np.mean(sidecar["rotor_rpm"])


@pytest.mark.parametrize("name", ["quad_a", "quad_7in"])
def test_loud_shaft_orders_do_not_divide_the_bpf(name):
    # A real propeller is never perfectly balanced: the Mambo's shaft orders sit about 10 dB
    # under its blade-pass tones, and the comb of all shaft orders must not win.
    for residual_db in (-8.0, -40.0):
        samples, blades, truth = _unbalanced(name, residual_db)
        bpf = estimate_bpf(samples, 16000)
        assert bpf / blades * 60 == pytest.approx(truth, rel=0.01), residual_db


def test_cli_json_and_text(tmp_path, capsys):
    samples, blades, truth = _unbalanced("quad_7in", -40.0)
    path = tmp_path / "clip.flac"
    sf.write(path, np.stack([samples, samples], axis=1), 16000)  # stereo FLAC
    assert main(["rpm", str(path), "--blades", str(blades), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rpm"] == pytest.approx(truth, rel=0.01)
    assert out["bpf_hz"] == pytest.approx(truth * blades / 60, rel=0.01)
    assert len(out["track"]) == 5 and all(len(point) == 2 for point in out["track"])
    assert main(["rpm", str(path), "--blades", str(blades)]) == 0
    assert capsys.readouterr().out.split()[1] == "rpm"


@pytest.mark.parametrize("argv,match", [(["--blades", "0"], "blades"),
                                        (["--blades", "2", "--fmin", "0"], "fmin"),
                                        (["--blades", "x"], "invalid int")])
def test_cli_errors(tmp_path, capsys, argv, match):
    path = tmp_path / "clip.wav"
    sf.write(path, np.sin(np.arange(16000) * 0.2), 16000)
    assert main(["rpm", str(path), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err


def test_cli_unreadable(tmp_path, capsys):
    (tmp_path / "x.wav").write_bytes(b"RIFF....")
    assert main(["rpm", str(tmp_path / "x.wav"), "--blades", "2"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.parametrize("name,blades,low,high", [("bebop", 3, 7000, 10000),
                                                  ("membo", 2, 16000, 21000)])
def test_real_drones_steady_and_plausible(realdata, name, blades, low, high):
    # Bebop 2 (three-blade, about 500 g) and Mambo (two-blade, about 60 g) hover near 8,500 and
    # 18,600 rpm; most raw clips must agree with the median to 10%.
    files = sorted(p for p in (realdata / "alemadi" / name).glob("*.wav")
                   if not p.name.startswith("mixed_"))[:60]
    rpm = np.array([track_rpm(*read_audio(p), blades).median_rpm for p in files])
    assert low < np.median(rpm) < high
    assert np.mean(np.abs(rpm / np.median(rpm) - 1) < 0.1) > 0.7


def test_causal_track_never_reads_audio_after_its_frame():
    # An online detector may only use the past: replace everything after 3 s by a loud comb at
    # 1.6x the blade-pass frequency. The whole-clip tracker follows the new tone even in the
    # first frames; the causal one keeps every frame that ended by 3 s exactly as it was.
    frame = load_airframe("quad_a")
    fs, blades = frame.sample_rate, frame.propeller.blades
    samples, sidecar = render_clip(frame, "healthy", "medium", 3, 6.0)
    truth = np.mean(sidecar["rotor_rpm"])
    cut = 3 * fs
    t = np.arange(len(samples) - cut) / fs
    changed = samples.copy()
    changed[cut:] = 0.5 * sum(np.sin(2 * np.pi * h * 1.6 * truth / 60 * blades * t) / h
                              for h in range(1, 6))
    past = slice(0, 5)  # frames of 1 s every 0.5 s that end by 3 s
    causal = track_rpm(samples, fs, blades, causal=True).rpm
    assert np.array_equal(track_rpm(changed, fs, blades, causal=True).rpm[past], causal[past])
    assert np.all(np.abs(causal[past] / truth - 1) < 0.01)
    whole = track_rpm(changed, fs, blades).rpm[past]
    assert np.all(np.abs(whole / truth - 1) > 0.3)  # what the whole-clip mean does instead


def test_plateau_slices_and_median_are_the_masks_and_np_median_bit_for_bit():
    # The tracker's plateau and floor bands are slices and its median a partition: the rpm a
    # user reads must stay what the boolean masks and np.median gave.
    freqs = np.fft.rfftfreq(32768, 1 / 16000)
    rng = np.random.default_rng(0)
    for centre in rng.uniform(50, 4000, 200):
        lo, hi = centre * (1 - rpm.PLATEAU), centre * (1 + rpm.PLATEAU)
        mask = (freqs > lo) & (freqs < hi)
        assert np.array_equal(freqs[rpm._plateau(freqs, centre)], freqs[mask])
    for n in (1, 2, 7, 60, 61):
        values = rng.exponential(size=n)
        assert rpm._median(values) == np.median(values)
    power = rng.exponential(size=len(freqs))
    for bpf, h in ((150.0, 3), (150.0, 10), (80.0, 10), (400.0, 1)):
        between = np.zeros(len(freqs), bool)
        for g in ((h - 0.5) * bpf, (h + 0.5) * bpf):
            between |= (freqs > g * (1 - rpm.PLATEAU)) & (freqs < g * (1 + rpm.PLATEAU))
        assert rpm._floor(bpf, h, freqs, power) == float(np.median(power[between])) + 1e-30


def test_picks_score_only_the_candidates_near_a_centre_bit_for_bit():
    # _picks_near scores only the candidates within SEARCH_SPAN of some frame's centre; the
    # picks must be those of scoring every candidate, a frame with none near included.
    rng = np.random.default_rng(1)
    fs = 16000
    freqs = np.fft.rfftfreq(32768, 1 / fs)
    power = rng.exponential(size=(6, len(freqs)))
    power[:, 2000:2100] *= 50  # a tone, so the scores are not all alike
    candidates = rpm._candidates(fs, 60.0, 2500.0)
    scores = rpm._harmonic_scores(power, freqs, candidates, fs)

    def scoring_all(centres):
        centres = np.broadcast_to(centres, (len(power),))[:, None]
        near = (candidates > centres / rpm.SEARCH_SPAN) & (candidates < centres * rpm.SEARCH_SPAN)
        picks = candidates[np.argmax(np.where(near, scores, -np.inf), axis=1)]
        return [rpm._mean_of_rotors(f, freqs, p, fs) for f, p in zip(picks, power)]

    for centres in (np.array([100.0, 130.0, 250.0, 251.0, 900.0, 9000.0]),  # 9 kHz: none near
                    300.0):
        assert np.array_equal(rpm._picks_near(power, freqs, fs, candidates, centres),
                              scoring_all(centres))
