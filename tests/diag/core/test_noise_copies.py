"""Noise mixed into copies of the training clips: seeded, training side only, named in the
model file, and a bad noise folder refused before anything is written."""

import numpy as np
import pytest
import soundfile as sf
import torch

from diag.core.data import load_dataset
from diag.core.features import FeatureSettings, bin_frequencies
from diag.core.model_file import load_model
from diag.core.noise_copies import with_noise_copies
from diag.core.train import FeatureCache, finetune, finetune_config
from propsim.datasets.noise_bank import noise_mix
from propsim.io.errors import UserError

RATE = 16000


@pytest.fixture(scope="module")
def hum_folder(tmp_path_factory):
    """A user's noise folder: two files of a 3 kHz hum, far from any rotor line of quad_b."""
    folder = tmp_path_factory.mktemp("noise")
    t = np.arange(3 * RATE) / RATE
    for i in range(2):
        sf.write(folder / f"hum{i}.wav", 0.3 * np.sin(2 * np.pi * (3000 + 40 * i) * t), RATE)
    return folder


def _hum_db(spec: torch.Tensor, settings: FeatureSettings) -> float:
    """Peak log power at 2.9 to 3.2 kHz, over the clip's mean (which the features remove)."""
    freqs = bin_frequencies(settings)
    return float(spec[(freqs > 2900) & (freqs < 3200)].max(dim=0).values.mean())


def test_each_clip_gets_its_copies_with_the_noise_in_them(quad_b, hum_folder):
    data = load_dataset(quad_b)
    train = data.subset(data.clips[:4])
    cache = FeatureCache(FeatureSettings())
    plain = cache.specs(train)
    mixed = with_noise_copies(train, cache, noise_mix(str(hum_folder), (0.0, 0.0)), 2, seed=3)
    assert len(mixed) == 12
    assert [c.label for c in mixed.clips[4:]] == [c.label for c in train.clips for _ in range(2)]
    copies = cache.specs(mixed)[4:]
    for spec, clean in zip(copies, [p for p in plain for _ in range(2)]):
        # at 0 dB the hum holds half the power: its band stands far above where it was
        assert _hum_db(spec, cache.settings) > _hum_db(clean, cache.settings) + 2.0  # 100x


def test_the_copies_repeat_under_a_seed_and_change_with_it(quad_b, hum_folder):
    data = load_dataset(quad_b)
    train = data.subset(data.clips[:2])
    mix = noise_mix(str(hum_folder), (-5.0, 20.0))

    def copies(seed):
        cache = FeatureCache(FeatureSettings())
        return cache.specs(with_noise_copies(train, cache, mix, 1, seed))[2:]

    assert all(torch.equal(a, b) for a, b in zip(copies(1), copies(1)))
    assert not all(torch.equal(a, b) for a, b in zip(copies(1), copies(2)))


@pytest.mark.slow
def test_finetune_mixes_the_training_side_only_and_says_which_noise(untrained, quad_b,
                                                                    hum_folder, tmp_path):
    out = tmp_path / "tuned.pt"
    cfg = finetune_config(epochs=2, noise=str(hum_folder), noise_snr_db=(0.0, 10.0))
    result = finetune(untrained, quad_b, 3, out, cfg)
    assert result["metrics"]["n_train"] == 6  # the copies are not counted as clips
    assert result["metrics"]["n_test"] == len(load_dataset(quad_b)) - 6
    assert not any("#noise" in str(c.path) for c in result["test"].clips)
    recorded = load_model(out)
    assert recorded.train_config["noise"] == str(hum_folder)
    assert recorded.metrics["noise_used"].endswith("(2 files)")


def test_an_empty_noise_folder_is_refused_before_anything_is_written(untrained, quad_b,
                                                                     tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "tuned.pt"
    with pytest.raises(UserError, match="empty"):
        finetune(untrained, quad_b, 3, out, finetune_config(epochs=1, noise=str(empty)))
    assert not out.exists()
