"""The parts of a transfer test set scored apart: bands of the test noise's drawn SNR, and the
faults one could hear apart from the buried ones, each with every healthy clip; and the scores
of those parts, from the same per-clip probabilities as the whole set's."""

from pathlib import Path

import numpy as np
import pytest

from diag.core.data import Clip, Dataset, load_dataset
from diag.core.evaluate import evaluate
from diag.experiments.common import audible
from diag.experiments.transfer.scoring import network_probabilities, part, scored
from diag.experiments.transfer.slices import (
    AUDIBLE,
    BURIED,
    SnrBands,
    clip_snr_db,
    sliced_test_folder,
    slices_of,
)
from propsim.datasets.airframe import AIRFRAMES, load_airframe
from propsim.datasets.dataset import generate
from propsim.datasets.noise_bank import noise_mix
from propsim.io.errors import UserError

THIRDS = SnrBands.even((-5.0, 5.0), 3)


@pytest.mark.parametrize("snr_db, band", [
    (-5.0, 0), (-1.7, 0), (-1.6, 1), (0.0, 1), (1.6, 1), (1.7, 2), (5.0, 2)])
def test_a_clip_lands_in_its_snr_band_each_closed_below_and_the_last_at_the_top(snr_db, band):
    assert THIRDS.band_of(snr_db) == band


def test_the_band_edges_themselves_open_the_next_band():
    for i, edge in enumerate(THIRDS.edges[1:-1], start=1):
        assert THIRDS.band_of(edge) == i
        assert THIRDS.band_of(float(np.nextafter(edge, -np.inf))) == i - 1
    assert THIRDS.labels == ["[-5, -1.67)", "[-1.67, 1.67)", "[1.67, 5]"]


@pytest.mark.parametrize("snr_db", [-5.01, 5.01])
def test_an_snr_outside_the_test_range_is_refused(snr_db):
    with pytest.raises(UserError, match="outside the test range"):
        THIRDS.band_of(snr_db)


def test_one_band_holds_the_whole_range_and_several_bands_need_a_range():
    one = SnrBands.even((-5.0, 5.0), 1)
    assert one.labels == ["[-5, 5]"] and {one.band_of(x) for x in (-5.0, 0.0, 5.0)} == {0}
    assert SnrBands.even((0.0, 0.0), 1).band_of(0.0) == 0
    with pytest.raises(UserError, match="wider than a point"):
        SnrBands.even((0.0, 0.0), 3)
    with pytest.raises(UserError, match="at least one band"):
        SnrBands.even((-5.0, 5.0), 0)


def test_the_drawn_snr_is_the_noise_step_of_the_recipe():
    assert clip_snr_db({"snr_db": 30.0, "noise_mix": {"snr_db": -2.5}}) == -2.5
    with pytest.raises(UserError, match="no noise step"):  # the airframe's own snr_db is not it
        clip_snr_db({"snr_db": 30.0}, "a.wav")


def _fake_test(faults: dict, healthy_snr=(0.0,)):
    """A test set of healthy clips at ``healthy_snr`` and faulty ones: {name: (signature, snr)};
    its recipes carry the signature, so a stand-in measure reads it back."""
    clips, recipes = [], {}
    for i, snr in enumerate(healthy_snr):
        clip = Clip(Path(f"/h{i}.wav"), "healthy", "healthy")
        clips.append(clip)
        recipes[clip.path] = {"noise_mix": {"snr_db": snr}}
    for name, (sig, snr) in faults.items():
        clip = Clip(Path(f"/{name}.wav"), "faulty", "prop_a")
        clips.append(clip)
        recipes[clip.path] = {"noise_mix": {"snr_db": snr}, "signature": sig}
    return Dataset("fake", tuple(clips), ("condition",)), recipes


