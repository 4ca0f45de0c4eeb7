"""What every experiment kind shares: the console headline of a finished run."""

from diag.experiments.common import report_headline


def test_the_console_headline_is_the_table_and_the_verdicts():
    report = "\n".join(["# quickstart", "", "text", "", "| row | ours |", "|---|---:|",
                         "| A | 99 |", "", "## Targets", "", "- A: met", "- B: missed", ""])
    assert report_headline(report) == "| row | ours |\n| A | 99 |\n\n- A: met\n- B: missed"
