"""Render a recipe into samples: a pure function, the same recipe gives the same bits.

Each rotor's tones are a periodic function of its shaft angle, so instead of summing one
``np.sin`` per harmonic (the naive reference in bench/), one revolution is built once by inverse
FFT from the shaft-order spectrum (``rotor.shaft_order_spectrum``) and read at the wandering
shaft angle with linear interpolation: cost per sample is independent of the harmonic count.
"""

from __future__ import annotations

import functools

import numpy as np

from propsim.physics.damage import FLUTTER_BANDWIDTH
from propsim.physics.noise import coloured_noise, fast_broadband, ornstein_uhlenbeck, speed_jumps
from propsim.physics.noise_mix import mix_noise
from propsim.physics.recording import apply_chain
from propsim.physics.room import SPEED_OF_SOUND, distances, room_mix
from propsim.physics.rotor import blade_thrust_share, shaft_order_spectrum

TABLE_SIZE = 4096  # samples per revolution, a power of two; >= 25 per cycle of the highest order
assert TABLE_SIZE & (TABLE_SIZE - 1) == 0, "RevolutionLookup wraps its index with a mask"
CONTROL_RATE = 500.0  # Hz, rate of the shaft-speed trajectory before interpolation
ROOM_PREROLL_S = 0.25  # rendered and dropped, so a room's reverberation is built up at t = 0
HIGHEST_TONE = 0.45  # tones stop at this fraction of the sample rate (no aliasing)
BROADBAND_CORNER_HZ = 400.0  # 1/f^2 broadband above this (docs/ARCHITECTURE.md, physics)
BPF_MODULATION = 0.5  # broadband depth modulated at blade pass
BREAK_FADE_S = 0.005  # the blade breaks within 5 ms
LEVEL_REFERENCE_S = 0.5  # a clip with a break in it takes its gain from this much before it
INTERACTION_STREAM = 7  # the coaxial tones' phases: their own stream of the waveform seed


def render(recipe: dict) -> np.ndarray:
    """The clip's samples, float32 in [-1, 1]."""
    return render_with_rpm(recipe)[0]


def render_with_rpm(recipe: dict) -> tuple[np.ndarray, list[float]]:
    """The clip's samples and each rotor's mean shaft rpm over it (``mean_shaft_rpm``), from
    one draw of the shaft speeds."""
    fs = recipe["sample_rate"]
    positions = np.array([r["position_m"] for r in recipe["rotors"]])
    mic = np.array(recipe["microphone_m"])
    ranges = distances(positions, mic)
    delays = np.round(ranges / SPEED_OF_SOUND * fs).astype(int)
    grid = render_grid(recipe)
    n, pre = grid.length + grid.first, -grid.first
    streams = _streams(recipe)
    speeds = _shaft_speeds(recipe, grid, streams)
    sources = [rotor_signal(recipe, i, grid, speeds[i], streams["sound"][i])
               for i in range(len(recipe["rotors"]))]
    if recipe.get("coaxial"):  # absent for other layouts: their sound as before
        add_interaction_tones(recipe, grid, speeds, sources)

    if recipe["room"] is None:
        mix = sum(s[pre - d: pre - d + n] / r for s, d, r in zip(sources, delays, ranges))
    else:
        mix = room_mix(sources, positions, mic, recipe["room"], fs, recipe["waveform_seed"])[pre:]
    mix = mix + _pwm(recipe, grid, streams["pwm"])[pre:]

    background = coloured_noise(streams["background"], n, recipe["noise_colour"], fs)
    reference = _rms(_before_the_break(recipe, mix))
    mix = mix + background * (reference * 10 ** (-recipe["snr_db"] / 20))
    mix *= 10 ** (recipe["level_dbfs"] / 20) / _rms(_before_the_break(recipe, mix))
    if recipe.get("noise_mix"):  # real noise around the drone (noise_mix.py)
        mix = mix_noise(mix, recipe["noise_mix"], recipe["sample_rate"])
        mix *= 10 ** (recipe["level_dbfs"] / 20) / _rms(_before_the_break(recipe, mix))
    if recipe.get("recording"):  # the drone's microphone and recorder (recording.py)
        mix = apply_chain(mix, recipe["recording"], fs)
    return np.clip(mix, -1.0, 1.0).astype(np.float32), _mean_rpm(speeds, grid)


