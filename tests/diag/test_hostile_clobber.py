"""Class 2: outputs never clobber inputs."""

import os

from diag.cli import main
from tests.propsim.hostile import refused


def test_an_input_is_never_an_output(quad_a, untrained, capsys):
    before = (quad_a / "manifest.csv").read_bytes()
    refused(capsys, main, ["pretrain", "--data", quad_a, "--out", quad_a / "manifest.csv",
                           "--force"], "is an input")
    refused(capsys, main, ["finetune", "--model", untrained, "--data", quad_a, "--out",
                           untrained, "--force"], "is an input")
    assert (quad_a / "manifest.csv").read_bytes() == before


def test_a_foreign_file_needs_force_and_a_folder_must_be_writable(quad_a, tmp_path, capsys):
    mine = tmp_path / "notes.txt"
    mine.write_text("mine")
    refused(capsys, main, ["pretrain", "--data", quad_a, "--out", mine], "--force")
    refused(capsys, main, ["pretrain", "--data", quad_a, "--out", tmp_path], "is a folder")
    refused(capsys, main, ["pretrain", "--data", quad_a, "--out", tmp_path / "no" / "m.pt"],
            "does not exist")
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "ro"
        locked.mkdir(mode=0o500)
        refused(capsys, main, ["pretrain", "--data", quad_a, "--out", locked / "m.pt"],
                "not writable")
    assert mine.read_text() == "mine"
