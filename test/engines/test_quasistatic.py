"""The quasi-static engine against the 1 kHz fused engine and against closed-form solutions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.engines.fused import run_fused
from dtwin_ros.engines.quasistatic import run_quasistatic
from dtwin_ros.engines.request import ENGINES, RunRequest, engine
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.cycle import cycle_drive, read_cycle
from dtwin_ros.models.battery import ecm_parameters, open_circuit_voltage
from dtwin_ros.models.breakdown import BREAKDOWN_TERMS, energy_breakdown
from dtwin_ros.models.run import DriveInputs
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.studies.cutoff import range_to_cutoff
from dtwin_ros.studies.loading import load_ride, ride_run
from dtwin_ros.studies.metrics import performance_metrics, record_every
from dtwin_ros.studies.ridespec import RideSpec

ROOT = Path(__file__).resolve().parents[2]
CONFIG = load_config()
MODELS = build_models(CONFIG)
DT_S, SPR = rates(CONFIG)
RIDER_S = DT_S * SPR
WH_PER_KM_REL = 0.01  # the accuracy asked of the engine (docs/PERFORMANCE.md)
TERM_REL = 0.02
RANGE_REL = 0.02
# A term smaller than this share of the ride's chemical energy is held to it instead: a single
# rider decision (one second of braking more or less at the 0.5 m/s margin) moves the small
# terms by more than 2 % of themselves (docs/PERFORMANCE.md).
TERM_FLOOR_OF_OCV = 0.005


def both(models, drive):
    fused = run_fused(models, drive, DT_S, SPR, record_every=SPR)
    quasi = run_quasistatic(models, drive, RIDER_S)
    return fused, quasi


def assert_agree(models, fused, quasi):
    km_f = fused['distance_m'][-1] / 1000.0
    km_q = quasi['distance_m'][-1] / 1000.0
    wh_km_f = fused.energy_j['battery'] / 3600.0 / km_f
    wh_km_q = quasi.energy_j['battery'] / 3600.0 / km_q
    assert wh_km_q == pytest.approx(wh_km_f, rel=WH_PER_KM_REL)
    bf = energy_breakdown(fused.energy_j, models.battery, fused['soc'][0], fused['soc'][-1])
    bq = energy_breakdown(quasi.energy_j, models.battery, quasi['soc'][0], quasi['soc'][-1])
    floor_wh = TERM_FLOOR_OF_OCV * abs(bf['ocv_side_wh'])
    # The brake's heat follows the rider's demand: the share by which the two riders' demands
    # differ (a braking event a rider period earlier or later) is added to its tolerance; the
    # heat per demand is held to 1 % by the open-loop test below (docs/PERFORMANCE.md).
    demand_f = fused['brake'].sum()
    demand_shift = abs(quasi['brake'].sum() - demand_f) / demand_f if demand_f > 0 else 0.0
    for term in (*BREAKDOWN_TERMS, 'terminal', 'ocv_side'):
        key = f'{term}_wh'
        tolerance = max(TERM_REL * abs(bf[key]), floor_wh)
        if term == 'brake':
            tolerance += demand_shift * abs(bf[key])
        assert abs(bq[key] - bf[key]) <= tolerance, (key, bf[key], bq[key])


@pytest.mark.parametrize('cycle', ['udds.csv', 'wmtc_part1.csv', 'wmtc_part2.csv'])
def test_agrees_with_the_fused_engine_on_drive_cycles(cycle):
    drive, _ = cycle_drive(*read_cycle(ROOT / 'cycles' / cycle), RIDER_S, 0.8, cycle)
    assert_agree(MODELS, *both(MODELS, drive))


@pytest.mark.parametrize('bag', sorted(p.name for p in (ROOT / 'bags').glob('*.mcap')))
def test_agrees_with_the_fused_engine_on_the_bundled_trips_followed(bag):
    loaded = load_ride(CONFIG, RideSpec(ROOT / 'bags' / bag))
    models = loaded.built_models()
    assert_agree(models, *both(models, loaded.drive))


def test_energy_terms_close_the_balance():
    drive, _ = cycle_drive(*read_cycle(ROOT / 'cycles' / 'wmtc_part1.csv'), RIDER_S, 0.8, 'w')
    quasi = run_quasistatic(MODELS, drive, RIDER_S)
    b = energy_breakdown(quasi.energy_j, MODELS.battery, quasi['soc'][0], quasi['soc'][-1])
    # exact integrals: only the stator's magnetic energy, end - start, is left over
    assert abs(b['residual_wh']) < 1e-6 * b['terminal_wh']
    assert b['bus_wh'] == 0.0
    assert quasi.steps == drive.rider_steps and quasi.channels.shape[1] == drive.rider_steps + 1


def test_coast_down_stops_where_friction_says():
    """No road load: the shaft decelerates at tau_f / J (eq. 38) and sticks at rest."""
    vehicle = MODELS.vehicle._replace(rolling_resistance_coefficient=0.0, drag_coefficient=0.0)
    models = MODELS._replace(vehicle=vehicle)
    n = 40
    v0_mps = 3.0
    drive = DriveInputs(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), 0.8, v0_mps)
    quasi = run_quasistatic(models, drive, RIDER_S)
    mp, vp = models.motor, models.vehicle
    r_over_n = vp.wheel_radius_m / vp.sprocket_ratio
    omega0 = v0_mps / r_over_n
    decel = mp.coulomb_friction_nm / mp.inertia_kgm2
    t_stop = omega0 / decel
    assert 5.0 < t_stop < n - 5.0
    expected = np.maximum(omega0 - decel * quasi['time_s'], 0.0)
    np.testing.assert_allclose(quasi['motor_speed_rad_s'], expected, atol=1e-9)
    assert quasi['distance_m'][-1] == pytest.approx(r_over_n * omega0 ** 2 / (2 * decel),
                                                    rel=1e-9)
    assert quasi.energy_j['friction'] == pytest.approx(0.5 * mp.inertia_kgm2 * omega0 ** 2,
                                                       rel=1e-9)


def test_currents_follow_the_current_loop_lag():
    """A held torque from rest: i_q = i_q* (1 - exp(-t / T_i)) (eq. 18), sampled each second."""
    n = 3
    drive = DriveInputs(np.full(n, 0.3), np.zeros(n), np.zeros(n), np.zeros(n), 0.8)
    quasi = run_quasistatic(MODELS, drive, RIDER_S)
    cp = MODELS.controller
    torque_nm = drive.throttle[0] * 54.0  # the throttle as a float32 message carries it
    assert np.all(quasi['torque_cmd_nm'][1:] == pytest.approx(torque_nm, rel=1e-15))
    i_q_ref = np.interp(torque_nm, cp.mtpa_torque_nm, cp.mtpa_i_q_a)
    t_s = quasi['time_s'][1:]
    np.testing.assert_allclose(quasi['i_q_a'][1:],
                               i_q_ref * (1.0 - np.exp(-t_s / cp.current_lag_s)), rtol=1e-12)


def test_rc_branch_relaxes_exactly_over_whole_steps():
    """At rest with no current, V_t = V_oc - V_p0 exp(-t / tau_p) (eq. 47) at every 1 s step
    (a backward-Euler step of eq. 2 would give V_p0 / (1 + dt / tau_p)^k instead)."""
    n = 20
    v_p0 = 2.0
    drive = DriveInputs(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), 0.6,
                        initial_v_p_v=v_p0)
    quasi = run_quasistatic(MODELS, drive, RIDER_S)
    bp = MODELS.battery
    _, _, tau_p_s = ecm_parameters(bp, 0.6, 0.0)
    expected = open_circuit_voltage(bp, 0.6) - v_p0 * np.exp(-quasi['time_s'] / tau_p_s)
    np.testing.assert_allclose(quasi['battery_voltage_v'], expected.astype(np.float32),
                               rtol=1e-6)
    assert np.all(quasi['battery_current_a'] == 0.0)
    euler = open_circuit_voltage(bp, 0.6) - v_p0 / (1 + RIDER_S / tau_p_s) ** np.arange(n + 1)
    assert np.max(np.abs(euler - expected)) > 100 * 1e-6 * expected[0]


def test_full_throttle_keeps_the_mean_bus_current_at_the_limit():
    n = 40
    drive = DriveInputs(np.ones(n), np.zeros(n), np.zeros(n), np.zeros(n), 0.5)
    quasi = run_quasistatic(MODELS, drive, RIDER_S)
    soc = quasi['soc']
    mean_current_a = (soc[:-1] - soc[1:]) * MODELS.battery.capacity_ah * 3600.0 / RIDER_S
    upper_a = MODELS.controller.bus_current_upper_a
    assert mean_current_a.max() <= upper_a * (1 + 1e-3)  # SoC as a float32 carries it
    assert np.sum(mean_current_a > upper_a * 0.999) >= 5  # the limit held for a while
    assert np.all(np.abs(quasi['torque_cmd_nm']) <= np.abs(quasi['torque_ref_nm']) + 1e-12)


def test_registered_and_refuses_what_needs_the_1khz_graph():
    assert 'quasistatic' in ENGINES
    drive = DriveInputs(np.full(3, 0.2), np.zeros(3), np.zeros(3), np.zeros(3), 0.8)
    request = RunRequest(MODELS, drive, DT_S, SPR)
    result = engine('quasistatic').run(request)
    assert result.engine == 'quasistatic' and result.steps == 3
    for option in ({'realtime': True}, {'external': ('battery',)}):
        with pytest.raises(DtwinError, match='1 kHz'):
            engine('quasistatic').run(request.with_(**option))


@pytest.mark.parametrize('cycle', ['wmtc_part1.csv', 'udds.csv'])
def test_range_to_the_cutoff_agrees_with_the_fused_engine(cycle):
    """Ridden lap after lap from a full pack to the pack's cut-off (studies/cutoff.py)."""
    loaded = load_ride(CONFIG, RideSpec(ROOT / 'cycles' / cycle))
    found = {}
    for name in ('fused', 'quasistatic'):
        result = ride_run(MODELS, CONFIG, loaded.drive, record_every(CONFIG, name), name)
        b = energy_breakdown(result.energy_j, MODELS.battery, result['soc'][0],
                             result['soc'][-1])
        found[name] = range_to_cutoff(loaded, MODELS, lap_ocv_wh=b['ocv_side_wh'],
                                      first_lap_missed=False, engine=name)
    assert found['quasistatic']['range_stop'] == found['fused']['range_stop']
    assert found['quasistatic']['range_km'] == pytest.approx(found['fused']['range_km'],
                                                             rel=RANGE_REL)


