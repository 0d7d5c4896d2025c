"""The friction brake: blended after regeneration, holding at rest, opposing motion."""

import pytest

from dtwin_ros.models import vehicle
from dtwin_ros.models.motor import (
    MotorInputs,
    friction_brake_nm,
    initial_state,
    shaft_acceleration,
    step,
    with_load,
)
from dtwin_ros.models.rider import DEFAULT_RIDER, rider_step
from dtwin_ros.models.vehicle import VehicleInputs, brake_demand_nm


def test_demand_torque_is_the_full_brake_deceleration_at_the_shaft(roam_air):
    vp = roam_air.vehicle
    full = vp.mass_kg * vp.brake_full_decel_mps2 * vp.wheel_radius_m / vp.sprocket_ratio
    assert brake_demand_nm(vp, 1.0) == pytest.approx(full)
    assert brake_demand_nm(vp, 0.25) == pytest.approx(full / 4)
    assert brake_demand_nm(vp, 0.0) == 0.0
    _, out = vehicle.step(vp, vehicle.initial_state(vp), VehicleInputs(150.0, 0.0, 0.0, 0.5), 1.0)
    assert out.brake_demand_nm == pytest.approx(full / 2)


def test_friction_supplies_what_regeneration_leaves():
    assert friction_brake_nm(0.0, 200.0, -17.0) == 0.0  # no demand, no brake
    assert friction_brake_nm(30.0, 200.0, 0.0) == 30.0  # no regen: all friction
    assert friction_brake_nm(30.0, 200.0, -17.0) == pytest.approx(13.0)  # regen first
    assert friction_brake_nm(10.0, 200.0, -17.0) == 0.0  # regen covers a light demand
    assert friction_brake_nm(30.0, 200.0, 20.0) == 30.0  # a driving torque is no regen
    assert friction_brake_nm(30.0, 0.0, -17.0) == 30.0  # at rest the whole demand holds


def test_braking_torque_is_the_demand_once_regeneration_counts():
    """Regen + friction = the demand: the deceleration the rider asked for (eq. 38)."""
    demand, tau_e = 30.0, -17.0
    dry = friction_brake_nm(demand, 100.0, tau_e)
    assert -tau_e + dry == pytest.approx(demand)


def test_brake_holds_a_standing_shaft_against_a_regen_torque(roam_air):
    """A standing bike with a residual regeneration torque rolls back without the brake and stays
    put with it; a brake weaker than the push lets it go, less fast."""
    mp = roam_air.motor
    push_nm = -10.0  # tau_e pushing backwards, more than Coulomb friction
    assert shaft_acceleration(mp, push_nm, 0.0, 0.0, 0.0) < 0.0
    assert shaft_acceleration(mp, push_nm, 0.0, 0.0, friction_brake_nm(12.0, 0.0, push_nm)) == 0.0
    weak = shaft_acceleration(mp, push_nm, 0.0, 0.0, friction_brake_nm(5.0, 0.0, push_nm))
    assert shaft_acceleration(mp, push_nm, 0.0, 0.0, 0.0) < weak < 0.0


def test_brake_decelerates_by_eq_38_and_stops_without_reversing(roam_air):
    mp = roam_air.motor._replace(lambda_pm_wb=0.0)  # no back-EMF: zero volts give no torque
    demand_nm = 20.0
    state = with_load(initial_state(mp, 50.0), 0.0, demand_nm)
    one, _ = step(mp, state, MotorInputs(0.0, 0.0, 0.0, 0.0), 1e-3)
    assert one.omega_m_rad_s == pytest.approx(
        50.0 - 1e-3 * (demand_nm + mp.coulomb_friction_nm) / mp.inertia_kgm2, rel=1e-12)
    for _ in range(20000):
        state, _ = step(mp, state, MotorInputs(0.0, 0.0, 0.0, 0.0), 1e-3)
    assert state.omega_m_rad_s == 0.0


def test_rider_holds_the_brake_at_a_stop_and_scales_it_with_the_excess_speed():
    p = DEFAULT_RIDER
    assert rider_step(p, 3.0, 0.0, 0.0, 1.0) == (0.0, 1.0, 0.0)  # at a stop: hold
    assert rider_step(p, 3.0, 0.0, 0.2, 1.0)[1] == 1.0  # nearly stopped at a stop: hold
    light = rider_step(p, 0.0, 10.0, 11.0, 1.0)[1]
    hard = rider_step(p, 0.0, 10.0, 13.0, 1.0)[1]
    assert 0.0 < light < hard <= 1.0
    assert light == pytest.approx(1.0 * p.brake_gain_per_mps)
    assert rider_step(p, 0.0, 10.0, 10.2, 1.0)[1] == 0.0  # inside the margin: no brake
    throttle, brake, _ = rider_step(p, 0.0, 10.0, 8.0, 1.0)
    assert throttle > 0.0 and brake == 0.0


def test_a_held_road_load_stops_the_shaft_but_never_reverses_it(roam_air):
    """Eq. 46: the road load acts while the bike moves. A load held from a rider step (uphill)
    brings the shaft to rest and leaves it there."""
    mp = roam_air.motor._replace(lambda_pm_wb=0.0)
    state = with_load(initial_state(mp, 2.0), 15.0, 0.0)
    for _ in range(3000):
        state, _ = step(mp, state, MotorInputs(0.0, 0.0, 0.0, 0.0), 1e-3)
        assert state.omega_m_rad_s >= 0.0
    assert state.omega_m_rad_s == 0.0
    assert shaft_acceleration(mp, 0.0, 0.0, 15.0, 0.0) == 0.0


def test_a_standing_rider_keeps_the_brake_on_until_the_throttle_opens():
    p = DEFAULT_RIDER
    assert rider_step(p, -5.0, 0.4, 0.0, 1.0)[:2] == (0.0, 1.0)  # wound-down integral: no throttle
    throttle, brake, _ = rider_step(p, 0.0, 2.0, 0.0, 1.0)
    assert throttle > 0.0 and brake == 0.0  # a target to go for: brake off, throttle on
