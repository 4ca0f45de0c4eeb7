"""Training: pretrain on one or many dataset folders, fine-tune on K clips of a new airframe.

Read top to bottom: the config, the two entry points, then the loop they share (``fit``) and
its pieces. Fine-tuning is the same loop with another config: a fresh head, fewer clips, a
lower rate for the pretrained body (or the body frozen). Everything random comes from the
config's seed: ``torch.manual_seed`` for weights and dropout, one ``torch.Generator`` for
shuffling, crops and frequency stretches, so a run on CPU repeats bit for bit.
"""

from __future__ import annotations

import copy
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import torch
import torch.nn.functional as F
from tqdm import tqdm

from diag.core.augment import augment
from diag.core.data import (
    CLASS_SETS,
    Dataset,
    check_classes,
    evidence_counts,
    load_datasets,
    select_shots,
    split_counts,
    split_fraction,
    targets,
)
from diag.core.evaluate import score
from diag.core.feature_settings import MAX_WINDOW_S
from diag.core.features import FeatureSettings, bin_frequencies, clip_spectrogram
from diag.core.model_file import check_features, check_room_for_model, load_model, save_model
from diag.core.models import build_model, clip_probabilities, window_arguments
from diag.core.noise_copies import with_noise_copies
from propsim.datasets.noise_bank import DEFAULT_SNR_DB, noise_mix
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError

# The longest training crop, in seconds: the longest window a detector judges
# (diag/online/detector_file.py), and paper_cnn's input length (1e6 s asked for 127 GB).
# A model file holds its weights plus the record around them (names, settings, history).


@dataclass
class TrainConfig:
    model: str = "propnet"  # or paper_cnn
    model_kwargs: dict = field(default_factory=dict)
    classes: str | None = None  # binary or three; None: binary (pretrain), the model's (finetune)
    features: dict = field(default_factory=dict)  # FeatureSettings overrides
    epochs: int = 40
    batch_size: int = 32
    # A small dataset is passed over several times per epoch (new crops each time), so that an
    # epoch is enough optimiser steps for early stopping to judge.
    min_epoch_clips: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-2
    patience: int = 8  # epochs without a better validation loss before stopping
    val_fraction: float = 0.2  # pretraining: held out of each (folder, class) group
    # pretraining on a fleet: hold out whole airframes instead, so early stopping picks the
    # epoch that does best on airframes it never trained on
    val_whole_airframes: bool = False
    seed: int = 0
    window_s: float = 1.0  # training crop; paper_cnn's fixed input length
    freq_stretch: float = 0.1  # up to +/-10% frequency stretch per crop, as an rpm change would
    # fine-tuning
    head_only: bool = False  # train the new head alone, the body frozen (BatchNorm too)
    body_lr_scale: float = 0.1  # the pretrained body learns at lr * this
    new_head: bool = True  # replace the last layer (the paper); False keeps the pretrained head
    val_per_class: int = 0  # fine-tuning: validation clips per class taken from the rest
    evaluate_rest: bool = True  # fine-tuning: score the clips not used as the test set
    # noise mixed into copies of the training clips (diag/core/noise_copies.py): a bank or a
    # folder (propsim.datasets.noise_bank), the SNR range in dB and the copies per clip; None: none
    noise: str | None = None
    noise_snr_db: tuple[float, float] = DEFAULT_SNR_DB
    noise_copies: int = 1
    progress: bool | None = None  # tqdm bars: None means only on a terminal

    def __post_init__(self):
        w = self.window_s
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not (
                math.isfinite(w) and 0 < w <= MAX_WINDOW_S):
            raise UserError(f"training config: window_s: seconds > 0 and at most "
                            f"{MAX_WINDOW_S:g}, got {w!r}")

    @classmethod
    def from_dict(cls, data: dict) -> TrainConfig:
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise UserError(f"training config: unknown key(s) {', '.join(unknown)}")
        return cls(**data)

    def to_dict(self) -> dict:
        return asdict(self)


def finetune_config(**overrides) -> TrainConfig:
    """Defaults for few-shot fine-tuning: a gentler rate, more passes over the few clips."""
    return TrainConfig(**{"epochs": 20, "lr": 1e-3, "batch_size": 16, "min_epoch_clips": 64,
                          "patience": 5, **overrides})


