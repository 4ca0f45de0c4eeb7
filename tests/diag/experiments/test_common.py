"""What every experiment kind shares: the console headline of a finished run, the list of the
model files it made."""

from diag.experiments.common import models_made, report_headline


def test_the_console_headline_is_the_table_and_the_verdicts():
    report = "\n".join(["# quickstart", "", "text", "", "| row | ours |", "|---|---:|",
                         "| A | 99 |", "", "## Targets", "", "- A: met", "- B: missed", ""])
    assert report_headline(report) == "| row | ours |\n| A | 99 |\n\n- A: met\n- B: missed"


def test_the_models_a_run_made_are_listed_relative_to_its_folder(tmp_path):
    for name in ("models/propnet_fleet.pt", "models/seed0/propnet_B_5shots.pt",
                 "seeds/seed1/propnet_full.pt", "models/propnet_fleet.key", "seeds/seed0.json"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(b"x")
    assert models_made(tmp_path) == ["models/propnet_fleet.pt", "models/seed0/propnet_B_5shots.pt",
                                     "seeds/seed1/propnet_full.pt"]
