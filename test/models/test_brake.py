"""The friction brake: blended after regeneration, holding at rest, opposing motion."""

import pytest

from dtwin_ros.models import vehicle
from dtwin_ros.models.motor import MotorInputs, initial_state, step, with_load
from dtwin_ros.models.rider import DEFAULT_RIDER, rider_step
from dtwin_ros.models.vehicle import VehicleInputs, friction_brake_nm


def full_demand_nm(vp):
    return vp.mass_kg * vp.brake_full_decel_mps2 * vp.wheel_radius_m / vp.sprocket_ratio


def test_friction_supplies_what_regeneration_leaves(roam_air):
    vp = roam_air.vehicle
    full = full_demand_nm(vp)
    assert friction_brake_nm(vp, 0.0, 200.0, 0.0) == 0.0  # no demand, no brake
    assert friction_brake_nm(vp, 1.0, 200.0, 0.0) == pytest.approx(full)  # no regen: all friction
    assert friction_brake_nm(vp, 1.0, 200.0, -17.0) == pytest.approx(full - 17.0)
    assert friction_brake_nm(vp, 0.5, 200.0, -17.0) == pytest.approx(max(0.0, full / 2 - 17.0))
    assert friction_brake_nm(vp, 0.1, 200.0, -17.0) == 0.0  # regen covers a light demand
    assert friction_brake_nm(vp, 1.0, 200.0, 30.0) == pytest.approx(full)  # driving: no regen
    assert friction_brake_nm(vp, 1.0, 0.0, -17.0) == pytest.approx(full)  # at rest: holds fully


def test_vehicle_step_returns_the_brake(roam_air):
    vp = roam_air.vehicle
    _, out = vehicle.step(vp, vehicle.initial_state(vp), VehicleInputs(150.0, 0.0, 0.0, 1.0, -5.0),
                          1.0)
    assert out.brake_torque_nm == pytest.approx(full_demand_nm(vp) - 5.0)


def test_brake_holds_a_standing_shaft_against_a_regen_torque(roam_air):
    """A standing bike with a negative (regeneration) torque rolls back without the brake and
    stays put with it."""
    mp = roam_air.motor._replace(lambda_pm_wb=0.0)
    back = 10.0  # N m pushing backwards, more than Coulomb friction
    free = with_load(initial_state(mp, 0.0), back, 0.0)
    held = with_load(initial_state(mp, 0.0), back, 12.0)
    free, _ = step(mp, free, MotorInputs(0.0, 0.0, 0.0, 0.0), 1e-3)
    held, _ = step(mp, held, MotorInputs(0.0, 0.0, 0.0, 0.0), 1e-3)
    assert free.omega_m_rad_s < 0.0
    assert held.omega_m_rad_s == 0.0
    # a brake weaker than the push lets it go, less fast
    weak = with_load(initial_state(mp, 0.0), back, 5.0)
    weak, _ = step(mp, weak, MotorInputs(0.0, 0.0, 0.0, 0.0), 1e-3)
    assert free.omega_m_rad_s < weak.omega_m_rad_s < 0.0


def test_brake_decelerates_by_eq_38_and_stops_without_reversing(roam_air):
    mp = roam_air.motor._replace(lambda_pm_wb=0.0)
    brake_nm = 20.0
    state = with_load(initial_state(mp, 50.0), 0.0, brake_nm)
    one, _ = step(mp, state, MotorInputs(0.0, 0.0, 0.0, 0.0), 1e-3)
    assert one.omega_m_rad_s == pytest.approx(
        50.0 - 1e-3 * (brake_nm + mp.coulomb_friction_nm) / mp.inertia_kgm2, rel=1e-12)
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
