import csv
import json

import pytest
import soundfile as sf

from propsim.datasets.dataset import generate
from propsim.datasets.recipe import sample_recipe
from propsim.io.dataset_folder import COLUMNS
from propsim.io.errors import UserError
from propsim.physics.synth import render


def read_manifest(folder):
    with open(folder / "manifest.csv", newline="") as f:
        return list(csv.DictReader(f))


def folder_bytes(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name != "dataset.yaml"}


@pytest.fixture(scope="module")
def small(tmp_path_factory, quad_a):
    return generate(quad_a, tmp_path_factory.mktemp("one") / "ds", clips_per_cell=2,
                    duration_s=0.5, seed=7, workers=1)


def test_a_dataset_has_every_cell_float_wavs_and_the_manifest_columns(small):
    rows = read_manifest(small)
    assert list(rows[0]) == COLUMNS["generated"]
    assert len(rows) == 3 * 3 * 2
    cells = {(r["condition"], r["thrust"]) for r in rows}
    assert len(cells) == 9
    for row in rows:
        info = sf.info(small / row["path"])
        assert ((info.samplerate, info.channels, info.subtype, info.frames)
                == (16000, 1, "FLOAT", 8000))
        assert row["label"] == ("healthy" if row["condition"] == "healthy" else "faulty")
        assert (row["faulty_rotor"] == "") == (row["condition"] == "healthy")
    assert (small / "dataset.yaml").exists()


def test_a_manifest_row_rerenders_its_clip_bit_for_bit(small):
    row = read_manifest(small)[5]
    recipe = json.loads(row["recipe"])
    stored, _ = sf.read(small / row["path"], dtype="float32")
    assert render(recipe).tobytes() == stored.tobytes()


def test_the_worker_count_never_changes_the_output(small, tmp_path, quad_a):
    other = generate(quad_a, tmp_path / "two", clips_per_cell=2, duration_s=0.5, seed=7, workers=2)
    assert folder_bytes(other) == folder_bytes(small)


def test_an_interrupted_run_resumes_and_ends_identical(small, tmp_path, quad_a):
    out = tmp_path / "resumed"
    generate(quad_a, out, clips_per_cell=2, duration_s=0.5, seed=7)
    # as if killed mid-run: no manifest, some clips never made, one WAV half-written
    (out / "manifest.csv").unlink()
    for name in ("quad_a_prop_b_high_0001", "quad_a_healthy_low_0000"):
        (out / "clips" / f"{name}.json").unlink()
        (out / "clips" / f"{name}.wav").unlink()
    (out / "clips" / ".quad_a_prop_b_high_0001.wav.abc.part").write_bytes(b"RIFF")
    (out / "clips" / "quad_a_prop_a_low_0000.json").unlink()  # WAV there, row not yet
    generate(quad_a, out, clips_per_cell=2, duration_s=0.5, seed=7)
    resumed = {k: v for k, v in folder_bytes(out).items() if not k.endswith(".part")}
    assert resumed == folder_bytes(small)


def test_a_folder_made_with_other_settings_is_not_mixed_into(small, quad_a):
    with pytest.raises(UserError, match="other settings"):
        generate(quad_a, small, clips_per_cell=3, duration_s=0.5, seed=7)


def test_bad_sizes_are_refused(tmp_path, quad_a):
    with pytest.raises(UserError, match="clips-per-cell"):
        generate(quad_a, tmp_path / "x", clips_per_cell=0)
    with pytest.raises(UserError, match="duration"):
        generate(quad_a, tmp_path / "x", duration_s=0)
    with pytest.raises(UserError, match="duration"):
        sample_recipe(quad_a, "healthy", "low", 0, duration_s=0.0)


def test_clips_per_cell_can_differ_by_condition_for_balanced_classes(tmp_path, quad_a):
    out = generate(quad_a, tmp_path / "bal",
                   clips_per_cell={"healthy": 2, "prop_a": 1, "prop_b": 1}, duration_s=0.25)
    labels = [r["label"] for r in read_manifest(out)]
    assert labels.count("healthy") == labels.count("faulty") == 6
    with pytest.raises(UserError, match="unknown condition 'prop_z'"):
        generate(quad_a, tmp_path / "bad", clips_per_cell={"prop_z": 1})
