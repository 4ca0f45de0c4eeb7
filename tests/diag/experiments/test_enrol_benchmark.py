"""diag run enrol: the figures' arithmetic, the file's checks, the drones' splits, and a whole
small run on a synthetic drone and stand-in recordings (resumed without recomputing)."""

import json
from dataclasses import replace

import numpy as np
import pytest
import soundfile as sf
import yaml

from diag.cli import main
from diag.enrolment.stand_ins import KINDS
from diag.experiments.config import EXPERIMENTS, Drone
from diag.experiments.enrol.config import RealDrones, SyntheticDrones, load_enrol_experiment
from diag.experiments.enrol.drones import elsewhere, real_drone, synthetic_drone
from diag.experiments.enrol.methods import THRESHOLDED
from diag.experiments.enrol.metrics import auc, drone_figures, pauc
from diag.experiments.enrol.run import drone_key, methods_of
from propsim.datasets.airframe import load_airframe
from propsim.datasets.recipe import sample_recipe
from propsim.io.errors import UserError
from propsim.physics.synth import render


def test_pauc_is_the_area_up_to_a_tenth_of_false_positives_over_a_tenth():
    healthy, faulty = np.arange(100.0), np.arange(100.0) + 1000
    assert pauc(healthy, faulty) == pytest.approx(1.0) and auc(healthy, faulty) == 1.0
    assert pauc(faulty, healthy) == pytest.approx(0.0)
    # one faulty clip above every healthy one, one below all: TPR 0.5 from FPR 0
    assert pauc(np.arange(10.0), np.array([-1.0, 20.0])) == pytest.approx(0.5)
    rng = np.random.default_rng(0)
    chance = [pauc(rng.normal(size=400), rng.normal(size=400)) for _ in range(20)]
    assert np.mean(chance) == pytest.approx(0.05, abs=0.02)


def test_figures_count_false_alarms_detections_and_audible_faults():
    class Judged:
        kind = ["prop_a", "prop_a", "bent_blade", "bent_blade"]
        severity = [0.14, 0.14, 0.1, 0.2]
        signature_db = [3.0, -9.0, 1.0, 2.0]
    scores = {"raw": {"healthy": np.array([-1.0, -2.0, 0.5, -3.0]),
                      "faulty": np.array([2.0, -5.0, 1.0, -0.5])},
              "0": {"healthy": np.array([-1.0, -1.0, -1.0, -1.0]),
                    "faulty": np.array([1.0, 1.0, 1.0, 1.0])}}
    f = drone_figures(scores, Judged(), thresholded=True)
    assert f["false_alarms"] == {"raw": 0.25, "0": 0.0}
    assert f["detected"] == {"raw": 0.5, "0": 1.0}
    assert f["audible"] == 3 and f["detected_audible"] == pytest.approx(5 / 6)
    assert f["auc"]["0"] == 1.0 and set(f["auc_by_kind"]) == {"prop_a", "bent_blade"}
    assert set(f["auc_by_severity"]) == {"bent_blade mild", "bent_blade harsh"}
    assert "false_alarms" not in drone_figures(scores, Judged(), thresholded=False)


def test_the_shipped_benchmark_loads_and_bad_amounts_are_refused(tmp_path):
    exp = load_enrol_experiment(EXPERIMENTS / "enrol.yaml")
    assert exp.enrol_seconds == (10.0, 60.0, 300.0) and exp.synthetic.airframes >= 20
    assert len(exp.seeds) >= 3 and exp.synthetic.family == "fleet_own"
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"name": "x", "kind": "enrol", "enrol_seconds": [5.0]}))
    with pytest.raises(UserError, match=r"bad.yaml: enrol_seconds: each amount at least 10 s"):
        load_enrol_experiment(bad)


def test_more_seeds_or_drones_keep_the_drones_already_done():
    exp = load_enrol_experiment(EXPERIMENTS / "enrol.yaml")
    key = drone_key(exp, "t", "b", EXPERIMENTS)
    more = replace(exp, seeds=(0, 1, 2, 3, 4),
                   synthetic=replace(exp.synthetic, airframes=40))
    assert drone_key(more, "t", "b", EXPERIMENTS) == key
    assert drone_key(replace(exp, false_alarms=0.05), "t", "b", EXPERIMENTS) != key


