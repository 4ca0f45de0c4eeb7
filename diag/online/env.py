"""PropFault-v0: one flight per episode, streamed in hops; the agent decides when to raise the
alarm.

Timeline. ``reset`` draws and renders a whole flight (diag/online/flight.py) and returns its first
hop, so ``info["t_s"]`` is the end of the audio heard so far. Each ``step`` is a decision on
that audio:

- action 1 (alarm): the alarm sounds at ``t_s``; the episode is ``terminated``. It is a true
  alarm when the blade broke before it (``alarm_s > fault_onset_s``: at least one sample of
  broken audio was heard), else a false alarm. No time passes, so the returned observation is
  the same hop again.
- action 0 (fly on): the next hop arrives and ``t_s`` grows by one hop. Flying on after the last
  hop ends the flight (``terminated``, the last hop again): ``missed`` when the blade broke,
  ``correct_rejection`` when it did not. The last partial hop of a flight, if any, is not heard.
- ``max_steps`` decisions without an end are ``truncated`` with the outcome still ``pending``
  and no reward (a time budget is not a fault in the flight).

What ``info`` holds. During an episode only what has happened: ``t_s``, ``alarm_s``,
``delay_s``, ``outcome`` (``pending``), ``airframe`` and ``rotor_rpm``, each rotor's mean shaft
rpm over the hop just heard, as the ESCs report it (Betaflight's bidirectional DShot, PX4's
``esc_status``; here the very speeds propsim renders, without telemetry noise). What the
flight still holds, whether and when a blade breaks (``fault_onset_s``, ``condition``,
``faulty_rotor``), joins ``info`` only once the episode has ended (terminated or truncated), so
a policy that reads ``info`` cannot peek at the answer; ``reveal_future=True`` shows it from
``reset`` on, for debugging.

Reward, paid once at the end: ``reward_true_alarm * exp(-delay_s / delay_tau_s)`` for a true
alarm, ``-penalty_false_alarm`` for a false alarm, ``-penalty_missed`` for a miss,
``reward_correct_rejection`` for a healthy flight left alone; 0 on every other step.
"""

from __future__ import annotations

import math
import numbers

import gymnasium
import numpy as np
from gymnasium import spaces
from scipy.signal import ShortTimeFFT
from scipy.signal.windows import hann

from diag.online.flight import (
    DEFAULT_AIRFRAMES,
    FAULT_CONDITIONS,
    Flight,
    FlightSettings,
    draw_flight,
    load_airframes,
)
from diag.online.localise import rpm_per_hop
from propsim.datasets.dataset import RENDER_BYTES_PER_SAMPLE
from propsim.io.errors import UserError
from propsim.io.limits import available_memory_bytes, check_fits

RENDER_SIZE = (256, 640)  # rows, columns of the rgb_array image: the whole flight, 0 to max Hz
RENDER_MAX_HZ = 4000.0  # shaft orders, blade pass and its sidebands all sit below this
RENDER_RANGE_DB = 80.0  # colour scale: the loudest cell so far down to this far below it
RENDER_FFT = 512
ONSET_RGB, ALARM_RGB = (0, 255, 255), (255, 40, 40)

OUTCOMES = ("pending", "true_alarm", "false_alarm", "missed", "correct_rejection")
PAST_KEYS = ("t_s", "alarm_s", "delay_s", "outcome", "airframe", "rotor_rpm")  # every step
FUTURE_KEYS = ("fault_onset_s", "condition", "faulty_rotor")  # only once the episode has ended
INFO_KEYS = PAST_KEYS + FUTURE_KEYS
# The largest reward or penalty, in size. Rewards of 1e200 are finite, but their squares are
# not: a learner's running return variance (gymnasium's NormalizeReward) turns them into inf
# and then NaN. No scale of one flight's score needs more than this.
MAX_REWARD = 1e6
REWARD_KEYS = ("reward_true_alarm", "penalty_false_alarm", "penalty_missed",
               "reward_correct_rejection")


