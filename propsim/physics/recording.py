"""The recording chain: what stands between the air and the file on a real drone.

Drawn per clip into the recipe (``recipe["recording"]``) when the airframe has a ``recording``
section, applied by ``synth.render`` after the acoustic mix, in the order of a real chain:
wind buffeting on the capsule, the capsule's response, automatic gain and compression, a DC
offset, clipping, then the band limit and smearing of a lossy codec.

Sources. Capsule: a MEMS or electret capsule rolls off below its vent's corner (typically 50 to
300 Hz) and has a port (Helmholtz) resonance of a few dB in the kHz range (TDK InvenSense
AN-1112, Microphone specifications explained; Knowles, SiSonic design guide). Wind: turbulent
pressure on an unshielded capsule is low-frequency, rising steeply below a few hundred Hz and
gusty, the main outdoor noise of drone microphones (Strasberg, J. Acoust. Soc. Am. 83(2), 1988,
Dimensional analysis of windscreen noise). Codecs: perceptual coders quantise short-time
spectra coarsely and drop what the louder parts mask (Brandenburg, MP3 and AAC explained,
AES 17th conf., 1999); the smearing is modelled as log-magnitude quantisation and a floor under
each frame's peak.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import signal

from propsim.io.schema import Range, spec
from propsim.physics.filters import butterworth_sos, peaking_biquad


@dataclass(frozen=True)
class Recording:
    """Ranges a clip's recording chain is drawn from."""
    highpass_hz: Range = spec((50.0, 300.0), gt=0)
    resonance_hz: Range = spec((2500.0, 6000.0), gt=0)
    resonance_db: Range = spec((0.0, 6.0), ge=0, le=20)
    lowpass_hz: Range = spec((3400.0, 7500.0), gt=0)
    compression_ratio: Range = spec((1.0, 4.0), ge=1, le=20)
    dc_offset: Range = spec((-0.02, 0.02), ge=-0.5, le=0.5)
    clip_level: Range = spec((0.2, 1.0), gt=0, le=1)  # clipping at this fraction of full scale
    wind_db: Range = spec((-40.0, -6.0), le=20)  # wind buffeting RMS re the clip's RMS
    codec_step_db: Range = spec((0.0, 6.0), ge=0, le=20)  # log-magnitude quantisation step
    codec_floor_db: Range = spec((-80.0, -40.0), le=0)  # bins this far under a frame's peak go


def draw_chain(settings: Recording, rng: np.random.Generator) -> dict:
    """One clip's chain, every value drawn in a fixed order."""
    out = {name: float(rng.uniform(*getattr(settings, name)))
           for name in Recording.__dataclass_fields__}
    out["wind_seed"] = int(rng.integers(2**63))
    return out


def apply_chain(x: np.ndarray, chain: dict, fs: int) -> np.ndarray:
    """The samples as the drone's recorder would have written them."""
    rms = float(np.sqrt(np.mean(np.square(x)))) + 1e-12
    x = x + wind_buffeting(len(x), fs, chain["wind_seed"]) * rms * 10 ** (chain["wind_db"] / 20)
    x = capsule(x, chain, fs)
    x = compress(x, chain["compression_ratio"], fs)
    x = np.clip(x + chain["dc_offset"], -chain["clip_level"], chain["clip_level"])
    return codec(x, chain, fs)


