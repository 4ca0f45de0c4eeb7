"""The base every kind of experiment shares (``diag.experiments.config.ExperimentConfig``): the
tail fields and the loader, declared once, with each kind's fields in the order they always had."""

from dataclasses import fields

import pytest

from diag.experiments.config import (
    TAIL,
    Experiment,
    ExperimentConfig,
    experiment_kind_of,
    load_experiment,
)
from diag.experiments.real.config import RealExperiment, is_real_experiment, load_real_experiment
from diag.experiments.transfer.config import (
    TransferExperiment,
    is_transfer_experiment,
    load_transfer_experiment,
)
from propsim.io.errors import UserError

KINDS = {  # a minimal file of each kind, and its loader
    "paper": ("name: x\nfleet: [quad_7in]\n", load_experiment),
    "real": ("name: x\nkind: real\nfleet: [quad_7in]\n", load_real_experiment),
    "transfer": ("name: x\nkind: transfer\ntargets: [quad_b]\n", load_transfer_experiment),
}
# The order the loader checks keys in and to_dict writes them (summary.json's "config").
ORDER = {
    Experiment: ["name", "description", "source", "target", "fleet", "paper_data", "fleet_data",
                 "protocol", "training", "latency"],
    RealExperiment: ["name", "kind", "description", "recordings", "base", "fleet", "fleet_data",
                     "twin_data", "injected_per_clip", "min_signature_db",
                     "distracted_per_clip", "train_noise", "train_noise_snr_db", "test_noise",
                     "test_noise_snr_db", "training", "seeds"],
    TransferExperiment: ["name", "kind", "description", "fleet", "targets", "target_data",
                         "protocol", "training", "propnet_order_bpf_hz", "networks"],
}


def _file(tmp_path, kind, extra=""):
    path = tmp_path / f"{kind}.yaml"
    path.write_text(KINDS[kind][0] + extra)
    return path


@pytest.mark.parametrize("cls", list(ORDER))
def test_each_kind_keeps_its_own_fields_and_writes_the_shared_tail_last(cls):
    assert issubclass(cls, ExperimentConfig)
    assert TAIL == ("workers", "data_dir", "runs_dir", "source_file")
    assert [f.name for f in fields(cls)] == ["name", *TAIL] + ORDER[cls][1:]
    assert not set(cls.__annotations__) & {"name", *TAIL}  # declared once, in the base
    exp = cls(name="x")
    assert (exp.workers, exp.data_dir, exp.runs_dir, exp.source_file) == (2, "data", "runs", "")
    assert list(exp.to_dict()) == ORDER[cls] + list(TAIL)
    with pytest.raises(TypeError):
        cls("x")  # keyword-only


@pytest.mark.parametrize("kind", list(KINDS))
def test_the_loader_notes_the_file_and_reads_the_tail(tmp_path, kind):
    path = _file(tmp_path, kind, "workers: 3\ndata_dir: d\nruns_dir: r\nsource_file: elsewhere\n")
    exp = KINDS[kind][1](path)
    assert (exp.workers, exp.data_dir, exp.runs_dir) == (3, "d", "r")
    assert exp.source_file == str(path)  # the file's own say is overruled


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("line, message", [
    ("workers: 0\n", "workers: must be at least 1, got 0"),
    ("workers: two\n", "workers: expected an integer, got text 'two'"),
    ("runs_dir: 3\n", "runs_dir: expected text, got int 3"),
    ("workerz: 3\n", "workerz: unknown key (did you mean 'workers'?)"),
])
def test_a_bad_tail_field_is_refused_alike_in_every_kind(tmp_path, kind, line, message):
    path = _file(tmp_path, kind, line)
    with pytest.raises(UserError) as caught:
        KINDS[kind][1](path)
    assert str(caught.value) == f"{path}: {message}"


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_file_without_a_name_is_refused(tmp_path, kind):
    path = tmp_path / "nameless.yaml"
    path.write_text(KINDS[kind][0].replace("name: x\n", ""))
    with pytest.raises(UserError, match=r"nameless.yaml: name: required key is missing$"):
        KINDS[kind][1](path)


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_file_with_two_bad_fields_is_refused_naming_one(tmp_path, kind):
    path = _file(tmp_path, kind, "workers: 0\ntraining: {batch_size: 0}\n")
    with pytest.raises(UserError, match="workers: must be at least 1|batch_size: must be at"):
        KINDS[kind][1](path)


def test_the_kind_a_file_says():
    assert [experiment_kind_of(n) for n in ("quickstart", "real_bebop", "transfer")] == [
        None, "real", "transfer"]
    assert experiment_kind_of(None) is None and experiment_kind_of("no_such_file") is None
    assert is_real_experiment("real_bebop") and not is_real_experiment("transfer")
    assert is_transfer_experiment("transfer") and not is_transfer_experiment("real_bebop")
    assert not is_real_experiment(None) and not is_transfer_experiment("no_such_file")


def test_the_shipped_files_load_each_as_its_kind():
    assert load_experiment().name == "quickstart" and load_experiment("paper").name == "paper"
    assert load_real_experiment("real_bebop").base.endswith(".yaml")
    assert all(t.endswith(".yaml") for t in load_transfer_experiment("transfer").targets)
    with pytest.raises(UserError, match="real_bebop.yaml: kind: unknown key"):
        load_experiment("real_bebop")