def test_full_throttle_figures_agree_with_the_fused_engine():
    """Top speed and 0-50 km/h (studies/metrics.py), the sweep's performance columns."""
    fused = performance_metrics(CONFIG, 'fused')
    quasi = performance_metrics(CONFIG, 'quasistatic')
    assert quasi['top_speed_kmh'] == pytest.approx(fused['top_speed_kmh'], rel=1e-3)
    # 0-50 km/h: linear between records, a second apart on the quasistatic engine
    assert quasi['t_0_50_s'] == pytest.approx(fused['t_0_50_s'], rel=0.02)


def test_brake_heat_agrees_with_the_fused_engine_on_a_ride_with_stops():
    """The same brake and throttle series in both engines (the fused rider's, WMTC part 1 with
    its stops, played open loop: a logical brake, full demand): the friction brake's heat (the
    blend of motor.friction_brake_nm, regeneration first) and the hold at the stops."""
    drive, _ = cycle_drive(*read_cycle(ROOT / 'cycles' / 'wmtc_part1.csv'), RIDER_S, 0.8, 'w')
    rider = run_fused(MODELS, drive, DT_S, SPR, record_every=SPR)
    n = drive.rider_steps
    played = DriveInputs(rider['throttle'][1:n + 1], rider['brake'][1:n + 1], drive.grade_rad,
                         drive.headwind_mps, 0.8, name='played')
    fused, quasi = both(MODELS, played)
    assert fused.energy_j['brake'] > 0.05 * fused.energy_j['battery']  # braking matters
    assert quasi.energy_j['brake'] == pytest.approx(fused.energy_j['brake'], rel=0.01)
    assert quasi['distance_m'][-1] == pytest.approx(fused['distance_m'][-1], rel=0.01)
    # held at the stops: never rolling backwards; standing wherever both engines stand
    assert quasi['vehicle_speed_mps'].min() == 0.0
    stopped = fused['vehicle_speed_mps'][:n + 1] == 0.0
    assert stopped.sum() > 10
    assert np.all(quasi['vehicle_speed_mps'][:n + 1][stopped] < 0.5)


