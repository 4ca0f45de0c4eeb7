"""The fields a model carries besides its weights, checked with no torch: one rule for the
``.pt`` model file (``model_file``) and the ``.onnx`` export's metadata (``onnx_model``).

Each field must be of its type before anything is built from it, the class names two or more
distinct names including ``healthy``, every number among the model's arguments within
``MAX_SIZE_ARGUMENT``, and the feature settings valid (``FeatureSettings.from_dict``); a
refusal is one line naming the file and the field.
"""

from __future__ import annotations

from pathlib import Path

from diag.core.feature_settings import FeatureSettings
from propsim.io.errors import UserError

FIELD_TYPES = {"model": str, "model_kwargs": dict, "state_dict": dict, "features": dict,
               "classes": list, "train_config": dict, "metrics": dict, "version": str}
MAX_SIZE_ARGUMENT = 100_000  # no layer of ours is wider; a larger number is a tampered file


def check_fields(path: Path, record: dict, types: dict | None = None) -> None:
    """Each field of the right type (``FIELD_TYPES``, and ``types`` on top), the classes and the
    model's size arguments in range. ``record`` holds ``classes``."""
    version = record.get("format_version", 0)
    if isinstance(version, bool) or not isinstance(version, int):
        raise UserError(f"{path}: format_version must be a whole number, got {version!r}")
    for key, kind in {**FIELD_TYPES, **(types or {})}.items():
        if key in record and not isinstance(record[key], kind):
            raise UserError(f"{path}: field {key} must be a {kind.__name__}, "
                            f"got {type(record[key]).__name__}")
    classes = record["classes"]
    if (len(classes) < 2 or not all(isinstance(c, str) for c in classes)
            or len(set(classes)) != len(classes) or "healthy" not in classes):
        raise UserError(f"{path}: classes must be two or more distinct names including "
                        f"'healthy', got {classes!r}")
    _check_size_arguments(path, record.get("model_kwargs", {}), "model_kwargs")


def _check_size_arguments(path: Path, kwargs: dict, where: str) -> None:
    """Every number among a model's arguments (nested ones too: an enrolled detector's trunk)
    within MAX_SIZE_ARGUMENT."""
    for key, value in kwargs.items():
        if isinstance(value, dict):
            _check_size_arguments(path, value, f"{where}.{key}")
            continue
        numbers = value if isinstance(value, list) else [value]
        if any(isinstance(v, (int, float)) and not abs(v) <= MAX_SIZE_ARGUMENT for v in numbers):
            raise UserError(f"{path}: {where}.{key} = {value!r} is out of range "
                            f"(at most {MAX_SIZE_ARGUMENT})")


def features_of(path, record: dict) -> FeatureSettings:
    """The record's feature settings, checked; a refusal names the file."""
    try:
        return FeatureSettings.from_dict(record["features"])
    except UserError as exc:
        raise UserError(f"{path}: {exc}") from None
