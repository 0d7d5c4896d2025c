"""Ride fits (characterisation/ride_*.py): known parameters recovered from rides made by the
twin's own models, ill-posed rides refused with the reason, held-out scores beside a baseline."""

from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.characterisation.ride_battery import fit_battery, predict_voltage, with_values
from dtwin_ros.characterisation.ride_common import IllPosedError, Ride, uniform_ride
from dtwin_ros.characterisation.ride_fit import fit_rides, road_vehicle
from dtwin_ros.characterisation.ride_road import (
    RoadVehicle,
    battery_power_w,
    fit_road,
    power_terms,
)
from dtwin_ros.engines.fused import run_fused
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.cycle import cycle_drive, read_cycle
from dtwin_ros.params import battery_params, build_models, load_config, rates
from dtwin_ros.vehicles.spec import VehicleSpec, design, write_design

WMTC1 = Path(__file__).resolve().parents[1] / 'data' / 'wmtc_part1.csv'  # see test/data/README.md
UNICYCLE = VehicleSpec('unicycle', 16, 14.0, 16.0, 2000.0, 35.0, 95.0)
DT_S = 0.2


@pytest.fixture(scope='module')
def unicycle(tmp_path_factory):
    out = tmp_path_factory.mktemp('ride') / 'unicycle.yaml'
    write_design(design(UNICYCLE), out, 'test')
    return load_config(out)