def pretrain(datasets: Sequence, out: str | Path, config: TrainConfig | None = None,
             val: Dataset | str | Path | None = None, recipe: dict | None = None) -> dict:
    """Train a new model on ``datasets`` (folders or Dataset objects) and save it to ``out``.

    Validation is ``val`` if given, else ``config.val_fraction`` of every (folder, class) group;
    the epoch with the lowest validation loss is kept. ``recipe`` (JSON-ready: how the data was
    made) is kept in the file's ``train_config`` so the model says what it learnt from. Returns
    metrics and the splits.
    """
    cfg = config or TrainConfig()
    classes = CLASS_SETS[_class_set(cfg.classes or "binary")]
    data = load_datasets(list(datasets))
    check_classes(data, classes)
    if val is None:
        train, val = split_fraction(data, cfg.val_fraction, classes, cfg.seed,
                                    cfg.val_whole_airframes)
    else:
        train, val = data, load_datasets([val])
    settings = FeatureSettings(**cfg.features)
    cache = FeatureCache(settings, cfg.progress)
    torch.manual_seed(cfg.seed)
    model = build_model(cfg.model, **_model_kwargs(cfg, settings, len(classes)))
    groups = [{"params": list(model.parameters()), "lr": cfg.lr}]
    check_room_for_model(out, model)
    history = fit(model, groups, train, val, cache, classes, cfg)
    metrics = {**history, "n_train": len(train), "n_val": len(val)}
    record = {**cfg.to_dict(), "classes": _class_set(cfg.classes or "binary"),
              "datasets": sorted({c.source for c in data.clips}),
              "evidence": evidence_counts(data), **({"recipe": recipe} if recipe else {})}
    save_model(out, model, cfg.model, settings, classes, record, metrics)
    return {"model": str(out), "metrics": metrics, "train": train, "val": val}


def train_from_scratch(dataset, out, config: TrainConfig | None = None, val=None) -> dict:
    """A model trained on one dataset alone: pretraining with a single folder."""
    return pretrain([dataset], out, config, val)


def finetune(model_file: str | Path, dataset, shots: int, out: str | Path,
             config: TrainConfig | None = None) -> dict:
    """Adapt a model file to ``dataset`` from ``shots`` clips per class and save it to ``out``.

    The last layer is replaced (``config.new_head``); the body trains at a lower rate, or not
    at all with ``config.head_only``. Optional validation comes from the other clips; what is
    left after shots and validation is the test set, scored into the metrics.
    """
    cfg = config or finetune_config()
    loaded, classes = _load_for_tuning(model_file, cfg)
    data = load_datasets([dataset])
    check_classes(data, classes)
    train, rest = select_shots(data, shots, classes, cfg.seed)
    val, test = rest.subset([]), rest
    if cfg.val_per_class:
        val, test = split_counts(rest, [cfg.val_per_class, None], classes, cfg.seed)
    return _adapt(loaded, classes, train, val, test, out, cfg, model_file, {"shots": shots})


def finetune_all(model_file: str | Path, datasets: Sequence, out: str | Path,
                 config: TrainConfig | None = None) -> dict:
    """Adapt a model file to every clip of ``datasets`` (folders or Dataset objects), less
    ``config.val_fraction`` of each (folder, class) group for validation (0: none, all
    ``config.epochs`` run): the way to fine-tune on real clips together with injected and twin
    faults (docs/real_recordings.md)."""
    cfg = config or finetune_config()
    loaded, classes = _load_for_tuning(model_file, cfg)
    data = load_datasets(list(datasets))
    check_classes(data, classes)
    train, val = data, data.subset([])
    if cfg.val_fraction:
        train, val = split_fraction(data, cfg.val_fraction, classes, cfg.seed)
    return _adapt(loaded, classes, train, val, val.subset([]), out, cfg, model_file, {})


def _load_for_tuning(model_file, cfg: TrainConfig):
    loaded = load_model(model_file)
    if cfg.features:
        wanted = FeatureSettings(**{**loaded.features.to_dict(), **cfg.features})
        check_features(loaded.features, wanted, f"{model_file}")
    classes = CLASS_SETS[_class_set(cfg.classes)] if cfg.classes else tuple(loaded.classes)
    return loaded, classes


def _adapt(loaded, classes, train: Dataset, val: Dataset, test: Dataset, out, cfg: TrainConfig,
           model_file, extra_metrics: dict) -> dict:
    """The fine-tuning both entry points share: new head, two learning rates, the loop."""
    model = loaded.model
    torch.manual_seed(cfg.seed)
    new_head = cfg.new_head or len(classes) != len(loaded.classes)
    if new_head:
        model.reset_head(len(classes))
    groups = _finetune_groups(model, cfg)
    check_room_for_model(out, model)
    cache = FeatureCache(loaded.features, cfg.progress)
    history = fit(model, groups, train, val, cache, classes, cfg, start_competes=not new_head)
    metrics = {**history, **extra_metrics, "n_train": len(train), "n_val": len(val),
               "n_test": len(test)}
    if cfg.evaluate_rest and len(test):
        metrics["test"] = score(clip_probabilities(model, cache.specs(test)), test, classes)
    record = {**cfg.to_dict(), "classes": list(classes), "pretrained_from": str(model_file),
              "pretrained_config": loaded.train_config,
              "datasets": sorted({c.source for c in train.clips + val.clips}),
              "evidence": evidence_counts(train.subset(train.clips + val.clips))}
    save_model(out, model, loaded.name, loaded.features, classes, record, metrics)
    return {"model": str(out), "metrics": metrics, "train": train, "val": val, "test": test}


