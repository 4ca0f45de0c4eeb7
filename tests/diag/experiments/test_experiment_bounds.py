"""Every kind of experiment file shares the base's checks (issue 25: 14, seeds out of range,
noise SNR ranges): a name is a plain name, never a path out of runs/; seeds and SNR ranges are
bounded at load; ``diag run`` refuses in one line and writes nothing."""

import dataclasses

import pytest
import yaml

from diag.cli import main
from diag.experiments.config import MAX_SEED, Experiment, find_experiment, load_experiment
from diag.experiments.real.config import load_real_experiment
from diag.experiments.transfer.config import load_transfer_experiment
from propsim.io.errors import UserError

KINDS = {"quickstart": load_experiment, "real_bebop": load_real_experiment,
         "transfer": load_transfer_experiment}


def written(tmp_path, builtin: str, change) -> str:
    """The built-in experiment ``builtin`` with ``change(data)`` applied, in ``tmp_path``."""
    data = yaml.safe_load(find_experiment(builtin).read_text())
    change(data)
    data["runs_dir"] = str(tmp_path / "runs")
    data["data_dir"] = str(tmp_path / "data")
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("builtin", sorted(KINDS))
@pytest.mark.parametrize("name", ["../../../x", "/tmp/outside", "a/b", ".hidden", "..", "",
                                  "x" * 81])
def test_a_name_that_is_a_path_is_refused_for_every_kind(tmp_path, capsys, builtin, name):
    path = written(tmp_path, builtin, lambda d: d.update(name=name))
    with pytest.raises(UserError, match="exp.yaml: name: must be a plain name"):
        KINDS[builtin](path)
    assert main(["run", path]) == 2
    line = one_error_line(capsys)
    assert "exp.yaml" in line and "name" in line
    assert not (tmp_path / "runs").exists() and not (tmp_path / "data").exists()


def test_an_experiment_made_in_code_keeps_the_same_rule():
    exp = load_experiment("quickstart")
    with pytest.raises(UserError, match="name"):
        dataclasses.replace(exp, name="../../x")
    with pytest.raises(UserError, match="name"):
        Experiment(name="/abs", fleet=("quad_13in",))


@pytest.mark.parametrize("builtin, change, key", [
    ("quickstart", lambda d: d["protocol"].update(seeds=[0, -1]), "protocol.seeds"),
    ("quickstart", lambda d: d.setdefault("paper_data", {}).update(seed=2**70),
     "paper_data.seed"),
    ("quickstart", lambda d: d.setdefault("fleet_data", {}).update(seed=MAX_SEED + 1),
     "fleet_data.seed"),
    ("real_bebop", lambda d: d.update(seeds=[-5]), "seeds"),
    ("real_bebop", lambda d: d["twin_data"].update(seed=-1), "twin_data.seed"),
    ("transfer", lambda d: d["target_data"].update(pool_seed=-1), "target_data.pool_seed"),
    ("transfer", lambda d: d["fleet"].update(seed=2**64), "fleet.seed"),
])
def test_a_seed_out_of_range_is_refused_at_load_with_file_and_key(tmp_path, capsys, builtin,
                                                                  change, key):
    path = written(tmp_path, builtin, change)
    with pytest.raises(UserError, match=f"exp.yaml: {key}: a seed is a whole number from 0"):
        KINDS[builtin](path)
    assert main(["run", path]) == 2
    assert key in one_error_line(capsys)


@pytest.mark.parametrize("builtin, change, key", [
    ("real_bebop", lambda d: d.update(test_noise_snr_db=[-1e9, -1e9]), "test_noise_snr_db"),
    ("transfer", lambda d: d["target_data"].update(test_snr_db=[-300, 0]),
     "target_data.test_snr_db"),
    ("transfer", lambda d: d["fleet"].update(noise_snr_db=[0, 1e9]), "fleet.noise_snr_db"),
])
def test_a_noise_snr_out_of_range_is_refused_at_load_with_file_and_key(tmp_path, builtin,
                                                                       change, key):
    path = written(tmp_path, builtin, change)
    with pytest.raises(UserError, match=f"exp.yaml: {key}: LO and HI must lie between"):
        KINDS[builtin](path)


def test_the_shipped_experiments_still_load():
    for builtin, load in KINDS.items():
        assert load(builtin).name == builtin
    assert load_experiment("paper").name == "paper"


def test_an_every_n_hops_its_detector_file_could_not_hold_is_refused_at_load(tmp_path):
    path = written(tmp_path, "quickstart",
                   lambda d: d.setdefault("latency", {}).update(every_n_hops=10**9))
    with pytest.raises(UserError, match="exp.yaml: latency.every_n_hops: must be at most"):
        load_experiment(path)