def wind_buffeting(n: int, fs: int, seed: int) -> np.ndarray:
    """Unit-RMS low-frequency turbulence: brown noise above 20 Hz, gusting over seconds."""
    rng = np.random.default_rng(seed)
    noise = signal.sosfilt(_wind_band(fs), np.cumsum(rng.standard_normal(n)))
    gust = np.interp(np.arange(n), np.linspace(0, n, max(2, n // fs * 2 + 2)),
                     np.abs(rng.standard_normal(max(2, n // fs * 2 + 2))))
    noise = noise * gust
    return noise / (np.sqrt(np.mean(np.square(noise))) + 1e-12)


@functools.lru_cache(maxsize=4)
def _wind_band(fs: int) -> np.ndarray:
    return signal.butter(2, [20.0, 200.0], "bandpass", fs=fs, output="sos")


def capsule(x: np.ndarray, chain: dict, fs: int) -> np.ndarray:
    """Vent high-pass, port resonance, and the band limit before the converter."""
    nyquist = fs / 2
    x = signal.sosfilt(butterworth_sos(2, chain["highpass_hz"], "highpass", fs), x)
    centre = min(chain["resonance_hz"], 0.9 * nyquist)
    b, a = peaking_biquad(centre, chain["resonance_db"], 2.0, fs)
    x = signal.lfilter(b, a, x)
    low = min(chain["lowpass_hz"], 0.95 * nyquist)
    return signal.sosfilt(butterworth_sos(6, low, "lowpass", fs), x)


def compress(x: np.ndarray, ratio: float, fs: int) -> np.ndarray:
    """Automatic gain: the level above the clip's median envelope is divided by ``ratio``."""
    if ratio <= 1.0:
        return x
    window = max(1, int(0.05 * fs))
    envelope = np.sqrt(moving_mean(np.square(x), window)) + 1e-9
    reference = np.median(envelope)
    gain = (np.maximum(envelope, reference) / reference) ** (1 / ratio - 1)
    return x * gain


def codec(x: np.ndarray, chain: dict, fs: int) -> np.ndarray:
    """Lossy-codec smearing: short-time log magnitudes quantised, masked bins dropped."""
    if chain["codec_step_db"] <= 0:
        return x
    z = short_time_spectra(x)
    magnitude = np.abs(z) + 1e-12
    level = 20 * np.log10(magnitude)
    step = chain["codec_step_db"]
    quantised = np.round(level / step) * step
    quantised[level < level.max(axis=1, keepdims=True) + chain["codec_floor_db"]] = -np.inf
    return overlap_added(z / magnitude * 10 ** (quantised / 20), len(x))


CODEC_FRAME = 512  # samples per codec frame, half of it the hop


def short_time_spectra(x: np.ndarray) -> np.ndarray:
    """``scipy.signal.stft(x, nperseg=CODEC_FRAME)[2].T`` bit for bit (periodic Hann, half
    overlap, half a frame of zeros at each end, zeros to a whole frame), frames by rows:
    scipy's general version spends longer checking and reshaping than transforming. A clip
    shorter than a frame (a low rate and a short clip) keeps the frame, zero-padded, where
    scipy would shorten it."""
    window, hop = _hann(CODEC_FRAME), CODEC_FRAME // 2
    padded = np.pad(x, (hop, hop))
    padded = np.pad(padded, (0, -(len(padded) - CODEC_FRAME) % hop))
    frames = np.lib.stride_tricks.sliding_window_view(padded, CODEC_FRAME)[::hop]
    return np.fft.rfft(frames * window, axis=1) / window.sum()


def overlap_added(spectra: np.ndarray, length: int) -> np.ndarray:
    """The inverse of ``short_time_spectra``, ``length`` samples: ``scipy.signal.istft``'s
    windowed overlap-add, divided by the summed squared windows, bit for bit."""
    window, hop = _hann(CODEC_FRAME), CODEC_FRAME // 2
    frames = np.fft.irfft(spectra * window.sum(), CODEC_FRAME, axis=1) * window
    count = len(frames)
    out, norm = np.zeros((count + 1) * hop), np.zeros((count + 1) * hop)
    out[: count * hop] += frames[:, :hop].ravel()
    out[hop:] += frames[:, hop:].ravel()
    squared = window * window
    norm[: count * hop] += np.tile(squared[:hop], count)
    norm[hop:] += np.tile(squared[hop:], count)
    return out[hop:hop + length] / norm[hop:hop + length]  # out spans the padded input


@functools.lru_cache(maxsize=2)
def _hann(n: int) -> np.ndarray:
    return signal.get_window("hann", n)


def moving_mean(x: np.ndarray, window: int) -> np.ndarray:
    """``np.convolve(x, np.ones(window) / window, "same")`` for x >= 0 in O(n), from a running
    sum: the mean of x[i - window // 2 : i + (window - 1) // 2 + 1], zeros outside."""
    total = np.concatenate(([0.0], np.cumsum(x, dtype=np.float64)))
    stop = np.minimum(np.arange(len(x)) + (window - 1) // 2 + 1, len(x))
    start = np.maximum(np.arange(len(x)) - window // 2, 0)
    # the running sum's rounding can leave a hair under zero where x is all zeros
    return np.maximum(total[stop] - total[start], 0.0) / window
