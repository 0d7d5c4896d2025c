"""Motor test readings -> R_s (eq. 48), L_d/L_q (eq. 49), lambda_pm (eq. 50)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.characterisation.motor_tests import COLUMNS, fit_motor_tests
from dtwin_ros.errors import DtwinError

# paper Table 8
R_S_OHM, L_D_H, L_Q_H, LAMBDA_PM_WB = 3.9e-3, 0.0787e-3, 0.0790e-3, 0.02
POLE_PAIRS = 5


def readings(rng: np.random.Generator, repeats: int = 3) -> list[str]:
    """What a lab would write down: 0.5 % meter noise on every reading."""
    def noisy(x: float) -> float:
        return x * (1 + rng.normal(0, 0.005))

    rows = [','.join(COLUMNS), '# DC test: 10 A between phases a and b']
    for _ in range(repeats):
        rows.append(f'dc,,,,{noisy(2 * R_S_OHM):.6g},,,,')
    for axis, l_h in (('d', L_D_H), ('q', L_Q_H)):
        for freq_hz in (50.0, 60.0, 50.0)[:repeats]:
            i_a = 20.0
            z = math.hypot(R_S_OHM, 2 * math.pi * freq_hz * l_h)
            rows.append(f'locked_rotor,{axis},{noisy(z * i_a):.6g},{i_a},,{freq_hz},,,')
    for k, rpm in enumerate((1000.0, 2000.0, 3000.0)[:repeats]):
        omega_e = POLE_PAIRS * rpm * 2 * math.pi / 60
        v_line = LAMBDA_PM_WB * math.sqrt(3) * omega_e / math.sqrt(2)
        if k % 2:  # frequency read off the scope instead of speed + pole pairs
            rows.append(f'back_emf,,,,,{omega_e / (2 * math.pi):.6g},{noisy(v_line):.6g},,')
        else:
            rows.append(f'back_emf,,,,,,{noisy(v_line):.6g},{rpm},{POLE_PAIRS}')
    return rows


def write(tmp_path: Path, rows: list[str]) -> Path:
    path = tmp_path / 'motor_tests.csv'
    path.write_text('\n'.join(rows) + '\n')
    return path


def test_recovers_table_8(tmp_path: Path) -> None:
    res = fit_motor_tests(write(tmp_path, readings(np.random.default_rng(5))))
    assert res.r_s.mean == pytest.approx(R_S_OHM, rel=0.03)
    assert res.l_d.mean == pytest.approx(L_D_H, rel=0.03)
    assert res.l_q.mean == pytest.approx(L_Q_H, rel=0.03)
    assert res.lambda_pm.mean == pytest.approx(LAMBDA_PM_WB, rel=0.03)
    assert len(res.r_s.values) == 3 and res.r_s.std > 0
    assert set(res.as_dict()) == {'r_s_ohm', 'l_d_h', 'l_q_h', 'lambda_pm_wb'}


def test_single_readings_have_nan_std(tmp_path: Path) -> None:
    res = fit_motor_tests(write(tmp_path, readings(np.random.default_rng(5), repeats=1)))
    assert math.isnan(res.l_q.std) and res.l_q.mean == pytest.approx(L_Q_H, rel=0.03)


@pytest.mark.parametrize('mutate, message', [
    (lambda rows: [r for r in rows if not r.startswith('dc')], 'no dc test row'),
    (lambda rows: [r for r in rows if not r.startswith('locked_rotor,q')], 'q axis'),
    (lambda rows: [r for r in rows if not r.startswith('back_emf')], 'no back_emf'),
    (lambda rows: [rows[0].replace('freq_hz', 'f')] + rows[1:], 'expected columns'),
    (lambda rows: rows + ['spin,,,,,,,,'], r'motor_tests.csv:\d+: unknown test'),
    (lambda rows: rows + ['locked_rotor,x,1,1,,50,,,'], 'axis must be d or q'),
    (lambda rows: rows + ['locked_rotor,d,,20,,50,,,'], 'needs v_rms_v'),
    (lambda rows: rows + ['locked_rotor,d,1e-5,20,,50,,,'], 'not above R_s'),
    (lambda rows: rows + ['back_emf,,,,,,nan,100,5'], 'positive number'),
])
def test_bad_readings_raise(tmp_path: Path, mutate, message: str) -> None:
    path = write(tmp_path, mutate(readings(np.random.default_rng(1))))
    with pytest.raises(DtwinError, match=message) as info:
        fit_motor_tests(path)
    assert 'motor_tests.csv' in str(info.value)
