import csv
import json

import numpy as np
import soundfile as sf

from diag.recordings.distract import distract_dataset
from propsim.datasets.airframe import load_airframe
from propsim.datasets.dataset import generate
from propsim.datasets.noise_bank import NoiseMix, load_noise_bank


def test_real_noise_copies_keep_labels_and_name_their_file(tmp_path):
    quad_a = load_airframe("quad_a")
    folder = tmp_path / "noise"
    folder.mkdir()
    sf.write(folder / "hiss.wav", 0.1 * np.random.default_rng(1).standard_normal(16000), 16000)
    data = generate(quad_a, tmp_path / "d", {"healthy": 1, "prop_a": 1}, 0.5, seed=2,
                    progress=False)
    made = distract_dataset(data, tmp_path / "out", 1, seed=3, progress=False,
                            noise=NoiseMix(load_noise_bank(str(folder)), (0.0, 0.0)))
    with open(tmp_path / "out" / "manifest.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [c.label for c in made.clips] == ["healthy"] * 3 + ["faulty"] * 3
    for row in rows:
        drawn = json.loads(row["distractor"])
        assert drawn["file"] == "hiss.wav" and drawn["snr_db"] == 0.0
        copy, _ = sf.read(tmp_path / "out" / row["path"])
        source, _ = sf.read(row["source_file"])
        assert np.abs(copy - source).max() > 0.01
