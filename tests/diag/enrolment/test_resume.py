"""An interrupted `diag enroll` resumes: the stages embedded before the interruption are not
embedded again, and the detector is the one an uninterrupted enrolment writes."""

import pytest
import torch

import diag.enrolment.enrol as enrol_module
from diag.cli import main
from diag.core.model_file import load_model
from diag.enrolment.resume import stage_folder


@pytest.mark.slow
def test_an_interrupted_enrolment_resumes_where_it_stopped(flights, enrolled, tmp_path,
                                                           monkeypatch, capsys):
    embedded = []
    real_embedder = enrol_module.embedder

    def counting_embedder(*args, interrupt_at=None):
        embed = real_embedder(*args)

        def counted(audio, desc):
            if desc == interrupt_at:
                raise KeyboardInterrupt
            embedded.append(desc)
            return embed(audio, desc)
        return counted

    out = tmp_path / "my_drone.pt"
    args = ["enroll", str(flights["enrol"]), "--out", str(out), "--noise", "synthetic"]
    monkeypatch.setattr(enrol_module, "embedder", lambda *a: counting_embedder(
        *a, interrupt_at="enrol: stand-ins"))
    assert main(args) != 0  # interrupted: no model, the stages done kept
    assert not out.exists() and len(list(stage_folder(out).glob("*.npz"))) == 2
    assert embedded == ["enrol: healthy windows", "enrol: noise copies"]

    embedded.clear()
    monkeypatch.setattr(enrol_module, "embedder", counting_embedder)
    capsys.readouterr()
    assert main(args) == 0
    # only what the interruption left undone
    assert embedded == ["enrol: stand-ins", "enrol: stand-ins' noise copies"]
    assert "resumed from" in capsys.readouterr().err
    assert not stage_folder(out).exists()  # done: nothing left to resume

    resumed, whole = load_model(out).model, load_model(enrolled).model
    for name in ("threshold", "spread", "term_centre", "precision", "direction"):
        assert torch.equal(getattr(resumed, name), getattr(whole, name)), name
