"""Score a replay against the trip's measurements: the report of paper Section 5 (Tables 11-14).

Choices (all on the MEASURED time base: the predicted records are interpolated at the measured
stamps inside the span both cover; the scores and Wh come from the one scorer that the validator
node and the live dashboard use too, nodes/validation/scorer.py, fed the whole series):
- terminal_voltage (Table 11): the battery model alone, fed the measured current and initialised
  with the measured voltage at the first stamp (Section 5.2), `battery_only_voltage`. The full
  twin's voltage is scored too, under `terminal_voltage_twin`.
- battery_power (Table 13): V_t * I, paper sign. motor_speed (Table 14): rpm.
- energy (Table 12): trapezoidal Wh of the measured power over the measured stamps and of the
  predicted power over the predicted records, both within the compared span. Wh/km: BOTH over the
  measured distance, the GPS path length (the smoothed 1 Hz path of Section 3, Table 2), as the
  paper's Table 12 does (its Wh / (Wh/km) gives Table 10's distance for predicted and measured
  alike), so the Wh/km error is the energy error. The twin's own figure, predicted Wh over its
  distance channel, is `energy.predicted_wh_per_km_twin_distance`; the measured motor speed
  integrated x r/N is a distance cross-check (`distance.measured_motor_m`).
- soc (Table 11): predicted change = the battery model's (as in Table 11); the full twin's change
  is `soc.twin_change_pct`. Measured change = the logged SoC if the bag has one, else Coulomb
  counting of the measured current with the configured capacity (`soc.measured_source`).
NaN (e.g. NRMSE of a constant series) is kept as NaN here and written as null in report.json.

Compared span: every score, energy and SoC figure covers sim time [0, compared_s], compared_s =
min(last predicted record, trip duration) (`compared_stop_s`); the plots show the same span.
`span` says how long it is: a span under SHORT_SPAN_S = 120 s (120 rider steps at 1 Hz) is
`short` and carries a `note` (printed under the terminal tables, in report.md and report.html):
Pearson's r and NRMSE over a minute or two of steady riding follow small ripples, not the ride
(the paper's trips run 4-7 min; trip 3's first 30 s give a motor-speed r of 0.40, its whole
266 s 0.97).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from dtwin_ros.models import metrics
from dtwin_ros.models.battery_alone import BatteryAlone
from dtwin_ros.models.breakdown import energy_breakdown
from dtwin_ros.models.run import RunResult
from dtwin_ros.nodes.validation.scorer import Scorer
from dtwin_ros.replay.prepare import RPM_PER_RAD_S, PreparedTrip

__all__ = ['BatteryOnly', 'SHORT_SPAN_S', 'battery_only_voltage', 'pack_voltage_warning',
           'compared_stop_s', 'empty_report', 'measured_soc_change', 'score_run', 'span_info']

SCORE_KEYS = ('mae', 'rmse', 'range', 'nrmse', 'r')
SIGNALS = ('battery_power', 'motor_speed', 'terminal_voltage')
ENERGY_KEYS = ('predicted_wh', 'measured_wh', 'predicted_wh_per_km', 'measured_wh_per_km',
               'error_wh_per_km', 'error_pct')
COMPLETE_TOLERANCE_S = 0.05
SHORT_SPAN_S = 120.0  # a compared span shorter than this is flagged (module docstring)


class BatteryOnly(NamedTuple):
    """The battery model fed the measured current, on the measured battery stamps."""

    time_s: np.ndarray
    voltage_v: np.ndarray
    soc: np.ndarray


def battery_only_voltage(prepared: PreparedTrip) -> BatteryOnly:
    """Section 5.2: the battery model initialised with the measured terminal voltage at the first
    stamp (soc_matching_voltage, V_p at its steady state for the first current) and driven by
    the measured battery current."""
    m = prepared.measured
    time_s = np.ascontiguousarray(m.battery_time_s, dtype=np.float64)
    voltage_v, soc = BatteryAlone(prepared.models.battery).step(
        time_s, m.battery_current_a, m.terminal_voltage_v)
    return BatteryOnly(time_s, voltage_v, soc)


def _window(t_s: np.ndarray, start_s: float, stop_s: float) -> np.ndarray:
    return (t_s >= start_s - 1e-9) & (t_s <= stop_s + 1e-9)


def _trapz_wh(power_w: np.ndarray, time_s: np.ndarray) -> float:
    if power_w.size < 2:
        return 0.0
    return metrics.energy_wh(power_w, time_s)


def measured_soc_change(prepared: PreparedTrip, stop_s: float) -> tuple[float, str]:
    """(measured SoC change in %, 'logged' | 'coulomb') over sim time [0, stop_s]."""
    m = prepared.measured
    keep = _window(m.battery_time_s, 0.0, stop_s)
    logged = keep & np.isfinite(m.soc)
    if np.count_nonzero(logged) >= 2:
        soc = m.soc[logged]
        return 100.0 * float(soc[-1] - soc[0]), 'logged'
    capacity_ah = prepared.config.node('battery')['capacity_ah']
    charge_ah = _trapz_wh(m.battery_current_a[keep], m.battery_time_s[keep])  # A h
    return -100.0 * charge_ah / capacity_ah, 'coulomb'


def _wh_per_km(energy_wh: float, distance_m: float) -> float:
    return metrics.wh_per_km(energy_wh, distance_m) if distance_m > 0 else math.nan


def compared_stop_s(prepared: PreparedTrip, result: RunResult | None) -> float:
    """End of the compared span in sim time: the last predicted record, at most the trip's
    duration; a run without two records compares nothing (0)."""
    if result is None or result.channels.shape[1] < 2:
        return 0.0
    return float(min(result['time_s'][-1], prepared.duration_s))


def span_info(compared_s: float, duration_s: float, rider_period_s: float = 1.0
              ) -> dict[str, Any]:
    """report['span']: the compared span's length, its rider steps, and a note when short."""
    steps = int(math.floor(compared_s / rider_period_s + 1e-9))
    short = compared_s < SHORT_SPAN_S
    note = None
    if compared_s <= 0:
        note = 'nothing was compared (the run recorded no predicted samples)'
    elif short:
        whole = 'the whole trip' if compared_s >= duration_s - COMPLETE_TOLERANCE_S else \
            f'of the {duration_s:.0f} s trip'
        note = (f'only {compared_s:.0f} s compared ({whole}; {steps} rider steps): scores over '
                f'less than {SHORT_SPAN_S:.0f} s say little about the twin, r and NRMSE '
                'follow small ripples')
        if compared_s < duration_s - COMPLETE_TOLERANCE_S:
            note += '; replay the whole trip (without --duration) for a meaningful score'
    return {'compared_s': float(compared_s), 'duration_s': float(duration_s),
            'rider_steps': steps, 'short': bool(short), 'short_below_s': SHORT_SPAN_S,
            'note': note}


