import json

import numpy as np

from propsim.datasets.recipe import sample_recipe
from propsim.physics.synth import render


def test_the_same_recipe_gives_the_same_bits_even_after_a_json_round_trip(quad_a):
    recipe = sample_recipe(quad_a, "prop_a", "high", 11, duration_s=2.0)
    replayed = json.loads(json.dumps(recipe))
    np.random.seed(123)  # global state must not matter
    assert render(recipe).tobytes() == render(replayed).tobytes()


def test_seeds_change_the_clip_and_conditions_share_the_rest_of_the_draw(quad_a):
    a = sample_recipe(quad_a, "healthy", "low", 1, duration_s=1.0)
    b = sample_recipe(quad_a, "healthy", "low", 2, duration_s=1.0)
    c = sample_recipe(quad_a, "prop_b", "low", 1, duration_s=1.0)
    assert not np.array_equal(render(a), render(b))
    assert a["rotors"] == c["rotors"] and a["waveform_seed"] == c["waveform_seed"]
    assert a["fault"] is None and c["fault"]["length_in"] == 9.6


def test_rooms_render_deterministically_too():
    from propsim.datasets.airframe import AIRFRAMES, load_airframe
    frame = load_airframe(AIRFRAMES / "quad_b.yaml")
    recipe = sample_recipe(frame, "healthy", "medium", 3, duration_s=1.0)
    assert recipe["room"] is not None
    first, second = render(recipe), render(recipe)
    assert first.dtype == np.float32 and first.tobytes() == second.tobytes()
    assert 0 < np.abs(first).max() <= 1
