"""The whole twin on the held-out stretches of rides: `twin_held_out(config, rides, in_train)`
rides each stretch (at least ride_fit.MIN_SEGMENT_S long) on the fused engine, the rider model
following the logged speed on a flat road in still air, from the logged speed and the SoC the
battery fit carries to the stretch's start (without a fit: the SoC whose OCV matches the first
logged voltage, as Section 5.2 starts the battery), V_p steady for the first current.
Returns the scores of ride_fit (battery power, energy, terminal voltage) of the twin's records
interpolated at the logged stamps, or {} without held-out stretches.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dtwin_ros.characterisation.ride_battery import BatteryFit, predict_voltage
from dtwin_ros.characterisation.ride_common import Ride
from dtwin_ros.characterisation.ride_fit import RideFitResult, held_out_scores, segment_masks
from dtwin_ros.engines.fused import run_fused
from dtwin_ros.io.cycle import cycle_drive
from dtwin_ros.models.battery_alone import soc_matching_voltage, steady_polarisation_v
from dtwin_ros.params import TwinConfig, build_models, rates

RECORD_S = 0.02  # the twin's records, interpolated at the logged stamps


def twin_held_out(config: TwinConfig, rides: list[Ride], in_train: list[np.ndarray],
                  fit: RideFitResult | None = None) -> dict[str, Any]:
    models = build_models(config)
    dt_s, spr = rates(config)
    keys = ('p', 'v', 'mp', 'mv')
    series: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    stamps: list[np.ndarray] = []
    for k, (ride, mask) in enumerate(zip(rides, in_train, strict=True)):
        soc_fit = None
        if fit is not None and isinstance(fit.battery, BatteryFit):
            soc_fit = predict_voltage(fit.battery.params, ride, fit.ride_soc0[k])[1]
        for seg in segment_masks(ride, ~mask):
            t = ride.t_s[seg] - ride.t_s[seg][0]
            i0, v0 = float(ride.current_a[seg][0]), float(ride.voltage_v[seg][0])
            soc0 = (soc_matching_voltage(models.battery, v0, i0) if soc_fit is None
                    else float(soc_fit[seg][0]))
            drive, _ = cycle_drive(t, ride.speed_mps[seg], np.zeros(t.size), dt_s * spr, soc0,
                                   ride.name)
            drive.initial_speed_mps = float(ride.speed_mps[seg][0])
            drive.initial_v_p_v = steady_polarisation_v(models.battery, soc0, i0)
            every = math.gcd(spr, max(1, int(round(RECORD_S / dt_s))))
            result = run_fused(models, drive, dt_s, spr, record_every=every)
            inside = t <= result['time_s'][-1]
            stamps.append(t[inside])
            series['p'].append(np.interp(t[inside], result['time_s'],
                                         result['battery_power_w']))
            series['v'].append(np.interp(t[inside], result['time_s'],
                                         result['battery_voltage_v']))
            series['mp'].append((ride.voltage_v * ride.current_a)[seg][inside])
            series['mv'].append(ride.voltage_v[seg][inside])
    if not stamps:
        return {}
    joined = {k: np.concatenate(series[k]) for k in keys}
    return held_out_scores(joined['p'], joined['v'], joined['mp'], joined['mv'], stamps)
