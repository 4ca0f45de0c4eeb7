import copy

import pytest

from propsim.datasets.airframe import AIRFRAMES, load_airframe, parse_airframe
from propsim.io.errors import UserError
from propsim.io.schema import load_yaml_file


def test_every_shipped_airframe_loads_and_the_fleet_is_varied():
    frames = [load_airframe(p) for p in sorted(AIRFRAMES.glob("*.yaml"))]
    names = {f.name for f in frames}
    assert {"quad_a", "quad_b"} <= names and len(frames) >= 8
    assert {4, 6, 8} <= {f.rotors.count for f in frames}
    assert {2, 3} <= {f.propeller.blades for f in frames}
    sizes = [f.propeller.diameter_in for f in frames]
    assert min(sizes) <= 5 and max(sizes) >= 15
    masses = [f.mass_kg for f in frames]
    assert min(masses) <= 0.3 and max(masses) >= 5
    assert {"body", "ground"} <= {f.microphone.mount for f in frames}
    assert {"room", "free_field"} <= {f.environment.kind for f in frames}
    for f in frames:
        assert (f.propeller.diameter_in / 2 < f.damage.prop_a_in < f.damage.prop_b_in
                < f.propeller.diameter_in)


def test_the_papers_two_quadrotors_use_10x4_5_props_broken_to_8_6_and_9_6_inches():
    for name in ("quad_a", "quad_b"):
        f = load_airframe(AIRFRAMES / f"{name}.yaml")
        assert (f.propeller.diameter_in, f.propeller.pitch_in, f.propeller.blades) == (10.0, 4.5, 2)
        assert (f.damage.prop_a_in, f.damage.prop_b_in) == (8.6, 9.6)


def base():
    return load_yaml_file(AIRFRAMES / "quad_a.yaml")


def edited(path, value):
    data = copy.deepcopy(base())
    *parents, key = path.split(".")
    node = data
    for p in parents:
        node = node.setdefault(p, {})
    node[key] = value
    return data


@pytest.mark.parametrize("path, value, expected", [
    ("propeller.diamter_in", 10.0,
     "propeller.diamter_in: unknown key (did you mean 'diameter_in'?)"),
    ("rotors.count", "four", "rotors.count: expected an integer"),
    ("propeller.diameter_in", 0.0, "propeller.diameter_in: must be at least 1"),
    ("mass_kg", -1.0, "mass_kg: must be greater than 0"),
    ("rotors.arm_length_m", -0.2, "rotors.arm_length_m: must be greater than 0"),
    ("damage.prop_a_in", 10.5, "damage.prop_a_in: a damaged propeller must be shorter"),
    ("damage.prop_b_in", 10.0, "damage.prop_b_in: a damaged propeller must be shorter"),
    ("environment.kind", "cave", "environment.kind: must be one of free_field, room"),
    ("background.snr_db", [30.0, 10.0], "background.snr_db: range [30.0, 10.0] has min above max"),
    ("thrust.low", 1.5, "thrust.medium: thrust levels must rise"),
    ("microphone.position_m", [0.0, 0.0], "microphone.position_m: expected a list of 3 numbers"),
])
def test_bad_values_name_the_file_the_key_and_the_reason(path, value, expected):
    with pytest.raises(UserError) as err:
        parse_airframe(edited(path, value), "quad_a.yaml")
    assert str(err.value).startswith("quad_a.yaml: ")
    assert expected in str(err.value)


def test_a_missing_required_key_is_named():
    data = base()
    del data["propeller"]
    with pytest.raises(UserError, match="propeller: required key is missing"):
        parse_airframe(data, "x.yaml")


def test_a_microphone_outside_the_room_is_refused():
    data = edited("environment", {"kind": "room", "altitude_m": [1.0, 1.5],
                                   "room_min_m": [5.0, 4.0, 3.0], "room_max_m": [6.0, 5.0, 3.5]})
    parse_airframe(data, "ok.yaml")  # fits
    data["microphone"] = {"mount": "ground", "position_m": [0.0, 0.0, 3.2]}
    with pytest.raises(UserError, match="microphone.position_m: .*leave the room"):
        parse_airframe(data, "x.yaml")
    data["microphone"] = {"mount": "ground", "position_m": [4.0, 0.0, 0.5]}
    with pytest.raises(UserError, match="microphone.position_m: .*do not fit"):
        parse_airframe(data, "x.yaml")


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(UserError, match="cannot read"):
        load_airframe(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(UserError, match="bad.yaml: not valid YAML"):
        load_airframe(bad)
    bad.write_text("- a list\n")
    with pytest.raises(UserError, match="expected a mapping"):
        load_airframe(bad)
