"""A fleet's dataset folder: members' YAML kept, airframe per clip, resume, worker invariance."""

import hashlib
from pathlib import Path

import pytest

from propsim.cli import main
from propsim.datasets.airframe import load_airframe
from propsim.datasets.family import draw_airframes, load_family
from propsim.datasets.fleet import generate_fleet
from propsim.io.dataset_folder import read_manifest

FLEET = load_family("fleet")


def checksums(folder):
    return {p.name: hashlib.md5(p.read_bytes()).hexdigest() for p in folder.glob("clips/*.wav")}


@pytest.mark.slow
def test_a_fleet_folder_keeps_each_member_and_names_the_airframe_of_every_clip(tmp_path):
    out = generate_fleet(FLEET, tmp_path / "f", 2, 1, 0.25, seed=2)
    rows, _ = read_manifest(out / "manifest.csv")
    members = [f.to_dict() for f in draw_airframes(FLEET, 2, 2)]
    assert {r["airframe"] for r in rows} == {m["name"] for m in members}
    for m in members:
        assert load_airframe(out / "airframes" / f"{m['name']}.yaml").to_dict() == m
    conditions = {r["condition"] for r in rows}
    assert conditions == {"healthy", "prop_a", "prop_b", "chipped_tip", "bent_blade",
                          "added_mass", "cracked_blade"}
    assert {r["label"] for r in rows if r["condition"] != "healthy"} == {"faulty"}


@pytest.mark.slow
def test_a_fleet_folder_is_reused_from_another_checkout(tmp_path):
    """The family file sits elsewhere in another clone; the folder must still be accepted."""
    out = generate_fleet(FLEET, tmp_path / "f", 1, 1, 0.25, seed=2)
    moved = tmp_path / "elsewhere" / "fleet.yaml"
    moved.parent.mkdir()
    moved.write_text(Path(FLEET.source).read_text())
    before = checksums(out)
    assert generate_fleet(load_family(moved), out, 1, 1, 0.25, seed=2) == out
    assert checksums(out) == before


@pytest.mark.slow
def test_a_fleet_resumes_and_ignores_the_worker_count(tmp_path):
    one = generate_fleet(FLEET, tmp_path / "one", 2, 1, 0.25, seed=4, workers=1)
    two = generate_fleet(FLEET, tmp_path / "two", 2, 1, 0.25, seed=4, workers=2)
    assert checksums(one) == checksums(two)
    rows = sorted((two / "clips").glob("*.json"))
    for row in rows[::3]:
        row.unlink()
    (two / "manifest.csv").unlink()
    generate_fleet(FLEET, tmp_path / "two", 2, 1, 0.25, seed=4, workers=2)
    assert checksums(one) == checksums(two)
    assert (one / "manifest.csv").read_text() == (two / "manifest.csv").read_text()


@pytest.mark.slow
def test_the_command_line_draws_a_fleet_and_refuses_a_bad_family(tmp_path, capsys):
    assert main(["generate", "fleet", "--airframes", "1", "--clips-per-cell", "1",
                 "--duration", "0.25", "--out", str(tmp_path / "f")]) == 0
    assert (tmp_path / "f" / "airframes" / "fleet_000.yaml").is_file()
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nblades: [2, 3]\ndiameter_in: [9.0, 3.0]\n")
    capsys.readouterr()
    assert main(["generate", str(bad), "--airframes", "2", "--out", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.yaml: diameter_in: range" in err
    assert not (tmp_path / "g").exists()
    assert main(["generate", "fleet", "--airframes", "0", "--out", str(tmp_path / "h")]) == 2
    assert not (tmp_path / "h").exists()
