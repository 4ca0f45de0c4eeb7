from pathlib import Path

import pytest
import torch

from diag.core.augment import augment, stretch_frequency
from diag.core.evaluate import evaluate
from diag.core.features import FeatureSettings, bin_frequencies
from diag.core.model_file import load_model
from diag.core.train import (
    TrainConfig,
    finetune,
    finetune_config,
    pretrain,
    train_from_scratch,
)
from propsim.io.errors import UserError


@pytest.mark.slow
def test_pretrain_learns_quad_a(pretrained, quad_a_heldout):
    path, result = pretrained
    assert result["metrics"]["n_train"] + result["metrics"]["n_val"] == 36
    assert result["metrics"]["val_accuracy"] >= 0.8
    assert evaluate(path, quad_a_heldout)["accuracy"] >= 0.8  # clips it never saw


@pytest.mark.slow
def test_finetune_on_a_few_clips_of_quad_b_learns(pretrained, quad_b, tmp_path):
    out = tmp_path / "b.pt"
    result = finetune(pretrained[0], quad_b, 3, out, finetune_config(seed=1, epochs=10))
    test = result["metrics"]["test"]
    assert result["metrics"]["n_train"] == 6 and test["n"] == 30
    assert test["accuracy"] >= 0.8
    # the test set is what was not trained on, and evaluate agrees with the stored score
    assert not {c.path for c in result["train"].clips} & {c.path for c in result["test"].clips}
    assert evaluate(out, result["test"])["accuracy"] == pytest.approx(test["accuracy"])
    assert load_model(out).train_config["pretrained_from"] == str(pretrained[0])


@pytest.mark.slow
def test_head_only_finetuning_leaves_the_body_alone(pretrained, quad_b, tmp_path):
    before = load_model(pretrained[0]).model.state_dict()
    finetune(pretrained[0], quad_b, 2, tmp_path / "h.pt",
             finetune_config(head_only=True, epochs=2, evaluate_rest=False))
    after = load_model(tmp_path / "h.pt").model.state_dict()
    body = [k for k in before if not k.startswith("head")]
    assert body and all(torch.equal(before[k], after[k]) for k in body)  # BN statistics too
    assert not torch.equal(before["head.1.weight"], after["head.1.weight"])


@pytest.mark.slow
def test_training_repeats_bit_for_bit(quad_a, tmp_path):
    cfg = TrainConfig(epochs=1, seed=3, min_epoch_clips=32)
    pretrain([quad_a], tmp_path / "1.pt", cfg)
    pretrain([quad_a], tmp_path / "2.pt", cfg)
    a, b = (torch.load(tmp_path / f"{i}.pt", weights_only=True)["state_dict"] for i in (1, 2))
    assert all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.slow
def test_paper_cnn_and_three_classes(quad_a, quad_a_heldout, tmp_path):
    result = train_from_scratch(quad_a, tmp_path / "p.pt",
                                TrainConfig(model="paper_cnn", classes="three", epochs=3,
                                            min_epoch_clips=64))
    loaded = load_model(tmp_path / "p.pt")
    assert loaded.classes == ["healthy", "prop_a", "prop_b"] and loaded.name == "paper_cnn"
    assert loaded.model.fixed_frames == FeatureSettings().frames_for_seconds(1.0)
    scored = evaluate(loaded, quad_a_heldout)
    assert scored["classes"] == loaded.classes and len(scored["confusion"]) == 3
    assert result["metrics"]["epochs_run"] <= 3


@pytest.mark.slow
def test_a_failed_save_leaves_nothing(quad_a, tmp_path, monkeypatch):
    # the model is made in memory (model_file.save_model), and the disk fills while its bytes
    # are written to the temporary file
    def broken_write(self, data):
        open(self, "wb").write(data[:4])
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(Path, "write_bytes", broken_write)
    with pytest.raises(UserError, match="cannot write the model file: No space left"):
        pretrain([quad_a], tmp_path / "m.pt", TrainConfig(epochs=1, min_epoch_clips=1))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_finetune_refuses_other_features(pretrained, quad_b, tmp_path):
    with pytest.raises(UserError, match="feature settings do not match"):
        finetune(pretrained[0], quad_b, 2, tmp_path / "x.pt",
                 finetune_config(features={"hop": 256}))
    assert not (tmp_path / "x.pt").exists()


def test_stretch_moves_a_line_by_the_factor():
    freqs = torch.as_tensor(bin_frequencies(FeatureSettings()), dtype=torch.float32)
    x = torch.zeros(2, len(freqs), 3)
    row = int((freqs - 1000).abs().argmin())
    x[:, row] = 1.0
    out = stretch_frequency(x, freqs, torch.tensor([1.0, 1.1]))
    torch.testing.assert_close(out[0], x[0])
    assert float(freqs[int(out[1, :, 0].argmax())]) == pytest.approx(1100, abs=8)


def test_augment_crops_to_the_shortest_clip_of_the_batch():
    gen = torch.Generator().manual_seed(0)
    freqs = torch.arange(1, 11, dtype=torch.float32)
    batch = augment([torch.randn(10, 40), torch.randn(10, 12)], 28, freqs, 0.1, gen)
    assert batch.shape == (2, 10, 12)


@pytest.mark.slow
def test_only_a_whole_pretrained_model_competes_as_epoch_0(pretrained, quad_b, tmp_path):
    """A learning rate that wrecks the weights: a kept head falls back to the starting model,
    a new (random) head never does."""
    wreck = dict(epochs=2, lr=50.0, body_lr_scale=1.0, val_per_class=4, evaluate_rest=False)
    kept = finetune(pretrained[0], quad_b, 2, tmp_path / "k.pt",
                    finetune_config(new_head=False, **wreck))["metrics"]
    assert kept["best_epoch"] == 0
    before, after = (load_model(p).model.state_dict() for p in (pretrained[0], tmp_path / "k.pt"))
    assert all(torch.equal(before[k], after[k]) for k in before)
    fresh = finetune(pretrained[0], quad_b, 2, tmp_path / "n.pt",
                     finetune_config(new_head=True, **wreck))["metrics"]
    assert fresh["best_epoch"] >= 1
