"""Where a ride's battery energy went: the energy breakdown (Wh) from a run's energy terms
(models/recording.py ENERGY_KEYS, J) and the SoC it started and ended at.

  ocv_side      C * integral of OCV(SoC) dSoC between the ride's SoCs (eq. 26 map, eq. 30):
                the chemical energy the pack gave (negative when the ride charged it)
  battery_loss  ocv_side - terminal: I^2 R_s and the polarisation branch (eq. 1, 47)
  bus           terminal - dc_bus: what the float32 bus messages drop (~0)
  inverter      dc_bus - ac (the inverter efficiency map)
  copper        eq. 39;  friction: eq. 40;  brake: the friction brake's heat
  aero          road - grade - rolling (eq. 43; road = tau_l omega, eq. 44-46)
  rolling       C_rr m g cos(theta) v (eq. 41);  grade: F_slope v (eq. 42), - downhill
  kinetic       1/2 J omega^2, end - start
  residual      terminal - (bus + inverter + copper + friction + brake + road + kinetic): the
                motor's discretisation and its magnetic energy; small
                (test/models/test_breakdown.py)
  regen         terminal energy into the pack while it charged (recovered), >= 0
Every key ends in _wh. Pure numpy.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from dtwin_ros.models.battery import BatteryParams

J_PER_WH = 3600.0
# The terms in the order a report lists them (each <name>_wh), with their labels.
BREAKDOWN_LABELS = {
    'aero': 'aerodynamic drag (eq. 43)',
    'rolling': 'rolling resistance (eq. 41)',
    'grade': 'grade (eq. 42; - downhill)',
    'friction': 'drivetrain friction (eq. 40)',
    'brake': 'friction brake (heat in the brakes)',
    'copper': 'motor copper loss (eq. 39)',
    'inverter': 'inverter loss (efficiency map)',
    'battery_loss': 'battery I2R + polarisation (eq. 1, 47)',
    'kinetic': 'kinetic energy, end - start',
    'bus': 'bus (message rounding)',
    'residual': 'residual (motor discretisation)',
    'regen': 'regeneration recovered (into the pack)',
}
BREAKDOWN_TERMS = tuple(BREAKDOWN_LABELS)


def ocv_energy_wh(bp: BatteryParams, soc_low: float, soc_high: float) -> float:
    """C * integral of OCV(SoC) dSoC from soc_low to soc_high (eq. 26 map, linear in between;
    clamped beyond the map as the model is), A h * V = Wh."""
    grid = np.union1d(np.clip(bp.soc_axis, soc_low, soc_high), [soc_low, soc_high])
    ocv_v = np.interp(grid, bp.soc_axis, bp.ocv_v)
    return bp.capacity_ah * float(np.sum(0.5 * (ocv_v[1:] + ocv_v[:-1]) * np.diff(grid)))


def ocv_side_wh(bp: BatteryParams, soc_start: float, soc_end: float) -> float:
    """The pack's chemical energy between the ride's SoCs; negative when the ride charged it."""
    if soc_end <= soc_start:
        return ocv_energy_wh(bp, soc_end, soc_start)
    return -ocv_energy_wh(bp, soc_start, soc_end)


def energy_breakdown(energy_j: Mapping[str, float], bp: BatteryParams, soc_start: float,
                     soc_end: float) -> dict[str, float]:
    """The breakdown (module docstring) in Wh, plus terminal_wh and ocv_side_wh."""
    e = {key: float(value) / J_PER_WH for key, value in energy_j.items()}
    ocv_wh = ocv_side_wh(bp, soc_start, soc_end)
    out = {
        'terminal_wh': e['battery'],
        'ocv_side_wh': ocv_wh,
        'aero_wh': e['road'] - e['slope'] - e['rolling'],
        'rolling_wh': e['rolling'],
        'grade_wh': e['slope'],
        'friction_wh': e['friction'],
        'brake_wh': e.get('brake', 0.0),
        'copper_wh': e['copper'],
        'inverter_wh': e['dc_bus'] - e['ac'],
        'battery_loss_wh': ocv_wh - e['battery'],
        'regen_wh': e['charged'],
        'kinetic_wh': e['kinetic'],
        'bus_wh': e['battery'] - e['dc_bus'],
    }
    accounted = (out['bus_wh'] + out['inverter_wh'] + e['copper'] + e['friction']
                 + out['brake_wh'] + e['road'] + e['kinetic'])
    out['residual_wh'] = e['battery'] - accounted
    return out


def breakdown_rows(breakdown: Mapping[str, float]) -> list[tuple[str, float, float]]:
    """(label, Wh, % of the pack's chemical energy): the terms that sum to it, the total, the
    terminal energy, and the regeneration recovered (already netted in the terms)."""
    total_wh = breakdown.get('ocv_side_wh', float('nan'))

    def share(wh: float) -> float:
        return 100.0 * wh / total_wh if total_wh and total_wh > 0 else float('nan')

    rows = [(label, breakdown[f'{term}_wh'], share(breakdown[f'{term}_wh']))
            for term, label in BREAKDOWN_LABELS.items() if term != 'regen']
    rows.append(('= pack chemical energy (OCV side)', total_wh, share(total_wh)))
    rows.append(('of which battery terminal energy', breakdown['terminal_wh'],
                 share(breakdown['terminal_wh'])))
    rows.append((BREAKDOWN_LABELS['regen'] + ', netted above', breakdown['regen_wh'],
                 share(breakdown['regen_wh'])))
    return rows
