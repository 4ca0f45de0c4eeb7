"""The classical baseline: shaft-order levels relative to the blade-pass tone."""

import numpy as np

from diag.core.baseline import order_features, order_grid
from propsim.airframe import AIRFRAMES, load_airframe
from propsim.dataset import render_clip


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
