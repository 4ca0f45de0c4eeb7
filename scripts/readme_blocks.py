"""Print one named code block of README.md, so CI and tests run what a user copies.

A block is named by an HTML comment on the line before its fence, ``<!-- readme:NAME -->``
(invisible on GitHub). ``python3 scripts/readme_blocks.py setup`` prints the set-up line.
Standard library only: CI runs it before any virtual environment exists.
"""

from __future__ import annotations

import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_block(name: str, readme: Path = README) -> str:
    """The text inside the fenced block that follows ``<!-- readme:NAME -->``."""
    lines = readme.read_text().splitlines()
    marker = f"<!-- readme:{name} -->"
    if lines.count(marker) != 1:
        raise SystemExit(f"{readme}: expected one {marker} line, found {lines.count(marker)}")
    start = lines.index(marker) + 1
    if not lines[start].startswith("```"):
        raise SystemExit(f"{readme}: {marker} must sit right above a ``` fence")
    end = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("```"))
    return "\n".join(lines[start + 1:end])


def commands(block: str) -> list[str]:
    """The shell commands of a block: comments and blank lines dropped, trailing comments too."""
    out = []
    for line in block.splitlines():
        line = line.split("  # ")[0].strip()
        if line and not line.startswith("#"):
            out.append(line)
    return out


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: python3 scripts/readme_blocks.py NAME")
    print(readme_block(sys.argv[1]))
