"""The layering rule of docs/ARCHITECTURE.md, checked on the import graph: a module imports
only from its own layer and the layers below it, and never from a sibling of its layer."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Lowest first. Prefixes in one tuple are siblings: neither may import the other.
LAYERS = [
    ("propsim.io",),  # plumbing: errors, files, audio, console, dataset folder, YAML schema
    ("propsim.physics",),  # one clip's sound from a recipe
    ("propsim.datasets",),  # airframes, recipes, noise banks, families, fleets, generation
    ("propsim.listening",),  # rpm, heard orders, the twin's fit, injection into recordings
    ("diag.core",),  # dataset, features, models, model file, training, evaluation, baseline
    ("diag.online", "diag.recordings"),  # streaming detection; datasets from recordings
    ("diag.enrolment",),  # a drone's own detector from its healthy recordings
    ("diag.experiments.common", "diag.experiments.config"),
    ("diag.experiments.paper", "diag.experiments.real", "diag.experiments.transfer",
     "diag.experiments.fleet_model", "diag.experiments.enrol"),
    ("propsim.cli", "diag.cli"),  # the two command lines, over everything
]
PACKAGES = ("propsim", "diag")  # their __init__ holds only the version (and the env's registration)


def layer_of(module: str):
    """(layer index, sibling prefix) of a module of ours, or None for anything else."""
    best = None
    for rank, siblings in enumerate(LAYERS):
        for prefix in siblings:
            if (module == prefix or module.startswith(prefix + ".")) and (
                    best is None or len(prefix) > len(best[1])):
                best = (rank, prefix)
    return best


def imports(module: str, source: str) -> set[str]:
    """Every module of ours that ``source`` imports, at the top or inside a function."""
    found = set()
    package = module if module in PACKAGES else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolve against the importing package
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            found.add(base)
    return {name for name in found if name.split(".")[0] in PACKAGES}


def upward_edges(sources: dict[str, str]) -> list[str]:
    """'a -> b' for every import that breaks the rule, given module name -> source text."""
    bad = []
    for module, source in sorted(sources.items()):
        mine = layer_of(module)
        for target in sorted(imports(module, source)):
            if target in PACKAGES:
                continue  # the package itself: its __init__, imported with any submodule anyway
            theirs = layer_of(target)
            if module in PACKAGES:
                bad.append(f"{module} -> {target} (a package __init__ imports no layer)")
            elif theirs is None or mine is None:
                continue
            elif theirs[0] > mine[0] or (theirs[0] == mine[0] and theirs[1] != mine[1]):
                bad.append(f"{module} -> {target}")
    return bad


def package_sources() -> dict[str, str]:
    sources = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            sources[name] = path.read_text()
    return sources


def test_no_module_imports_a_higher_layer_or_a_sibling():
    sources = package_sources()
    assert len(sources) > 40
    assert upward_edges(sources) == []


def test_every_module_belongs_to_a_layer():
    sources = package_sources()
    unplaced = [m for m, text in sources.items()
                if m not in PACKAGES and layer_of(m) is None and text.strip()]
    assert unplaced == []


@pytest.mark.parametrize("module, source, edge", [
    ("diag.core.train", "from diag.online.detect import StreamingDetector", "diag.online.detect"),
    ("diag.core.train", "def f():\n    from diag.cli import main\n", "diag.cli"),
    ("propsim.physics.synth", "import diag.core.models", "diag.core.models"),
    ("propsim.io.files", "from propsim.datasets.recipe import sample_recipe",
     "propsim.datasets.recipe"),
    ("propsim.physics.synth", "from propsim.datasets.noise_bank import NoiseMix",
     "propsim.datasets.noise_bank"),
    ("propsim.datasets.fleet", "from propsim.listening.fit import fit", "propsim.listening.fit"),
    ("propsim.listening.rpm", "from propsim.cli import main", "propsim.cli"),
    ("diag.core.train", "import propsim.cli", "propsim.cli"),
    ("diag.online.env", "from diag.recordings import inject", "diag.recordings"),  # sibling
    ("diag.experiments.real.run", "from ..paper.run import say", "diag.experiments.paper.run"),
])
def test_a_planted_upward_import_is_caught(module, source, edge):
    assert upward_edges({module: source}) == [f"{module} -> {edge}"]


def test_downward_imports_pass():
    assert upward_edges({"diag.cli": "from diag.experiments.paper.run import run_experiment",
                         "diag.online.detect": "from diag.core.features import filterbank",
                         "diag.core.data": "from propsim.io.errors import UserError"}) == []