def fit(model, groups: list, train: Dataset, val: Dataset, cache: FeatureCache,
        classes: Sequence[str], cfg: TrainConfig, start_competes: bool = False) -> dict:
    """The training loop: AdamW, a balanced loss, early stopping on validation loss.

    The loss weighs every class alike and, within a class, every kind of evidence alike
    (``balance_weights``): 20 real healthy clips count as much as 200 twin clips.

    Leaves ``model`` holding the weights of its best validation epoch and returns the history.
    With ``start_competes`` (fine-tuning a whole pretrained model, head kept) epoch 0, the
    weights it started with, competes too, so that fine-tuning never leaves it worse on the
    validation clips than it was; a new head or a new model starts random, and does not.
    Without validation the last epoch is kept.
    """
    gen = torch.Generator().manual_seed(cfg.seed)
    # checked before any clip is read, so a bad noise folder fails first
    mix = None if cfg.noise is None else noise_mix(cfg.noise, cfg.noise_snr_db)
    if mix is not None:
        train = with_noise_copies(train, cache, mix, cfg.noise_copies, cfg.seed)
    specs, labels = cache.specs(train), torch.as_tensor(targets(train, classes))
    val_specs, val_labels = cache.specs(val), torch.as_tensor(targets(val, classes))
    frames = _window_frames(model, cache.settings, cfg, train.clips, specs)
    weight, val_weight = balance_weights(train, classes), balance_weights(val, classes)
    freqs = torch.as_tensor(bin_frequencies(cache.settings), dtype=torch.float32)
    opt = torch.optim.AdamW(groups, weight_decay=cfg.weight_decay)
    best, best_state, since, history, start = math.inf, None, 0, [], []
    if len(val) and start_competes:
        start = [{"epoch": 0, **_validate(model, val_specs, val_labels, val_weight)}]
        best, best_state = start[0]["val_loss"], copy.deepcopy(model.state_dict())
    bar = tqdm(range(cfg.epochs), desc=f"train {type(model).__name__}", unit="epoch",
               disable=progress_disabled(cfg.progress))
    for epoch in bar:
        loss = _train_epoch(model, opt, specs, labels, weight, frames, freqs, cfg, gen)
        if not cfg.head_only:
            refresh_batchnorm(model, specs, frames, cfg.batch_size)
        row = {"epoch": epoch + 1, "train_loss": round(loss, 5)}
        if len(val):
            row.update(_validate(model, val_specs, val_labels, val_weight))
            if row["val_loss"] < best - 1e-6:
                best, best_state, since = row["val_loss"], copy.deepcopy(model.state_dict()), 0
            else:
                since += 1
        history.append(row)
        bar.set_postfix({k: v for k, v in row.items() if k != "epoch"})
        if len(val) and since >= cfg.patience:
            break
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    best_row = min(start + history, key=lambda r: r["val_loss"]) if len(val) else history[-1]
    heard = {} if mix is None else {"noise_used": mix.bank.describe()}
    return {"best_epoch": best_row["epoch"], "epochs_run": len(history),
            **{k: v for k, v in best_row.items() if k != "epoch"}, **heard, "history": history}


def _train_epoch(model, opt, specs, labels, weight, frames, freqs, cfg, gen) -> float:
    _train_mode(model, cfg.head_only)
    passes = max(1, math.ceil(cfg.min_epoch_clips / len(specs)))
    order = torch.cat([torch.randperm(len(specs), generator=gen) for _ in range(passes)])
    total = 0.0
    for start in range(0, len(order), cfg.batch_size):
        batch = order[start:start + cfg.batch_size].tolist()
        x = augment([specs[i] for i in batch], frames, freqs, cfg.freq_stretch, gen)
        losses = F.cross_entropy(model(x), labels[batch], reduction="none")
        loss = (losses * weight[batch]).sum() / weight[batch].sum()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        total += loss.item() * len(batch)
    return total / len(order)


