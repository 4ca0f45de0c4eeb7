"""Issue 25: ``training.window_s: 1e6`` was accepted at load and failed 17 s later trying to
allocate 127 GB. Every kind of experiment now refuses it at load, in one line naming the file
and the key, and ``diag run`` writes nothing."""

import pytest
import yaml

from diag.cli import main
from diag.core.feature_settings import MAX_WINDOW_S
from diag.experiments.config import Training, find_experiment, load_experiment
from diag.experiments.real.config import load_real_experiment
from diag.experiments.transfer.config import load_transfer_experiment
from propsim.io.errors import UserError

KINDS = {"quickstart": load_experiment, "real_bebop": load_real_experiment,
         "transfer": load_transfer_experiment}


def written(tmp_path, builtin: str, window_s) -> str:
    data = yaml.safe_load(find_experiment(builtin).read_text())
    data.setdefault("training", {})["window_s"] = window_s
    data["runs_dir"] = str(tmp_path / "runs")
    data["data_dir"] = str(tmp_path / "data")
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.mark.parametrize("builtin", sorted(KINDS))
def test_a_huge_training_window_is_refused_at_load_with_file_and_key(tmp_path, capsys, builtin):
    path = written(tmp_path, builtin, 1e6)
    with pytest.raises(UserError, match="exp.yaml: training.window_s: must be at most 60"):
        KINDS[builtin](path)
    assert main(["run", path]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exp.yaml" in err[0] and "training.window_s" in err[0], err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "data").exists()


@pytest.mark.parametrize("window_s", [0, -1, ".nan", ".inf"])
def test_other_windows_out_of_bounds_are_refused_at_load(tmp_path, window_s):
    path = written(tmp_path, "quickstart", 1.0)
    text = open(path).read().replace("window_s: 1.0", f"window_s: {window_s}")
    open(path, "w").write(text)
    with pytest.raises(UserError, match="exp.yaml: training.window_s"):
        load_experiment(path)


def test_the_experiment_bound_is_the_training_bound(tmp_path):
    bound = Training.__dataclass_fields__["window_s"].metadata["le"]
    assert bound == MAX_WINDOW_S
    assert load_experiment(written(tmp_path, "quickstart", MAX_WINDOW_S)).training.window_s \
        == MAX_WINDOW_S
