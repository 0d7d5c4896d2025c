"""dq motor parameters from DC, locked-rotor and back-EMF test readings (paper Section 4.2).

The lab fills in one CSV, one row per reading (repeats are rows; blank cells where a column does
not apply; lines starting with `#` are comments):

    test,axis,v_rms_v,i_rms_a,r_line_ohm,freq_hz,v_emf_line_rms_v,speed_rpm,pole_pairs
    dc,,,,0.0078,,,,
    locked_rotor,d,0.500,20.0,,50,,,
    locked_rotor,q,0.502,20.0,,50,,,
    back_emf,,,,,,38.5,3000,5

- `dc`: `r_line_ohm`, the line-to-line DC resistance; R_s = R_line / 2 (eq. 48).
- `locked_rotor`: `axis` d or q, `v_rms_v` applied phase voltage RMS, `i_rms_a` phase current
  RMS, `freq_hz` electrical frequency of the supply;
  L = sqrt((V/I)^2 - R_s^2) / omega_e (eq. 49), omega_e = 2 pi freq_hz.
- `back_emf`: `v_emf_line_rms_v` open-circuit line-to-line RMS voltage and either `freq_hz`
  (electrical) or `speed_rpm` with `pole_pairs`; lambda_pm = sqrt(2) V / (sqrt(3) omega_e)
  (eq. 50).
Repeats are averaged; the sample standard deviation is reported when there are >= 2.

`config_blocks(result)`: the parameter-file blocks the fit updates - the motor node AND the
controller's own model of the motor (its r_s_ohm, l_d_h, l_q_h, lambda_pm_wb, which drive the MTPA
tables and the voltage model of the field-oriented control), with the same values, so a fitted
motor never runs under a controller that assumes the old one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dtwin_ros.csvfile import read_table
from dtwin_ros.errors import DtwinError

COLUMNS = ('test', 'axis', 'v_rms_v', 'i_rms_a', 'r_line_ohm', 'freq_hz', 'v_emf_line_rms_v',
           'speed_rpm', 'pole_pairs')
TESTS = ('dc', 'locked_rotor', 'back_emf')


@dataclass
class Estimate:
    mean: float
    std: float  # sample standard deviation over repeats, NaN for a single reading
    values: list[float]


@dataclass
class MotorResult:
    r_s: Estimate  # ohm
    l_d: Estimate  # H
    l_q: Estimate  # H
    lambda_pm: Estimate  # Wb

    def as_dict(self) -> dict[str, float]:
        return {'r_s_ohm': self.r_s.mean, 'l_d_h': self.l_d.mean, 'l_q_h': self.l_q.mean,
                'lambda_pm_wb': self.lambda_pm.mean}


FITTED_KEYS = ('r_s_ohm', 'l_d_h', 'l_q_h', 'lambda_pm_wb')
UPDATED_NODES = ('motor', 'controller')


def config_blocks(result: MotorResult) -> dict[str, dict[str, float]]:
    """{node: ros__parameters} for config/roam_air.yaml: the motor and the controller's model."""
    values = result.as_dict()
    return {node: {k: values[k] for k in FITTED_KEYS} for node in UPDATED_NODES}


def _estimate(values: list[float]) -> Estimate:
    std = float(np.std(values, ddof=1)) if len(values) > 1 else math.nan
    return Estimate(float(np.mean(values)), std, values)


def _number(row: dict[str, str], key: str, where: str) -> float:
    text = (row.get(key) or '').strip()
    if not text:
        raise DtwinError(f'{where}: {row["test"]} row needs {key}')
    try:
        value = float(text)
    except ValueError:
        raise DtwinError(f'{where}: {key} is not a number: {text!r}') from None
    if not (math.isfinite(value) and value > 0):
        raise DtwinError(f'{where}: {key} must be a positive number, got {text}')
    return value


def read_rows(path: Path | str) -> list[tuple[str, dict[str, str]]]:
    """Rows of the test CSV as (location 'file:line', row dict)."""
    path = Path(path)
    table = read_table(path, header=True, what='motor test CSV', delimiters=',')
    header = tuple(table.header or ())
    if header != COLUMNS:
        raise DtwinError(f'{path}: expected columns {",".join(COLUMNS)}, got {",".join(header)}')
    rows = []
    for k, cells in enumerate(table.rows):
        row = {name: (cells[i].strip() if i < len(cells) else '') for i, name in enumerate(header)}
        if row['test'] not in TESTS:
            raise DtwinError(f'{table.where(k)}: unknown test {row["test"]!r}; '
                             f'valid: {", ".join(TESTS)}')
        rows.append((table.where(k), row))
    return rows


def fit_motor_tests(path: Path | str) -> MotorResult:
    rows = read_rows(path)
    r_line = [_number(r, 'r_line_ohm', w) for w, r in rows if r['test'] == 'dc']
    if not r_line:
        raise DtwinError(f'{path}: no dc test row (r_line_ohm)')
    r_s = _estimate([v / 2.0 for v in r_line])  # eq. 48

    inductance: dict[str, list[float]] = {'d': [], 'q': []}
    for where, row in rows:
        if row['test'] != 'locked_rotor':
            continue
        if row['axis'] not in inductance:
            raise DtwinError(f'{where}: locked_rotor axis must be d or q, got {row["axis"]!r}')
        z_ohm = _number(row, 'v_rms_v', where) / _number(row, 'i_rms_a', where)
        omega_e = 2.0 * math.pi * _number(row, 'freq_hz', where)
        if z_ohm <= r_s.mean:
            raise DtwinError(f'{where}: |Z| = V/I = {z_ohm:.4g} ohm is not above R_s = '
                             f'{r_s.mean:.4g} ohm')
        inductance[row['axis']].append(math.sqrt(z_ohm ** 2 - r_s.mean ** 2) / omega_e)  # eq. 49
    for axis, values in inductance.items():
        if not values:
            raise DtwinError(f'{path}: no locked_rotor row for the {axis} axis')

    flux = []
    for where, row in rows:
        if row['test'] != 'back_emf':
            continue
        v_line = _number(row, 'v_emf_line_rms_v', where)
        if row['freq_hz']:
            omega_e = 2.0 * math.pi * _number(row, 'freq_hz', where)
        else:  # omega_e = p omega_m
            omega_e = (_number(row, 'pole_pairs', where)
                       * _number(row, 'speed_rpm', where) * 2.0 * math.pi / 60.0)
        flux.append(math.sqrt(2.0) * v_line / (math.sqrt(3.0) * omega_e))  # eq. 50
    if not flux:
        raise DtwinError(f'{path}: no back_emf row')
    return MotorResult(r_s, _estimate(inductance['d']), _estimate(inductance['q']),
                       _estimate(flux))
