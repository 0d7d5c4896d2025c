"""The thermal models in a whole ride: the pack heats and its warmer maps sag less (two-way
coupling), the winding heats until the controller derates, the composed node graph steps the same
states to the bit, and report.json's thermal summary counts the derated time."""

from __future__ import annotations

import numpy as np
import pytest

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.engines.fused import run_fused
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import CHANNELS
from dtwin_ros.models.thermal_report import thermal_summary
from dtwin_ros.params import build_models, load_config, rates

from .conftest import brake_test_ride
from .test_battery_temperature_run import two_temperature_config

THERMAL = {'battery': {'heat_capacity_j_per_k': 300.0, 'heat_transfer_w_per_k': 1.0},
           'controller': {'winding_heat_capacity_j_per_k': 30.0,
                          'winding_heat_transfer_w_per_k': 0.5,
                          'inverter_heat_capacity_j_per_k': 200.0,
                          'inverter_heat_transfer_w_per_k': 1.0,
                          'winding_derate_start_c': 20.0, 'winding_limit_c': 60.0},
           '*': {'ambient_temperature_c': 0.0}}


@pytest.fixture(scope='module')
def runs(tmp_path_factory: pytest.TempPathFactory):
    path = two_temperature_config(tmp_path_factory.mktemp('thermal'), 0.0)
    base = load_config(path)
    config = base.with_overrides(THERMAL)
    dt_s, spr = rates(config)
    drive = brake_test_ride(22)
    hot = run_fused(build_models(config), drive, dt_s, spr)
    iso = run_fused(build_models(base), drive, dt_s, spr)
    composed = run_composed(config, drive, dt_s, spr)
    pack_only = run_fused(build_models(base.with_overrides(
        {'battery': THERMAL['battery'], '*': THERMAL['*']})), drive, dt_s, spr)
    return config, hot, iso, composed, pack_only


def test_the_pack_heats_and_its_warmer_maps_sag_less(runs) -> None:
    _, _, iso, _, pack = runs
    t_c = pack['battery_temperature_c']
    assert t_c[0] == 0.0 and t_c.max() > 10.0  # ~16 C after the 22 s ride
    assert np.all(iso['battery_temperature_c'] == 0.0)
    # the warmer pack's R_s and R_p are lower: less sag discharging, less rise charging
    loaded = (np.abs(pack['battery_current_a']) > 20.0) & (pack['time_s'] > 3.0)
    assert np.count_nonzero(loaded) > 5000
    dv = (pack['battery_voltage_v'] - iso['battery_voltage_v'])[loaded]
    assert np.all(dv * np.sign(pack['battery_current_a'][loaded]) > 0.0)


def test_the_winding_heats_and_the_controller_derates(runs) -> None:
    _, hot, iso, _, _ = runs
    assert hot['winding_temperature_c'].max() > 25.0
    assert hot['torque_derate'].min() < 0.9
    assert np.all(iso['torque_derate'] == 1.0)
    ref, cmd, f = hot['torque_ref_nm'], hot['torque_cmd_nm'], hot['torque_derate']
    assert np.all(np.abs(cmd) <= f * np.abs(ref) + 1e-9)  # the factor caps the command
    summary = thermal_summary({name: hot[name] for name in CHANNELS})
    assert summary['derated_s'] > 1.0 and summary['derate_min'] < 0.9
    assert summary['winding_peak_c'] == pytest.approx(hot['winding_temperature_c'].max())


def test_composed_steps_the_same_thermal_states_to_the_bit(runs) -> None:
    _, hot, _, composed, _ = runs
    for i, name in enumerate(CHANNELS):
        assert np.array_equal(composed.channels[i], hot.channels[i]), name
    assert composed.energy_j == hot.energy_j


def test_airflow_needs_the_fused_engine(runs) -> None:
    config = runs[0].with_overrides({'battery': {'heat_transfer_w_per_k_per_mps': 0.2}})
    dt_s, spr = rates(config)
    with pytest.raises(DtwinError, match='heat_transfer_w_per_k_per_mps'):
        run_composed(config, brake_test_ride(2), dt_s, spr)


def test_airflow_cools_the_pack_in_the_fused_engine(runs) -> None:
    config = runs[0]
    dt_s, spr = rates(config)
    drive = brake_test_ride(22)
    still = runs[1]
    windy = run_fused(build_models(config.with_overrides(
        {'battery': {'heat_transfer_w_per_k_per_mps': 5.0}})), drive, dt_s, spr)
    assert windy['battery_temperature_c'][-1] < still['battery_temperature_c'][-1]
