"""Propagation from rotors to the microphone: free field (delay, 1/r) or a pyroomacoustics
ShoeBox."""

from __future__ import annotations

import functools

import numpy as np
from scipy import fft

from propsim.physics.filters import ZeroPhase

SPEED_OF_SOUND = 343.0  # m/s at 20 C


def distances(positions: np.ndarray, microphone: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.asarray(positions) - np.asarray(microphone), axis=1)


def room_mix(sources: list[np.ndarray], positions: np.ndarray, microphone: np.ndarray,
             room: dict, fs: int, seed: int) -> np.ndarray:
    """Sum of the rotor signals as the microphone hears them in a ShoeBox room.

    The image-source order comes from Sabine's formula for the drawn RT60, capped by the
    airframe's ``max_order`` so that rendering stays fast. The room is built here, in the calling
    process, because pyroomacoustics rooms do not pickle. Output is aligned so that sample 0 is
    time 0 at the source (the fractional-delay filter's latency is removed), and has the input's
    length.

    pyroomacoustics computes the impulse responses, high-passed as its ``simulate`` would
    (the same filter, designed once per setting here rather than once per room); the mix is
    then one inverse FFT of the summed spectra instead of ``simulate``'s convolution per rotor,
    and only the part of each response that reaches the kept samples is used. The sound is
    ``simulate``'s to single-precision rounding (``simulate`` transforms the float32 rotor
    signals in single precision, this in double).
    """
    import pyroomacoustics as pra  # heavy import, only needed for rooms

    pra.random.seed(seed % 2**32)
    dims = list(room["size_m"])
    absorption, sabine_order = pra.inverse_sabine(room["rt60_s"], dims)
    shoebox = pra.ShoeBox(dims, fs=fs, materials=pra.Material(absorption),
                          max_order=int(min(sabine_order, room["max_order"])), air_absorption=False)
    for position in positions:
        shoebox.add_source(list(position))
    shoebox.add_microphone(np.asarray(microphone, dtype=float).reshape(3, 1))
    latency = pra.constants.get("frac_delay_length") // 2
    kept = latency + len(sources[0])  # later response samples only reach dropped ones
    responses = [rir[:kept] for rir in _impulse_responses(pra, shoebox, fs)]
    return summed_convolution(sources, responses)[latency:kept]


def summed_convolution(signals: list[np.ndarray], responses: list[np.ndarray]) -> np.ndarray:
    """sum_i convolve(signals[i], responses[i]) in full, by one inverse real FFT."""
    length = max(len(s) for s in signals) + max(len(h) for h in responses) - 1
    size = fft.next_fast_len(length, real=True)
    spectrum = sum(fft.rfft(np.asarray(s, np.float64), size) * fft.rfft(h, size)
                   for s, h in zip(signals, responses))
    return fft.irfft(spectrum, size)[:length]


def _impulse_responses(pra, shoebox, fs: int) -> list[np.ndarray]:
    """The shoebox's impulse responses to its microphone, high-passed as ``simulate`` would
    have them: pyroomacoustics' own high-pass is switched off for ``compute_rir`` and applied
    here, with the filter made once per setting. A pyroomacoustics without that high-pass
    (no ``rir_hpf_*`` settings) applies none, and neither does this."""
    try:
        wanted = pra.constants.get("rir_hpf_enable")
        cutoff, options = pra.constants.get("rir_hpf_fc"), pra.constants.get("rir_hpf_kwargs")
    except NameError:
        shoebox.compute_rir()
        return shoebox.rir[0]
    # A process-wide setting, put back at once: propsim renders rooms in processes, never in
    # threads that could see it switched off.
    pra.constants.set("rir_hpf_enable", False)
    try:
        shoebox.compute_rir()
    finally:
        pra.constants.set("rir_hpf_enable", wanted)
    if not wanted:
        return shoebox.rir[0]
    highpass = _response_highpass(fs, cutoff, tuple(sorted(options.items())))
    return [highpass(rir) for rir in shoebox.rir[0]]


@functools.lru_cache(maxsize=8)
def _response_highpass(fs: int, cutoff_hz: float, options: tuple) -> ZeroPhase:
    """pyroomacoustics' response high-pass at these settings, applied as it applies it
    (``sosfiltfilt``)."""
    import pyroomacoustics as pra

    return ZeroPhase(pra.utilities.design_highpass_filter_sos(fs, cutoff_hz, **dict(options)))
