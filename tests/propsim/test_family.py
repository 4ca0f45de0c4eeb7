"""Families of airframes: strict validation, seeded draws, the default fleet."""

import pytest

from propsim.datasets.airframe import load_airframe
from propsim.datasets.family import draw_airframes, load_family, parse_family
from propsim.datasets.recipe import sample_recipe
from propsim.io.errors import UserError
from propsim.io.schema import load_yaml_file

FLEET = load_family("fleet")


@pytest.mark.slow
def test_the_default_fleet_has_100_airframes_none_like_the_references_or_held_out_ones():
    frames = draw_airframes(FLEET, FLEET.airframes, 0)
    assert len(frames) >= 100 and len({f.name for f in frames}) == len(frames)
    for name in ("quad_a", "quad_b", "quad_9in_3blade", "hexa_12in"):
        ref = load_airframe(name)
        for f in frames:
            shape = (f.rotors.count, f.propeller.blades) == (ref.rotors.count,
                                                             ref.propeller.blades)
            assert not (shape and abs(f.propeller.diameter_in / ref.propeller.diameter_in - 1)
                        < 0.15), (f.name, name)
    assert {f.rotors.count for f in frames} == {3, 4, 6, 8}
    assert {f.propeller.blades for f in frames} == {2, 3, 4, 5}
    assert {f.environment.kind for f in frames} == {"free_field", "room"}


@pytest.mark.slow
def test_mass_and_speed_scale_plausibly_with_the_diameter():
    frames = draw_airframes(FLEET, 100, 1)
    small = [f for f in frames if f.propeller.diameter_in < 5]
    large = [f for f in frames if f.propeller.diameter_in > 15]
    assert small and large
    rpm = lambda f: sample_recipe(f, "healthy", "medium", 0, 0.5)["rotors"][0]["rpm"]  # noqa: E731
    assert max(f.mass_kg / f.rotors.count for f in small) < min(
        f.mass_kg / f.rotors.count for f in large)
    assert min(map(rpm, small)) > max(map(rpm, large))  # small props spin faster
    for f in frames:
        assert 500 < rpm(f) < 40000, f.name
        assert 0.35 <= f.propeller.pitch_in / f.propeller.diameter_in <= 0.8


def test_draws_are_seeded():
    a = [f.to_dict() for f in draw_airframes(FLEET, 5, 3)]
    assert a == [f.to_dict() for f in draw_airframes(FLEET, 5, 3)]
    assert a != [f.to_dict() for f in draw_airframes(FLEET, 5, 4)]
    assert a[:3] == [f.to_dict() for f in draw_airframes(FLEET, 3, 3)]  # more members, same first


@pytest.mark.parametrize("key, value, reason", [
    ("diameter_in", [], "expected a list of 2 numbers"),
    ("diameter_in", [30.0, 2.0], "min above max"),
    ("airframes", 0, "at least 1"),
    ("rotor_count", [], "empty list of choices"),
    ("blades", [2, 9], "9 is not allowed"),
    ("damage_kinds", ["dented"], "'dented' is not allowed"),
    ("severity", {"chipped_tip": [0.02, 0.7]}, "at most 0.5"),
    ("wings", 2, "unknown key"),
    ("residual_imbalance_db", [-20.0, -40.0], "min above max"),
    ("residual_imbalance_db", [-30.0, 3.0], "at most 0"),
    ("rotor_spread_pct", [4.0, 1.0], "min above max"),
    ("rpm_wander_pct", [0.5, 12.0], "at most 10"),
    ("coaxial_share", 1.5, "at most 1"),
])
def test_a_bad_family_names_file_key_and_reason(key, value, reason):
    data = load_yaml_file(FLEET.source)
    data[key] = value
    with pytest.raises(UserError, match=reason) as caught:
        parse_family(data, "mine.yaml")
    assert str(caught.value).startswith(f"mine.yaml: {key}")


def test_an_unknown_excluded_airframe_is_named_with_the_family():
    family = parse_family({**load_yaml_file(FLEET.source), "exclude": ["nope"]}, "mine.yaml")
    with pytest.raises(UserError, match="mine.yaml: exclude: airframe 'nope'"):
        draw_airframes(family, 1, 0)


def test_uneven_healthy_propellers_change_nothing_but_their_mismatch():
    uneven = load_family("fleet_uneven")
    assert uneven.residual_imbalance_db == (-45.0, -24.0)
    # fleet_uneven (the shipped model's) predates fleet's coaxial members
    flat = parse_family({**load_yaml_file(FLEET.source), "coaxial_share": 0.0}, "flat.yaml")
    plain, wide = draw_airframes(flat, 4, 5), draw_airframes(uneven, 4, 5)
    for a, b in zip(plain, wide):
        assert a.variation.residual_imbalance_db == (-45.0, -32.0)  # the airframe default
        assert b.variation.residual_imbalance_db == (-45.0, -24.0)
        kept = lambda frame: {k: v for k, v in frame.to_dict().items()  # noqa: E731
                              if k not in ("variation", "description", "name")}
        assert kept(a) == kept(b)


def test_a_speed_spread_range_is_drawn_per_member_and_moves_nothing_else():
    data = {**load_yaml_file(FLEET.source), "rotor_spread_pct": [0.5, 5.0],
            "rpm_wander_pct": [0.3, 2.0]}
    spread = parse_family(data, "spread.yaml")
    plain, drawn = draw_airframes(FLEET, 6, 5), draw_airframes(spread, 6, 5)
    spreads = [f.variation.rotor_spread_pct for f in drawn]
    assert all(0.5 <= s <= 5.0 for s in spreads) and len(set(spreads)) == 6
    assert all(0.3 <= f.variation.rpm_wander_pct <= 2.0 for f in drawn)
    assert all(f.variation.rotor_spread_pct == 1.0 for f in plain)  # the airframe default
    kept = lambda frame: {k: v for k, v in frame.to_dict().items()  # noqa: E731
                          if k not in ("variation", "description", "name")}
    assert [kept(a) for a in plain] == [kept(b) for b in drawn]
    assert [f.to_dict() for f in drawn] == [f.to_dict() for f in draw_airframes(spread, 6, 5)]


def test_coaxial_members_are_y6_or_x8_pairs_and_render():
    coax = parse_family({**load_yaml_file(FLEET.source), "coaxial_share": 1.0}, "coax.yaml")
    plain, drawn = draw_airframes(FLEET, 6, 2), draw_airframes(coax, 6, 2)
    for a, b in zip(plain, drawn):
        assert b.rotors.layout == "coaxial"
        assert b.rotors.count == (6 if a.rotors.count in (3, 6) else 8)
        assert a.propeller == b.propeller  # only the layout and its frame change
    recipe = sample_recipe(drawn[0], "healthy", "medium", 0, 0.5)
    assert len(recipe["coaxial"]["pairs"]) == drawn[0].rotors.count // 2
    # a share of 0 (every shipped family) draws nothing more: members as before
    none = parse_family({**load_yaml_file(FLEET.source), "coaxial_share": 0.0}, "none.yaml")
    assert [f.to_dict() for f in draw_airframes(none, 6, 2)] == [f.to_dict() for f in plain]
