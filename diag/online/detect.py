"""The streaming detector: audio in hops, a sliding window of spectrogram frames, an alarm.

Every hop only the new STFT frames are computed, from a sample buffer shorter than one frame
plus one frame hop; their band power joins a ring of the window's frames. The model's input is
then exactly ``features.spectrogram`` of the audio those frames cover (up to float rounding):
that function scales the clip to unit RMS and removes the mean log power, so the ring also keeps
each frame's sample energy, from which the window's RMS follows without touching old samples.

The model's P(faulty) (1 - P(healthy)) goes to a decision rule (diag/online/rules.py) that decides
the alarm. The detector is also a policy for ``diag/PropFault-v0``: ``detector(observation)``
returns 1 (alarm) or 0; call ``reset()`` between episodes.

A ``.pt`` model runs in torch; an ``.onnx`` model (``diag export``) runs in ONNX Runtime with
the frames made in numpy, so this module imports no torch itself: a drone needs none.
"""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path
from typing import NamedTuple

import numpy as np

from diag.core.feature_settings import FeatureSettings
from diag.core.open_model import open_model
from diag.core.verdict import p_faulty
from diag.online.detector_file import calibrated_rule, check_hop, read_detector_file
from diag.online.frame_stream import FrameStream, frame_mean_squares, streams_frames
from diag.online.recording import first_alarm_in, watchable
from diag.online.rules import Cusum, KOfN
from propsim.io.errors import UserError

DEFAULT_HOP_S = 0.1  # the environment's hop; run_file reads files in hops of this length


class Decision(NamedTuple):
    p_faulty: float  # NaN until the window has filled
    statistic: float  # the rule's statistic (k-of-n: high hops among the last n; CUSUM: S)
    alarm: bool


class FrameRing:
    """The newest ``size`` band-power frames of a stream, made incrementally."""

    def __init__(self, settings: FeatureSettings, size: int, backend: str = "torch"):
        self.settings, self.size = settings, size
        self.maths = frame_maths(settings, backend)
        self.reset()

    def reset(self) -> None:
        self._pending = np.zeros(0, np.float32)  # samples from the next frame's start on
        self._power: deque = deque(maxlen=self.size)  # (bins,) raw band power per frame
        self._lead: deque = deque(maxlen=self.size)  # energy of each frame's first hop of samples
        self._full = 0.0  # energy of the newest frame's n_fft samples
        # the frames the last push completed: band power (bins, new), mean square of each
        # frame's samples (new,); a streaming model encodes these alone (frame_stream.py)
        self.new_frames = None

    @property
    def full(self) -> bool:
        return len(self._power) == self.size

    def push(self, samples: np.ndarray) -> int:
        """Add samples; returns how many new frames they completed."""
        s = self.settings
        x = np.concatenate([self._pending, np.asarray(samples, np.float32)])
        n = s.frames(len(x))
        if n == 0:
            self._pending = x
            return 0
        power = self.maths.band_power(x[: s.n_fft + (n - 1) * s.hop])
        sq = x.astype(np.float64) ** 2
        for i in range(n):
            self._power.append(power[:, i])
            self._lead.append(sq[i * s.hop:(i + 1) * s.hop].sum())
        self._full = sq[(n - 1) * s.hop:(n - 1) * s.hop + s.n_fft].sum()
        self._pending = x[n * s.hop:]
        energy = np.concatenate([[0.0], np.cumsum(sq)])
        self.new_frames = (power, frame_mean_squares(energy, n, s.n_fft, s.hop))
        return n

    def spectrogram(self):
        """``features.spectrogram`` of the audio under the ring's frames, (bins, frames)."""
        s = self.settings
        # Energy of the covered span: the first hop of every frame but the newest, then the
        # newest frame whole. Unit RMS scales the power by 1 / mean square.
        energy = sum(list(self._lead)[:-1]) + self._full
        mean_square = max(energy / (s.n_fft + (len(self._power) - 1) * s.hop), 1e-24)
        return self.maths.log_power(self.maths.stack(self._power) / mean_square)


