"""diag latency: tiny seeded runs on the session's small quad_a model, and the accounting."""

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import soundfile as sf

from diag.cli import main
from diag.experiments.paper.latency_stage import (
    latency_section,
    latency_stage,
    latency_target_lines,
)
from diag.online.detect import StreamingDetector
from diag.online.env import PropFaultEnv
from diag.online.latency import CALIBRATION_OFFSET, measure_latency, run_flights
from diag.online.latency_calibration import _drift_rank, choose_threshold, target_share
from diag.online.latency_metrics import outcome_metrics, upper_95
from diag.online.latency_sweep import alarm_times
from diag.online.rules import Cusum, KOfN
from propsim.io.errors import UserError

# A few seconds of calibration can show no rate: these tests take it as it comes ("rate").
SHORT = dict(flight_s=5.0, calibration_episodes=3, baseline_clip_s=2.0, criterion="rate")


@pytest.fixture(scope="module")
def model(untrained):
    """The accounting does not need a model that knows anything: an untrained one is enough."""
    return untrained


@pytest.fixture(scope="module")
def result(model, tmp_path_factory):
    plots = tmp_path_factory.mktemp("latency")
    return measure_latency(model, ["quad_a"], 5, seed=7, plots=plots, field_baselines=True,
                           **SHORT)


@pytest.mark.slow
def test_measure_latency_reports_every_key_with_sane_values(result):
    for key in ("episodes", "median_delay_s", "p95_delay_s", "max_delay_s", "missed_rate",
                "false_alarms_per_hour", "false_alarms_per_hour_upper95", "healthy_hours",
                "threshold", "baseline", "sweep", "calibration"):
        assert key in result
    assert result["episodes"] == 5 and len(result["flights"]) == 5
    assert result["faulty_flights"] + result["healthy_flights"] == 5
    assert 0.0 < result["healthy_hours"] <= 5 * 5.0 / 3600
    for metrics in (result, result["baseline"]):
        assert metrics["true_alarms"] + metrics["missed"] <= metrics["faulty_flights"]
        if metrics["median_delay_s"] is not None:
            assert (0 < metrics["median_delay_s"] <= metrics["p95_delay_s"]
                    <= metrics["max_delay_s"] <= 5.0)
        assert metrics["false_alarms_per_hour_upper95"] > (metrics["false_alarms_per_hour"] or 0)
    # the baseline can only alarm at the end of a whole 2 s clip
    assert {f["baseline_alarm_s"] for f in result["flights"]} <= {None, 2.0, 4.0}
    assert result["plot"].endswith("operating_curve.png")


@pytest.mark.slow
def test_higher_thresholds_alarm_later_and_less(result):
    alarms = [r["true_alarms"] + r["false_alarms"] for r in result["sweep"]]
    assert alarms == sorted(alarms, reverse=True)
    assert alarms[0] > 0  # the most sensitive threshold hears something: the test is not empty


@pytest.mark.slow
def test_threshold_is_chosen_on_calibration_flights_not_the_reported_ones(result):
    ok = [r["threshold"] for r in result["sweep"] if r["calibration_false_alarms_per_hour"] <= 1.0]
    assert result["threshold"] == min(ok)
    assert (result["calibration"]["seeds"]
            == f"{7 + CALIBRATION_OFFSET}..{7 + CALIBRATION_OFFSET + 2}")
    assert "not on the 5 reported flights" in result["calibration"]["note"]


@pytest.mark.slow
@pytest.mark.parametrize("rule", [Cusum(drift=0.0), KOfN(2, 3)])
def test_offline_replay_equals_the_online_detector_in_the_env(model, rule):
    env = PropFaultEnv(airframes=("quad_a",), flight_s=4.0)
    detector = StreamingDetector(model, rule=rule)
    seeds = range(3)
    records = run_flights(env, detector, seeds)
    heard = 0
    for threshold in ((0.05, 2.0, 1e4) if isinstance(rule, Cusum) else (0.3, 0.9, 1.0)):
        detector.threshold = threshold
        offline = alarm_times(records, detector.rule)
        for seed, expected in zip(seeds, offline):
            detector.reset()
            obs, info = env.reset(seed=seed)
            done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(detector(obs))
                done = terminated or truncated
            assert info["alarm_s"] == expected, (threshold, seed)
            heard += expected is not None
    assert heard > 0


