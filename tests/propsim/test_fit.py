"""propsim fit: a twin hears the drone's rpm and sounds closer to the recordings than its base."""

import numpy as np
import pytest
import soundfile as sf

from propsim.cli import main
from propsim.datasets.airframe import AIRFRAMES, load_airframe, parse_airframe
from propsim.datasets.dataset import render_clip
from propsim.io.schema import load_yaml_file
from propsim.listening.fit import (
    _spectrum,
    fit_twin,
    load_recordings,
    log_spectral_distance,
    mean_spectrum,
)

# Real drone: (folder, base airframe with its blade count). Bebop 2 props have three blades,
# the Mambo's two (propsim.listening.rpm hears the shaft orders between blade-pass tones
# accordingly).
REAL = [("bebop", "quad_9in_3blade"), ("membo", "micro_3in")]


@pytest.fixture(scope="module")
def heavier_racer(tmp_path_factory):
    """Six 1 s 'recordings' of a racer 30% heavier and noisier than racer_5in.yaml."""
    data = load_yaml_file(AIRFRAMES / "racer_5in.yaml")
    data["mass_kg"] *= 1.3
    data["background"] = {"snr_db": [4.0, 6.0], "colour": "white"}
    frame = parse_airframe(data, "heavier racer")
    folder = tmp_path_factory.mktemp("racer")
    truth = []
    for seed in range(6):
        samples, sidecar = render_clip(frame, "healthy", "medium", 100 + seed, 1.0)
        sf.write(folder / f"rec{seed}.wav", samples, 16000, subtype="PCM_16")
        truth.append(np.mean(sidecar["rotor_rpm"]))
    return folder, float(np.mean(truth))


@pytest.mark.slow
def test_twin_of_a_synthetic_drone(heavier_racer, tmp_path, capsys):
    folder, rpm = heavier_racer
    out = tmp_path / "twin.yaml"
    assert main(["fit", str(folder), "--base", str(AIRFRAMES / "racer_5in.yaml"),
                 "--out", str(out), "--clips", "3", "--name", "racer_twin"]) == 0
    assert "twin" in capsys.readouterr().out
    twin, base = load_airframe(out), load_airframe(AIRFRAMES / "racer_5in.yaml")
    assert twin.name == "racer_twin" and twin.propeller == base.propeller.__class__(
        **{**base.propeller.__dict__, "harmonic_decay": twin.propeller.harmonic_decay})
    assert twin.mass_kg == pytest.approx(1.3 * base.mass_kg, rel=0.03)  # rpm^2 ~ mass
    _, clip = render_clip(twin, "healthy", "medium", 0, 1.0)
    assert np.mean(clip["rotor_rpm"]) == pytest.approx(rpm, rel=0.02)
    assert twin.background.colour == "white" and twin.background.snr_db[1] < 15


def test_cli_errors(heavier_racer, tmp_path, capsys):
    folder, _ = heavier_racer
    base = str(AIRFRAMES / "racer_5in.yaml")
    for argv, match in [(["--out", str(tmp_path / "t.txt")], ".yaml"),
                        (["--out", str(tmp_path / "no" / "t.yaml")], "does not exist"),
                        (["--out", str(tmp_path / "t.yaml"), "--clips", "0"], "clips")]:
        assert main(["fit", str(folder), "--base", base, *argv]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and match in err, err
    (tmp_path / "bad.wav").write_bytes(b"RIFF")
    assert main(["fit", str(tmp_path / "bad.wav"), "--base", base, "--out",
                 str(tmp_path / "t.yaml")]) == 2
    assert "cannot read audio" in capsys.readouterr().err
    assert not (tmp_path / "t.yaml").exists()


@pytest.mark.slow
@pytest.mark.parametrize("name,base", REAL)
def test_twin_sounds_closer_than_its_base(realdata, name, base, capsys):
    files = sorted(p for p in (realdata / "alemadi" / name).glob("*.wav")
                   if not p.name.startswith("mixed_"))
    frame = load_airframe(AIRFRAMES / f"{base}.yaml")
    fit = fit_twin(files[:12], frame, n_clips=4)
    # Judged on recordings the fit never heard, with twin and base clips of other seeds.
    freqs, heard = mean_spectrum(load_recordings(files[12:60], 16000), 16000)
    twin = log_spectral_distance(freqs, heard, _spectrum(fit.twin, 8, 1.0, 7)[1])
    original = log_spectral_distance(freqs, heard, _spectrum(frame, 8, 1.0, 7)[1])
    with capsys.disabled():
        print(f"\n{name}: log-spectral distance to held-out clips, base {base} {original:.2f} dB,"
              f" twin {twin:.2f} dB")
    assert fit.distance_twin < fit.distance_base
    assert twin < 0.7 * original