def frame_maths(settings: FeatureSettings, backend: str):
    """The STFT and log of the frame ring: torch for a torch model, numpy for ONNX Runtime."""
    if settings.order_bpf_hz:
        # The ring keeps frames on the time axis; an order-tracked model needs each window
        # resampled at its own heard rpm, which the ring cannot do frame by frame.
        raise UserError(f"this model reads order-tracked clips (order_bpf_hz "
                        f"{settings.order_bpf_hz:g}); the streaming detector, diag watch and "
                        f"diag latency need a model on the plain spectrogram")
    if backend == "torch":
        from diag.core.features import TorchFrames

        return TorchFrames(settings)
    from diag.core.numpy_features import NumpyFrames

    return NumpyFrames(settings)


class StreamingDetector:
    """P(faulty) over a sliding window, updated every hop, and a decision rule on it.

    ``model_file``: a path (``.pt``, or ``.onnx`` for ONNX Runtime) or a loaded model. By
    default the detector uses the settings that ``diag latency`` calibrated for this model file
    (``MODEL.detector.json``, see diag/online/detector_file.py): its rule, window and
    every_n_hops; ``calibration`` holds them (None when there are none, and then the bare
    defaults below apply). ``window_s``: the window the model judges (default: the calibrated
    one, else the model's own training window, which paper_cnn requires). ``rule``: a KOfN or
    Cusum (default: the calibrated one, else Cusum()); ``threshold`` overrides the rule's.
    ``every_n_hops``: run the model on every n-th hop only (the rule sees only those), trading
    delay for compute (default: the calibrated one, else 1). ``calibrated=False`` ignores the
    detector file (``diag latency`` itself, which makes it).
    """

    def __init__(self, model_file, window_s: float | None = None, rule=None,
                 threshold: float | None = None, every_n_hops: int | None = None,
                 calibrated: bool = True):
        self.loaded = open_model(model_file)
        self.model = self.loaded.model  # the torch module; None on ONNX Runtime
        if self.model is not None:
            self.model.eval()
        self.features = self.loaded.features
        self.calibration = read_detector_file(self.loaded.path) if calibrated else None
        cal = self.calibration or {}
        self.n_frames = self._window_frames(window_s if window_s is not None
                                            else cal.get("window_s"))
        self.window_samples = self.features.n_fft + (self.n_frames - 1) * self.features.hop
        self.window_s = self.window_samples / self.features.sample_rate
        if rule is None:
            rule = calibrated_rule(cal) if cal else Cusum()
        if every_n_hops is None:
            every_n_hops = cal.get("every_n_hops", 1)
        self.rule = rule
        if not isinstance(self.rule, (KOfN, Cusum)):
            raise UserError(f"rule: expected a KOfN or Cusum rule, got {type(self.rule).__name__}")
        if threshold is not None:
            self.rule = self.rule.with_threshold(threshold)
        if int(every_n_hops) != every_n_hops or every_n_hops < 1:
            raise UserError(f"every_n_hops: a whole number >= 1, got {every_n_hops}")
        self.every_n_hops = int(every_n_hops)
        self.healthy_index = self.loaded.classes.index("healthy")
        self.ring = FrameRing(self.features, self.n_frames, self.loaded.backend)
        # A streaming model encodes each hop's new frames alone; its step keeps the rest.
        self.stream = FrameStream(self.loaded) if streams_frames(self.loaded) else None
        self.reset()

    def _window_frames(self, window_s) -> int:
        fixed = self.loaded.fixed_frames
        where = "window_s"
        if window_s is None:
            window_s = self.loaded.train_config.get("window_s", 1.0)
            if fixed:
                return fixed
            where = f"{self.loaded.path or self.loaded.name}: train_config window_s"
        # A model file's own field may be tampered with: text or NaN must not reach round().
        if isinstance(window_s, bool) or not isinstance(window_s, (int, float)) or not (
                math.isfinite(window_s) and window_s > 0):
            raise UserError(f"{where}: must be a finite number of seconds > 0, got {window_s!r}")
        n = self.features.frames_for_seconds(window_s)
        if n < 1:
            raise UserError(f"window_s: {window_s} s is shorter than one STFT frame of "
                            f"{self.features.n_fft / self.features.sample_rate:.3f} s")
        if fixed and n != fixed:
            raise UserError(f"window_s: {self.loaded.name} judges windows of exactly {fixed} "
                            f"frames, but {window_s} s gives {n}; leave window_s out")
        return n

    @property
    def threshold(self) -> float:
        return self.rule.threshold

    @threshold.setter
    def threshold(self, value: float) -> None:
        self.rule = self.rule.with_threshold(value)  # validated, and the rule's state kept fresh

    def reset(self) -> None:
        """Forget the stream: a new flight or file starts from an empty window."""
        self.ring.reset()
        if self.stream is not None:
            self.stream.reset()
        self.rule.reset()
        self._full_hops = 0
        self._last = Decision(float("nan"), 0.0, False)

    def update(self, samples) -> Decision:
        """Hear one hop of audio (any length up to the window); the decision after it."""
        samples = np.asarray(samples, np.float32).reshape(-1)
        if len(samples) > self.window_samples:
            raise UserError(f"hop of {len(samples)} samples is longer than the detector's window "
                            f"of {self.window_samples} ({self.window_s:.3f} s): frames would be "
                            f"dropped unseen; use shorter hops or a longer window_s")
        if self.ring.push(samples) and self.stream is not None:
            self.stream.push(*self.ring.new_frames)
        if not self._judges_now():
            return self._last
        p = self.probability()
        statistic, alarm = self.rule.update(p)
        self._last = Decision(p, statistic, alarm)
        return self._last

    def _judges_now(self) -> bool:
        # Counted from the first full window, so hop_probabilities skips the same hops.
        if not self.ring.full:
            self._full_hops = 0
            return False
        self._full_hops += 1
        return (self._full_hops - 1) % self.every_n_hops == 0

    def probability(self) -> float:
        """The model's P(faulty) for the current window (the window must be full)."""
        if self.stream is not None:
            return float(p_faulty(self.stream.probabilities(), self.loaded.classes))
        probs = self.loaded.window_probabilities([self.ring.spectrogram()])
        return float(p_faulty(probs[0], self.loaded.classes))

    def __call__(self, observation) -> int:
        """Gymnasium policy: 1 (raise the alarm) or 0 (fly on) for the newest hop."""
        return int(self.update(observation).alarm)

    def run_file(self, path: str | Path, hop_s: float = DEFAULT_HOP_S,
                 block: int | None = None) -> float | None:
        """Seconds into the file at which the alarm would have sounded, or None. The file is
        read ``block`` samples at a time (see ``recording.open_recording``). Settings
        calibrated at another hop are refused (``detector_file.check_hop``)."""
        check_hop(self.calibration, hop_s, self.loaded.path)
        recording, hop = watchable(path, self, hop_s, block)
        end = first_alarm_in(self, recording, hop)
        return None if end is None else end / self.features.sample_rate


