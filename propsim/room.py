"""Propagation from rotors to the microphone: free field (delay, 1/r) or a pyroomacoustics
ShoeBox."""

from __future__ import annotations

import numpy as np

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
    """
    import pyroomacoustics as pra  # heavy import, only needed for rooms

    pra.random.seed(seed % 2**32)
    dims = list(room["size_m"])
    absorption, sabine_order = pra.inverse_sabine(room["rt60_s"], dims)
    shoebox = pra.ShoeBox(dims, fs=fs, materials=pra.Material(absorption),
                          max_order=int(min(sabine_order, room["max_order"])), air_absorption=False)
    for position, source in zip(positions, sources):
        shoebox.add_source(list(position), signal=source)
    shoebox.add_microphone(np.asarray(microphone, dtype=float).reshape(3, 1))
    shoebox.simulate()
    latency = pra.constants.get("frac_delay_length") // 2
    out = shoebox.mic_array.signals[0]
    return out[latency:latency + len(sources[0])]