def _before_the_break(recipe: dict, mix: np.ndarray) -> np.ndarray:
    """The part of the clip that sets its noise level and gain: all of it, or, when a blade
    breaks during the clip, its first LEVEL_REFERENCE_S, so that nothing before a break that
    comes later than that depends on the break (a streamed flight must not hear the future)."""
    fault = recipe["fault"]
    if fault is None or fault["onset_s"] is None:
        return mix
    return mix[: int(LEVEL_REFERENCE_S * recipe["sample_rate"])]


def render_grid(recipe: dict) -> SampleGrid:
    """The samples a render computes: the clip plus a pre-roll before t = 0.

    Free field: each rotor arrives late by its own whole number of samples (the sub-sample rest
    only turns the random tone phases), so the pre-roll covers the longest delay. A room builds
    up its reverberation in the pre-roll.
    """
    fs = recipe["sample_rate"]
    n = int(round(recipe["duration_s"] * fs))
    if recipe["room"]:
        pre = int(round(ROOM_PREROLL_S * fs))
    else:
        positions = np.array([r["position_m"] for r in recipe["rotors"]])
        ranges = distances(positions, np.array(recipe["microphone_m"]))
        pre = int(np.round(ranges / SPEED_OF_SOUND * fs).max())
    return SampleGrid(fs, n + pre, -pre)


def mean_shaft_rpm(recipe: dict) -> list[float]:
    """Each rotor's mean shaft rpm over the clip, from the very trajectory ``render`` draws."""
    grid = render_grid(recipe)
    return _mean_rpm(shaft_speeds(recipe, grid), grid)


def _mean_rpm(speeds: np.ndarray, grid: SampleGrid) -> list[float]:
    return (speeds[:, -grid.first:].mean(axis=1) * 60).tolist()


class SampleGrid:
    """Sample times of a render, with a coarse control grid whose points fall on samples."""

    def __init__(self, fs: int, length: int, first: int = 0):
        self.fs, self.length, self.first = fs, length, first
        self.step = max(1, int(round(fs / CONTROL_RATE)))
        self.control_rate = fs / self.step
        self.control_points = length // self.step + 2
        self.times = (np.arange(length) + first) / fs

    def upsample(self, control: np.ndarray) -> np.ndarray:
        """Linear interpolation from the control grid to every sample."""
        ramp = np.arange(self.step) / self.step
        fine = control[:-1, None] + np.diff(control)[:, None] * ramp[None, :]
        return fine.ravel()[: self.length]


def _streams(recipe: dict) -> dict:
    """Independent random streams, so each part of the sound can be redrawn on its own."""
    n = len(recipe["rotors"])
    seeds = np.random.SeedSequence(recipe["waveform_seed"]).spawn(2 * n + 3)
    rngs = [np.random.default_rng(s) for s in seeds]
    return {"speed": rngs[:n], "sound": rngs[n:2 * n], "wind": rngs[-3], "pwm": rngs[-2],
            "background": rngs[-1]}


def shaft_speeds(recipe: dict, grid: SampleGrid) -> np.ndarray:
    """Every rotor's shaft rate in Hz on ``grid``, shape (rotors, samples); as ``render`` draws
    it."""
    return _shaft_speeds(recipe, grid, _streams(recipe))


def _shaft_speeds(recipe: dict, grid: SampleGrid, streams: dict) -> np.ndarray:
    """The speeds from their own streams (the wind's and each rotor's speed stream), so drawing
    them before or apart from the sound changes no bit of either."""
    gust = ornstein_uhlenbeck(streams["wind"], grid.control_points, 1 / grid.control_rate,
                              tau=1.5, sigma=recipe["wind_pct"] / 100)
    return np.stack([shaft_speed(recipe, i, grid, gust, streams["speed"][i])
                     for i in range(len(recipe["rotors"]))])