def _speed_profile(n: int, rng: np.random.Generator) -> np.ndarray:
    """Accelerations, cruises and braking between 0 and 12 m/s, at DT_S."""
    accel = np.repeat(rng.choice([-1.2, -0.4, 0.0, 0.0, 0.5, 1.0], size=n // 25 + 1), 25)[:n]
    v = np.zeros(n)
    for k in range(1, n):
        v[k] = min(max(v[k - 1] + accel[k] * DT_S, 0.0), 12.0)
    return v


def test_battery_fit_recovers_a_known_ecm(unicycle):
    rng = np.random.default_rng(3)
    n = 3000
    t = np.arange(n) * DT_S
    current = np.repeat(rng.uniform(-8.0, 25.0, size=n // 40 + 1), 40)[:n]
    truth = with_values(battery_params(unicycle), 0.15, 0.05, 12.0, 0.0, 14.0)
    ride = Ride(t, np.zeros(n), np.zeros(n), current)
    v, _ = predict_voltage(truth, ride._replace(voltage_v=np.full(n, 64.0)))
    ride = ride._replace(voltage_v=v + rng.normal(0.0, 0.01, n))
    fit = fit_battery([ride], battery_params(unicycle))  # prior: the design's own maps
    est = fit.estimates
    assert est['r_s_ohm'].value == pytest.approx(0.15, rel=0.01)
    assert est['r_p_ohm'].value == pytest.approx(0.05, rel=0.03)
    assert est['tau_p_s'].value == pytest.approx(12.0, rel=0.05)
    assert est['r_s_ohm'].stderr < 0.01 * 0.15
    assert fit.rmse_v == pytest.approx(0.01, rel=0.2)  # down to the noise
    # the ride draws 1.4 A h of 14: enough charge moved for the capacity (eq. 30 via the OCV)
    assert est['capacity_ah'].value == pytest.approx(14.0, rel=0.03)
    assert 'ocv_offset_v' in fit.not_fitted  # no logged SoC
    short = fit_battery([Ride(*(a[:600] for a in ride[:4]))], battery_params(unicycle))
    assert 'moves' in short.not_fitted['capacity_ah']


def test_road_fit_recovers_known_parameters():
    rng = np.random.default_rng(4)
    n = 4000
    vehicle = RoadVehicle(95.0, 9.81, 1.2, 3.5)
    ride = Ride(np.arange(n) * DT_S, _speed_profile(n, rng), np.ones(n), np.zeros(n))
    truth = {'rolling_resistance_coefficient': 0.012, 'cda_m2': 0.5, 'eta_motoring': 0.85,
             'eta_regen': 0.6}
    power = battery_power_w(truth, vehicle, power_terms(ride)) + rng.normal(0.0, 10.0, n)
    fit = fit_road([ride._replace(current_a=power)], vehicle)  # V = 1: V I is the power
    for name, value in truth.items():
        assert fit.estimates[name].value == pytest.approx(value, rel=0.05), name
        assert fit.estimates[name].stderr < 0.05 * value


def test_ill_posed_rides_say_why():
    n = 2000
    vehicle = RoadVehicle(95.0, 9.81, 1.2, 3.5)
    cruise = Ride(np.arange(n) * DT_S, np.full(n, 8.0), np.ones(n), np.full(n, 150.0))
    with pytest.raises(IllPosedError, match='too little acceleration'):
        fit_road([cruise], vehicle)
    with pytest.raises(IllPosedError, match='current barely changes'):
        fit_battery([cruise._replace(voltage_v=np.full(n, 60.0), current_a=np.full(n, 3.0))],
                    battery_params(load_config()))


@pytest.fixture(scope='module')
def twin_ride(unicycle):
    """WMTC part 1 at 55 % speed (to 31 km/h) ridden by the twin, logged at 5 Hz with noise."""
    models = build_models(unicycle)
    dt_s, spr = rates(unicycle)
    t, v, _ = read_cycle(WMTC1)
    drive, _ = cycle_drive(t, 0.55 * v, np.zeros_like(v), dt_s * spr, 0.9, 'wmtc')
    r = run_fused(models, drive, dt_s, spr, record_every=int(round(DT_S / dt_s)))
    rng = np.random.default_rng(5)
    size = r['time_s'].size
    return uniform_ride(Ride(r['time_s'], r['vehicle_speed_mps'] + rng.normal(0, 0.05, size),
                             r['battery_voltage_v'] + rng.normal(0, 0.02, size),
                             r['battery_current_a'] + rng.normal(0, 0.05, size), 'wmtc'))


def test_twin_made_ride_gives_back_the_twin(unicycle, twin_ride):
    result = fit_rides([twin_ride], unicycle, (0.0, 300.0))
    b, r = result.battery, result.road
    bp = battery_params(unicycle)
    assert b.estimates['r_s_ohm'].value == pytest.approx(bp.r_s_discharge_ohm[0], rel=0.02)
    assert b.estimates['r_p_ohm'].value == pytest.approx(bp.r_p_discharge_ohm[0], rel=0.05)
    assert b.estimates['tau_p_s'].value == pytest.approx(bp.tau_p_discharge_s[0], rel=0.10)
    veh, mot = unicycle.node('vehicle'), unicycle.node('motor')
    # a ride cannot tell bearing friction (a constant force tau_f / r) from rolling resistance
    c_rr = (veh['rolling_resistance_coefficient'] + mot['coulomb_friction_nm']
            / mot['wheel_radius_m'] / (veh['gross_mass_kg'] * veh['gravity_mps2']))
    assert r.estimates['rolling_resistance_coefficient'].value == pytest.approx(c_rr, rel=0.05)
    cda = veh['drag_coefficient'] * veh['frontal_area_m2']
    assert r.estimates['cda_m2'].value == pytest.approx(cda, rel=0.05)
    assert 0.85 < r.estimates['eta_motoring'].value < 1.0
    phys, base = result.scores['physics'], result.scores['baseline']
    assert phys['terminal_voltage']['rmse'] < 0.05  # the noise is 0.02 V
    assert phys['battery_power']['r'] > 0.9 > base['battery_power']['r']
    assert abs(phys['energy']['error_pct']) < 10.0
    assert phys['terminal_voltage']['rmse'] < base['terminal_voltage']['rmse']


def test_train_window_outside_every_ride_is_refused(unicycle, twin_ride):
    with pytest.raises(DtwinError, match='--train-s 5000:6000'):
        fit_rides([twin_ride], unicycle, (5000.0, 6000.0))


def test_road_vehicle_takes_the_rotating_parts(unicycle):
    rv = road_vehicle(unicycle)
    m = unicycle.node('motor')
    assert rv.rotating_mass_kg == pytest.approx(m['drivetrain_inertia_kgm2']
                                                / m['wheel_radius_m'] ** 2)


def test_logged_soc_gives_the_ocv_offset(unicycle):
    rng = np.random.default_rng(6)
    n = 2000
    current = np.repeat(rng.uniform(-8.0, 25.0, size=n // 40 + 1), 40)[:n]
    prior = battery_params(unicycle)
    truth = with_values(prior, 0.15, 0.05, 12.0, 0.3, prior.capacity_ah)  # map 0.3 V low
    ride = Ride(np.arange(n) * DT_S, np.zeros(n), np.zeros(n), current)
    v, _ = predict_voltage(truth, ride, 0.8)
    ride = ride._replace(voltage_v=v + rng.normal(0.0, 0.01, n))
    fit = fit_battery([ride], prior, soc0=[0.8])  # a BMS's SoC at the start
    assert fit.estimates['ocv_offset_v'].value == pytest.approx(0.3, abs=0.01)
    assert fit.estimates['r_s_ohm'].value == pytest.approx(0.15, rel=0.01)
    assert 'ocv_offset_v' not in fit.not_fitted
