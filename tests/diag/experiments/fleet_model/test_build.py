"""The shipped fleet model's builder: a tiny rebuild records its recipe inside the model file,
and noise we may not redistribute is refused before anything is generated."""

import pytest

from diag.core.model_file import load_model
from diag.experiments.fleet_model.build import FleetModelRecipe, build_fleet_model
from propsim.io.errors import UserError

TINY_FAMILY = """
name: tiny
rotor_count: [4]
blades: [2, 3]
diameter_in: [5.0, 12.0]
damage_kinds: [chipped_tip]
environment: [free_field]
residual_imbalance_db: [-40.0, -30.0]
"""


@pytest.mark.slow
def test_a_rebuild_records_family_seeds_noise_and_training_in_the_model(tmp_path):
    family = tmp_path / "tiny.yaml"
    family.write_text(TINY_FAMILY)
    recipe = FleetModelRecipe(family=str(family), airframes=2, clips_per_cell=1,
                              duration_s=0.5, fleet_seed=3, epochs=1, window_s=0.5)
    out = tmp_path / "fleet.pt"
    build_fleet_model(recipe, tmp_path / "work", out, workers=1, progress=False)
    loaded = load_model(out)
    made = loaded.train_config["recipe"]
    assert made["family"] == str(family) and len(made["family_sha256"]) == 64
    assert (made["airframes"], made["fleet_seed"], made["noise"]) == (2, 3, "synthetic")
    assert made["noise_used"].startswith("synthetic distractors")
    assert made["rebuild"] == "python scripts/build_fleet_model.py"
    assert (loaded.train_config["epochs"], loaded.train_config["seed"]) == (1, 0)
    # 2 airframes x 3 thrust levels x (1 healthy + prop_a, prop_b, chipped_tip): all synthetic
    assert loaded.train_config["evidence"] == {"synthetic": {"faulty": 18, "healthy": 6}}
    assert (tmp_path / "work" / recipe.fleet_folder() / "manifest.csv").is_file()


@pytest.mark.parametrize("bank", ["esc50-train", "real"])
def test_noise_we_may_not_redistribute_is_refused(tmp_path, bank):
    refused = f"noise: '{bank}' cannot train a model we ship: .*CC BY-NC"
    with pytest.raises(UserError, match=refused):
        build_fleet_model(FleetModelRecipe(noise=bank), tmp_path / "work", tmp_path / "m.pt")
    assert not (tmp_path / "work").exists()


@pytest.mark.slow
def test_a_streamnet_trunk_is_built_on_the_same_recipe(tmp_path):
    family = tmp_path / "tiny.yaml"
    family.write_text(TINY_FAMILY)
    recipe = FleetModelRecipe(family=str(family), airframes=2, clips_per_cell=1,
                              duration_s=0.5, fleet_seed=3, epochs=1, window_s=0.5,
                              model="streamnet")
    out = build_fleet_model(recipe, tmp_path / "work", tmp_path / "s.pt", workers=1,
                            progress=False)
    loaded = load_model(tmp_path / "s.pt")
    assert loaded.name == "streamnet" and loaded.train_config["recipe"]["model"] == "streamnet"
    assert out["metrics"]["n_train"] > 0
