"""The fleet model that ships inside the package (``diag/models/propnet_fleet.pt``): what
``diag finetune``, ``diag evaluate`` and ``diag predict`` use when no ``--model`` is given, so a
user fine-tunes on their own drone without pretraining first.

It is found with importlib.resources like the built-in configs, so a non-editable install has
it too. ``python scripts/build_fleet_model.py`` rebuilds it; its recipe (family, seeds, noise)
and training settings are in the file's ``train_config``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from propsim.io.errors import UserError

SHIPPED_MODEL = "propnet_fleet.pt"
REBUILD = "python scripts/build_fleet_model.py"


def shipped_model_path() -> Path:
    """The shipped model file; refused in one line when this install lacks it."""
    path = Path(str(resources.files("diag").joinpath("models", SHIPPED_MODEL)))
    if not path.is_file():
        raise UserError(f"no --model given and this install has no shipped fleet model "
                        f"({path}); give --model, or rebuild it with {REBUILD}")
    return path


def describe_shipped(train_config: dict) -> str:
    """What the shipped model learnt from, in a few words, from its recorded recipe."""
    recipe = train_config.get("recipe", {})
    if not recipe:
        return f"{train_config.get('model', 'a model')} of unrecorded origin"
    return (f"{train_config.get('model', 'propnet')} pretrained on {recipe['airframes']} "
            f"airframes of the {recipe['family']} family, {recipe['noise']} noise")
