"""`diag run` end to end on a tiny experiment: report, metrics, resume, bad experiment files."""

import json

import pytest

from diag.cli import main
from diag.experiments.config import load_experiment
from diag.experiments.paper.run import run_experiment
from propsim.io.errors import UserError

TINY = """
name: tiny
description: a two-minute-free check of the whole job
source: quad_a
target: quad_b
fleet: [quad_13in]
paper_data: {{clips: {{healthy: 2, prop_a: 1, prop_b: 1}}, duration_s: 1.0, seed: 0}}
fleet_data: {{clips: {{healthy: 2, prop_a: 1, prop_b: 1}}, duration_s: 1.0, seed: 1}}
protocol:
  train_per_class: 2
  val_per_class: 2
  test_per_class: 2
  shots: [1]
  target_val_per_class: 2
  learning_curve: [0, 1]
  seeds: [0]
training: {{pretrain_epochs: 1, scratch_epochs: 1, finetune_epochs: 1, window_s: 0.5}}
latency: {{episodes: 0}}
data_dir: {root}/data
runs_dir: {root}/runs
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("run")
    path = root / "tiny.yaml"
    path.write_text(TINY.format(root=root))
    return path


@pytest.fixture(scope="module")
def finished(tiny):
    return run_experiment(tiny, progress=False)


@pytest.mark.slow
def test_the_whole_job_writes_a_report_metrics_and_figures(finished):
    report = (finished / "report.md").read_text()
    assert "| (i) trained and tested on A | held-out clips of A, n = 4 (small) | 96.67 |" in report
    assert "shaft-order logistic regression" in report and "one seed" in report
    assert "+/- 0.00" not in report
    assert (finished / "learning_curve.png").stat().st_size > 1000
    metrics = json.loads((finished / "metrics.json").read_text())
    rows = metrics["rows"]["propnet"]
    assert set(rows) == {"A", "B_no_transfer", "B_2_clips"}
    assert all(0 <= rows[r]["mean"] <= 1 for r in rows)
    assert set(metrics["learning_curve"]) == {"propnet", "paper_cnn_from_A",
                                             "paper_cnn_scratch", "baseline"}
    assert metrics["learning_curve"]["paper_cnn_scratch"]["0"] is None
    # every model file the run made, each a path from the run folder that opens
    assert "models/propnet_fleet.pt" in metrics["models"]
    assert "models/seed0/propnet_B_1shots.pt" in metrics["models"]
    assert all((finished / m).is_file() for m in metrics["models"])
    assert len(metrics["models"]) == len(list(finished.rglob("*.pt")))


@pytest.mark.slow
def test_a_rerun_reuses_finished_seeds_and_data(tiny, finished):
    seed_file = finished / "seeds" / "seed0.json"
    before = seed_file.read_text()
    stamp = seed_file.stat().st_mtime_ns
    run_experiment(tiny, progress=False)
    assert seed_file.stat().st_mtime_ns == stamp and seed_file.read_text() == before


def test_an_experiment_that_pretrains_on_its_target_is_refused(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nfleet: [quad_b]\n")
    with pytest.raises(UserError, match="fleet: must not contain the target"):
        load_experiment(bad)


@pytest.mark.parametrize("text, expected", [
    ("name: x\nfleet: [quad_7in]\nprotocl: {}\n",
     "protocl: unknown key (did you mean 'protocol'?)"),
    ("name: x\nfleet: [nope]\n", "airframe file nope"),
    ("name: x\nfleet: [quad_7in]\nprotocol: {seeds: []}\n",
     "protocol.seeds: needs at least one seed"),
])
def test_bad_experiment_files_are_one_line_and_exit_2(tmp_path, capsys, text, expected):
    path = tmp_path / "e.yaml"
    path.write_text(text)
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert expected in err and len(err.strip().splitlines()) == 1