def thermal_models(**controller):
    """The twin with its pack, winding and inverter thermal models on (small heat capacities,
    so a cycle heats them by tens of kelvin)."""
    bp = MODELS.battery._replace(heat_capacity_j_per_k=3000.0, heat_transfer_w_per_k=2.0,
                                 heat_transfer_w_per_k_per_mps=0.2)
    cp = MODELS.controller._replace(winding_heat_capacity_j_per_k=400.0,
                                    winding_heat_transfer_w_per_k=2.0,
                                    inverter_heat_capacity_j_per_k=300.0,
                                    inverter_heat_transfer_w_per_k=1.5, **controller)
    return MODELS._replace(battery=bp, controller=cp)


THERMAL_REL = 0.01  # of each temperature's rise over the ride (measured: 0.2 % or less)


def test_temperatures_agree_with_the_fused_engine():
    """Pack (battery.thermal_step with the step's mean heat), winding and inverter
    (controller.lumped_temperature with the step's mean losses) on UDDS."""
    models = thermal_models()
    drive, _ = cycle_drive(*read_cycle(ROOT / 'cycles' / 'udds.csv'), RIDER_S, 0.8, 'udds')
    fused, quasi = both(models, drive)
    n = drive.rider_steps + 1
    for channel in ('battery_temperature_c', 'winding_temperature_c', 'inverter_temperature_c'):
        rise = fused[channel][:n] - fused[channel][0]
        assert rise.max() > 10.0, channel
        error = np.abs(quasi[channel][:n] - fused[channel][:n]).max()
        assert error <= THERMAL_REL * rise.max(), (channel, error, rise.max())
    assert_agree(models, fused, quasi)


def test_pack_derating_agrees_with_the_fused_engine():
    """Derating bands low enough for the pack to reach them on UDDS: controller.derate_factor
    cuts the torque in both engines alike."""
    models = thermal_models(pack_derate_start_c=30.0, pack_limit_c=45.0)
    drive, _ = cycle_drive(*read_cycle(ROOT / 'cycles' / 'udds.csv'), RIDER_S, 0.8, 'udds')
    fused, quasi = both(models, drive)
    n = drive.rider_steps + 1
    assert fused['torque_derate'][:n].min() < 0.9
    np.testing.assert_allclose(quasi['torque_derate'][:n], fused['torque_derate'][:n],
                               atol=0.02)
    assert_agree(models, fused, quasi)
