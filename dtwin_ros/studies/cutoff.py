"""Range to the pack's cut-off: ride a ride again and again, from a full pack (SoC
RANGE_START_SOC, V_p = 0), in one fused run, until the pack stops it.

The laps are the ride's inputs end to end (target trace, grade, wind; or the recorded throttle
and brake); the pack carries its state from lap to lap. The ride stops at the first record where
  'cut-off voltage'  the terminal voltage falls below battery.cutoff_voltage_v (Table 6: 63 V;
                     voltage sag under load at low SoC ends a ride before the SoC floor does),
  'SoC floor'        the SoC falls below battery.cutoff_soc (the maps' lower end, 10 %),
  'trace missed'     a lap misses the trace (studies/trace.py) that the first lap followed: the
                     pack can no longer give the power the ride needs (the range ends with the
                     last lap that followed it),
  'lap limit'        MAX_LAPS laps or MAX_RANGE_S of riding without any of these (range_km is
                     then a lower bound),
  'the ride charges the pack'  a ride whose first run ended with more charge than it began
                     (downhill): range_km inf, nothing ridden.
range_km is the distance ridden to that point; range_laps the laps (fractional); range_ocv_wh the
pack's chemical energy used (C * integral of OCV dSoC from the start to the stop);
range_cutoff_km the distance to the pack's own stop (voltage or SoC floor) whether or not the
trace was kept to the end (NaN when the laps ridden did not reach it).
Records every RANGE_RECORD_S: a voltage dip shorter than that may be missed (the current limiter
settles in about 2 s, so sags last longer). On the quasistatic engine: a record each rider period,
the voltage at its end (the step's peak current at a launch, where the sag is deepest).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from dtwin_ros.models.breakdown import ocv_energy_wh, ocv_side_wh
from dtwin_ros.models.run import DriveInputs
from dtwin_ros.params import TwinModels, rates
from dtwin_ros.studies.loading import LoadedRide, ride_run
from dtwin_ros.studies.trace import trace_errors_kmh, trace_verdict

RANGE_START_SOC = 1.0  # a full pack
RANGE_RECORD_S = 0.1
MAX_LAPS = 400
MAX_RANGE_S = 100_000.0  # 28 h of riding: a 3 kWh pack at 100 W average lasts less
LAP_MARGIN = 1.1  # laps planned = margin x the usable-energy estimate, + 1 (else run again, 2x)
NO_RANGE = {'range_km': math.nan, 'range_cutoff_km': math.nan, 'range_laps': 0.0,
            'range_stop': 'not computed', 'range_ocv_wh': math.nan, 'range_soc_end': math.nan,
            'range_voltage_end_v': math.nan}  # the same keys when the range is not asked for


def _laps(drive: DriveInputs, laps: int) -> DriveInputs:
    target = None if drive.target_speed_mps is None else np.tile(drive.target_speed_mps, laps)
    return replace(drive, throttle=np.tile(drive.throttle, laps),
                   brake=np.tile(drive.brake, laps), grade_rad=np.tile(drive.grade_rad, laps),
                   headwind_mps=np.tile(drive.headwind_mps, laps), target_speed_mps=target,
                   initial_soc=RANGE_START_SOC, initial_v_p_v=0.0, name=f'{drive.name} x{laps}')


def _max_laps(lap_s: float) -> int:
    return max(1, min(MAX_LAPS, int(MAX_RANGE_S // lap_s)))


def _planned_laps(loaded: LoadedRide, models: TwinModels, lap_ocv_wh: float,
                  lap_s: float) -> int:
    battery = loaded.config.node('battery')
    usable_wh = ocv_energy_wh(models.battery, battery['cutoff_soc'], RANGE_START_SOC)
    return int(min(_max_laps(lap_s), math.ceil(LAP_MARGIN * usable_wh / lap_ocv_wh) + 1))


def range_to_cutoff(loaded: LoadedRide, models: TwinModels, *, lap_ocv_wh: float,
                    first_lap_missed: bool, engine: str = 'fused') -> dict[str, Any]:
    """range_km, range_cutoff_km, range_laps, range_stop, range_ocv_wh, range_soc_end,
    range_voltage_end_v (module docstring); on the fused engine or `engine`."""
    config = loaded.config
    dt_s, spr = rates(config)
    every = (spr if engine == 'quasistatic'
             else math.gcd(spr, max(1, int(round(RANGE_RECORD_S / dt_s)))))
    per_rider = spr // every
    battery = config.node('battery')
    cutoff_v, cutoff_soc = float(battery['cutoff_voltage_v']), float(battery['cutoff_soc'])
    n = loaded.drive.rider_steps
    lap_s = n * spr * dt_s
    if not lap_ocv_wh > 0:  # a ride that charges the pack (downhill) never reaches a cut-off
        return {**NO_RANGE, 'range_km': math.inf, 'range_stop': 'the ride charges the pack'}
    laps = _planned_laps(loaded, models, lap_ocv_wh, lap_s)
    while True:
        result = ride_run(models, config, _laps(loaded.drive, laps), every, engine)
        below_v = np.flatnonzero(result['battery_voltage_v'] < cutoff_v)
        below_soc = np.flatnonzero(result['soc'] < cutoff_soc)
        stops = {'cut-off voltage': below_v[0] if below_v.size else None,
                 'SoC floor': below_soc[0] if below_soc.size else None}
        trace = np.concatenate([[loaded.trace_mps[0]], np.tile(loaded.trace_mps[1:], laps)])
        error_kmh = trace_errors_kmh(result, trace, per_rider)
        if not first_lap_missed:
            for lap in range(laps):
                if trace_verdict(error_kmh[lap * n:(lap + 1) * n], spr * dt_s)['trace_missed']:
                    stops['trace missed'] = lap * n * per_rider
                    break
        found = {reason: index for reason, index in stops.items() if index is not None}
        if found or laps >= _max_laps(lap_s):
            break
        laps = min(_max_laps(lap_s), 2 * laps)
    if found:
        reason = min(found, key=lambda r: found[r])
        index = int(found[reason])
    else:
        reason, index = 'lap limit', result.channels.shape[1] - 1
    soc_stop = float(result['soc'][index])
    time_s = float(result['time_s'][index])
    pack = [found[r] for r in ('cut-off voltage', 'SoC floor') if r in found]
    return {
        'range_km': float(result['distance_m'][index]) / 1000.0,
        'range_cutoff_km': (float(result['distance_m'][int(min(pack))]) / 1000.0 if pack
                            else math.nan),
        'range_laps': time_s / lap_s,
        'range_stop': reason,
        'range_ocv_wh': ocv_side_wh(models.battery, RANGE_START_SOC, soc_stop),
        'range_soc_end': soc_stop,
        'range_voltage_end_v': float(result['battery_voltage_v'][index]),
    }