class PropFaultEnv(gymnasium.Env):
    """A flight in which a propeller may break; raise the alarm soon after, never before."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, airframes=DEFAULT_AIRFRAMES,
                 flight_s: float = 30.0, hop_s: float = 0.1, fault_probability: float = 0.5,
                 onset_window=(0.2, 0.8), conditions=FAULT_CONDITIONS, hold_s=(2.0, 6.0),
                 ramp_s=(0.5, 2.0), reward_true_alarm: float = 1.0, delay_tau_s: float = 1.0,
                 penalty_false_alarm: float = 1.0, penalty_missed: float = 1.0,
                 reward_correct_rejection: float = 0.0, max_steps: int | None = None,
                 reveal_future: bool = False):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise UserError(f"render_mode: use one of {self.metadata['render_modes']} or None, "
                            f"got {render_mode!r}")
        self.render_mode = render_mode
        _check_kwargs({"flight_s": flight_s, "hop_s": hop_s, "fault_probability": fault_probability,
                       "reward_true_alarm": reward_true_alarm, "delay_tau_s": delay_tau_s,
                       "penalty_false_alarm": penalty_false_alarm,
                       "penalty_missed": penalty_missed,
                       "reward_correct_rejection": reward_correct_rejection},
                      {"onset_window": onset_window, "hold_s": hold_s, "ramp_s": ramp_s},
                      max_steps, reveal_future)
        self.settings = FlightSettings(airframes, flight_s, fault_probability, onset_window,
                                       conditions, hold_s, ramp_s)
        # Loaded once here, so a bad file fails at construction; Airframes are frozen
        # dataclasses of plain values, so they pickle.
        self._frames = load_airframes(self.settings.airframes)
        self.sample_rate = _common_sample_rate(self._frames)
        check_fits(RENDER_BYTES_PER_SAMPLE * flight_s * self.sample_rate, available_memory_bytes(),
                   f"PropFaultEnv: rendering a flight of {flight_s:g} s at reset",
                   "use a shorter flight_s")
        self.hop_samples = int(round(hop_s * self.sample_rate))
        self.hop_s = self.hop_samples / self.sample_rate  # the hop actually used
        self.hops_per_flight = int(round(flight_s * self.sample_rate)) // max(self.hop_samples, 1)
        _check_env_settings(hop_s, flight_s, self.hop_samples, self.hops_per_flight, delay_tau_s,
                            (penalty_false_alarm, penalty_missed))
        self.rewards = {"true_alarm": float(reward_true_alarm), "delay_tau_s": float(delay_tau_s),
                        "false_alarm": -float(penalty_false_alarm),
                        "missed": -float(penalty_missed),
                        "correct_rejection": float(reward_correct_rejection)}
        self.max_steps = max_steps
        self.reveal_future = bool(reveal_future)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.hop_s}  # real-time playback
        self.observation_space = spaces.Box(-1.0, 1.0, (self.hop_samples,), np.float32)
        self.action_space = spaces.Discrete(2)
        self.flight: Flight | None = None  # the whole current flight: for evaluation, not policies
        self._hop = 0  # hops heard so far
        self._steps = 0
        self._alarm_s: float | None = None
        self._outcome = "pending"

    # ---- Gymnasium API ----

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.flight = draw_flight(self.settings, self.np_random, self._frames)
        self._rotor_rpm = rpm_per_hop(self.flight.recipe, self.hop_samples)  # (hops, rotors)
        self._hop, self._steps, self._alarm_s, self._outcome = 1, 0, None, "pending"
        return self._observation(), self._info(ended=False)

    def step(self, action):
        if self.flight is None or self._outcome != "pending":
            raise RuntimeError("PropFaultEnv.step: call reset() first (no flight, or it is over)")
        if not self.action_space.contains(action):
            raise ValueError("PropFaultEnv.step: action must be 0 (fly on) or 1 (alarm), "
                             f"got {action!r}")
        self._steps += 1
        reward, terminated = 0.0, False
        if int(action) == 1:
            self._alarm_s = self.t_s
            fault = self.flight.onset_s
            self._outcome = ("true_alarm" if fault is not None and self._alarm_s > fault
                             else "false_alarm")
            terminated = True
        elif self._hop >= self.hops_per_flight:  # flew on past the last hop: landed
            self._outcome = "correct_rejection" if self.flight.onset_s is None else "missed"
            terminated = True
        else:
            self._hop += 1
        if terminated:
            reward = self._final_reward()
        truncated = (not terminated and self.max_steps is not None
                     and self._steps >= self.max_steps)
        return (self._observation(), reward, terminated, truncated,
                self._info(ended=terminated or truncated))

    def render(self):
        if self.render_mode != "rgb_array" or self.flight is None:
            return None
        return spectrogram_image(self.audio_so_far(), self.sample_rate, self.settings.flight_s,
                                 self.flight.onset_s, self._alarm_s)

    # ---- what the detector and latency report read ----

    @property
    def t_s(self) -> float:
        """End of the audio heard so far, seconds from take-off."""
        return self._hop * self.hop_samples / self.sample_rate

    def audio_so_far(self) -> np.ndarray:
        """Every sample heard so far (a copy), what a causal detector may have seen."""
        return self.flight.samples[: self._hop * self.hop_samples].copy()

    # ---- internals ----

    def _observation(self) -> np.ndarray:
        end = self._hop * self.hop_samples
        hop = self.flight.samples[end - self.hop_samples: end]
        # a fresh array every time (callers may keep or change it), inside the Box
        return np.clip(hop, -1.0, 1.0).astype(np.float32, copy=True)

    def _delay_s(self) -> float | None:
        return self._alarm_s - self.flight.onset_s if self._outcome == "true_alarm" else None

    def _final_reward(self) -> float:
        """Finite by construction: every reward is bounded by MAX_REWARD, the delay is > 0 and
        finite, so the exponential lies in [0, 1] (exp(-inf) is 0 when tau is tiny)."""
        if self._outcome == "true_alarm":
            return self.rewards["true_alarm"] * math.exp(
                -self._delay_s() / self.rewards["delay_tau_s"])
        return self.rewards[self._outcome]

    def _info(self, ended: bool) -> dict:
        f = self.flight
        info = {"t_s": self.t_s, "alarm_s": self._alarm_s, "delay_s": self._delay_s(),
                "outcome": self._outcome, "airframe": f.airframe,
                "rotor_rpm": tuple(float(r) for r in self._rotor_rpm[self._hop - 1])}
        if ended or self.reveal_future:
            info.update(fault_onset_s=f.onset_s, condition=f.condition,
                        faulty_rotor=f.faulty_rotor)
        return info


def _common_sample_rate(frames) -> int:
    rates = {f.name: f.sample_rate for f in frames}
    if len(set(rates.values())) != 1:
        raise UserError(f"airframes: all must share one sample rate (the observation has a fixed "
                        f"size), got {rates}")
    return next(iter(rates.values()))


def _check_kwargs(numbers_: dict, pairs: dict, max_steps, reveal_future) -> None:
    """Every number a finite real (not text, not true/false), every range two of them, before
    anything is built: a bad keyword is one line naming it, never a traceback."""
    def number(name, value):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise UserError(f"{name}: must be a number, got {value!r}")
        try:
            finite = math.isfinite(value)
        except OverflowError:  # a whole number too large for a float
            raise UserError(f"{name}: must be a finite number, got a whole number of about "
                            f"10^{int(abs(int(value)).bit_length() * math.log10(2))}") from None
        if not finite:
            raise UserError(f"{name}: must be a finite number, got {value}")

    for name, value in numbers_.items():
        number(name, value)
        if name in REWARD_KEYS and not abs(value) <= MAX_REWARD:
            raise UserError(f"{name}: must lie between -{MAX_REWARD:g} and {MAX_REWARD:g}, "
                            f"got {value:.3g}")
    for name, value in pairs.items():
        if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 2:
            raise UserError(f"{name}: expected two numbers [min, max], got {value!r}")
        for v in value:
            number(name, v)
    if max_steps is not None and (isinstance(max_steps, bool)
                                  or not isinstance(max_steps, numbers.Real)
                                  or not math.isfinite(max_steps)
                                  or int(max_steps) != max_steps or max_steps < 1):
        raise UserError(f"max_steps: a whole number of steps >= 1, or None, got {max_steps!r}")
    if not isinstance(reveal_future, (bool, np.bool_)):
        raise UserError(f"reveal_future: true or false, got {reveal_future!r}")


def _check_env_settings(hop_s, flight_s, hop_samples, hops, tau, penalties):
    if not hop_s > 0 or hop_samples < 1:
        raise UserError(f"hop_s: must be at least one sample long, got {hop_s}")
    if hops < 1:
        raise UserError(f"hop_s: the hop ({hop_s} s) is longer than the flight ({flight_s} s)")
    if not tau > 0:
        raise UserError(f"delay_tau_s: must be greater than 0, got {tau}")
    if min(penalties) < 0:
        raise UserError(f"penalty_false_alarm, penalty_missed: give penalties as numbers >= 0 "
                        f"(they are subtracted), got {list(penalties)}")


def spectrogram_image(audio: np.ndarray, fs: int, flight_s: float, onset_s: float | None,
                      alarm_s: float | None, size=RENDER_SIZE,
                      max_hz: float = RENDER_MAX_HZ) -> np.ndarray:
    """The flight so far as an RGB uint8 image: time across the whole flight (not yet flown is
    black), frequency up to ``max_hz`` upwards; onset (cyan) and alarm (red) as vertical lines.

    Numpy and a colour map only: no figure, so it is fast and leaves nothing open.
    """
    from matplotlib import colormaps  # only when drawing; imports no GUI backend

    rows, cols = size
    image = np.zeros((rows, cols, 3), np.uint8)
    col_t = (np.arange(cols) + 0.5) * flight_s / cols
    heard = col_t < len(audio) / fs
    if len(audio) >= RENDER_FFT and heard.any():
        stft = ShortTimeFFT(hann(RENDER_FFT, sym=False), hop=RENDER_FFT // 2, fs=fs)
        db = 10 * np.log10(stft.spectrogram(audio) + 1e-12)  # (bins, frames)
        level = np.clip((db - db.max()) / RENDER_RANGE_DB + 1, 0.0, 1.0)
        frames = np.clip(np.round(col_t[heard] * fs / stft.hop).astype(int) - stft.p_min,
                         0, db.shape[1] - 1)
        row_hz = (rows - 0.5 - np.arange(rows)) * min(max_hz, fs / 2) / rows  # top row highest
        bins = np.clip(np.round(row_hz / stft.delta_f).astype(int), 0, db.shape[0] - 1)
        rgba = colormaps["magma"](level[np.ix_(bins, frames)])
        image[:, heard] = (rgba[..., :3] * 255).astype(np.uint8)
    for when, colour in ((onset_s, ONSET_RGB), (alarm_s, ALARM_RGB)):
        if when is not None:
            c = min(int(when / flight_s * cols), cols - 1)
            image[:, max(c - 1, 0): c + 1] = colour
    return image
