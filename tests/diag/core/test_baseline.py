"""The classical baseline: shaft-order levels relative to the blade-pass tone."""

import numpy as np

from diag.core.baseline import off_blade_order_db, order_features, order_grid
from propsim.datasets.airframe import AIRFRAMES, load_airframe
from propsim.datasets.dataset import render_clip


def test_order_features_light_up_the_once_per_turn_order_of_a_broken_blade():
    frame = load_airframe(AIRFRAMES / "quad_a.yaml")
    grid = order_grid(2)
    one = np.argmin(np.abs(grid - 1.0))
    bpf = np.argmin(np.abs(grid - 2.0))
    healthy = order_features(render_clip(frame, "healthy", "medium", 4, 3.0)[0], 16000, 2)
    # the broken rotor spins 21% faster: its 1x sits near 1.2 orders of the others' shaft rate
    faulty = order_features(render_clip(frame, "prop_a", "medium", 4, 3.0)[0], 16000, 2)
    assert abs(healthy[bpf]) < 1e-9  # relative to the blade-pass tone by construction
    assert faulty[one:one + 2].max() > healthy[one:one + 2].max() + 6
    assert healthy.shape == faulty.shape == grid.shape


def test_off_blade_order_level_reads_the_once_per_turn_tone_against_the_blade_pass_tone():
    fs, shaft = 16000, 100.0  # three blades: blade-pass 300 Hz
    t = np.arange(2 * fs) / fs
    comb = sum(np.sin(2 * np.pi * k * 300.0 * t) / k for k in (1, 2, 3))
    noise = 1e-4 * np.random.default_rng(0).standard_normal(t.size)
    for level_db in (-30.0, -12.0, 0.0):
        once = 10 ** (level_db / 20) * np.sin(2 * np.pi * shaft * t)
        assert abs(off_blade_order_db(comb + once + noise, fs, 3) - level_db) < 1.0
    # the blade-pass harmonics themselves are not counted, however loud
    assert off_blade_order_db(comb + noise, fs, 3) < -40
