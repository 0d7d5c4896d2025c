"""ride_metrics and performance_metrics: the API keys, the energy balance, range, launch."""

from __future__ import annotations

import math
import pickle
from typing import Any

import pytest

from dtwin_ros.params import load_config
from dtwin_ros.studies.metrics import performance_metrics, ride_metrics
from dtwin_ros.studies.rides import ride_spec

API_KEYS = {'ride', 'distance_km', 'energy_wh', 'wh_per_km', 'range_km', 'soc_end',
            'peak_current_a', 'peak_power_w', 'time_at_current_limit_s', 'trace_rms_kmh',
            'trace_max_kmh', 'trace_missed', 'avg_speed_kmh', 'aero_wh', 'rolling_wh',
            'grade_wh', 'friction_wh', 'brake_wh', 'copper_wh', 'inverter_wh', 'battery_loss_wh',
            'regen_wh'}


def same_bits(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Equal to the bit, NaN included."""
    return pickle.dumps({k: a[k] for k in sorted(a)}) == pickle.dumps({k: b[k] for k in sorted(b)})


def test_ride_metrics_has_the_api_keys_and_is_deterministic(short_cycle):
    config = load_config()
    ride = ride_spec(short_cycle, short_cycle.parent)
    first = ride_metrics(config, ride, to_cutoff=False)
    assert set(first) >= API_KEYS
    again = ride_metrics(config, ride, to_cutoff=False)
    assert same_bits(first, again)
    assert first['ride'] == 'wmtc1_120s' and first['trace_missed'] is False
    assert 0.5 < first['distance_km'] < 1.5 and 10.0 < first['wh_per_km'] < 80.0
    assert math.isnan(first['range_km'])


def test_performance_metrics_of_the_defaults():
    perf = performance_metrics(load_config())
    assert 60.0 < perf['top_speed_kmh'] < 120.0
    assert 2.0 < perf['t_0_50_s'] < 15.0
    assert abs(perf['top_speed_drift_kmh']) < 0.5  # settled


def small_pack(capacity_ah: float):
    return load_config().with_overrides({'battery': {'capacity_ah': capacity_ah}})


def test_a_larger_pack_rides_further_to_the_cutoff(short_cycle):
    ride = ride_spec(short_cycle, short_cycle.parent)
    small = ride_metrics(small_pack(0.5), ride)
    large = ride_metrics(small_pack(0.8), ride)
    for row in (small, large):
        assert row['range_stop'] in ('cut-off voltage', 'SoC floor') and row['range_laps'] > 1
        # stopped at the first record (0.1 s) past the cut-off: at most one record past 10 %
        assert row['range_soc_end'] > 0.09
    assert large['range_km'] > 1.3 * small['range_km']
    assert large['range_laps'] > small['range_laps']


def test_the_cutoff_voltage_ends_the_range_earlier_than_the_soc_floor(short_cycle):
    ride = ride_spec(short_cycle, short_cycle.parent)
    config = small_pack(0.5)  # OCV 65.9 V at the 10 % floor: 66 V is met under load before it
    by_voltage = ride_metrics(config.with_overrides({'battery': {'cutoff_voltage_v': 66.0}}),
                              ride)
    by_soc = ride_metrics(config.with_overrides({'battery': {'cutoff_voltage_v': 40.0}}), ride)
    assert by_voltage['range_stop'] == 'cut-off voltage' and by_soc['range_stop'] == 'SoC floor'
    assert by_voltage['range_voltage_end_v'] < 66.0
    assert by_voltage['range_soc_end'] > by_soc['range_soc_end']
    assert by_soc['range_soc_end'] == pytest.approx(0.1, abs=5e-3)
    assert by_voltage['range_km'] < by_soc['range_km']


def test_a_higher_sprocket_ratio_launches_quicker():
    low = performance_metrics(load_config().with_overrides({'*': {'sprocket_ratio': 3.5}}))
    high = performance_metrics(load_config().with_overrides({'*': {'sprocket_ratio': 4.5}}))
    assert high['t_0_50_s'] < low['t_0_50_s']
    # the price: the motor's speed range ends at a lower bike speed (eq. 45)
    assert high['top_speed_kmh'] < low['top_speed_kmh']


def test_breakdown_keys_add_up_to_the_terminal_energy(short_cycle):
    row = ride_metrics(load_config(), ride_spec(short_cycle, short_cycle.parent),
                       to_cutoff=False)
    losses = sum(row[k] for k in ('aero_wh', 'rolling_wh', 'grade_wh', 'friction_wh',
                                  'brake_wh', 'copper_wh', 'inverter_wh', 'kinetic_wh', 'bus_wh',
                                  'residual_wh'))
    assert losses == pytest.approx(row['energy_wh'], rel=1e-12)
    assert row['battery_loss_wh'] == pytest.approx(row['ocv_side_wh'] - row['energy_wh'])


def test_a_hard_launch_holds_the_battery_current_limit(tmp_path):
    step = tmp_path / 'step.csv'  # a trace that jumps to 80 km/h: the rider opens fully
    step.write_text('time_s,speed_kmh\n' + ''.join(f'{t},{0 if t < 2 else 80}\n'
                                                    for t in range(31)))
    row = ride_metrics(load_config(), ride_spec(step, tmp_path), to_cutoff=False)
    limit_a = load_config().node('controller')['bus_current_upper_a']
    assert limit_a <= row['peak_current_a'] < 1.1 * limit_a  # Algorithm 3 holds it, ~5 % over
    assert 5.0 < row['time_at_current_limit_s'] < 28.0
    assert row['peak_power_w'] > 5000.0


def test_a_lap_that_misses_the_trace_ends_the_range(tmp_path, monkeypatch):
    # 0 -> 80 km/h at 2 km/h/s, 30 s at 80, a stop: near the top speed (85 km/h at SoC 0.8,
    # 79 km/h at 0.2), so the first laps keep up and the low pack no longer does; a tighter
    # criterion (4 km/h for 5 s) so that a short ride shows it
    from dtwin_ros.studies import trace
    monkeypatch.setattr(trace, 'MISS_KMH', 4.0)
    monkeypatch.setattr(trace, 'MISS_S', 5.0)
    lap = tmp_path / 'lap.csv'
    speeds = [min(80.0, 2.0 * t) if t < 70 else max(0.0, 80.0 - 8.0 * (t - 70))
              for t in range(86)]
    lap.write_text('time_s,speed_kmh\n' + ''.join(f'{t},{v}\n' for t, v in enumerate(speeds)))
    row = ride_metrics(small_pack(5.0), ride_spec(lap, tmp_path))
    assert row['trace_missed'] is False and row['trace_shortfall_kmh'] < 4.0  # the first lap
    assert row['range_stop'] == 'trace missed'
    assert row['range_laps'] == float(int(row['range_laps'])) >= 2  # ends with a whole lap
    assert row['range_km'] < row['range_cutoff_km']  # the pack itself would have gone on
    assert row['range_soc_end'] > 0.15


def test_a_ride_that_charges_the_pack_has_no_cutoff(tmp_path):
    hill = tmp_path / 'downhill.csv'  # 25 km/h down a 10 % slope: the rider brakes, regenerates
    hill.write_text('time_s,speed_kmh,grade\n' + ''.join(
        f'{t},{min(25.0, 5.0 * t)},-0.1\n' for t in range(121)))
    row = ride_metrics(load_config(), ride_spec(hill, tmp_path))
    assert row['ocv_side_wh'] < 0 and row['regen_wh'] > 0 and row['grade_wh'] < 0
    assert row['range_km'] == math.inf and row['range_stop'] == 'the ride charges the pack'
