"""notebooks/walkthrough.ipynb runs top to bottom at a tiny size and is committed stripped.

The run replaces nothing but the cell tagged ``parameters``: the overrides below are appended to
it, so the notebook a researcher opens is the notebook that is tested.
"""

import subprocess
import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "notebooks" / "walkthrough.ipynb"
STRIP = ROOT / "scripts" / "strip_notebook.py"

TINY = {
    "DEMO_CLIP_S": 1.0,
    "SOURCE_AIRFRAMES": ["quad_a"],
    "CLIP_S": 1.5,
    "CLIPS_PER_CELL": {"healthy": 1, "prop_a": 1, "prop_b": 1},
    "TARGET_CLIPS_PER_CELL": {"healthy": 2, "prop_a": 1, "prop_b": 1},
    "SHOTS": 2,
    "PRETRAIN_EPOCHS": 1,
    "FINETUNE_EPOCHS": 1,
    "FLIGHT_S": 3.0,
    "TORCH_THREADS": 1,
}


def parameters_cell(nb):
    tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1, "the notebook needs exactly one cell tagged 'parameters'"
    first_code = next(c for c in nb.cells if c.cell_type == "code")
    assert tagged[0] is first_code, "the parameters cell must be the first code cell"
    return tagged[0]


def tiny_notebook(work: Path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    cell = parameters_cell(nb)
    overrides = {**TINY, "WORK": str(work)}
    cell.source += ("\n\n# overrides from tests/test_notebook.py\n"
                    + "".join(f"{k} = {v!r}\n" for k, v in overrides.items())
                    + "import sys\nprint('kernel python:', sys.executable)\n")
    return nb, cell


@pytest.mark.slow
def test_walkthrough_runs_tiny(tmp_path, monkeypatch):
    work, cwd = tmp_path / "work", tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.setenv("PROPDIAG_QUIET", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb, params = tiny_notebook(work)
    # kernel_name python3 resolves to the interpreter running the tests when ipykernel is
    # installed beside it (no user kernelspec needed); the parameters cell prints it to check.
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                                     resources={"metadata": {"path": str(cwd)}})
    start = time.perf_counter()
    client.execute()  # raises CellExecutionError, naming the cell, if any cell raises
    elapsed = time.perf_counter() - start
    printed = "".join(o.get("text", "") for o in params.outputs if o.output_type == "stream")
    assert f"kernel python: {sys.executable}" in printed, printed
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors
    assert list(cwd.iterdir()) == [], "the notebook wrote outside its work folder"
    for name in ("spectrograms.png", "confusion.png", "episode.png"):
        assert (work / "figures" / name).stat().st_size > 0
    assert (work / "models" / "finetuned.pt").is_file()
    assert elapsed < 120, f"the tiny notebook took {elapsed:.0f} s"


def test_committed_notebook_has_no_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    parameters_cell(nb)
    for i, cell in enumerate(c for c in nb.cells if c.cell_type == "code"):
        assert not cell.outputs, f"code cell {i} has outputs: run scripts/strip_notebook.py"
        assert cell.execution_count is None, f"code cell {i} has an execution count"
    check = subprocess.run([sys.executable, str(STRIP), "--check", str(NOTEBOOK)],
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stderr


@pytest.mark.slow
def test_strip_notebook_script(tmp_path):
    cell = nbformat.v4.new_code_cell("print(1)", execution_count=3,
                                     outputs=[nbformat.v4.new_output("stream", text="1\n")])
    cell.metadata["execution"] = {"iopub.status.idle": "2024-01-01T00:00:00"}
    path = tmp_path / "dirty.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=[cell, nbformat.v4.new_markdown_cell("hi")]),
                   path)

    def strip(*args):
        return subprocess.run([sys.executable, str(STRIP), *args, str(path)],
                              capture_output=True, text=True)

    dirty = strip("--check")
    assert dirty.returncode == 1 and "not stripped" in dirty.stderr
    assert strip().returncode == 0
    clean = nbformat.read(path, as_version=4)
    assert clean.cells[0].outputs == [] and clean.cells[0].execution_count is None
    assert "execution" not in clean.cells[0].metadata
    assert clean.cells[0].source == "print(1)" and clean.cells[1].source == "hi"
    assert strip("--check").returncode == 0
