"""The fleet model shipped in the package: small, found without a checkout's paths, trained on
nothing we may not redistribute, its recipe inside it, and a model that already hears breaks."""

import hashlib
from dataclasses import asdict

import pytest

from diag.core import shipped_model
from diag.core.evaluate import evaluate
from diag.core.model_file import load_model
from diag.core.shipped_model import describe_shipped, shipped_model_path
from diag.experiments.fleet_model.build import NOT_REDISTRIBUTABLE, FleetModelRecipe
from propsim.datasets.family import FAMILIES
from propsim.io.errors import UserError

SHIPPED = load_model(shipped_model_path())
ZERO_SHOT_QUAD_B = 0.75  # measured 0.833 on this 36-clip set (12 healthy, 24 broken blades)


def test_the_shipped_model_is_small_and_a_binary_propnet():
    assert shipped_model_path().stat().st_size < 2 * 1024 * 1024
    assert SHIPPED.name == "propnet" and SHIPPED.classes == ["healthy", "faulty"]


def test_it_records_the_recipe_that_rebuilds_it():
    # recipes name their model since a streamnet could be built on one; the shipped file is
    # older, and its model is named in its train_config, as in every model file
    recipe = {"model": SHIPPED.train_config["model"], **SHIPPED.train_config["recipe"]}
    # the builder's defaults are the shipped file's recipe, so the rebuild command needs none
    assert {k: recipe[k] for k in asdict(FleetModelRecipe())} == {
        **asdict(FleetModelRecipe()), "noise_snr_db": list(FleetModelRecipe().noise_snr_db)}
    family = (FAMILIES / f"{recipe['family']}.yaml").read_bytes()
    assert recipe["family_sha256"] == hashlib.sha256(family).hexdigest()  # the family as shipped
    config = SHIPPED.train_config
    assert (config["epochs"], config["seed"], config["window_s"]) == (
        recipe["epochs"], recipe["seed"], recipe["window_s"])
    assert f"{recipe['airframes']} airframes of the {recipe['family']} family" in (
        describe_shipped(config))


def test_it_heard_nothing_real_and_no_noise_we_may_not_redistribute():
    assert set(SHIPPED.train_config["evidence"]) == {"synthetic"}
    recipe = SHIPPED.train_config["recipe"]
    assert recipe["noise"] not in NOT_REDISTRIBUTABLE
    assert recipe["noise_used"].startswith("synthetic distractors")


@pytest.mark.slow
def test_zero_shot_it_tells_a_broken_blade_on_an_airframe_it_never_heard(quad_b):
    assert evaluate(shipped_model_path(), quad_b)["accuracy"] >= ZERO_SHOT_QUAD_B


def test_an_install_without_it_says_so_in_one_line(monkeypatch):
    monkeypatch.setattr(shipped_model, "SHIPPED_MODEL", "missing.pt")
    with pytest.raises(UserError, match="no shipped fleet model .* give --model, or rebuild it "
                                        "with python scripts/build_fleet_model.py"):
        shipped_model_path()
