"""The model file (docs/ARCHITECTURE.md): one ``torch.save`` of plain types and tensors.

Loadable with ``torch.load(weights_only=True)`` (no pickled classes, so opening a model file
cannot run code). The file is written under a temporary name and renamed into place, so an
interrupted or failed save never leaves a half-written model under the final name.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from diag import __version__
from diag.core.feature_settings import FeatureSettings, check_features
from diag.core.models import build_model
from diag.core.verdict import p_faulty
from propsim.io.errors import UserError
from propsim.io.files import atomic_path

__all__ = ["LoadedModel", "as_loaded", "check_features", "load_model", "p_faulty",
           "save_model"]

FORMAT = "propdiag-model"
FORMAT_VERSION = 1


@dataclass
class LoadedModel:
    model: nn.Module
    name: str
    features: FeatureSettings
    classes: list[str]
    train_config: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    version: str = ""
    path: str = ""
    backend = "torch"

    @property
    def fixed_frames(self) -> int | None:
        """Frames every window must have (paper_cnn), or None (any length)."""
        return getattr(self.model, "fixed_frames", None)

    def window_probabilities(self, windows) -> np.ndarray:
        """Class probabilities (windows, classes), float32, of spectrogram windows of one shape."""
        with torch.inference_mode():
            return self.model(torch.stack(list(windows))).softmax(dim=1).numpy()


def as_loaded(model: str | Path | LoadedModel) -> LoadedModel:
    """A loaded model as it is; a path is loaded."""
    return model if isinstance(model, LoadedModel) else load_model(model)


def save_model(path: str | Path, model: nn.Module, name: str, features: FeatureSettings,
               classes, train_config: dict | None = None, metrics: dict | None = None) -> Path:
    """Write the model file atomically; returns its path."""
    path = Path(path)
    record = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "version": __version__,
        "model": name, "model_kwargs": dict(model.kwargs),
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "features": features.to_dict(), "classes": list(classes),
        "train_config": train_config or {}, "metrics": metrics or {},
    }
    if not path.parent.is_dir():
        raise UserError(f"{path}: folder {path.parent} does not exist")
    try:
        with atomic_path(path) as tmp:
            torch.save(record, tmp)
    except OSError as exc:
        raise UserError(f"{path}: cannot write the model file: {exc.strerror or exc}") from None
    return path


def load_model(path: str | Path, features: FeatureSettings | None = None) -> LoadedModel:
    """Read a model file; ``features``, if given, must equal the file's settings."""
    record = _read(Path(path))
    settings = FeatureSettings.from_dict(record["features"])
    if features is not None:
        check_features(settings, features, path)
    model = build_model(record["model"], **record["model_kwargs"])
    try:
        model.load_state_dict(record["state_dict"])
    except RuntimeError as exc:
        raise UserError(f"{path}: weights do not fit model {record['model']}: "
                        f"{str(exc).splitlines()[0]}") from None
    n_freq = record["model_kwargs"].get("n_freq")
    if n_freq is not None and n_freq != settings.n_bins:
        raise UserError(f"{path}: the model takes {n_freq} frequency rows, but its feature "
                        f"settings give {settings.n_bins}")
    model.eval()
    return LoadedModel(model, record["model"], settings, list(record["classes"]),
                       record.get("train_config", {}), record.get("metrics", {}),
                       record.get("version", ""), str(path))


def _read(path: Path) -> dict:
    if not path.is_file():
        raise UserError(f"{path}: no such model file")
    try:
        record = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # torch raises many types (and long texts) for a file that is not its own
        raise UserError(f"{path}: not a propdiag model file (not a readable torch file)") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise UserError(f"{path}: not a propdiag model file (no '{FORMAT}' format marker)")
    if record.get("format_version", 0) > FORMAT_VERSION:
        raise UserError(f"{path}: model file format {record['format_version']} is newer than this "
                        f"diag understands ({FORMAT_VERSION}); upgrade propdiag")
    missing = [k for k in ("model", "model_kwargs", "state_dict", "features", "classes")
               if k not in record]
    if missing:
        raise UserError(f"{path}: model file lacks {', '.join(missing)}")
    return record
