"""Class 4: the YAML loader is safe against its own format."""

import time

import pytest

from propsim.cli import main
from tests.propsim.hostile import QUAD_B, refused

BOMB = "name: x\na: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a]\n" \
       "c: &c [*b, *b, *b, *b, *b, *b, *b, *b]\ndescription: *c\n"


@pytest.mark.parametrize("content, match", [
    (b"\x00\xff\xfe" * 1000, "not a text file"),
    (b"name: quad\x00\n", "NUL"),
    (("a: " + "[" * 100_000 + "]" * 100_000).encode(), "nested more than"),
    (("a: " + "{b: " * 5_000 + "1" + "}" * 5_000).encode(), "nested more than"),
    (BOMB.encode(), "aliases"),
    (b"x" * 2_000_000, "larger than"),
    (QUAD_B.read_bytes() + b"\nmass_kg: 2.0\n", "given twice"),
    (QUAD_B.read_bytes().replace(b"  count: 4\n", b"  count: 4\n  count: 6\n"), "given twice"),
])
def test_hostile_yaml_is_one_line_quickly(tmp_path, capsys, content, match):
    path = tmp_path / "frame.yaml"
    path.write_bytes(content)
    started = time.perf_counter()
    refused(capsys, main, ["render", path, "--condition", "healthy", "--thrust", "low",
                           "--out", tmp_path / "x.wav"], match)
    assert time.perf_counter() - started < 5
    assert not (tmp_path / "x.wav").exists()


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "frame.yaml"
    path.write_bytes(b"\xef\xbb\xbf" + QUAD_B.read_bytes())
    assert main(["render", str(path), "--condition", "healthy", "--thrust", "low",
                 "--duration", "0.2", "--out", str(tmp_path / "x.wav")]) == 0
