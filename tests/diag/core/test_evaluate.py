import json

import numpy as np
import pytest

from diag.core.data import CLASS_SETS, load_dataset
from diag.core.evaluate import evaluate, format_table, predict, score


@pytest.mark.slow
def test_evaluate_reports_every_metric_and_breakdown(pretrained, quad_a_heldout, tmp_path):
    result = evaluate(pretrained[0], quad_a_heldout, plots=tmp_path / "plots")
    assert {"accuracy", "balanced_accuracy", "f1", "roc_auc", "n", "confusion", "classes",
            "by_thrust", "by_condition"} <= set(result)
    assert result["n"] == 27 and np.sum(result["confusion"]) == 27
    assert set(result["by_thrust"]) == {"low", "medium", "high"}
    assert sum(r["n"] for r in result["by_condition"].values()) == 27
    assert (tmp_path / "plots" / "confusion.png").read_bytes()[:4] == b"\x89PNG"
    json.dumps(result)  # plain types only
    table = format_table(result)
    assert "balanced_accuracy" in table and "by thrust" in table and "prop_b" in table


def test_score_counts_right_and_wrong(quad_a):
    ds = load_dataset(quad_a)
    truth = np.array([c.label == "faulty" for c in ds.clips])
    probs = np.stack([1 - truth, truth], axis=1).astype(float)
    probs[0] = [0.2, 0.8]  # one healthy clip called faulty
    result = score(probs, ds, CLASS_SETS["binary"])
    assert result["accuracy"] == pytest.approx(35 / 36)
    assert result["balanced_accuracy"] == pytest.approx((11 / 12 + 1) / 2)
    assert result["confusion"] == [[11, 1], [0, 24]]
    assert result["by_condition"]["healthy"]["accuracy"] == pytest.approx(11 / 12)


def test_a_three_class_model_on_a_binary_only_dataset_scores_healthy_vs_faulty(quad_a, tmp_path):
    ds = load_dataset(quad_a)
    ds = ds.subset(c.__class__(c.path, c.label) for c in ds.clips)  # drop conditions
    probs = np.tile([0.1, 0.3, 0.6], (len(ds), 1))  # all faulty
    result = score(probs, ds, CLASS_SETS["three"])
    assert result["classes"] == ["healthy", "faulty"] and result["confusion"] == [[0, 12], [0, 24]]
    assert result["roc_auc"] == pytest.approx(0.5)


@pytest.mark.slow
def test_predict_gives_one_row_per_file(pretrained, quad_a_heldout):
    files = sorted((quad_a_heldout / "clips").glob("*.wav"))
    rows = predict(pretrained[0], files)
    assert [r["path"] for r in rows] == [str(f) for f in files]
    assert all(0 <= r["p_faulty"] <= 1 and r["predicted"] in ("healthy", "faulty") for r in rows)
    assert all((r["p_faulty"] >= 0.5) == (r["predicted"] == "faulty") for r in rows)


@pytest.mark.slow
def test_one_class_sets_give_no_f1_and_breakdowns_read_low_to_high(untrained, quad_a_heldout):
    data = load_dataset(quad_a_heldout)
    healthy = data.subset(c for c in data.clips if c.label == "healthy")
    result = score(np.tile([0.9, 0.1], (len(healthy.clips), 1)), healthy, ["healthy", "faulty"])
    assert result["accuracy"] == 1.0 and result["f1"] is None and result["roc_auc"] is None
    assert "f1                 n/a" in format_table(result)
    assert list(result["by_thrust"]) == ["low", "medium", "high"]
