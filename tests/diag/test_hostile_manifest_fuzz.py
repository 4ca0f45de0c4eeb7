"""A seeded fuzz of the manifest: every mutation of a valid dataset folder's manifest.csv makes
``diag evaluate`` exit 0 or exit 2 with one line; never a traceback, a hang, or a read of a
file outside the folder (audio, or any open at all)."""

import signal
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from diag.cli import main

HEADER = ["path", "label", "condition", "thrust", "airframe", "evidence"]
ROWS = [["clips/h0.wav", "healthy", "healthy", "0.5", "quad_b", "synthetic"],
        ["clips/h1.wav", "healthy", "healthy", "0.7", "quad_b", "synthetic"],
        ["clips/f0.wav", "faulty", "prop_a", "0.5", "quad_b", "synthetic"],
        ["clips/f1.wav", "faulty", "prop_b", "0.7", "quad_b", "synthetic"]]
PATHS = ["../outside.wav", "../../outside.wav", "clips/../../outside.wav", "clips/link.wav",
         "/proc/self/environ", "/etc/passwd", "clips", ".", "", " ", "clips/missing.wav",
         "clips/notes.wav", "clips/h0.wav\x00", "clips/./h1.wav", "CLIPS/h0.wav"]
CELLS = st.sampled_from(PATHS + [
    "=cmd|' /C calc'!A0", "healthy", "faulty",
    "HEALTHY", "broken", "nan", "inf", "-1", "1e308", "\"", "\"\"\"", "a,b", "\r", "\ufeff",
    "é" * 3, "x" * 5000, "clips/h0.wav", "clips/f0.wav"])
EDITS = ("path", "path", "cell", "cell", "cell", "duplicate", "drop_row", "drop_column",
         "header", "bom", "truncate", "blank", "extra_cell", "crlf")
_OPENED: list = []


def _audit(event, args):
    if event == "open" and _OPENED and isinstance(args[0], (str, bytes, Path)):
        _OPENED.append(str(args[0] if not isinstance(args[0], bytes) else args[0].decode()))


sys.addaudithook(_audit)


def _mutate(data) -> str:
    rows = [list(HEADER)] + [list(r) for r in ROWS]
    edits = [data.draw(st.sampled_from(EDITS)) for _ in range(data.draw(st.integers(1, 3)))]
    for edit in edits:
        i = data.draw(st.integers(0, len(rows) - 1))
        if edit == "path":
            rows[data.draw(st.integers(1, len(rows) - 1))][0] = data.draw(st.sampled_from(PATHS))
        elif edit == "cell":
            rows[i][data.draw(st.integers(0, len(rows[i]) - 1))] = data.draw(CELLS)
        elif edit == "duplicate":
            rows.insert(i, list(rows[i]))
        elif edit == "drop_row" and len(rows) > 1:
            del rows[i]
        elif edit == "drop_column":
            j = data.draw(st.integers(0, len(HEADER) - 1))
            rows = [r[:j] + r[j + 1:] for r in rows]
        elif edit == "header":
            rows[0][data.draw(st.integers(0, len(rows[0]) - 1))] = data.draw(CELLS)
        elif edit == "extra_cell":
            rows[i].append(data.draw(CELLS))
        elif edit == "blank":
            rows.insert(i, [])
    text = "\n".join(",".join(r) for r in rows) + "\n"
    if "bom" in edits:
        text = "\ufeff" + text
    if "truncate" in edits:
        text = text[:data.draw(st.integers(0, len(text)))]
    if "crlf" in edits:
        text = text.replace("\n", "\r\n")
    return text


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A valid dataset folder, a WAV beside it that no manifest may reach, and a link to it."""
    root = tmp_path_factory.mktemp("manifest_fuzz")
    data = root / "data"
    (data / "clips").mkdir(parents=True)
    rng = np.random.default_rng(0)
    for name in ("h0", "h1", "f0", "f1"):
        sf.write(data / "clips" / f"{name}.wav", 0.1 * rng.standard_normal(8000).astype(np.float32),
                 16000, subtype="FLOAT")
    sf.write(root / "outside.wav", np.full(8000, 0.1, np.float32), 16000, subtype="FLOAT")
    (data / "clips" / "link.wav").symlink_to(root / "outside.wav")
    (data / "clips" / "notes.wav").write_text("not audio")
    return data


def _alarm(*_):
    raise TimeoutError("a mutation hung")


def _outside(opened, data: Path) -> list:
    inside = data.resolve()
    return [p for p in opened if "outside" in p or p.startswith(("/proc", "/etc"))
            or (str(inside.parent) in p and not Path(p).resolve().is_relative_to(inside)
                and not p.endswith(".pt"))]


@pytest.mark.slow
@seed(12)
@settings(max_examples=80, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_mutated_manifests_exit_0_or_2(folder, untrained, capsys, data):
    (folder / "manifest.csv").write_bytes(_mutate(data).encode("utf-8", "surrogatepass"))
    original_sf = sf.SoundFile.__init__
    read_paths = []

    def recording_init(self, file, *args, **kwargs):
        read_paths.append(str(file))
        return original_sf(self, file, *args, **kwargs)

    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(10)
    _OPENED[:] = ["<on>"]
    sf.SoundFile.__init__ = recording_init  # sf.read opens a SoundFile too
    try:
        status = main(["evaluate", "--model", str(untrained), "--data", str(folder)])
    finally:
        sf.SoundFile.__init__ = original_sf
        signal.alarm(0)
        opened, _OPENED[:] = list(_OPENED[1:]), []
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert not _outside(opened + read_paths, folder), (opened, read_paths)
    assert [Path(p).resolve().is_relative_to(folder.resolve()) for p in read_paths] == \
        [True] * len(read_paths), read_paths
    assert status == 0 or (status == 2 and err.count("\n") == 1), (status, err)
