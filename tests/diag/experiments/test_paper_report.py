"""The report of diag run says what each figure rests on and never overclaims."""

from diag.experiments.config import load_experiment
from diag.experiments.paper.report import (
    _cell,
    _wall_time,
    paper_table,
    row_test_sizes,
    target_lines,
)


def _stats(mean, n=1, std=0.0):
    return {"mean": mean, "std": std, "min": mean, "max": mean, "n": n}


SUMMARY = {"seeds": [0], "wall_s": 30.0, "seed_wall_s": [622.0],
           "rows": {"paper_cnn": {"A": _stats(0.625), "B_no_transfer": _stats(0.8056),
                                  "B_10_clips": _stats(0.5556)},
                    "propnet": {"A": _stats(1.0), "B_no_transfer": _stats(0.9444),
                                "B_10_clips": _stats(0.9444)}},
           "learning_curve": {"propnet": {"0": _stats(0.8889)},
                              "baseline": {"0": _stats(0.9444)}}}


def test_quickstart_rows_give_their_test_sets_and_sizes():
    sizes = row_test_sizes(load_experiment("quickstart"), 36)
    assert sizes == {"A": 8, "B_no_transfer": 36, "B_4_clips": 24, "B_10_clips": 18,
                     "curve": 18}  # 36 clips of B against the curve's 18: said, not hidden
    table = "\n".join(paper_table(SUMMARY, sizes))
    assert "| (i) trained and tested on A | held-out clips of A, n = 8 (small) |" in table
    assert "| (ii) on all of B, no transfer | every clip of B, n = 36 |" in table
    assert "the rest of B (less shots and validation), n = 18 (small)" in table


def test_one_seed_is_one_figure_and_the_wall_time_is_the_work_s():
    assert _cell(_stats(0.625)) == "62.50, one seed"
    assert _cell(_stats(0.9, n=3, std=0.01)) == "90.00 +/- 1.00 (90.0)"
    assert "This run took 30 s. The seeds' own work took 622 s" in _wall_time(SUMMARY)


def test_targets_name_rows_and_the_baseline_that_beats_us_in_words():
    lines = target_lines(SUMMARY)
    assert not any("B_10_clips" in line for line in lines)
    assert "- fine-tuned on 10 clips of B: target 97%, got 94.44%" in lines[-2]
    assert "the shaft-order logistic regression (classical baseline) is ahead at K=0" in lines[-1]