def test_the_five_commands_are_compared_when_asked_and_keyed_by_their_epochs():
    exp = load_enrol_experiment(EXPERIMENTS / "enrol.yaml")
    assert exp.baselines == ("five_commands",) and exp.five_commands_epochs >= 1
    assert "five_commands" in methods_of(exp) and "five_commands" in THRESHOLDED
    key = drone_key(exp, "t", "b", EXPERIMENTS)
    longer = replace(exp, five_commands_epochs=exp.five_commands_epochs + 1)
    assert drone_key(longer, "t", "b", EXPERIMENTS) != key
    without = replace(exp, baselines=())
    assert "five_commands" not in methods_of(without)
    assert drone_key(without, "t", "b", EXPERIMENTS) != key
    # left out, its epochs shape nothing
    assert (drone_key(replace(without, five_commands_epochs=7), "t", "b", EXPERIMENTS)
            == drone_key(without, "t", "b", EXPERIMENTS))


def test_unknown_or_repeated_baselines_are_refused(tmp_path):
    bad = tmp_path / "bad.yaml"
    for baselines in (["five_command"], ["five_commands", "five_commands"], "five_commands"):
        bad.write_text(yaml.safe_dump({"name": "x", "kind": "enrol", "baselines": baselines}))
        with pytest.raises(UserError, match=r"bad.yaml: baselines"):
            load_enrol_experiment(bad)


@pytest.mark.parametrize("epochs", [0, -1, 2.5, "many", 1000])
def test_a_bad_five_commands_epochs_is_one_line_naming_the_field(tmp_path, capsys, epochs):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"name": "x", "kind": "enrol", "five_commands_epochs": epochs,
                                   "runs_dir": str(tmp_path / "runs")}))
    with pytest.raises(UserError, match=r"bad.yaml: five_commands_epochs"):
        load_enrol_experiment(bad)
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "five_commands_epochs" in err[0]
    assert not (tmp_path / "runs").exists()


def test_elsewhere_flies_the_drone_in_the_other_place():
    for name, there in (("quad_a", "room"), ("hexa_12in", "free_field")):
        assert elsewhere(load_airframe(name)).environment.kind == there
    frame = load_airframe("quad_a")
    away = elsewhere(frame)
    assert away.problem() is None
    assert away.background.colour != frame.background.colour
    assert away.unevenness == frame.unevenness and away.propeller == frame.propeller


def test_judged_in_same_flies_the_judged_flights_where_the_drone_was_enrolled(tmp_path):
    frame = load_airframe("quad_a")
    config = SyntheticDrones(healthy_tests=2, faults_per_kind=1, ceiling_faults_per_kind=0,
                             judged_in="same")
    drone = synthetic_drone(frame, 0, config, 10.0)
    assert "own conditions (free field)" in drone.note
    assert "room (enrolled free field)" in synthetic_drone(
        frame, 0, replace(config, judged_in="elsewhere"), 10.0).note
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"name": "x", "kind": "enrol",
                                   "synthetic": {"judged_in": "nowhere"}}))
    with pytest.raises(UserError, match=r"bad.yaml: synthetic.judged_in"):
        load_enrol_experiment(bad)


def test_the_ceiling_hears_the_enrolment_and_as_many_times_more_in_its_place():
    frame = load_airframe("quad_a")
    config = SyntheticDrones(healthy_tests=2, faults_per_kind=1, ceiling_faults_per_kind=1,
                             ceiling_audio_times=3)
    drone = synthetic_drone(frame, 0, config, 10.0)
    flights = list(drone.ceiling_healthy(10.0))
    assert sum(len(f) for f in flights) / 16000 == pytest.approx(30.0)
    assert all(np.array_equal(a, b) for a, b in zip(flights[:2], drone.enrol_audio))
    later = flights[2:]
    assert not any(np.array_equal(a, b) for a in later for b in drone.enrol_audio)
    assert all(np.array_equal(a, b) for a, b in zip(later, list(drone.ceiling_healthy(10.0))[2:]))


def _recordings(folder, n_recordings=6, clips=3):
    """Stand-in recordings of a 2-blade drone, named as the real dataset's (recording-clip)."""
    frame = load_airframe("quad_b")
    folder.mkdir(parents=True)
    for r in range(n_recordings):
        for k in range(clips):
            recipe = sample_recipe(frame, "healthy", "medium", 100 * r + k, 2.0)
            sf.write(folder / f"rec{r:02d}-clip{k}.wav", render(recipe), 16000)
    (folder / "mixed_rec00-clip0.wav").write_bytes(b"never read")


