"""An interrupted ``diag enroll`` resumes where it stopped.

Embedding the windows is nearly all of an enrolment's time (half a minute for a minute of
audio on two cores, minutes for more). Each embedded stage (the healthy windows, their noise
copies, the stand-ins) is saved once done in a folder beside the model, ``<out>.enrolling``,
under a key of what made it: the stage's audio, bit for bit, and the trunk's file. A rerun
with the same recordings and options loads the stages done and embeds only the rest; other
recordings, options or trunk give other audio or another trunk, so another key, and that
stage is embedded afresh. The folder goes once the model file is written; a failed or
interrupted enrolment leaves it for the next try, and no model file.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np

from diag.core.data import file_digest

Embedded = tuple[np.ndarray, np.ndarray]  # embeddings (rows) and fault log-odds


def stage_folder(out: Path) -> Path:
    return Path(out).with_name(Path(out).name + ".enrolling")


class StageStore:
    """``store(name, audio, embed)``: ``embed(audio)``, or what an earlier try saved of it."""

    def __init__(self, out: Path, trunk_path: str | Path, say: Callable[[str], None]):
        self.folder = stage_folder(out)
        # a trunk built in memory has no file to name it by: nothing is saved for it
        known = bool(trunk_path) and Path(trunk_path).is_file()
        self.trunk = file_digest(Path(trunk_path)) if known else None
        self.say = say

    def __call__(self, name: str, audio: list, embed: Callable[[list], Embedded]) -> Embedded:
        if self.trunk is None:
            return embed(audio)
        path = self.folder / f"{name}-{self._key(audio)}.npz"
        if path.is_file():
            try:
                with np.load(path) as saved:
                    rows, logits = saved["rows"], saved["logits"]
                if len(rows) == len(logits) == len(audio):
                    self.say(f"{name}: resumed from {path}")
                    return rows, logits
            except (OSError, ValueError, KeyError):  # cut short by the interruption: redo it
                pass
        rows, logits = embed(audio)
        self._save(path, rows, logits)
        return rows, logits

    def finish(self) -> None:
        """The model file is written: nothing is left to resume."""
        shutil.rmtree(self.folder, ignore_errors=True)

    def _key(self, audio: list) -> str:
        digest = hashlib.sha256(self.trunk.encode())
        for window in audio:
            window = np.ascontiguousarray(window, dtype=np.float32)
            digest.update(len(window).to_bytes(8, "little"))
            digest.update(window.tobytes())
        return digest.hexdigest()[:20]

    def _save(self, path: Path, rows: np.ndarray, logits: np.ndarray) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        part = path.with_name(path.name + ".part")
        with open(part, "wb") as handle:  # a file object: savez adds no suffix to it
            np.savez(handle, rows=rows, logits=logits)
        os.replace(part, path)  # whole or absent: an interruption never leaves half a stage