def test_outcome_metrics_count_like_the_env():
    flight = lambda onset: {"onset_s": onset, "p": np.zeros(100), "hop_samples": 1600,  # noqa: E731
                            "sample_rate": 16000}  # 10 s flights
    flights = [flight(None), flight(None), flight(4.0), flight(4.0), flight(6.0), flight(5.0)]
    # rejection, false, true, false (at onset), miss, true
    alarms = [None, 3.0, 4.5, 4.0, None, 5.2]
    m = outcome_metrics(flights, alarms)
    assert (m["true_alarms"], m["false_alarms"], m["missed"]) == (2, 2, 1)
    assert m["median_delay_s"] == pytest.approx(0.35) and m["max_delay_s"] == pytest.approx(0.5)
    assert m["missed_rate"] == pytest.approx(1 / 4)
    healthy_s = 10 + 3 + 4 + 4 + 6 + 5
    assert m["healthy_hours"] == pytest.approx(healthy_s / 3600, abs=1e-6)
    assert m["false_alarms_per_hour"] == pytest.approx(2 / (healthy_s / 3600))
    none = outcome_metrics(flights[:2], [None, None])
    assert none["false_alarms_per_hour"] == 0 and none["missed_rate"] is None
    assert none["false_alarms_per_hour_upper95"] == pytest.approx(2.9957 / (20 / 3600), rel=1e-3)


def test_bad_inputs_raise_user_errors(model, tmp_path):
    with pytest.raises(UserError, match="no such file"):
        measure_latency(model, ["quad_nowhere.yaml"], 2, **SHORT)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x00" * 64)
    with pytest.raises(UserError, match="not a propdiag model file"):
        measure_latency(junk, ["quad_a"], 2, **SHORT)
    with pytest.raises(UserError, match="episodes"):
        measure_latency(model, ["quad_a"], 0, **SHORT)


def test_latency_stage_names_the_missing_shots(tmp_path):
    exp = SimpleNamespace(protocol=SimpleNamespace(seeds=(3,), shots=(2, 5)),
                          latency=SimpleNamespace(shots=10, episodes=4, flight_s=5.0),
                          target="quad_b")
    with pytest.raises(UserError, match="add 10 to protocol.shots"):
        latency_stage(exp, {}, tmp_path)


@pytest.mark.slow
def test_latency_section_has_the_table_the_targets_and_the_plot(result, tmp_path):
    lines = latency_section(result, tmp_path)
    text = "\n".join(lines)
    assert "| median delay, s |" in text and "paper-style 6 s clips" in text
    assert "![operating curve](operating_curve.png)" in text
    assert "calibration flights" in text
    # 25 s of flight cannot support a rate per hour: said, never a number like 74.7 per hour
    assert "the false-alarm rate is not measured here" in text
    assert "| false alarms per hour | not measured | not measured | 0.50 |" in text
    assert "| false alarms per hour, 95% upper bound | not measured | not measured | 1.00 |" in text
    targets = latency_target_lines(result)
    assert len(targets) == 5 and all(t.startswith("- online detection, ") for t in targets)
    assert all("not measured (0.01 h of healthy flight" in t for t in targets[-2:])


# ---- command line ----

