"""Hear the rpm: blade-pass frequency and shaft rpm over time, from audio alone.

Three steps on Hann-window power spectra of ``frame_s`` frames:

1. **Harmonic sum** (coarse): a candidate blade-pass frequency f scores the log power near its
   harmonics h*f minus the log power half-way between them, (h - 1/2)*f. The bands are a few
   percent wide, so the slightly different speeds of four rotors count as one tone, and the
   half-way term rejects f/2 (whose odd multiples fall on noise) and 2f (whose half-way points
   fall on real harmonics). The clip's mean spectrum picks the tone; each frame then searches
   within 15% of it, so an octave error in one noisy frame cannot make the track jump.
2. **Unfold**: a real propeller is never perfectly balanced, so its shaft orders are heard
   faintly between the blade-pass harmonics, and the harmonic sum may pick the shaft rate
   itself. If every m-th harmonic of the pick towers over its neighbours (FOLD_DB), the pick
   was BPF/m. (A broken blade makes the shaft orders loud; the pick is then the shaft rate, and it
   stays so, which is what a comb that regular means.)
3. **Mean of the rotors** (fine): around each harmonic the rotors' tones form a plateau a few
   percent wide. A power-weighted centroid of it leans towards the loudest rotor (the nearest
   one, and the fastest, since loudness grows with rpm^2); weighting each frequency by its level
   in dB above the local floor weighs every rotor's tone nearly alike, so the centroid sits at
   the mean of the rotors. The harmonics' estimates are averaged, weighted by their peak SNR.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HARMONICS = 8  # harmonics in the coarse score
BAND = 0.02  # relative half-width of a harmonic's band in the coarse score
CANDIDATE_STEP = 0.002  # relative spacing of candidate frequencies
SEARCH_SPAN = 1.15  # a frame's pick stays within this factor of the clip's: thrust 0.75x to 1.3x
FOLD_DB = 5.0  # every m-th harmonic this much louder than its neighbours: the pick was BPF / m
AUDIBLE_DB = 10.0  # a harmonic this far above the noise between harmonics is heard
PLATEAU = 0.05  # relative half-width around a harmonic where the rotors' tones sit
PLATEAU_MARGIN_DB = 6.0  # levels counted from this far above the floor
SMOOTHING = 0.003  # relative width of the moving average over the spectrum before weighting
FINE_HARMONICS = 10
TOP_HZ = 4000.0  # harmonics above this are too smeared by rpm wander to help


@dataclass(frozen=True)
class RpmTrack:
    times_s: np.ndarray
    bpf_hz: np.ndarray
    blades: int

    @property
    def rpm(self) -> np.ndarray:
        return self.bpf_hz / self.blades * 60

    @property
    def median_rpm(self) -> float:
        return float(np.median(self.rpm))

    @property
    def median_bpf_hz(self) -> float:
        return float(np.median(self.bpf_hz))

    def to_dict(self) -> dict:
        """What ``diag rpm --json`` prints."""
        return {"rpm": round(self.median_rpm, 2), "bpf_hz": round(self.median_bpf_hz, 3),
                "blades": self.blades,
                "track": [[round(float(t), 4), round(float(r), 2)]
                          for t, r in zip(self.times_s, self.rpm)]}


def estimate_bpf(samples: np.ndarray, fs: int, fmin: float = 60.0, fmax: float = 2500.0) -> float:
    """Blade-pass frequency (Hz) of a stretch of multirotor audio, taken as one frame."""
    samples = np.asarray(samples, dtype=np.float64)
    track = _bpf_frames(samples[None, :], fs, fmin, fmax)
    return float(track[0])


def track_rpm(samples: np.ndarray, fs: int, blades: int, frame_s: float = 1.0,
              hop_s: float = 0.5, fmin: float = 60.0, fmax: float = 2500.0,
              causal: bool = False) -> RpmTrack:
    """BPF every ``hop_s`` over frames of ``frame_s`` (the whole clip if it is shorter).

    ``causal``: each frame's search centre comes from the mean spectrum of that frame and the
    ones before it only, so the estimate at time t never depends on audio after its frame (an
    online detector's view); otherwise from the whole clip's mean spectrum."""
    samples = np.asarray(samples, dtype=np.float64)
    frame = min(len(samples), int(frame_s * fs))
    hop = max(1, int(hop_s * fs))
    starts = np.arange(0, len(samples) - frame + 1, hop)
    frames = samples[starts[:, None] + np.arange(frame)[None, :]]
    return RpmTrack((starts + frame / 2) / fs, _bpf_frames(frames, fs, fmin, fmax, causal),
                    blades)


def _bpf_frames(frames: np.ndarray, fs: int, fmin: float, fmax: float,
                causal: bool = False) -> np.ndarray:
    """Blade-pass frequency of each row of ``frames``."""
    power, freqs = frame_power(frames, fs)
    if causal:
        return bpf_of_frames_causal(power, freqs, fs, fmin, fmax)
    return bpf_of_frames(power, power.mean(axis=0), freqs, fs, fmin, fmax)


def frame_power(frames: np.ndarray, fs: int) -> tuple[np.ndarray, np.ndarray]:
    """Hann-window power spectrum of each row of ``frames``, and its frequencies."""
    length = frames.shape[1]
    n_fft = 1 << int(np.ceil(np.log2(max(length, 2) * 2)))
    centred = frames - frames.mean(axis=1, keepdims=True)
    power = np.abs(np.fft.rfft(centred * np.hanning(length), n_fft, axis=1)) ** 2
    return power, np.fft.rfftfreq(n_fft, 1 / fs)


def bpf_of_frames(power: np.ndarray, mean: np.ndarray, freqs: np.ndarray, fs: int,
                  fmin: float, fmax: float) -> np.ndarray:
    """Blade-pass frequency of each frame's ``power``, searched near the one ``mean`` (the
    whole recording's mean spectrum) holds."""
    candidates = _candidates(fs, fmin, fmax)
    overall = candidates[np.argmax(_harmonic_scores(mean[None], freqs, candidates, fs)[0])]
    return _picks_near(power, freqs, fs, candidates, _unfold(overall, freqs, mean, fs))


def bpf_of_frames_causal(power: np.ndarray, freqs: np.ndarray, fs: int, fmin: float,
                         fmax: float) -> np.ndarray:
    """As ``bpf_of_frames``, but each frame searches near the tone of the running mean of the
    spectra up to and including its own, so no frame's estimate reads a later frame."""
    candidates = _candidates(fs, fmin, fmax)
    running = np.cumsum(power, axis=0) / np.arange(1, len(power) + 1)[:, None]
    tones = candidates[np.argmax(_harmonic_scores(running, freqs, candidates, fs), axis=1)]
    centres = np.array([_unfold(f, freqs, m, fs) for f, m in zip(tones, running)])
    return _picks_near(power, freqs, fs, candidates, centres)


def _candidates(fs: int, fmin: float, fmax: float) -> np.ndarray:
    fmax = min(fmax, 0.45 * fs / 3)  # at least three harmonics below Nyquist
    return fmin * (1 + CANDIDATE_STEP) ** np.arange(
        int(np.log(fmax / fmin) / np.log1p(CANDIDATE_STEP)) + 1)


def _picks_near(power, freqs, fs, candidates, centres) -> np.ndarray:
    """Each frame's best candidate within SEARCH_SPAN of its centre (one for all, or one per
    frame), refined to the mean of the rotors."""
    centres = np.broadcast_to(np.asarray(centres, float), (len(power),))[:, None]
    near = (candidates > centres / SEARCH_SPAN) & (candidates < centres * SEARCH_SPAN)
    # Only the candidates some frame may pick are scored (a tenth of them): each score is a
    # function of its own candidate and frame, so the picks are those of scoring all of them.
    # A frame with none near picks the first candidate, as argmax over all -inf does.
    seen = np.flatnonzero(near.any(axis=0))
    picks = np.full(len(power), candidates[0])
    if len(seen):
        span = slice(seen[0], seen[-1] + 1)
        scores = _harmonic_scores(power, freqs, candidates[span], fs)
        best = candidates[span][np.argmax(np.where(near[:, span], scores, -np.inf), axis=1)]
        picks = np.where(near.any(axis=1), best, candidates[0])
    return np.array([_mean_of_rotors(f, freqs, p, fs) for f, p in zip(picks, power)])


def _harmonic_scores(power: np.ndarray, freqs: np.ndarray, candidates: np.ndarray,
                     fs: int) -> np.ndarray:
    """Harmonic-sum contrast of every candidate in every frame, shape (frames, candidates)."""
    cumulative = np.concatenate([np.zeros((len(power), 1)), np.cumsum(power, axis=1)], axis=1)
    # 1e-300 keeps a frame of digital silence (zeros between flights) finite: log(0) is -inf.
    floor = power.mean(axis=1, keepdims=True)[:, :, None] * 1e-6 + 1e-300

    def band_log_power(centres):
        lo = np.searchsorted(freqs, centres * (1 - BAND))
        hi = np.searchsorted(freqs, centres * (1 + BAND))
        width = np.maximum(hi - lo, 1)
        return np.log((cumulative[:, hi] - cumulative[:, lo]) / width + floor)

    h = np.arange(1, HARMONICS + 1)[:, None]
    heard = h * candidates * (1 + BAND) < 0.45 * fs  # harmonics above that are not counted
    contrast = band_log_power(h * candidates) - band_log_power((h - 0.5) * candidates)
    return np.where(heard, contrast, 0.0).sum(axis=1) / heard.sum(axis=0)


def _unfold(f: float, freqs: np.ndarray, power: np.ndarray, fs: int) -> float:
    """m * f while every m-th harmonic of f stands FOLD_DB above its two neighbours (step 2).

    Only the orders up to the last one heard above the noise count (a comb that ends must not
    look like one whose every other tone is missing); the median of the local contrasts shrugs
    off a stray tone. m is 2 or 3, again and again, so four- and six-blade props unfold in two
    steps."""
    for _ in range(3):
        orders = np.arange(1, int(min(TOP_HZ, 0.45 * fs) / f) + 1)
        levels = _band_db(power, freqs, orders * f)
        noise = np.median(_band_db(power, freqs, (orders - 0.5) * f))
        heard = np.flatnonzero(levels > noise + AUDIBLE_DB)
        levels = levels[: heard[-1] + 1] if len(heard) else levels[:0]
        lifts = {}
        for m in (2, 3):
            k = np.arange(m, len(levels), m) - 1  # orders m, 2m, ... with a right neighbour
            if len(k) >= 2:
                lifts[m] = float(np.median(levels[k] - (levels[k - 1] + levels[k + 1]) / 2))
        m = max(lifts, key=lifts.get, default=None)
        if m is None or lifts[m] < FOLD_DB:
            return f
        f = m * f
    return f


def _band_db(power: np.ndarray, freqs: np.ndarray, centres: np.ndarray) -> np.ndarray:
    cumulative = np.concatenate([[0.0], np.cumsum(power)])
    lo = np.minimum(np.searchsorted(freqs, centres * (1 - BAND)), len(freqs) - 1)
    hi = np.maximum(np.searchsorted(freqs, centres * (1 + BAND)), lo + 1)
    return 10 * np.log10((cumulative[hi] - cumulative[lo]) / (hi - lo) + 1e-30)


def _mean_of_rotors(bpf: float, freqs: np.ndarray, power: np.ndarray, fs: int) -> float:
    """The rotors' mean blade-pass frequency near ``bpf``, from the dB-weighted centroid of
    each harmonic's plateau (see step 3); ``bpf`` itself if no harmonic stands out."""
    df = freqs[1] - freqs[0]
    estimates, weights = [], []
    for h in range(1, FINE_HARMONICS + 1):
        centre = h * bpf
        if centre * (1 + PLATEAU) > min(TOP_HZ, 0.45 * fs):
            break
        band = _plateau(freqs, centre)
        k = int(round(SMOOTHING * centre / df))
        level = np.convolve(power[band], np.ones(2 * k + 1) / (2 * k + 1), mode="same")
        above = 10 * np.log10(level / _floor(bpf, h, freqs, power) + 1e-30)
        weight = np.maximum(above - PLATEAU_MARGIN_DB, 0.0)
        if weight.sum() > 0:
            estimates.append(np.sum(freqs[band] * weight) / weight.sum() / h)
            weights.append(above.max())
    return float(np.average(estimates, weights=weights)) if estimates else float(bpf)


def _plateau(freqs: np.ndarray, centre: float) -> slice:
    """The bins strictly within PLATEAU of ``centre`` in the ascending ``freqs``: the bins of
    ``(freqs > lo) & (freqs < hi)``, as a slice (a mask over the whole spectrum per harmonic
    and frame was most of the tracker's time)."""
    lo = int(np.searchsorted(freqs, centre * (1 - PLATEAU), side="right"))
    return slice(lo, max(lo, int(np.searchsorted(freqs, centre * (1 + PLATEAU)))))


def _floor(bpf: float, h: int, freqs: np.ndarray, power: np.ndarray) -> float:
    """Median power half-way to the neighbouring harmonics: noise, not tones."""
    below, above = _plateau(freqs, (h - 0.5) * bpf), _plateau(freqs, (h + 0.5) * bpf)
    if above.start < below.stop:  # the two bands overlap: their union is one run of bins
        between = power[below.start:max(below.stop, above.stop)]
    else:
        between = np.concatenate([power[below], power[above]])
    return _median(between) + 1e-30 if len(between) else 1e-30


def _median(values: np.ndarray) -> float:
    """``np.median`` of a 1-D float array, bit for bit, without its per-call overhead."""
    n = len(values)
    middle = np.partition(values, [(n - 1) // 2, n // 2])
    return float((middle[(n - 1) // 2] + middle[n // 2]) / 2) if n % 2 == 0 \
        else float(middle[n // 2])
