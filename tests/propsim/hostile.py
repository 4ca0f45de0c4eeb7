"""Helpers of the hostile-input tests: run a command line, and read its one-line refusal."""

from pathlib import Path

QUAD_B = Path(__file__).resolve().parents[2] / "propsim/configs/airframes/quad_b.yaml"


def refused(capsys, main, argv, match: str = "") -> str:
    """``main(argv)`` exits 2 with one line on stderr holding ``match``; returns that line."""
    try:
        status = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse's usage errors leave through sys.exit
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error:" in err and "Traceback" not in err, err
    assert match in err, err
    return err


def airframe_with(tmp_path, old: str, new: str, name="frame.yaml") -> Path:
    text = QUAD_B.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return path
