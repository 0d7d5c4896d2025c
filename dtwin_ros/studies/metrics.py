"""Per-ride and per-design metrics of a study, on the fused engine (engines/request.py):
`ride_metrics(config, ride)` and `performance_metrics(config)`; plain picklable dicts, the same
bits for the same inputs.

ride_metrics keys (units in the names): distance_km, energy_wh (battery terminal, the run's
'battery' term), wh_per_km, soc_end, peak_current_a and peak_power_w (battery, over the records:
RECORDS_PER_S a second), time_at_current_limit_s (battery current within CURRENT_LIMIT_BAND of
the controller's bus_current_upper_a), trace_rms_kmh, trace_max_kmh (bike speed at t_j+1 against
the trace), trace_shortfall_s and trace_missed (studies/trace.py), avg_speed_kmh (distance over
the ride's time), the breakdown (models/breakdown.py: aero_wh ... regen_wh), and with to_cutoff
the range by riding the ride down to the pack's cut-off (studies/cutoff.py: range_km,
range_cutoff_km, range_laps, range_stop, range_ocv_wh, range_soc_end, range_voltage_end_v;
without it the same keys, NaN, range_stop 'not computed'), next to the simple
estimate usable_range_km (usable pack Wh over the ride's OCV-side Wh, cli/ride.py's rule). No run
time in the dict (it would break the bit-for-bit rule): time the call to measure it.

performance_metrics: full throttle (1.0) from rest on a flat road in still air for PERF_DURATION_S
at the config's initial SoC. t_0_50_s: the first time the bike reaches 50 km/h (linear between
records); top_speed_kmh: the mean speed over the last TOP_WINDOW_S of the run, where the
acceleration has died away (top_speed_drift_kmh: the rise over that window, to check it).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dtwin_ros.models.breakdown import BREAKDOWN_TERMS, energy_breakdown, ocv_energy_wh
from dtwin_ros.models.run import DriveInputs, RunResult
from dtwin_ros.params import TwinConfig, TwinModels, build_models, rates
from dtwin_ros.studies.cutoff import NO_RANGE, range_to_cutoff
from dtwin_ros.studies.loading import LoadedRide, fused_run, load_ride
from dtwin_ros.studies.ridespec import RideSpec
from dtwin_ros.studies.trace import trace_errors_kmh, trace_verdict

RECORDS_PER_S = 100  # record every fast_rate / 100 steps (10 at 1 kHz): peaks at 10 ms
CURRENT_LIMIT_BAND = 0.02  # "at the limit": I >= (1 - 2 %) * bus_current_upper_a
PERF_DURATION_S = 120.0  # long enough for the Roam Air to settle at its top speed
TOP_WINDOW_S = 5.0
USABLE_SOC = (0.1, 1.0)  # the usable-energy estimate's window (cli/ride.py)


def record_every(config: TwinConfig) -> int:
    """Fast steps between records: about RECORDS_PER_S a second, a divisor of a rider period."""
    dt_s, spr = rates(config)
    return math.gcd(spr, max(1, int(round(1.0 / (dt_s * RECORDS_PER_S)))))


def run_metrics(result: RunResult, trace_mps: np.ndarray, models: TwinModels,
                config: TwinConfig, every: int) -> dict[str, Any]:
    """The per-ride metrics of a run (no range): see the module docstring."""
    dt_s, spr = rates(config)
    distance_km = float(result['distance_m'][-1]) / 1000.0
    energy_wh = result.energy_j['battery'] / 3600.0
    current_a = result['battery_current_a']
    limit_a = float(config.node('controller')['bus_current_upper_a'])
    error_kmh = trace_errors_kmh(result, trace_mps, spr // every)
    verdict = trace_verdict(error_kmh, spr * dt_s)
    duration_s = float(result['time_s'][-1] - result['time_s'][0])
    soc = result['soc']
    breakdown = energy_breakdown(result.energy_j, models.battery, float(soc[0]), float(soc[-1]))
    usable_wh = ocv_energy_wh(models.battery, *USABLE_SOC)
    ocv_wh = breakdown['ocv_side_wh']
    return {
        'distance_km': distance_km,
        'energy_wh': energy_wh,
        'wh_per_km': energy_wh / distance_km if distance_km > 0 else math.nan,
        'soc_start': float(soc[0]),
        'soc_end': float(soc[-1]),
        'peak_current_a': float(np.max(current_a)),
        'peak_power_w': float(np.max(result['battery_power_w'])),
        'time_at_current_limit_s': float(np.sum(current_a >= (1.0 - CURRENT_LIMIT_BAND)
                                                * limit_a) * every * dt_s),
        **verdict,
        'avg_speed_kmh': 3600.0 * distance_km / duration_s if duration_s > 0 else math.nan,
        'duration_s': duration_s,
        **{f'{term}_wh': breakdown[f'{term}_wh'] for term in BREAKDOWN_TERMS},
        'ocv_side_wh': ocv_wh,
        'usable_pack_wh': usable_wh,
        'usable_range_km': (distance_km * usable_wh / ocv_wh if ocv_wh > 0 and distance_km > 0
                            else math.nan),
        'gross_mass_kg': float(config.node('vehicle')['gross_mass_kg']),
    }


def ride_row(ride: RideSpec, loaded: LoadedRide, models: TwinModels, result: RunResult,
             every: int, to_cutoff: bool) -> dict[str, Any]:
    """One ride's row from its run: run_metrics, then (to_cutoff) the range to the cut-off."""
    row: dict[str, Any] = {'ride': ride.name, 'ride_kind': loaded.kind, 'ride_mode': ride.mode,
                           **run_metrics(result, loaded.trace_mps, models, loaded.config, every)}
    if to_cutoff:
        row.update(range_to_cutoff(loaded, models, lap_ocv_wh=row['ocv_side_wh'],
                                   first_lap_missed=row['trace_missed']))
    else:
        row.update(NO_RANGE)
    return row


