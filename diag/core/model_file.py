"""The model file (docs/ARCHITECTURE.md): one ``torch.save`` of plain types and tensors.

Loadable with ``torch.load(weights_only=True)`` (no pickled classes, so opening a model file
cannot run code). The file is written under a temporary name and renamed into place, so an
interrupted or failed save never leaves a half-written model under the final name. It is made
in memory first (``torch.save`` to a path records that path's name inside the zip), so the
same model saved twice, under any names, is the same bytes: its SHA-256 (which a detector file
keeps) changes only when the model does.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from diag import __version__
from diag.core.feature_settings import FeatureSettings, check_features
from diag.core.model_fields import check_fields, features_of
from diag.core.models import build_model
from diag.core.streaming_model import check_stream_fields
from diag.core.verdict import p_faulty
from propsim.io import limits
from propsim.io.errors import UserError
from propsim.io.files import write_bytes

__all__ = ["LoadedModel", "as_loaded", "check_features", "load_model", "p_faulty",
           "save_model"]

FORMAT = "propdiag-model"
FORMAT_VERSION = 1
MODEL_FILE_OVERHEAD_BYTES = 1_000_000  # the record around the weights, generously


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
    buffer = io.BytesIO()
    torch.save(record, buffer)  # a buffer's records are all under "archive/", whatever the name
    try:
        write_bytes(path, buffer.getvalue())
    except OSError as exc:
        raise UserError(f"{path}: cannot write the model file: {exc.strerror or exc}") from None
    return path


def load_model(path: str | Path, features: FeatureSettings | None = None) -> LoadedModel:
    """Read a model file; ``features``, if given, must equal the file's settings."""
    record = _read(Path(path))
    settings = features_of(path, record)
    if features is not None:
        check_features(settings, features, path)
    check_stream_fields(path, record["model"], record["model_kwargs"], settings)
    _check_sizes(path, record)
    model = build_model(record["model"], **record["model_kwargs"])
    try:
        model.load_state_dict(record["state_dict"])
    except RuntimeError as exc:
        raise _weights_do_not_fit(path, record, str(exc).splitlines()[0]) from None
    kwargs = record["model_kwargs"]
    n_freq = kwargs.get("trunk", kwargs).get("n_freq")  # an enrolled detector's is its trunk's
    if n_freq is not None and n_freq != settings.n_bins:
        raise UserError(f"{path}: the model takes {n_freq} frequency rows, but its feature "
                        f"settings give {settings.n_bins}")
    model.eval()
    return LoadedModel(model, record["model"], settings, list(record["classes"]),
                       record.get("train_config", {}), record.get("metrics", {}),
                       record.get("version", ""), str(path))


def check_model_output(out: str | Path, inputs, force: bool = False, is_ours=None) -> Path:
    """Refuse, before any training, a model-file output that would destroy something: an input
    (a model file, a dataset folder or a file inside one) always; an existing file that is not a
    model file (``is_ours``, default: a ``.pt`` of ours) unless ``force``; an output folder that
    is missing or not writable."""
    out = Path(out)
    target = out.resolve()
    for given in inputs:
        given = Path(given).resolve()
        owned = [given / "manifest.csv", given / "dataset.yaml"] if given.is_dir() else []
        if target == given or target in owned:
            raise UserError(f"{out}: is an input of this command ({given}); write the model "
                            f"elsewhere")
    if out.is_dir():
        raise UserError(f"{out}: is a folder; --out names the model file to write")
    if out.exists() and not force and not (is_ours or _is_model_file)(out):
        raise UserError(f"{out}: exists and is not a propdiag model file; give --force to "
                        f"replace it, or write elsewhere")
    if not out.parent.is_dir():
        raise UserError(f"{out}: folder {out.parent} does not exist")
    if not os.access(out.parent, os.W_OK | os.X_OK):
        raise UserError(f"{out}: folder {out.parent} is not writable")
    return out


def _is_model_file(path: Path) -> bool:
    try:
        _read(path)
        return True
    except UserError:
        return False


def _read(path: Path) -> dict:
    if not path.is_file():
        raise UserError(f"{path}: no such model file")
    if path.suffix.lower() == ".onnx":  # diag export's output: ONNX Runtime opens it, not torch
        raise UserError(f"{path}: an ONNX model, which only diag predict, diag watch and "
                        f"StreamingDetector take; give the .pt model file it was exported from")
    try:
        record = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # torch raises many types (and long texts) for a file that is not its own
        raise UserError(f"{path}: not a propdiag model file (not a readable torch file)") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise UserError(f"{path}: not a propdiag model file (no '{FORMAT}' format marker)")
    version = record.get("format_version", 0)
    if isinstance(version, bool) or not isinstance(version, int):
        raise UserError(f"{path}: format_version must be a whole number, got {version!r}")
    if record.get("format_version", 0) > FORMAT_VERSION:
        raise UserError(f"{path}: model file format {record['format_version']} is newer than this "
                        f"diag understands ({FORMAT_VERSION}); upgrade propdiag")
    missing = [k for k in ("model", "model_kwargs", "state_dict", "features", "classes")
               if k not in record]
    if missing:
        raise UserError(f"{path}: model file lacks {', '.join(missing)}")
    check_fields(path, record)
    return record


def _check_sizes(path, record: dict) -> None:
    """The weights' shapes and the head's width, checked on a model built without memory
    (the meta device), so a tampered size is refused before anything is allocated."""
    with torch.device("meta"):
        shapes = build_model(record["model"], **record["model_kwargs"]).state_dict()
    for key, meta in shapes.items():
        given = record["state_dict"].get(key)
        if not isinstance(given, torch.Tensor) or tuple(given.shape) != tuple(meta.shape):
            shape = tuple(given.shape) if isinstance(given, torch.Tensor) else given
            raise _weights_do_not_fit(path, record,
                                      f"{key} is {shape}, the model needs {tuple(meta.shape)}")
    n_out = record["model_kwargs"].get("n_classes", 2)
    if n_out != len(record["classes"]):
        raise UserError(f"{path}: {len(record['classes'])} class names "
                        f"({', '.join(record['classes'])}) for a head of {n_out} outputs")


def _weights_do_not_fit(path, record: dict, detail: str) -> UserError:
    again = ("; enrolled by an older propdiag, whose detector had other terms: enrol the drone "
             "again (diag enroll)" if record["model"] == "enrolled" else "")
    return UserError(f"{path}: weights do not fit model {record['model']}: {detail}{again}")


def model_file_bytes(model) -> int:
    """About how large ``model``'s file will be: its weights and the record around them."""
    weights = sum(t.numel() * t.element_size() for t in model.state_dict().values())
    return weights + MODEL_FILE_OVERHEAD_BYTES


def check_room_for_model(out: str | Path, model) -> None:
    """Refuse, before any training, a model file that the disk under ``out`` cannot hold: a
    full disk found after ten minutes of training loses them."""
    out = Path(out)
    limits.check_fits(model_file_bytes(model), limits.free_disk_bytes(out.parent),
                      f"{out}: the model file", "free some disk or write the model elsewhere")
