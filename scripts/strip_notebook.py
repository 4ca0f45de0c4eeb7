"""Strip outputs and execution counts from notebooks, so their diffs show only what was written.

    python scripts/strip_notebook.py [NOTEBOOK ...]          strip in place
                                                             (default: notebooks/*.ipynb)
    python scripts/strip_notebook.py --check [NOTEBOOK ...]  exit 1 if any notebook has outputs

Also drops the per-cell execution timings that nbclient and Jupyter record in cell metadata.
Run it before every commit of a notebook; tests/test_notebook.py runs ``--check``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]
VOLATILE_METADATA = ("execution", "collapsed", "scrolled")


def problems(nb) -> list[str]:
    """What would be stripped: one line per cell that carries outputs or run state."""
    found = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        what = [name for name, present in (
            ("outputs", bool(cell.get("outputs"))),
            ("execution_count", cell.get("execution_count") is not None),
            ("execution metadata", any(k in cell.metadata for k in VOLATILE_METADATA)))
            if present]
        if what:
            found.append(f"cell {i}: {', '.join(what)}")
    return found


def strip(nb):
    """The notebook without outputs, execution counts or execution timings (changed in place)."""
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
        for key in VOLATILE_METADATA:
            cell.metadata.pop(key, None)
    return nb


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", type=Path,
                        help="notebooks to strip (default: notebooks/*.ipynb)")
    parser.add_argument("--check", action="store_true",
                        help="change nothing; exit 1 if a notebook has outputs or execution counts")
    args = parser.parse_args(argv)
    paths = args.notebooks or sorted((ROOT / "notebooks").glob("*.ipynb"))
    dirty = 0
    for path in paths:
        try:
            nb = nbformat.read(path, as_version=4)
        except (OSError, ValueError) as exc:
            print(f"{path}: cannot read the notebook: {exc}", file=sys.stderr)
            return 2
        found = problems(nb)
        if args.check:
            if found:
                dirty += 1
                print(f"{path}: not stripped ({'; '.join(found)}); "
                      f"run python scripts/strip_notebook.py {path}", file=sys.stderr)
        elif found:
            nbformat.write(strip(nb), path)
            print(f"stripped {path}")
    return 1 if dirty else 0


if __name__ == "__main__":
    sys.exit(main())
