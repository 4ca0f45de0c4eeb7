"""``diag export --int8 --calibration``: a calibration clip is read only as far as its windows
go (issue 25: clips were read whole), and the windows kept stay bounded however many clips."""

import numpy as np
import pytest
import soundfile as sf

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from diag.core import onnx_export  # noqa: E402
from diag.core.admission import admitted_spectrogram  # noqa: E402
from diag.core.model_file import load_model  # noqa: E402
from diag.core.numpy_features import spectrogram  # noqa: E402
from propsim.io import audio_blocks  # noqa: E402
from propsim.io.audio import read_audio  # noqa: E402
from propsim.io.errors import UserError  # noqa: E402

RATE = 16000


def _flight(path, seconds, rate=RATE, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(int(rate * seconds)) / rate
    x = sum(0.1 * np.sin(2 * np.pi * f * t) for f in (80, 160, 320, 1170))
    sf.write(path, (x + 0.02 * rng.standard_normal(len(t))).astype(np.float32), rate,
             subtype="FLOAT")
    return path


@pytest.fixture
def counted(monkeypatch):
    """Samples read through audio_blocks, and no whole-file read at all."""
    read = {"samples": 0}
    blocks = audio_blocks.mono_blocks

    def counting(*args, **kwargs):
        for block in blocks(*args, **kwargs):
            read["samples"] += len(block)
            yield block

    monkeypatch.setattr(audio_blocks, "mono_blocks", counting)
    monkeypatch.setattr(sf, "read", lambda *a, **k: pytest.fail("a clip was read whole"))
    return read


def test_a_long_clip_is_read_only_as_far_as_its_windows(untrained, tmp_path, counted,
                                                        monkeypatch):
    monkeypatch.setattr(onnx_export, "MAX_CALIBRATION_WINDOWS", 4)
    loaded = load_model(untrained)
    clip = _flight(tmp_path / "long.wav", 40.0)
    windows = onnx_export.calibration_windows(loaded, [clip])
    frames = onnx_export.window_frames(loaded)
    assert len(windows) == 4 and all(w.shape == (loaded.features.n_bins, frames) for w in windows)
    seconds = onnx_export.calibration_seconds(loaded.features, frames)
    assert seconds < 6 and counted["samples"] == int(np.ceil(seconds * RATE))  # of 40 s


def test_a_clip_shorter_than_its_windows_gives_what_reading_it_whole_gave(untrained, tmp_path):
    loaded = load_model(untrained)
    clips = [_flight(tmp_path / f"c{i}.wav", 3.0, seed=i) for i in range(3)]
    frames = onnx_export.window_frames(loaded)
    before = []
    for clip in clips:
        samples, rate = read_audio(clip)
        spec = admitted_spectrogram(samples, rate, loaded.features, clip, spectrogram)
        before += [spec[:, i:i + frames] for i in range(0, spec.shape[1] - frames + 1, frames)]
    now = onnx_export.calibration_windows(loaded, clips)
    assert len(now) == len(before) > 0
    assert all(np.array_equal(a, b) for a, b in zip(now, before))


def test_many_clips_keep_a_bounded_set_of_windows(untrained, tmp_path, monkeypatch):
    """20 clips of 2 windows each, with room for 2: every clip is admitted, the windows held
    are halved as they pile up, and the 2 given come from across the clips, not the first."""
    monkeypatch.setattr(onnx_export, "MAX_CALIBRATION_WINDOWS", 2)
    loaded = load_model(untrained)
    clips = [_flight(tmp_path / f"c{i}.wav", 4.0, seed=i) for i in range(20)]
    admitted_clips = []
    admitted = onnx_export.admitted_spectrogram

    def spy(samples, rate, *args):
        admitted_clips.append(len(samples))
        return admitted(samples, rate, *args)

    monkeypatch.setattr(onnx_export, "admitted_spectrogram", spy)
    windows = onnx_export.calibration_windows(loaded, clips)
    assert len(windows) == 2 and len(admitted_clips) == 20
    first = onnx_export.calibration_windows(loaded, clips[:1])
    assert not np.array_equal(windows[1], first[1])


def test_the_start_of_a_clip_is_admitted_as_a_whole_clip_is(untrained, tmp_path):
    loaded = load_model(untrained)
    quiet = tmp_path / "quiet.wav"
    sf.write(quiet, np.zeros(5 * RATE, np.float32), RATE, subtype="FLOAT")
    with pytest.raises(UserError, match="quiet.wav: silent"):
        onnx_export.calibration_windows(loaded, [quiet])
    broken = tmp_path / "nan.wav"
    x = np.full(5 * RATE, 0.1, np.float32)
    x[7] = np.nan
    sf.write(broken, x, RATE, subtype="FLOAT")
    with pytest.raises(UserError, match="nan.wav: audio holds NaN"):
        onnx_export.calibration_windows(loaded, [broken])