def test_the_audible_split_goes_by_the_signature_with_every_healthy_clip_on_both_sides():
    test, recipes = _fake_test({"loud": (4.0, 0.0), "edge": (0.0, 0.0), "quiet": (-0.1, 0.0),
                                "buried": (-20.0, 0.0)}, healthy_snr=(-4.0, 4.0))
    measured = []

    def signature(recipe):
        measured.append(recipe["signature"])
        return recipe["signature"]

    slices = slices_of(test, recipes, THIRDS, 0.0, signature)
    names = {key: [c.path.stem for c in slices.part(key).clips] for key in (AUDIBLE, BURIED)}
    assert names == {AUDIBLE: ["h0", "h1", "loud", "edge"], BURIED: ["h0", "h1", "quiet", "buried"]}
    assert sorted(measured) == [-20.0, -0.1, 0.0, 4.0]  # each fault measured, no healthy clip
    assert slices.faults_in(AUDIBLE) == 2 and slices.faults_in(BURIED) == 2
    loud_only = slices_of(test, recipes, THIRDS, 3.0, signature)
    assert [c.path.stem for c in loud_only.part(AUDIBLE).clips] == ["h0", "h1", "loud"]


def test_each_clip_is_in_the_band_of_its_drawn_snr():
    test, recipes = _fake_test({"a": (0.0, -1.6666), "b": (0.0, 1.6667), "c": (0.0, 5.0)},
                               healthy_snr=(-5.0, -2.0))
    slices = slices_of(test, recipes, THIRDS, 0.0, lambda recipe: recipe["signature"])
    low, mid, high = THIRDS.labels
    assert [c.path.stem for c in slices.part(low).clips] == ["h0", "h1"]
    assert [c.path.stem for c in slices.part(mid).clips] == ["a"]
    assert [c.path.stem for c in slices.part(high).clips] == ["b", "c"]


def test_a_slice_is_scored_from_its_own_clips_and_an_empty_one_is_none():
    test, recipes = _fake_test({"f1": (5.0, 4.0), "f2": (-5.0, 4.0)}, healthy_snr=(-4.0, 4.0))
    slices = slices_of(test, recipes, THIRDS, 0.0, lambda recipe: recipe["signature"])
    # P(healthy), P(faulty) per clip: h0 right, h1 wrong, f1 right, f2 wrong
    probs = np.array([[0.9, 0.1], [0.4, 0.6], [0.2, 0.8], [0.7, 0.3]])
    result = scored(probs, ("healthy", "faulty"), slices)
    assert result["accuracy"] == 0.5 and result["roc_auc"] == 0.75
    assert result[AUDIBLE] == {"n": 3, "accuracy": pytest.approx(2 / 3),
                               "balanced_accuracy": 0.75, "roc_auc": 1.0}
    assert result[BURIED]["accuracy"] == pytest.approx(1 / 3) and result[BURIED]["roc_auc"] == 0.5
    low, mid, high = THIRDS.labels
    assert result["snr_bands"][low] == {"n": 1, "accuracy": 1.0, "balanced_accuracy": 1.0,
                                        "roc_auc": None}  # one class: no ROC-AUC
    assert result["snr_bands"][mid]["n"] == 0 and result["snr_bands"][mid]["accuracy"] is None
    assert part(probs, ("healthy", "faulty"), slices, high)["roc_auc"] == 0.5


@pytest.mark.slow
def test_real_slices_agree_with_the_audible_filter_and_the_whole_score_with_evaluate(
        tmp_path, untrained):
    folder = generate(load_airframe(AIRFRAMES / "quad_a.yaml"), tmp_path / "d",
                      {"healthy": 1, "prop_a": 1, "prop_b": 1}, 1.0, 3, 1, False,
                      noise=noise_mix("synthetic", (-5.0, 5.0)))
    slices = sliced_test_folder(str(folder), THIRDS.edges, 0.0)
    data = load_dataset(folder)
    assert slices.part(AUDIBLE).clips == audible(data, 0.0).clips
    assert set(slices.part(AUDIBLE).clips) | set(slices.part(BURIED).clips) == set(data.clips)
    assert sum(len(slices.part(label)) for label in THIRDS.labels) == len(data)
    assert all(-5.0 <= snr <= 5.0 for snr in slices.snr_db)
    result = scored(*network_probabilities(untrained, data), slices)
    reference = evaluate(untrained, data)
    assert result["accuracy"] == reference["accuracy"]
    assert result["roc_auc"] == reference["roc_auc"]
    assert result["by_condition"] == {c: v["accuracy"]
                                      for c, v in reference["by_condition"].items()}
