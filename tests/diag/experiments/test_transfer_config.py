import pytest

from diag.cli import main
from diag.experiments.transfer.config import is_transfer_experiment, load_transfer_experiment
from propsim.datasets.airframe import load_airframe
from propsim.datasets.family import load_family, resembles
from propsim.io.errors import UserError


def test_builtin_transfer_tests_outdoor_airframes_the_fleet_excludes():
    exp = load_transfer_experiment("transfer")
    assert is_transfer_experiment("transfer") and not is_transfer_experiment("quickstart")
    excluded = [load_airframe(name) for name in load_family(exp.fleet.family).exclude]
    for target in exp.targets:  # each is shaped like an airframe the fleet never draws
        frame = load_airframe(target)
        assert frame.environment.kind == "free_field"
        assert any(resembles(frame.to_dict(), other) for other in excluded), frame.name
    assert any(load_airframe(t).rotors.layout == "coaxial" for t in exp.targets)
    assert exp.target_data.test_noise == "esc50-test" and exp.fleet.noise == "real"
    assert tuple(exp.protocol.learning_curve) == (0, 2, 5, 10, 20)
    assert len(exp.protocol.seeds) >= 3


def test_an_unknown_key_is_refused_with_file_and_key(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("name: t\nkind: transfer\ntargets: [quad_b]\nfleet: {airframez: 3}\n")
    with pytest.raises(UserError, match="airframez"):
        load_transfer_experiment(path)


def test_propnet_order_tracking_out_of_range_is_refused_with_file_and_key(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("name: t\nkind: transfer\ntargets: [quad_b]\npropnet_order_bpf_hz: 5\n")
    with pytest.raises(UserError, match="t.yaml.*propnet_order_bpf_hz"):
        load_transfer_experiment(path)


@pytest.mark.parametrize("value", ["often", "1", "[true]"])
def test_a_leave_one_out_that_is_not_true_or_false_is_refused_with_file_and_key(
        tmp_path, capsys, value):
    path = tmp_path / "t.yaml"
    path.write_text("name: t\nkind: transfer\ntargets: [quad_b, quad_a]\n"
                    f"protocol: {{leave_one_out: {value}}}\n")
    _refused_in_one_line(path, capsys, "t.yaml: protocol.leave_one_out: expected true or false",
                         "protocol.leave_one_out")


def test_leave_one_out_needs_two_targets_and_is_off_unless_given(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("name: t\nkind: transfer\ntargets: [quad_b]\n")
    assert load_transfer_experiment(path).protocol.leave_one_out is False
    path.write_text("name: t\nkind: transfer\ntargets: [quad_b]\n"
                    "protocol: {leave_one_out: true}\n")
    with pytest.raises(UserError, match="t.yaml: protocol.leave_one_out: needs at least two"):
        load_transfer_experiment(path)
    path.write_text("name: t\nkind: transfer\ntargets: [quad_b, quad_a]\n"
                    "protocol: {leave_one_out: true}\n")
    assert load_transfer_experiment(path).protocol.leave_one_out is True


@pytest.mark.parametrize("protocol, test_snr, reason", [
    ("{snr_bands: 0}", "[-5, 5]", "snr_bands"),
    ("{snr_bands: 2.5}", "[-5, 5]", "snr_bands"),
    ("{snr_bands: 3}", "[2, 2]", "protocol.snr_bands: 3 bands of a test SNR range that is one")])
def test_snr_bands_that_cannot_cut_the_test_range_are_refused_in_one_line(
        tmp_path, capsys, protocol, test_snr, reason):
    path = tmp_path / "t.yaml"
    path.write_text(f"name: t\nkind: transfer\ntargets: [quad_b]\nprotocol: {protocol}\n"
                    f"target_data: {{test_snr_db: {test_snr}}}\n")
    _refused_in_one_line(path, capsys, f"t.yaml: .*{reason}", "snr_bands")


def test_one_snr_band_of_a_point_range_is_allowed_and_three_is_the_default(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text("name: t\nkind: transfer\ntargets: [quad_b]\n")
    assert load_transfer_experiment(path).protocol.snr_bands == 3
    path.write_text("name: t\nkind: transfer\ntargets: [quad_b]\nprotocol: {snr_bands: 1}\n"
                    "target_data: {test_snr_db: [2, 2]}\n")
    assert load_transfer_experiment(path).protocol.snr_bands == 1


def _refused_in_one_line(path, capsys, match: str, field: str) -> None:
    """Loading ``path`` raises a UserError matching ``match``, and ``diag run`` on it exits 2
    with one line naming the file and ``field``."""
    with pytest.raises(UserError, match=match):
        load_transfer_experiment(path)
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "t.yaml" in err and field in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("networks", ["[]", "[propnet, propnet]", "[resnet]"])
def test_networks_that_are_none_twice_or_unknown_are_refused_naming_the_field(tmp_path,
                                                                            networks):
    path = tmp_path / "t.yaml"
    path.write_text(f"name: t\nkind: transfer\ntargets: [quad_b]\nnetworks: {networks}\n")
    with pytest.raises(UserError, match="t.yaml.*networks.*propnet, paper_cnn, streamnet") as e:
        load_transfer_experiment(path)
    assert "\n" not in str(e.value)
