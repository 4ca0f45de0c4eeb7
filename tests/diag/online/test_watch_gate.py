"""diag watch without --rpm-log: the shaft rate it hears is diag rpm's (one rule, one track),
near the truth of a rendered clip; --rotors without a log is refused in one line."""

import json

import numpy as np
import pytest
import soundfile as sf

from diag.cli import main
from diag.online.which_rotor import which_rotor
from propsim.datasets.airframe import load_airframe
from propsim.datasets.recipe import sample_recipe
from propsim.io.schema import builtin_folder
from propsim.physics.synth import render_with_rpm


@pytest.fixture(scope="module")
def two_blade_clip(tmp_path_factory):
    """quad_a (2 blades) at hover for 4 s, rendered by propsim: the file and its true rpm."""
    frame = load_airframe(builtin_folder("propsim", "configs", "airframes") / "quad_a.yaml")
    recipe = sample_recipe(frame, "healthy", "medium", seed=3, duration_s=4.0)
    assert recipe["blades"] == 2
    samples, rpm = render_with_rpm(recipe)
    path = tmp_path_factory.mktemp("watch_gate") / "quad_a.wav"
    sf.write(path, samples, recipe["sample_rate"], subtype="FLOAT")
    return path, float(np.mean(rpm))


def _rpm_track(path, capsys):
    assert main(["rpm", str(path), "--blades", "2", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("alarm_s", [0.3, 1.0, 2.45, 3.9])
def test_watch_hears_the_shaft_rate_diag_rpm_hears(two_blade_clip, capsys, alarm_s):
    path, truth = two_blade_clip
    heard = _rpm_track(path, capsys)
    found = which_rotor(path, alarm_s, 16000, 0.1, None, blades=2)
    assert abs(found["shaft_rpm"] - truth) / truth < 0.03
    assert abs(heard["rpm"] - truth) / truth < 0.03
    # The very value of diag rpm's track: the frame that ends by the alarm (the first before).
    track = {round(t, 4): r for t, r in heard["track"]}
    assert round(found["shaft_rpm"], 2) in track.values()
    assert f"{found['shaft_rpm']:.0f} rpm" in found["where"]


def test_watch_prints_diag_rpms_shaft_rate(untrained, two_blade_clip, capsys):
    path, truth = two_blade_clip
    heard = _rpm_track(path, capsys)
    # A threshold this low alarms at once: the line then says the shaft rate heard.
    assert main(["watch", "--model", str(untrained), str(path), "--json", "--rule", "cusum",
                 "--threshold", "1e-6", "--drift", "0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["alarm_s"] is not None and out["rotor"] is None
    assert abs(out["shaft_rpm"] - truth) / truth < 0.03
    assert round(out["shaft_rpm"], 2) in [r for _, r in heard["track"]]


def test_rotors_without_an_rpm_log_is_refused(untrained, two_blade_clip, capsys):
    path, _ = two_blade_clip
    assert main(["watch", "--model", str(untrained), str(path), "--rotors", "4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--rotors" in err[0] and "--rpm-log" in err[0]