@pytest.mark.slow
def test_latency_json_prints_exactly_one_object(model, capsys, tmp_path):
    model = Path(shutil.copy(model, tmp_path / "mine.pt"))  # latency writes beside it
    argv = ["latency", "--model", str(model), "--airframe", "quad_a", "--episodes", "2",
            "--calibration-episodes", "1", "--calibrate-by", "rate", "--flight-s", "3", "--json",
            "--plots", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    result = json.loads(out)
    for key in ("episodes", "median_delay_s", "p95_delay_s", "missed_rate",
                "false_alarms_per_hour", "healthy_hours", "baseline"):
        assert key in result
    assert result["episodes"] == 2 and isinstance(result["baseline"], dict)
    assert (tmp_path / "operating_curve.png").stat().st_size > 1000
    assert result["detector_file"] == str(tmp_path / "mine.detector.json")


@pytest.mark.slow
def test_watch_uses_what_latency_calibrated_and_says_so(model, capsys, tmp_path):
    model = Path(shutil.copy(model, tmp_path / "mine.pt"))
    wav = tmp_path / "flight.wav"
    env = PropFaultEnv(airframes=("quad_a",), flight_s=3.0, fault_probability=1.0)
    env.reset(seed=0)
    sf.write(wav, env.unwrapped.flight.samples, env.sample_rate, subtype="FLOAT")
    assert main(["watch", "--model", str(model), str(wav)]) == 0
    assert "uncalibrated defaults" in capsys.readouterr().out
    assert main(["latency", "--model", str(model), "--airframe", "quad_a", "--episodes", "2",
                 "--calibration-episodes", "2", "--calibrate-by", "rate", "--flight-s", "3",
                 "--json"]) == 0
    chosen = json.loads(capsys.readouterr().out)
    assert main(["watch", "--model", str(model), str(wav), "--json", "--plots", str(tmp_path)]) == 0
    watched = json.loads(capsys.readouterr().out)
    assert watched["calibrated"] is True
    assert (watched["threshold"], watched["drift"]) == (chosen["threshold"], chosen["drift"])
    assert StreamingDetector(model).threshold == chosen["threshold"]  # the library default too
    assert (tmp_path / "watch.png").stat().st_size > 1000
    main(["watch", "--model", str(model), str(wav)])
    assert "calibrated by diag latency on 2 calibration flights" in capsys.readouterr().out


def test_watch_says_when_or_that_it_never_would(model, capsys, tmp_path):
    env = PropFaultEnv(airframes=("quad_a",), flight_s=3.0, fault_probability=1.0)
    env.reset(seed=0)
    wav = tmp_path / "flight.wav"
    sf.write(wav, env.unwrapped.flight.samples, env.sample_rate, subtype="FLOAT")
    assert main(["watch", "--model", str(model), str(wav), "--rule", "k_of_n", "--k", "1",
                 "--n", "1", "--threshold", "1e-9", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["alarm_s"] == pytest.approx(1.0)
    assert main(["watch", "--model", str(model), str(wav), "--threshold", "1e6"]) == 0
    assert capsys.readouterr().out.startswith("no alarm")


@pytest.mark.parametrize("argv,match", [
    (["latency", "--airframe", "nowhere.yaml", "--episodes", "2"], "no such file"),
    (["latency", "--airframe", "quad_a", "--episodes", "0"], "episodes"),
    (["latency", "--airframe", "quad_a", "--episodes", "1", "--rule", "k_of_n", "--k", "9"],
     "k <= n"),
    (["latency", "--airframe", "quad_a", "--episodes", "1", "--false-alarms-per-hour", "0"],
     "--false-alarms-per-hour"),
    (["watch", "missing.wav"], "cannot read audio"),
    (["watch", "missing.wav", "--window-s", "0.01"], "shorter than one STFT frame"),
])
def test_cli_bad_input_is_one_line_and_exit_2(model, capsys, argv, match):
    assert main(argv[:1] + ["--model", str(model)] + argv[1:]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("diag: error:") and match in err, err


def test_cli_refuses_a_file_that_is_not_a_model(capsys, tmp_path):
    junk = tmp_path / "junk.pt"
    junk.write_text("not a model")
    assert main(["watch", "--model", str(junk), str(junk)]) == 2
    assert "not a propdiag model file" in capsys.readouterr().err


@pytest.mark.slow
def test_cusum_drift_is_chosen_on_calibration_flights(result):
    from diag.online.latency_calibration import DRIFTS, choose_drift

    hop = {"hop_samples": 1600, "sample_rate": 16000}
    healthy = {"onset_s": None, "p": np.full(300, 0.9), **hop}  # log-odds 2.2 every hop
    faulty = {"onset_s": 10.0, "p": np.r_[np.full(100, 0.01), np.full(200, 0.999)], **hop}
    rule, rows = choose_drift([healthy, faulty] * 3, Cusum(), DRIFTS,
                              np.geomspace(0.05, 300, 48), 1.0, criterion="rate")
    by = {r["drift"]: r for r in rows}
    assert not by[0.0]["target_reached"] and not by[1.0]["target_reached"]  # healthy hops add up
    assert by[2.0]["target_reached"] and by[2.0]["calibration_median_delay_s"] > 1.0
    assert by[3.0]["calibration_median_delay_s"] == pytest.approx(0.1)
    assert rule.drift == 3.0  # the first drift that reaches the target at the least delay
    # measure_latency without a drift calibrates it and says so; with one it keeps it
    assert {r["drift"] for r in result["drift_calibration"]} == set(DRIFTS)
    assert result["drift"] in DRIFTS and "drift and threshold" in result["calibration"]["note"]


@pytest.mark.slow
def test_latency_stage_can_finetune_on_stream_windows_first(model, tmp_path):
    import shutil

    exp = SimpleNamespace(protocol=SimpleNamespace(seeds=(0,), shots=(2,)),
                          latency=SimpleNamespace(shots=2, episodes=2, flight_s=3.0,
                                                  stream_clips_per_class=3, every_n_hops=2,
                                                  calibrate_by="rate"),
                          target="quad_a")
    (tmp_path / "models" / "seed0").mkdir(parents=True)
    shutil.copy(model, tmp_path / "models" / "seed0" / "propnet_B_2shots.pt")
    result = latency_stage(exp, {}, tmp_path, progress=False)
    assert result["model"].endswith("propnet_B_2shots_stream.pt") and result["every_n_hops"] == 2
    assert (tmp_path / "data" / "stream_quad_a_seed0" / "manifest.csv").is_file()


@pytest.mark.slow
def test_result_carries_the_flight_hour_keys(result):
    assert result["false_alarms_upper_95"] == result["false_alarms_per_hour_upper95"]
    if result["false_alarms"]:
        assert result["arl0_hours"] == pytest.approx(result["healthy_hours"]
                                                     / result["false_alarms"], rel=1e-4)
    else:
        assert result["arl0_hours"] is None
    assert result["arl0_hours_lower_95"] == pytest.approx(1 / result["false_alarms_upper_95"])
    faulty = [f for f in result["flights"] if f["onset_s"] is not None]
    assert sum(m["faulty_flights"] for m in result["by_condition"].values()) == len(faulty)
    for name, m in result["by_condition"].items():
        assert {f["severity"] for f in faulty if f["condition"] == name} == {m["severity"]}
    assert result["baselines"]["paper_clips_2s"] == result["baseline"]
    for name in ("px4_imbalance", "cusum_orders", "page_hinkley_orders"):
        m = result["baselines"][name]
        assert m["true_alarms"] + m["missed"] <= m["faulty_flights"] == result["faulty_flights"]
        assert m["false_alarms_upper_95"] > (m["false_alarms_per_hour"] or 0)
    assert result["severity_plot"].endswith("delay_by_severity.png")


@pytest.mark.slow
def test_hours_runs_flights_until_the_healthy_time_is_there(model):
    r = measure_latency(model, ["quad_a"], None, hours=30 / 3600, **SHORT)
    heard = sum(5.0 if f["onset_s"] is None else f["onset_s"] for f in r["flights"])
    assert heard >= 30.0 and r["episodes"] == len(r["flights"]) >= 6
    assert r["hours_asked"] == pytest.approx(30 / 3600)


@pytest.mark.parametrize("hours", ["0", "-2", "nan"])
def test_hours_must_be_positive(model, hours, capsys):
    assert main(["latency", "--model", str(model), "--airframe", "quad_a",
                 "--hours", hours]) == 2
    err = capsys.readouterr().err
    assert "--hours" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_result_names_the_broken_rotor_at_true_alarms(result):
    heard = [f for f in result["flights"] if f["alarm_s"] is not None
             and f["onset_s"] is not None and f["alarm_s"] > f["onset_s"]]
    assert result["localised_flights"] == len(heard)
    for f in heard:
        assert 0 <= f["named_rotor"] < 4
    if heard:
        assert 0.0 <= result["localisation_accuracy"] <= 1.0


def _sweep_row(threshold: float, false_alarms: int, hours: float) -> dict:
    return {"threshold": threshold, "calibration_false_alarms_per_hour": false_alarms / hours,
            "calibration_false_alarms_upper_95": upper_95(false_alarms, hours)}


def test_the_upper_bound_criterion_needs_the_calibration_to_show_the_target():
    # Ten calibration hours: 0, 1, 2 and 5 false alarms as the threshold falls.
    sweep = [_sweep_row(t, k, 10.0) for t, k in ((40.0, 0), (30.0, 1), (20.0, 2), (10.0, 5))]
    assert choose_threshold(sweep, 0.5, "rate") == (10.0, True)  # 5 in 10 h is 0.5 per hour
    # 1 in 10 h bounds the rate at 0.47 per hour, 2 in 10 h only at 0.63: 30 is the last
    assert choose_threshold(sweep, 0.5, "upper_95") == (30.0, True)
    # half an hour of calibration cannot show 0.5 per hour even with no false alarm (6 / h)
    short = [_sweep_row(t, 0, 0.5) for t in (40.0, 30.0)]
    assert choose_threshold(short, 0.5, "rate") == (30.0, True)
    assert choose_threshold(short, 0.5, "upper_95") == (40.0, False)


def test_an_unknown_criterion_is_refused(model):
    with pytest.raises(UserError, match="criterion"):
        measure_latency(model, ["quad_a"], 1, **{**SHORT, "criterion": "median"})


def _drift_row(drift: float, missed: float, median: float, p95: float) -> dict:
    return {"drift": drift, "target_reached": True, "calibration_missed_rate": missed,
            "calibration_median_delay_s": median, "calibration_p95_delay_s": p95}


def test_drift_by_targets_takes_the_fastest_drift_within_the_targets():
    # What 1000 calibration flights gave: drift 0 misses none but is slow, drift 2 misses one
    # break in 520 (within 1%) and is fast, drift 4 is fast but misses 1.3%.
    rows = [_drift_row(0.0, 0.0, 0.57, 1.11), _drift_row(2.0, 0.0019, 0.41, 0.86),
            _drift_row(4.0, 0.0135, 0.37, 1.38)]
    pick = lambda by: min(rows, key=lambda r: _drift_rank(r, by))["drift"]  # noqa: E731
    assert pick("misses") == 0.0
    assert pick("targets") == 2.0
    # with no drift within the targets, the one least over its worst: drift 0 is 1.8 times its
    # median target, drift 4 twice its miss target
    slow = [_drift_row(0.0, 0.0, 0.9, 2.0), _drift_row(4.0, 0.02, 0.4, 1.0)]
    assert min(slow, key=lambda r: _drift_rank(r, "targets"))["drift"] == 0.0


def test_drift_by_targets_keeps_the_most_room_under_the_closest_target():
    # Ten calibration hours of the README's model: drift 1 has the lowest p95 but its median
    # uses 98% of the 0.5 s target (new flights gave 0.504 s); drift 3 uses at most 80% of any.
    rows = [_drift_row(1.0, 0.0012, 0.492, 1.015), _drift_row(2.0, 0.0025, 0.471, 1.170),
            _drift_row(3.0, 0.0037, 0.400, 1.139), _drift_row(4.0, 0.0123, 0.400, 1.917)]
    assert [round(target_share(r), 2) for r in rows] == [0.98, 0.94, 0.8, 1.28]
    assert min(rows, key=lambda r: _drift_rank(r, "targets"))["drift"] == 3.0
    assert target_share({**rows[0], "calibration_median_delay_s": None}) == float("inf")
    # Ten calibration hours of the path's seed-1 model: no drift within every target. Fewest
    # misses takes drift 0 (median 0.66 s, 1.33 times its target); "targets" drift 3, whose p95
    # is 3% over.
    none_within = [_drift_row(0.0, 0.0, 0.664, 1.779), _drift_row(2.0, 0.0025, 0.452, 1.673),
                   _drift_row(3.0, 0.0037, 0.375, 1.540), _drift_row(4.0, 0.0025, 0.346, 1.982)]
    assert min(none_within, key=lambda r: _drift_rank(r, "misses"))["drift"] == 0.0
    assert min(none_within, key=lambda r: _drift_rank(r, "targets"))["drift"] == 3.0