def score_run(prepared: PreparedTrip, result: RunResult, complete: bool | None = None,
              battery_only: BatteryOnly | None = None) -> dict[str, Any]:
    """The report.json structure for one replay (keys documented in docs/ and REPORT_KEYS)."""
    m = prepared.measured
    pred_t = result['time_s']
    stop_s = compared_stop_s(prepared, result)
    if complete is None:
        complete = pred_t[-1] >= prepared.duration_s - COMPLETE_TOLERANCE_S
    if battery_only is None:
        battery_only = battery_only_voltage(prepared)
    keep_b = _window(m.battery_time_s, 0.0, stop_s)
    scorer = Scorer(prepared.models.battery)
    scorer.predicted_battery(pred_t, result['battery_power_w'], result['battery_voltage_v'])
    scorer.predicted_motor(pred_t, result['motor_speed_rad_s'] * RPM_PER_RAD_S)
    scorer.measured_battery(m.battery_time_s[keep_b], m.terminal_voltage_v[keep_b],
                            m.battery_current_a[keep_b])
    scorer.measured_motor(m.motor_time_s, m.motor_speed_rpm)
    scores = {name: {key: values[key] for key in SCORE_KEYS}
              for name, values in scorer.scores().items()}
    report: dict[str, Any] = {
        'trip': prepared.name,
        'engine': result.engine,
        'sim': {'steps': int(result.steps), 'wall_s': float(result.wall_s),
                'realtime_factor': float(result.realtime_factor)},
        **scores,
    }
    predicted_m = float(result['distance_m'][-1] - result['distance_m'][0])
    road = prepared.road
    gps_m = float(np.diff(np.interp(prepared.sim_start_s + np.array([0.0, stop_s]),
                                    road.time_s, road.distance_m))[0])
    vehicle = prepared.config.node('vehicle')
    keep_m = _window(m.motor_time_s, 0.0, stop_s)
    motor_m = _trapz_wh(m.motor_speed_rpm[keep_m] / RPM_PER_RAD_S, m.motor_time_s[keep_m]) \
        * 3600.0 * vehicle['wheel_radius_m'] / vehicle['sprocket_ratio']
    energy = scorer.energy(gps_m)
    report['energy'] = {
        **{key: energy[key] for key in ENERGY_KEYS},
        'predicted_wh_per_km_twin_distance': _wh_per_km(energy['predicted_wh'], predicted_m),
    }
    report['distance'] = {'predicted_m': predicted_m, 'measured_m': gps_m,
                          'measured_source': 'wheel' if prepared.ride_mode else 'gps',
                          'measured_motor_m': motor_m}
    measured_change, source = measured_soc_change(prepared, stop_s)
    soc_b = battery_only.soc[keep_b]
    report['soc'] = {
        'predicted_change_pct': 100.0 * float(soc_b[-1] - soc_b[0]),
        'measured_change_pct': measured_change,
        'measured_source': source,
        'twin_change_pct': 100.0 * float(result['soc'][-1] - result['soc'][0]),
        'initial_soc': float(prepared.drive.initial_soc),
        'initial_soc_source': prepared.initial_soc_source,
    }
    report['source'] = prepared.source
    report['duration_s'] = float(prepared.duration_s)
    report['compared_s'] = stop_s
    report['span'] = span_info(stop_s, prepared.duration_s, prepared.rider_period_s)
    report['complete'] = bool(complete)
    # where the twin's energy went over the whole run (models/breakdown.py)
    report['breakdown'] = {**energy_breakdown(result.energy_j, prepared.models.battery,
                                              float(result['soc'][0]), float(result['soc'][-1])),
                           'covers_s': float(result['time_s'][-1])}
    return report