def first_alarm_s(detector: StreamingDetector, samples: np.ndarray,
                  hop_s: float = DEFAULT_HOP_S) -> float | None:
    """Stream ``samples`` through a fresh detector in hops; the end of the alarming hop, or None."""
    hop = int(round(hop_s * detector.features.sample_rate))
    if hop < 1:
        raise UserError(f"hop_s: must be at least one sample long, got {hop_s}")
    detector.reset()
    for end in range(hop, len(samples) + 1, hop):
        if detector.update(samples[end - hop:end]).alarm:
            return end / detector.features.sample_rate
    return None


def hop_probabilities(detector: StreamingDetector, samples: np.ndarray, hop: int,
                      batch_size: int = 64) -> np.ndarray:
    """P(faulty) after each whole hop of ``samples``, as ``update`` would give it online (NaN
    where the detector does not judge: window not yet full, or a hop skipped by every_n_hops).

    The same ring makes the windows; only the model runs batched, which is what makes a
    threshold sweep over hundreds of flights affordable. The rule is not touched.
    """
    detector.reset()
    windows, judged = [], []
    for i, end in enumerate(range(hop, len(samples) + 1, hop)):
        detector.ring.push(samples[end - hop:end])
        if detector._judges_now():
            windows.append(detector.ring.spectrogram())
            judged.append(i)
    p = np.full(len(samples) // hop, np.nan)
    for start in range(0, len(windows), batch_size):
        probs = detector.loaded.window_probabilities(windows[start:start + batch_size])
        probs = probs.astype(np.float64)
        p[judged[start:start + batch_size]] = p_faulty(probs, detector.loaded.classes)
    detector.reset()
    return p