def test_a_real_drone_is_split_by_recording(tmp_path):
    _recordings(tmp_path / "drone")
    drone = real_drone(tmp_path, Drone("drone", 2), RealDrones(enrol_share=0.5), 3, 10.0)
    enrolled_s = sum(len(x) for x in drone.enrol_audio) / 16000
    assert 10.0 <= enrolled_s <= 12.0  # the amount and a short clip's margin
    assert len(drone.judged.healthy) == 9  # three recordings of three clips held out
    assert len(drone.judged.faulty) == len(drone.judged.kind) == len(drone.judged.signature_db)


@pytest.mark.slow
def test_a_small_benchmark_runs_reports_and_resumes(tmp_path, capsys):
    _recordings(tmp_path / "recordings" / "drone", n_recordings=10)
    config = tmp_path / "small.yaml"
    config.write_text(yaml.safe_dump({
        "name": "small", "kind": "enrol", "enrol_seconds": [10.0],
        "synthetic": {"airframes": 1, "healthy_tests": 3, "faults_per_kind": 1,
                      "ceiling_faults_per_kind": 1, "ceiling_audio_times": 2},
        "real": {"root": str(tmp_path / "recordings"),
                 "drones": [{"folder": "drone", "blades": 2}], "enrol_share": 0.5},
        "test_noise": "synthetic", "five_commands_epochs": 1, "seeds": [0],
        "runs_dir": str(tmp_path / "runs")}))
    assert main(["run", str(config)]) == 0
    run = tmp_path / "runs" / "small"
    metrics = json.loads((run / "metrics.json").read_text())
    assert set(metrics["table"]) == {"synthetic", "drone"}
    assert "ceiling" in metrics["table"]["synthetic"]["10"]  # shown the drone broken
    assert "ceiling" not in metrics["table"]["drone"]["10"]  # no real drone is
    ours = metrics["table"]["drone"]["10"]["enrolled"]
    assert 0.0 <= ours["auc_pooled"]["mean"] <= 1.0 and "false_alarms.raw" in ours
    lines, summed = (metrics["table"]["drone"]["10"][m] for m in ("shaft_lines", "enrolled_lines"))
    assert "false_alarms.raw" in lines and "false_alarms.raw" not in summed  # ranked only
    for drones in ("synthetic", "drone"):  # the five commands, fine-tuned on each drone
        five = metrics["table"][drones]["10"]["five_commands"]
        for figure in ("auc_pooled", "pauc_pooled", "auc_audible", "auc.raw", "auc.0"):
            assert five[figure] is None or 0.0 <= five[figure]["mean"] <= 1.0, figure
        assert 0.0 <= five["auc_pooled"]["mean"] <= 1.0
        for figure in ("false_alarms.raw", "false_alarms.0", "detected.raw", "detected_audible"):
            assert five[figure] is None or 0.0 <= five[figure]["mean"] <= 1.0, figure
        assert five["false_alarms.raw"] is not None and five["detected.raw"] is not None
    for drones in ("synthetic", "drone"):  # every stand-in kind left out in turn
        left_out = metrics["left_out"][drones]["10"]
        assert {k for k in left_out if k.startswith("auc_by_kind.")} == {
            f"auc_by_kind.{kind}" for kind in KINDS}
    report = (run / "report.md").read_text()
    assert "## Real drone: drone" in report and "diag enroll (ours)" in report
    assert "Kinds left out of the stand-ins, enrolled on 10 s" in report
    five_rows = [r for r in report.splitlines()
                 if r.startswith("| 10 s | five commands (fine-tuned) |")]
    assert len(five_rows) == 2 and "Five commands (fine-tuned): the path before" in report
    assert (run / "report.png").stat().st_size > 10_000 and "(report.png)" in report
    saved = sorted((run / "seeds").glob("seed0_*.json"))
    assert len(saved) == 2
    stamps = [p.stat().st_mtime_ns for p in saved]
    capsys.readouterr()
    assert main(["run", str(config)]) == 0
    assert "already done" in capsys.readouterr().err
    assert [p.stat().st_mtime_ns for p in saved] == stamps