def pack_voltage_warning(prepared: PreparedTrip) -> str | None:
    """One line when the measured pack voltage cannot come from the configured pack (another
    vehicle's log replayed on this config), else None. The measured voltage with the series
    drop added back, V + I R_s (~ the OCV), is compared with (a) the pack's OCV window
    [OCV(lowest SoC), OCV(1)] widened by 5 % of the full voltage, on the median sample, and
    (b) where the initial SoC comes from the log or the metadata, the OCV at that SoC at the
    start: more than 10 % of the full voltage apart."""
    m = prepared.measured
    if m.battery_time_s.size == 0:
        return None
    b = prepared.models.battery
    r_s = float(np.median(b.r_s_discharge_ohm))
    ocv_est = m.terminal_voltage_v + m.battery_current_a * r_s
    low_v, high_v = float(b.ocv_v[0]), float(b.ocv_v[-1])
    margin_v = 0.05 * high_v
    median_v = float(np.median(ocv_est))
    window = f'{low_v:.1f}-{high_v:.1f} V'
    config = prepared.config.path.name
    if not low_v - margin_v <= median_v <= high_v + margin_v:
        return (f'{prepared.source}: measured pack voltage (median {median_v:.1f} V at rest '
                f'equivalent) is outside the configured pack\'s window {window} ({config}): '
                'the log is of another vehicle? give its parameter file with --config')
    if prepared.initial_soc_source in ('logged', 'metadata'):
        soc0 = float(prepared.drive.initial_soc)
        expected_v = float(np.interp(soc0, b.soc_axis, b.ocv_v))
        if abs(float(ocv_est[0]) - expected_v) > 0.1 * high_v:
            return (f'{prepared.source}: measured pack voltage {float(ocv_est[0]):.1f} V at the '
                    f'start, but the configured pack ({config}, window {window}) has '
                    f'{expected_v:.1f} V at the {prepared.initial_soc_source} SoC '
                    f'{100 * soc0:.0f} %: the log is of another vehicle? give its parameter '
                    'file with --config')
    return None


def empty_report(prepared: PreparedTrip, engine: str) -> dict[str, Any]:
    """The report.json structure with every value null: a run interrupted before any output."""
    nothing: dict[str, Any] = {
        'trip': prepared.name, 'engine': engine,
        'sim': {'steps': 0, 'wall_s': None, 'realtime_factor': None},
        **{key: dict.fromkeys(SCORE_KEYS) for key in (*SIGNALS, 'terminal_voltage_twin')},
        'energy': dict.fromkeys((*ENERGY_KEYS, 'predicted_wh_per_km_twin_distance')),
        'distance': {'predicted_m': None, 'measured_m': None, 'measured_source': 'gps',
                     'measured_motor_m': None},
        'soc': {'predicted_change_pct': None, 'measured_change_pct': None,
                'measured_source': None, 'twin_change_pct': None,
                'initial_soc': float(prepared.drive.initial_soc),
                'initial_soc_source': prepared.initial_soc_source},
        'source': prepared.source, 'duration_s': float(prepared.duration_s), 'compared_s': 0.0,
        'span': span_info(0.0, prepared.duration_s, prepared.rider_period_s), 'complete': False,
    }
    return nothing


REPORT_KEYS: dict[str, tuple[str, ...] | None] = {
    'trip': None, 'engine': None, 'sim': ('steps', 'wall_s', 'realtime_factor'),
    **{key: SCORE_KEYS for key in SIGNALS}, 'energy': ENERGY_KEYS,
    'soc': ('predicted_change_pct', 'measured_change_pct'),
    'span': ('compared_s', 'rider_steps', 'short', 'note'), 'complete': None,
}
