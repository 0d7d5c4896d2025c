"""HPPC fit (paper Section 4.1): synthetic Thevenin truth, repeats, bad files, committed maps."""

from __future__ import annotations

import csv
import gzip
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.characterisation.hppc import fit_directory, read_hppc_csv
from dtwin_ros.errors import DtwinError

REPO = Path(__file__).resolve().parents[2]
TRUTH = {'discharge': (0.060, 0.025, 15.0), 'charge': (0.055, 0.030, 20.0)}  # R_s, R_p, tau_p
OCV_V = 75.0


HPPC_PACK = REPO / 'data' / 'hppc_pybamm_20s9p'  # the simulated 20S9P pack (data/README.md)


def thevenin_log(rng: np.random.Generator, scale: dict[str, float] | None = None,
                 rest_s: float = 5.0, pulse_s: float = 10.0, relax_s: float = 60.0,
                 current_a: float = 40.0) -> np.ndarray:
    """1 kHz rest / discharge / rest / charge / rest (the data README protocol, shorter first
    rest), exact Thevenin step response (eq. 1, eq. 47), scope-like noise (20 mV, 50 mA).
    A rest relaxes with the tau_p of the pulse before it; `scale` multiplies R_s per direction."""
    dt_s, v_p0 = 1e-3, 0.0
    t_parts, i_parts, v_parts = [], [], []
    r_s, r_p, tau = TRUTH['discharge']
    for duration_s, i_a in [(rest_s, 0.0), (pulse_s, current_a), (relax_s, 0.0),
                            (pulse_s, -current_a), (relax_s, 0.0)]:
        n = np.arange(int(round(duration_s / dt_s)))
        if i_a:
            direction = 'discharge' if i_a > 0 else 'charge'
            r_s, r_p, tau = TRUTH[direction]
            r_s *= (scale or {}).get(direction, 1.0)
        a = np.exp(-dt_s / tau)
        v_inf = r_p * i_a
        v_p = v_inf + (v_p0 - v_inf) * a ** n  # eq. 47 solved for a constant current
        v_p0 = v_inf + (v_p0 - v_inf) * a ** len(n)
        t_parts.append((n + sum(map(len, t_parts))) * dt_s)
        i_parts.append(np.full(len(n), i_a))
        v_parts.append(OCV_V - i_a * r_s - v_p)  # eq. 1
    t, i, v = (np.concatenate(x) for x in (t_parts, i_parts, v_parts))
    return np.column_stack([t, i + rng.normal(0, 0.05, t.size), v + rng.normal(0, 0.020, t.size)])


def write_log(path: Path, data: np.ndarray) -> Path:
    opener = gzip.open if path.suffix == '.gz' else open
    with opener(path, 'wt') as fh:
        fh.write('time_s,current_a,voltage_v\n')
        np.savetxt(fh, data, delimiter=',', fmt=['%.3f', '%.3f', '%.4f'])
    return path