def ride_metrics(config: TwinConfig, ride: RideSpec, *, to_cutoff: bool = True) -> dict[str, Any]:
    """Ride `ride` once on `config` (fused engine), plus (to_cutoff) the range to the pack's
    cut-off. Keys: the module docstring."""
    loaded: LoadedRide = load_ride(config, ride)
    models = loaded.built_models()
    every = record_every(loaded.config)
    result = fused_run(models, loaded.config, loaded.drive, every)
    return ride_row(ride, loaded, models, result, every, to_cutoff)


def performance_metrics(config: TwinConfig) -> dict[str, float]:
    """Full throttle from rest, flat road, no wind: top_speed_kmh and t_0_50_s (docstring)."""
    dt_s, spr = rates(config)
    n = int(round(PERF_DURATION_S / (spr * dt_s)))
    soc0 = float(config.node('battery')['initial_soc'])
    drive = DriveInputs(np.ones(n), np.zeros(n), np.zeros(n), np.zeros(n), soc0,
                        name='full throttle')
    every = record_every(config)
    result = fused_run(build_models(config), config, drive, every)
    t_s = result['time_s']
    speed_kmh = result['vehicle_speed_mps'] * 3.6
    window = t_s >= t_s[-1] - TOP_WINDOW_S
    above = np.flatnonzero(speed_kmh >= 50.0)
    if above.size == 0:
        t_0_50_s = math.nan
    elif above[0] == 0:
        t_0_50_s = 0.0
    else:
        i = int(above[0])
        t_0_50_s = float(np.interp(50.0, speed_kmh[i - 1:i + 1], t_s[i - 1:i + 1]))
    return {
        'top_speed_kmh': float(np.mean(speed_kmh[window])),
        't_0_50_s': t_0_50_s,
        'top_speed_drift_kmh': float(speed_kmh[-1] - speed_kmh[window][0]),
    }
