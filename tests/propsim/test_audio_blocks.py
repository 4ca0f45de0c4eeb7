"""Long recordings in blocks: joined blocks are the whole file, checks see every sample."""

import numpy as np
import pytest
import soundfile as sf

from propsim.io.audio import read_audio, resample
from propsim.io.audio_blocks import mono_blocks, resampled_blocks, scan_audio, spans
from propsim.io.errors import UserError


def _noise(path, rate, seconds, channels=2, seed=0):
    x = np.random.default_rng(seed).standard_normal((int(rate * seconds), channels)) * 0.1
    sf.write(path, x.astype(np.float32), rate, subtype="FLOAT")
    return path


@pytest.mark.parametrize("rate", [16000, 22050, 44100, 48000])
def test_resampled_blocks_join_into_the_whole_file_resampled(tmp_path, rate):
    path = _noise(tmp_path / "a.wav", rate, 3.3)
    whole, _ = read_audio(path)
    blocks = list(resampled_blocks(path, scan_audio(path, block=5000), 16000, block=5000))
    assert len(blocks) > 5 and max(len(b) for b in blocks) <= 5000 * 16000 / rate + 1
    np.testing.assert_array_equal(np.concatenate(blocks), resample(whole, rate, 16000))


def test_scan_measures_the_whole_file_as_read_audio_would(tmp_path):
    path = _noise(tmp_path / "a.wav", 16000, 2.0)
    whole, _ = read_audio(path)
    info = scan_audio(path, block=777)
    assert (info.rate, info.frames) == (16000, len(whole))
    assert info.rms == pytest.approx(np.sqrt(np.mean(whole.astype(np.float64) ** 2)), rel=1e-9)
    assert info.peak == np.abs(whole).max()


def test_scan_refuses_nan_in_a_late_block_empty_files_and_pipes(tmp_path):
    x = np.zeros(40000, np.float32) + 0.1
    x[-3] = np.nan
    sf.write(tmp_path / "nan.wav", x, 16000, subtype="FLOAT")
    with pytest.raises(UserError, match="nan.wav: audio holds NaN"):
        scan_audio(tmp_path / "nan.wav", block=1000)
    sf.write(tmp_path / "empty.wav", np.zeros(0, np.float32), 16000, subtype="FLOAT")
    with pytest.raises(UserError, match="empty"):
        scan_audio(tmp_path / "empty.wav")
    (tmp_path / "notes.wav").write_text("not audio")
    with pytest.raises(UserError, match="notes.wav: cannot read audio"):
        scan_audio(tmp_path / "notes.wav")


def test_mono_blocks_never_exceed_the_block(tmp_path):
    path = _noise(tmp_path / "a.wav", 16000, 1.0)
    sizes = [len(b) for b in mono_blocks(path, 3000)]
    assert max(sizes) == 3000 and sum(sizes) == 16000


def test_spans_cover_every_sample_once_per_step_and_the_tail():
    x = np.arange(23, dtype=np.float32)
    got = list(spans(iter(np.array_split(x, 4)), 8, 4))
    assert [int(s[0]) for s in got] == [0, 4, 8, 12, 16]
    assert all(len(s) == 8 for s in got[:-1]) and got[-1].tolist() == list(range(16, 23))


def test_an_excerpt_is_the_whole_file_resampled_there(tmp_path):
    from propsim.io.audio import load_audio
    from propsim.io.audio_blocks import resampled_excerpt, resampled_length

    rng = np.random.default_rng(3)
    path = tmp_path / "x48k.wav"
    sf.write(path, (0.1 * rng.standard_normal(48000 * 3)).astype(np.float32), 48000,
             subtype="FLOAT")
    whole = load_audio(path, 16000)
    assert resampled_length(48000 * 3, 48000, 16000) == len(whole)
    for first, last in [(0, 100), (7777, 23333), (len(whole) - 16000, len(whole))]:
        np.testing.assert_allclose(resampled_excerpt(path, 16000, first, last),
                                   whole[first:last], atol=1e-6)
    np.testing.assert_array_equal(resampled_excerpt(path, 48000, 5, 9),
                                  load_audio(path, 48000)[5:9])
