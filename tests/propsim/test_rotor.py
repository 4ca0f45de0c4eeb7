import numpy as np

from propsim.physics.rotor import (
    GRAVITY,
    blade_radii,
    damaged_rpm_factor,
    hover_rpm,
    imbalance_moment,
    shaft_order_spectrum,
)


def test_thrust_law_matches_the_measured_10x4_5_propeller():
    # Multistar 1045 on a 780 KV motor: 482 g at 5,568 rpm and 1,546 g at 9,836 rpm
    # (docs/ARCHITECTURE.md, physics)
    for grams, rpm in ((482, 5568), (1546, 9836)):
        assert abs(hover_rpm(grams / 1000 * GRAVITY, 10.0, 0.11) / rpm - 1) < 0.03


def test_a_shorter_blade_spins_the_rotor_faster_but_less_than_a_whole_smaller_disc():
    for length, whole_disc in ((8.6, (10 / 8.6) ** 2), (9.6, (10 / 9.6) ** 2)):
        factor = damaged_rpm_factor(blade_radii(10.0, 2, length), 5.0)
        assert 1.0 < factor < whole_disc
    assert damaged_rpm_factor(blade_radii(10.0, 2, 8.6), 5.0) > damaged_rpm_factor(
        blade_radii(10.0, 2, 9.6), 5.0)


def test_imbalance_grows_with_the_missing_tip_and_is_zero_when_healthy():
    assert imbalance_moment(blade_radii(10.0, 2, None), 5.0) == 0
    assert imbalance_moment(blade_radii(10.0, 2, 8.6), 5.0) > imbalance_moment(
        blade_radii(10.0, 2, 9.6), 5.0) > 0


def test_equal_blades_cancel_every_order_that_is_not_a_blade_pass_multiple():
    orders = np.arange(1, 13)
    for blades in (2, 3, 4):
        equal = np.abs(shaft_order_spectrum(np.ones(blades), orders, 10.0))
        assert np.all(equal[orders % blades != 0] < 1e-12)
        assert np.all(equal[orders % blades == 0] > 0.3)
        weak = np.ones(blades)
        weak[0] = 0.7
        assert np.all(np.abs(shaft_order_spectrum(weak, orders, 10.0))[orders % blades != 0] > 0.05)