def rotor_signal(recipe: dict, index: int, grid: SampleGrid, shaft_hz: np.ndarray,
                 rng) -> np.ndarray:
    """One rotor's sound at its hub on ``grid``, at shaft rate ``shaft_hz`` (Hz per sample):
    tones, modulated broadband, louder when faster."""
    fs, blades = recipe["sample_rate"], recipe["blades"]
    rotor, fault = recipe["rotors"][index], recipe["fault"]
    fault = fault if fault is not None and fault["rotor"] == index else None

    turns = np.cumsum(shaft_hz) / fs + rng.uniform()
    angle = RevolutionLookup(turns)

    # How many orders fit below HIGHEST_TONE follows from the nominal speed (with 5% for the
    # wander), and the draws are sized for any speed, so that nothing before a break depends on
    # how fast the broken rotor spins after it.
    top_hz = rotor["rpm"] / 60 * _profile_peak(recipe) * 1.05
    draws = int(HIGHEST_TONE * fs / (0.5 * top_hz)) + 1
    phases = np.exp(2j * np.pi * rng.uniform(size=draws + 4))
    jitter = 10 ** (rng.normal(0.0, recipe["harmonic_jitter_db"], draws) / 20)
    residual = 10 ** (rotor["residual_imbalance_db"] / 20)
    gains = 1 + residual * rng.standard_normal(blades)  # drawn always: later draws stay
    if "blade_gains" in rotor:  # the airframe's own mismatch, the same on every flight; its
        gains = np.asarray(rotor["blade_gains"])  # mass imbalance sits at a fixed angle to it
        phases[-1] = phases[0] * np.exp(1j * rotor["imbalance_phase"])
    orders = np.arange(1, int(HIGHEST_TONE * fs / top_hz) + 1)
    tonal = angle.read(tone_table(recipe, gains, orders, phases, jitter, residual))
    noise = fast_broadband(rng, grid.length, BROADBAND_CORNER_HZ, fs)
    modulation = angle.read(_modulation_table(blades))  # 1 + depth cos(B x angle)
    if fault is not None:
        broken = _broken_weight(fault, grid.times)
        share = blade_thrust_share(np.array(fault["blade_radii_in"]), recipe["diameter_in"] / 2)
        share = share * np.array(fault.get("blade_loading", 1.0))  # a bent or cracked blade
        orders = np.arange(1, int(HIGHEST_TONE * fs / (top_hz * fault["rpm_factor"])) + 1)
        damaged = tone_table(recipe, gains * share, orders, phases, jitter, fault["imbalance"])
        tonal += broken * (angle.read(damaged) - tonal)
        if fault.get("flutter"):
            tonal += broken * cracked_blade_flutter(recipe, angle, gains * share, orders, phases,
                                                    jitter, fault["flutter"], fs)
        # the unequal blades also stir the air unequally: broadband modulated once per turn
        modulation += broken * min(0.5, fault["imbalance"]) * angle.cos(1)
    broadband = noise * modulation * np.float32(10 ** (recipe["broadband_db"] / 20) / _rms(noise))

    loudness = np.square(shaft_hz * (60 / recipe["rpm_reference"]), dtype=np.float32)
    return loudness * (tonal + broadband)


