"""ride_metrics and performance_metrics: the API keys, the energy balance, range, launch."""

from __future__ import annotations

import math
import pickle
from typing import Any

from dtwin_ros.params import load_config
from dtwin_ros.studies.metrics import performance_metrics, ride_metrics
from dtwin_ros.studies.rides import ride_spec

API_KEYS = {'ride', 'distance_km', 'energy_wh', 'wh_per_km', 'range_km', 'soc_end',
            'peak_current_a', 'peak_power_w', 'time_at_current_limit_s', 'trace_rms_kmh',
            'trace_max_kmh', 'trace_missed', 'avg_speed_kmh', 'aero_wh', 'rolling_wh',
            'grade_wh', 'friction_wh', 'copper_wh', 'inverter_wh', 'battery_loss_wh', 'regen_wh'}


def same_bits(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Equal to the bit (NaN included), the call's run time aside."""
    return pickle.dumps({k: a[k] for k in sorted(a) if k != 'wall_s'}) == pickle.dumps(
        {k: b[k] for k in sorted(b) if k != 'wall_s'})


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