@torch.no_grad()
def refresh_batchnorm(model, specs: list, frames: int, batch_size: int) -> None:
    """Recompute BatchNorm statistics over the training clips with the current weights.

    Running averages (momentum 0.1) trail the weights by tens of steps; on small datasets the
    few steps per epoch leave them far off, and eval mode then disagrees with training. One
    forward pass with a cumulative average fixes that (and, fine-tuning, adapts them to the
    new airframe).
    """
    norms = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    if not norms:
        return
    saved = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative average over the pass
    model.train()
    frames = min(frames, min(s.shape[-1] for s in specs))
    for start in range(0, len(specs), batch_size):
        model(torch.stack([s[:, :frames] for s in specs[start:start + batch_size]]))
    for m, momentum in zip(norms, saved):
        m.momentum = momentum
    model.eval()


def balance_weights(dataset: Dataset, classes: Sequence[str]) -> torch.Tensor:
    """A weight per clip: each class weighs the same in all, and within a class each kind of
    evidence (real, injected, synthetic) weighs the same. Without an evidence column these are
    plain class weights (healthy is a third of propsim data)."""
    labels = targets(dataset, classes).tolist()
    groups = [(label, clip.evidence) for label, clip in zip(labels, dataset.clips)]
    sizes = Counter(groups)
    kinds = {label: sum(1 for g in sizes if g[0] == label) for label in set(labels)}
    return torch.tensor([len(groups) / (len(kinds) * kinds[g[0]] * sizes[g]) for g in groups],
                        dtype=torch.float32)


def _validate(model, specs, labels, weight) -> dict:
    probs = clip_probabilities(model, specs)
    losses = F.nll_loss(probs.clamp_min(1e-7).log(), labels, reduction="none")
    loss = ((losses * weight).sum() / weight.sum()).item()
    accuracy = (probs.argmax(dim=1) == labels).float().mean().item()
    return {"val_loss": round(loss, 5), "val_accuracy": round(accuracy, 5)}


class FeatureCache:
    """Spectrograms computed once per clip per run; training revisits them every epoch."""

    def __init__(self, settings: FeatureSettings, progress: bool | None = None):
        self.settings, self.progress, self._specs = settings, progress, {}

    def specs(self, dataset: Dataset) -> list:
        todo = [c for c in dataset.clips if c.path not in self._specs]
        bar = tqdm(todo, desc="features", unit="clip", disable=progress_disabled(self.progress))
        for clip in bar:
            self._specs[clip.path] = clip_spectrogram(clip.path, self.settings)
        return [self._specs[c.path] for c in dataset.clips]

    def put(self, path: Path, spec) -> None:
        """A spectrogram made elsewhere (a noise copy) under a name no file has."""
        self._specs[path] = spec


def _window_frames(model, settings, cfg, clips, specs) -> int:
    """Crop length in frames; paper_cnn needs every clip to hold one whole window."""
    if model.fixed_frames is None:
        return max(1, settings.frames_for_seconds(cfg.window_s))
    for clip, s in zip(clips, specs):
        if s.shape[-1] < model.fixed_frames:
            raise UserError(f"{clip.path}: clip has {s.shape[-1]} frames, shorter than the "
                            f"model's window of {model.fixed_frames} frames")
    return model.fixed_frames


def _model_kwargs(cfg: TrainConfig, settings: FeatureSettings, n_classes: int) -> dict:
    kwargs = {"n_classes": n_classes, "n_freq": settings.n_bins,
              **window_arguments(cfg.model, settings, cfg.window_s), **cfg.model_kwargs}
    if min(kwargs.get("n_frames", 1), kwargs.get("window_frames", 1)) < 1:
        raise UserError(f"window_s {cfg.window_s} is shorter than one analysis window")
    return kwargs


def _finetune_groups(model, cfg: TrainConfig) -> list:
    head = list(model.head.parameters())
    ids = {id(p) for p in head}
    body = [p for p in model.parameters() if id(p) not in ids]
    if cfg.head_only:
        for p in body:
            p.requires_grad_(False)
        return [{"params": head, "lr": cfg.lr}]
    return [{"params": head, "lr": cfg.lr}, {"params": body, "lr": cfg.lr * cfg.body_lr_scale}]


def _train_mode(model, head_only: bool) -> None:
    """Head-only fine-tuning keeps the body in eval mode: BatchNorm statistics stay frozen."""
    if head_only:
        model.eval()
        model.head.train()
    else:
        model.train()


def _class_set(name: str) -> str:
    if name not in CLASS_SETS:
        raise UserError(f"classes: use one of {', '.join(CLASS_SETS)}, got {name!r}")
    return name
