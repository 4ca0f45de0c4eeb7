"""propsim.physics.room.room_mix is pyroomacoustics' own ShoeBox simulation, to rounding."""

import numpy as np
import pyroomacoustics as pra
import pytest

from propsim.physics.room import room_mix

FS = 16000
ROOM = {"size_m": [6.0, 5.0, 3.0], "rt60_s": 0.4, "max_order": 8}


def simulated(sources, positions, mic):
    """What room_mix stands for: ShoeBox.simulate, aligned and cut as room_mix documents."""
    absorption, order = pra.inverse_sabine(ROOM["rt60_s"], ROOM["size_m"])
    box = pra.ShoeBox(ROOM["size_m"], fs=FS, materials=pra.Material(absorption),
                      max_order=int(min(order, ROOM["max_order"])), air_absorption=False)
    for position, source in zip(positions, sources):
        box.add_source(list(position), signal=source)
    box.add_microphone(mic.reshape(3, 1))
    box.simulate()
    latency = pra.constants.get("frac_delay_length") // 2
    return box.mic_array.signals[0][latency:latency + len(sources[0])]


@pytest.mark.parametrize("seconds", [0.05, 1.0])  # shorter and longer than the responses
def test_room_mix_is_shoebox_simulate(seconds):
    rng = np.random.default_rng(0)
    sources = [rng.standard_normal(int(seconds * FS)).astype(np.float32) for _ in range(3)]
    positions = np.array([[2.0, 2.0, 1.5], [2.3, 2.0, 1.5], [2.0, 2.3, 1.6]])
    mic = np.array([2.15, 2.15, 1.4])
    want = simulated(sources, positions, mic)
    got = room_mix(sources, positions, mic, ROOM, FS, seed=1)
    assert got.shape == want.shape == (len(sources[0]),)
    # simulate takes the float32 rotor signals' FFT in single precision; room_mix in double
    assert np.max(np.abs(got - want)) < 1e-6 * np.max(np.abs(want))


@pytest.mark.parametrize("setting, value", [("rir_hpf_fc", 300.0), ("rir_hpf_enable", False)])
def test_room_mix_follows_a_high_pass_setting_changed_between_rooms(setting, value):
    rng = np.random.default_rng(1)
    sources = [rng.standard_normal(4000).astype(np.float32)]
    positions, mic = np.array([[2.0, 2.0, 1.5]]), np.array([2.4, 2.1, 1.4])
    room_mix(sources, positions, mic, ROOM, FS, seed=1)  # the default filter made first
    before = pra.constants.get(setting)
    pra.constants.set(setting, value)
    try:
        want = simulated(sources, positions, mic)
        got = room_mix(sources, positions, mic, ROOM, FS, seed=1)
    finally:
        pra.constants.set(setting, before)
    assert np.max(np.abs(got - want)) < 1e-6 * np.max(np.abs(want))


def test_room_mix_leaves_pyroomacoustics_settings_as_they_were():
    sources = [np.ones(800, np.float32)]
    room_mix(sources, np.array([[2.0, 2.0, 1.5]]), np.array([2.5, 2.0, 1.5]), ROOM, FS, 0)
    assert pra.constants.get("rir_hpf_enable") is True
