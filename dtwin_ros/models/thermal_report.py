"""Heat over a run, from its recorded channels (models/recording.py CHANNELS): the peak pack,
winding and inverter temperatures and the time-mean pack temperature (deg C), the time the
controller derated the torque (s: the kept samples' intervals ending in a derated step, so a
record_every > 1 run counts in its own steps) and the deepest derating (factor 0-1, 1 = none).
Pure numpy.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

THERMAL_CHANNELS = ('time_s', 'battery_temperature_c', 'winding_temperature_c',
                    'inverter_temperature_c', 'torque_derate')


def thermal_summary(channels: Mapping[str, np.ndarray]) -> dict[str, float]:
    """`channels` maps channel names to their recorded arrays (a RunResult reads the same)."""
    t_s = np.asarray(channels['time_s'])
    derate = np.asarray(channels['torque_derate'])
    derated = derate[1:] < 1.0
    battery_c = np.asarray(channels['battery_temperature_c'])
    dt = np.diff(t_s)
    mean_c = (float(np.sum(0.5 * (battery_c[1:] + battery_c[:-1]) * dt) / np.sum(dt))
              if t_s.size > 1 and np.sum(dt) > 0 else float(battery_c[0]))
    return {
        'battery_peak_c': float(np.nanmax(battery_c)),
        'battery_mean_c': mean_c,
        'battery_start_c': float(channels['battery_temperature_c'][0]),
        'winding_peak_c': float(np.nanmax(channels['winding_temperature_c'])),
        'inverter_peak_c': float(np.nanmax(channels['inverter_temperature_c'])),
        'derated_s': float(np.sum(np.diff(t_s)[derated])),
        'derate_min': float(np.nanmin(derate)),
    }
