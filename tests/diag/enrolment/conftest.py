"""Recordings of one synthetic drone, rendered once: healthy flights to enrol and judge, and
the same drone with a broken blade."""

import json

import numpy as np
import pytest
import soundfile as sf

from propsim.datasets.airframe import load_airframe
from propsim.datasets.recipe import sample_recipe
from propsim.physics.synth import render

FS = 16000


def render_flight(path, condition, thrust, seed, seconds):
    recipe = sample_recipe(load_airframe("quad_b"), condition, thrust, seed, seconds)
    sf.write(path, render(recipe), FS, subtype="FLOAT")
    return path


@pytest.fixture(scope="session")
def flights(tmp_path_factory):
    """Six healthy flights of 5 s to enrol on (each in a room of its own, at three thrusts);
    two later healthy ones and two with a blade broken to 8.6 in (prop_a) to judge."""
    root = tmp_path_factory.mktemp("flights")
    enrol = root / "enrol"
    enrol.mkdir()
    for i in range(6):
        render_flight(enrol / f"flight_{i}.wav", "healthy", ("low", "medium", "high")[i % 3],
                      10 + i, 5.0)
    later = (("healthy_a", "healthy", 20), ("healthy_b", "healthy", 21),
             ("broken_a", "prop_a", 22), ("broken_b", "prop_a", 23))
    judged = {name: render_flight(root / f"{name}.wav", condition, "medium", seed, 3.0)
              for name, condition, seed in later}
    return {"enrol": enrol, **judged}


@pytest.fixture(scope="session")
def enrolled(flights, tmp_path_factory):
    """The drone of ``flights`` enrolled on its six flights (synthetic noise copies): a model
    file, its report and its detector.json, made once for every test that judges with it."""
    from diag.cli import main

    out = tmp_path_factory.mktemp("enrolled") / "my_drone.pt"
    assert main(["enroll", str(flights["enrol"]), "--out", str(out), "--noise",
                 "synthetic"]) == 0
    return out


@pytest.fixture
def silent(tmp_path):
    path = tmp_path / "silent.wav"
    sf.write(path, np.zeros(FS * 20, np.float32), FS)
    return path


def predicted(capsys, model, files) -> list:
    """``diag predict --json``'s P(faulty) of each file under ``model`` (.pt or .onnx)."""
    from diag.cli import main

    capsys.readouterr()
    assert main(["predict", "--model", str(model), "--json", *map(str, files)]) == 0
    return [row["p_faulty"] for row in json.loads(capsys.readouterr().out)]