def test_recovers_known_thevenin_parameters_with_repeats(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    write_log(tmp_path / 'hppc_soc050.csv.gz', thevenin_log(rng))
    write_log(tmp_path / 'hppc_soc050_r2.csv', thevenin_log(rng))
    write_log(tmp_path / 'hppc_soc050_r3.csv', thevenin_log(rng))
    # a repeat with a bad contact on the discharge pulse: R_s doubled, must be rejected
    write_log(tmp_path / 'hppc_soc050_r4.csv', thevenin_log(rng, {'discharge': 2.0}))
    write_log(tmp_path / 'hppc_soc020.csv', thevenin_log(rng, current_a=20.0))
    res = fit_directory(tmp_path)
    assert res.soc.tolist() == [0.2, 0.5]
    assert res.ocv_v == pytest.approx([OCV_V, OCV_V], abs=0.005)
    for direction, (r_s, r_p, tau) in TRUTH.items():
        assert res[direction].r_s_ohm == pytest.approx([r_s, r_s], rel=0.03)
        assert res[direction].r_p_ohm == pytest.approx([r_p, r_p], rel=0.10)
        assert res[direction].tau_p_s == pytest.approx([tau, tau], rel=0.15)
    outliers = [f.source for f in res.pulses if f.outlier]
    assert len(outliers) == 1 and outliers[0].endswith('hppc_soc050_r4.csv')


@pytest.mark.parametrize('defect, message', [
    ('short', 'lasts 1.000 s'),
    ('none', 'no current pulse'),
    ('columns', 'expected columns'),
    ('nan', 'NaN'),
    ('no_rest', 'rest before the first pulse'),
    ('close', 'rest before the pulse at 15.500 s'),
])
def test_degenerate_files_raise(tmp_path: Path, defect: str, message: str) -> None:
    rng = np.random.default_rng(3)
    path = tmp_path / 'hppc_soc030.csv'
    if defect == 'short':
        data = thevenin_log(rng, pulse_s=1.0, relax_s=3.0)
    elif defect == 'close':
        data = thevenin_log(rng, relax_s=0.5)
    elif defect == 'no_rest':
        data = thevenin_log(rng, rest_s=0.0, relax_s=3.0)
    else:
        data = thevenin_log(rng, relax_s=3.0)
    if defect == 'none':
        data[:, 1] = rng.normal(0, 0.05, len(data))
    if defect == 'nan':
        data[1234, 2] = np.nan
    write_log(path, data)
    if defect == 'columns':
        text = path.read_text().replace('voltage_v', 'volts', 1)
        path.write_text(text)
    with pytest.raises(DtwinError, match=message) as info:
        fit_directory(tmp_path)
    assert 'hppc_soc030.csv' in str(info.value) and '\n' not in str(info.value)


def test_directory_without_hppc_files_raises(tmp_path: Path) -> None:
    with pytest.raises(DtwinError, match='no hppc_socNNN'):
        fit_directory(tmp_path)


def test_non_uniform_time_raises(tmp_path: Path) -> None:
    path = tmp_path / 'hppc_soc040.csv'
    path.write_text('time_s,current_a,voltage_v\n0,0,75\n0.001,0,75\n0.5,0,75\n')
    with pytest.raises(DtwinError, match='hppc_soc040.csv.*uniformly'):
        read_hppc_csv(path)


def test_uneven_discharge_only_files_with_a_repeated_stamp(tmp_path: Path) -> None:
    """The issue's cycler export: 0.1 s in pulses, 1 s at rest, one repeated stamp, no charge
    pulse: fitted in seconds, the charge map copied from the discharge fit, all said in notes."""
    rng = np.random.default_rng(11)
    for soc_pct in (30, 60):
        data = thevenin_log(rng)
        data = data[data[:, 0] < 74.999]  # rest, discharge pulse, relaxation: no charge pulse
        on = np.abs(data[:, 1]) > 5.0
        keep = (np.arange(len(data)) % np.where(on, 100, 1000)) == 0
        data = data[keep]
        data = np.insert(data, 40, data[40], axis=0)  # one repeated stamp
        write_log(tmp_path / f'hppc_soc{soc_pct:03d}.csv', data)
    res = fit_directory(tmp_path)
    assert res.soc.tolist() == [0.3, 0.6]
    assert any('DISCHARGE-ONLY' in n for n in res.notes)
    assert any('1 repeated time stamps' in n for n in res.notes)
    assert any('uneven sampling' in n for n in res.notes)
    r_s, r_p, tau = TRUTH['discharge']
    assert res['discharge'].r_s_ohm == pytest.approx([r_s, r_s], rel=0.05)
    assert res['discharge'].r_p_ohm == pytest.approx([r_p, r_p], rel=0.3)
    assert res['discharge'].tau_p_s == pytest.approx([tau, tau], rel=0.3)
    assert np.array_equal(res['charge'].r_s_ohm, res['discharge'].r_s_ohm)


def read_config_csv(path: Path) -> tuple[str, list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    rows = list(csv.reader(lines[1:]))
    return lines[0], rows[0], np.array(rows[1:], dtype=float)


def test_tool_reproduces_committed_battery_maps(tmp_path: Path) -> None:
    hppc_dir = HPPC_PACK
    spec = importlib.util.spec_from_file_location('fit_hppc', REPO / 'tools' / 'fit_hppc.py')
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.main([str(hppc_dir), str(tmp_path)]) == 0
    for name, columns in [
        ('battery_ocv.csv', ['soc', 'ocv_v']),
        ('battery_ecm.csv', ['soc', 'r_s_discharge_ohm', 'r_p_discharge_ohm',
                             'tau_p_discharge_s', 'r_s_charge_ohm', 'r_p_charge_ohm',
                             'tau_p_charge_s'])]:
        head, cols, committed = read_config_csv(REPO / 'config' / name)
        new_head, new_cols, fresh = read_config_csv(tmp_path / name)
        assert head.startswith('# provenance: ') and head == new_head
        assert cols == new_cols == columns
        assert committed[:, 0].tolist() == pytest.approx(np.arange(1, 11) / 10)
        np.testing.assert_allclose(fresh, committed, rtol=1e-3)  # solver jitter ~1e-5
    _, _, ecm = read_config_csv(REPO / 'config' / 'battery_ecm.csv')
    _, _, ocv = read_config_csv(REPO / 'config' / 'battery_ocv.csv')
    # data README: R_s 54-84 mOhm, R_p 14-59 mOhm, tau_p 10-27 s, OCV 65.9-84.0 V (roughly)
    assert 65.8 < ocv[:, 1].min() and ocv[:, 1].max() < 84.1
    assert np.all(np.diff(ocv[:, 1]) > 0)
    r_s, r_p, tau = ecm[:, [1, 4]], ecm[:, [2, 5]], ecm[:, [3, 6]]
    assert 0.050 < r_s.min() and r_s.max() < 0.090
    assert 0.012 < r_p.min() and r_p.max() < 0.065
    assert 8.0 < tau.min() and tau.max() < 30.0
