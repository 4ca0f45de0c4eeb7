"""A seeded fuzz of airframe YAML: every mutation exits 0 with finite audio or 2 with one line;
never a traceback, a hang, or a file outside --out."""

import signal

import numpy as np
import pytest
import soundfile as sf
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from propsim.cli import main
from tests.propsim.hostile import QUAD_B

LINES = QUAD_B.read_text().splitlines()
VALUES = st.sampled_from(["1e9", ".inf", "-.nan", "0", "-1", "1e-300", "1e30", "'../x'",
                          "[1, 2]", "{a: 1}", "*x", "&x 3", "null", "true", "\"\"", "5000.0",
                          "[[[[[[[[[]]]]]]]]]", "\x00", "0x10", "1_000"])


def _mutate(data) -> str:
    lines = list(LINES)
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(lines) - 1))
        key, sep, _ = lines[i].partition(":")
        if sep and not key.lstrip().startswith("#"):
            lines[i] = f"{key}: {data.draw(VALUES)}"
    return "\n".join(lines) + "\n"


def _alarm(*_):
    raise TimeoutError("a mutation hung")


@pytest.mark.slow
@seed(12)
@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_mutated_airframes_exit_0_or_2(tmp_path_factory, capsys, data):
    root = tmp_path_factory.mktemp("fuzz")
    frame = root / "frame.yaml"
    frame.write_text(_mutate(data))
    out = root / "out"
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(30)
    try:
        status = main(["generate", str(frame), "--out", str(out), "--clips-per-cell",
                       "healthy=1", "--duration", "0.2"])
    finally:
        signal.alarm(0)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert set(p.name for p in root.iterdir()) <= {"frame.yaml", "out"}
    if status == 0:
        for wav in (out / "clips").glob("*.wav"):
            samples, _ = sf.read(wav)
            assert len(samples) > 0 and np.isfinite(samples).all()
    else:
        assert status == 2 and err.count("\n") == 1, err