def add_interaction_tones(recipe: dict, grid: SampleGrid, speeds: np.ndarray,
                          sources: list) -> None:
    """Each coaxial pair's blade-crossing tones, at k B (f_upper + f_lower) for every k below
    HIGHEST_TONE, falling like the blade-pass harmonics; the first stands ``interaction_db``
    under the lower rotor's own sound, and all of them come from the lower rotor's hub.
    ``speeds``: the rotors' shaft rates on ``grid``, as they were rendered."""
    fs, blades = recipe["sample_rate"], recipe["blades"]
    rng = np.random.default_rng([recipe["waveform_seed"], INTERACTION_STREAM])
    for upper, lower in recipe["coaxial"]["pairs"]:
        crossing = blades * (speeds[upper] + speeds[lower])  # Hz, blades crossing per second
        top = int(HIGHEST_TONE * fs / crossing.max())
        k = np.arange(1, top + 1)
        first = np.sqrt(2) * _rms(sources[lower]) * 10 ** (recipe["coaxial"]["interaction_db"] / 20)
        amplitude = first * np.exp(-(k - 1) / recipe["envelope_decay"])
        phase = rng.uniform(size=top)
        # one crossing period of all k tones, read at the crossing angle like a rotor's table
        bins = np.zeros(TABLE_SIZE // 2 + 1, complex)
        bins[k] = amplitude * np.exp(2j * np.pi * phase) * (TABLE_SIZE / 2)
        period = np.fft.irfft(bins, TABLE_SIZE)
        tones = RevolutionLookup(np.cumsum(crossing) / fs).read(np.append(period, period[0]))
        sources[lower] = sources[lower] + tones


class RevolutionLookup:
    """Where each sample falls within its revolution, for reading one-revolution tables."""

    def __init__(self, turns: np.ndarray):
        # turns >= 0 (speeds are positive), so truncation is floor; TABLE_SIZE is a power of
        # two, so the product is exact and masking the index wraps it to its revolution
        position = turns * TABLE_SIZE
        whole = position.astype(np.intp)
        self.weight = (position - whole).astype(np.float32)
        self.index = whole & (TABLE_SIZE - 1)

    def read(self, table: np.ndarray) -> np.ndarray:
        """Linear interpolation in a closed table of TABLE_SIZE + 1 points."""
        table = table.astype(np.float32)
        return table.take(self.index) + self.weight * np.diff(table).take(self.index)

    def cos(self, order: int) -> np.ndarray:
        return self.read(_cosine_table(order))


def shaft_speed(recipe: dict, index: int, grid: SampleGrid, gust: np.ndarray,
                rng) -> np.ndarray:
    """Shaft rate in Hz: a slow walk plus ESC jumps every 20 to 50 ms plus the shared gusts,
    times the broken rotor's spin-up."""
    sigma = recipe["rpm_wander_pct"] / 100
    dt = 1 / grid.control_rate
    walk = ornstein_uhlenbeck(rng, grid.control_points, dt, tau=0.5, sigma=0.8 * sigma)
    jumps = speed_jumps(rng, grid.control_points, dt, sigma=0.6 * sigma)
    fault = recipe["fault"]
    fault = fault if fault is not None and fault["rotor"] == index else None
    rpm = recipe["rotors"][index]["rpm"]
    control = 1 + walk + jumps + gust
    if recipe.get("rpm_profile"):  # thrust commands that move during the clip
        points = np.array(recipe["rpm_profile"])
        control_times = (grid.first + np.arange(grid.control_points) * grid.step) / grid.fs
        control = control * np.interp(control_times, points[:, 0], points[:, 1])
    return rpm / 60 * grid.upsample(control) * _spin_up(fault, grid.times)


def _pwm(recipe: dict, grid: SampleGrid, rng) -> np.ndarray:
    """The ESCs' switching line, heard at every rotor (one clock rate for all of them)."""
    hz = recipe["pwm_hz"] * (1 + 0.002 * rng.standard_normal())
    amplitude = 10 ** (recipe["pwm_db"] / 20) * len(recipe["rotors"]) ** 0.5
    return amplitude * np.sin(2 * np.pi * (hz * grid.times + rng.uniform()))


def _profile_peak(recipe: dict) -> float:
    profile = recipe.get("rpm_profile")
    return max(factor for _, factor in profile) if profile else 1.0


def tone_table(recipe, gains, orders, phases, jitter, imbalance) -> np.ndarray:
    """One revolution of a rotor's tones: blade loading, once-per-turn imbalance, motor lines.

    The imbalance shakes the rotor, so it both adds a 1x tone and modulates all tones once
    per turn, which puts sidebands at (mB +/- 1) shaft orders around every blade-pass harmonic.
    """
    n = len(orders)
    spectrum = shaft_order_spectrum(gains, orders, recipe["envelope_decay"]) * jitter[:n]
    spectrum = spectrum * phases[:n]
    spectrum[0] += imbalance * phases[-1]
    poles_half = recipe["motor_poles"] // 2
    for j in range(1, 4):  # electrical tones at poles/2 shaft orders and two harmonics
        if j * poles_half <= len(orders):
            spectrum[j * poles_half - 1] += (10 ** (recipe["motor_tone_db"] / 20) * 0.6 ** (j - 1)
                                             * phases[-1 - j])
    bins = np.zeros(TABLE_SIZE // 2 + 1, complex)
    bins[orders] = spectrum
    table = np.fft.irfft(bins, TABLE_SIZE) * (TABLE_SIZE / 2)
    angle = np.arange(TABLE_SIZE) / TABLE_SIZE
    table *= 1 + min(0.5, imbalance) * np.cos(2 * np.pi * angle + np.angle(phases[-1]))
    table -= table.mean()  # a microphone hears no DC
    return np.append(table, table[0])  # closed, so interpolation wraps


def _blade_table(recipe, gains, orders, phases, jitter) -> np.ndarray:
    """One revolution of the tones of the blades in ``gains`` alone (zero gain: left out)."""
    n = len(orders)
    bins = np.zeros(TABLE_SIZE // 2 + 1, complex)
    bins[orders] = (shaft_order_spectrum(gains, orders, recipe["envelope_decay"])
                    * jitter[:n] * phases[:n])
    table = np.fft.irfft(bins, TABLE_SIZE) * (TABLE_SIZE / 2)
    return np.append(table, table[0])


def cracked_blade_flutter(recipe, angle, gains, orders, phases, jitter, flutter: dict,
                          fs: int) -> np.ndarray:
    """What a cracked blade adds to its rotor's steady tones: the tones of that blade (the
    first of ``gains``) alone, its loading fluttering (``flutter_signal``), on the rotor's
    ``angle``. synth renders it and listening.inject adds it to a real recording."""
    alone = np.where(np.arange(len(gains)) == 0, gains, 0.0)
    blade = angle.read(_blade_table(recipe, alone, orders, phases, jitter))
    return blade * flutter_signal(flutter, len(blade), fs)


def flutter_signal(flutter: dict, length: int, fs: int) -> np.ndarray:
    """A cracked blade's loading fluctuation: narrowband noise around its bending mode,
    RMS ``depth`` (propsim/physics/damage.py)."""
    rng = np.random.default_rng(flutter["seed"])
    spectrum = np.fft.rfft(rng.standard_normal(length))
    freqs = np.fft.rfftfreq(length, 1 / fs)
    width = FLUTTER_BANDWIDTH * flutter["hz"]
    spectrum *= np.exp(-0.5 * ((freqs - flutter["hz"]) / width) ** 2)
    wobble = np.fft.irfft(spectrum, length)
    return (flutter["depth"] / _rms(wobble) * wobble).astype(np.float32)


@functools.lru_cache(maxsize=8)
def _cosine_table(order: int) -> np.ndarray:
    return np.cos(2 * np.pi * order * np.arange(TABLE_SIZE + 1) / TABLE_SIZE)


@functools.lru_cache(maxsize=8)
def _modulation_table(blades: int) -> np.ndarray:
    """The broadband's blade-pass modulation over one turn, read like the tones."""
    return 1 + BPF_MODULATION * _cosine_table(blades)


def _broken_weight(fault, times) -> np.ndarray | float:
    """0 before the blade breaks, 1 after, with a 5 ms transition."""
    if fault is None:
        return 0.0
    if fault["onset_s"] is None:
        return 1.0
    return np.clip((times - fault["onset_s"]) / BREAK_FADE_S, 0.0, 1.0)


def _spin_up(fault, times) -> np.ndarray | float:
    """Speed factor of the broken rotor: the controller brings it up to speed over response_s."""
    if fault is None:
        return 1.0
    if fault["onset_s"] is None:
        return fault["rpm_factor"]
    since = np.maximum(times - fault["onset_s"], 0.0)
    return 1 + (fault["rpm_factor"] - 1) * (1 - np.exp(-since / fault["response_s"]))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) + 1e-12
