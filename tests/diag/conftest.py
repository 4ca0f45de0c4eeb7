"""Tiny synthetic datasets and one pretrained model, made once per test session."""


import pytest
import torch

from diag.core.features import FeatureSettings
from diag.core.model_file import save_model
from diag.core.models import build_model
from diag.core.train import TrainConfig, pretrain
from propsim.datasets.airframe import AIRFRAMES, load_airframe
from propsim.datasets.dataset import generate


@pytest.fixture(autouse=True, scope="session")
def _quiet_progress():
    # One thread: the suite's tiny convolutions gain nothing from two, and two threads on a
    # machine that is busy with something else slow down by an order of magnitude.
    torch.set_num_threads(1)
    mp = pytest.MonkeyPatch()
    mp.setenv("PROPDIAG_QUIET", "1")
    yield
    mp.undo()


def _make(root, airframe, clips_per_cell, seed):
    return generate(load_airframe(AIRFRAMES / f"{airframe}.yaml"), root / f"{airframe}_{seed}",
                    clips_per_cell, 2.0, seed, progress=False)


@pytest.fixture(scope="session")
def data_root(tmp_path_factory):
    return tmp_path_factory.mktemp("data")


@pytest.fixture(scope="session")
def quad_a(data_root):
    """36 clips of quad_a (2 s, 4 per condition and thrust): the training set."""
    return _make(data_root, "quad_a", 4, 0)


@pytest.fixture(scope="session")
def quad_a_heldout(data_root):
    """27 other clips of quad_a (another root seed): never trained on."""
    return _make(data_root, "quad_a", 3, 1)


@pytest.fixture(scope="session")
def quad_b(data_root):
    """36 clips of quad_b: the transfer target."""
    return _make(data_root, "quad_b", 4, 2)


@pytest.fixture(scope="session")
def pretrained(quad_a, tmp_path_factory):
    """propnet pretrained on quad_a; returns (model path, pretrain result)."""
    out = tmp_path_factory.mktemp("models") / "propnet_a.pt"
    result = pretrain([quad_a], out, TrainConfig(epochs=15, min_epoch_clips=128, patience=5))
    return out, result


@pytest.fixture(scope="session")
def untrained(tmp_path_factory):
    """A propnet model file that was never trained: enough wherever only the model file's
    contract matters (error paths, shapes), and made in milliseconds."""
    torch.manual_seed(0)
    out = tmp_path_factory.mktemp("untrained") / "untrained.pt"
    return save_model(out, build_model("propnet").eval(), "propnet", FeatureSettings(),
                      ["healthy", "faulty"])
