"""HPPC from continuous cycler tests: the real Nissan Leaf cell (Bitrode exports) and synthetic
Thevenin truth with uneven sampling, repeated stamps, several currents and no charge pulses.

Real data: data/real/nissan_leaf_cell (Oak Ridge National Laboratory, Wiggins, Allu,
Wang, "Nissan Leaf cell data", doi:10.5281/zenodo.2580327, MIT licence; see the README there).
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from dtwin_ros.characterisation.cycler import read_cycler_csv
from dtwin_ros.characterisation.hppc_continuous import (
    ContinuousResult,
    Options,
    fit_continuous,
)
from dtwin_ros.cli.main import main
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import BatteryParams, battery_step

REPO = Path(__file__).resolve().parents[2]
LEAF = {10.0: 'NissanLeaf-cell-Low-Current-HPPC-10C.csv.gz',
        25.0: 'NissanLeaf-cell-Low-Current-HPPC-25C-2.csv.gz',
        40.0: 'NissanLeaf-cell-Low-Current-HPPC-40C-1.csv.gz'}
DIRECTIONS = ('discharge', 'charge')


def leaf_dir() -> Path:
    return REPO / 'data' / 'real' / 'nissan_leaf_cell'


@pytest.fixture(scope='module')
def leaf() -> dict[float, ContinuousResult]:
    return {t: fit_continuous(read_cycler_csv(leaf_dir() / name)) for t, name in LEAF.items()}


def r_s_at(res: ContinuousResult, soc: float, direction: str = 'discharge') -> float:
    return float(np.interp(soc, res.result.soc, res.result.ecm[direction].r_s_ohm))


def test_leaf_all_temperatures_fitted(leaf: dict[float, ContinuousResult]) -> None:
    for temp, res in leaf.items():
        # 10 % SoC steps from full to the 3.0 V cut-off; 33.1 Ah nominal, about 30.5 Ah measured
        assert len(res.steps) == 10, temp
        assert 29.0 < res.capacity_ah < 32.0
        assert res.result.soc[-1] == pytest.approx(1.0)
        assert np.all(np.diff(res.result.ocv_v) > 0)
        assert 3.4 < res.result.ocv_v[0] and res.result.ocv_v[-1] < 4.21
        assert not res.charge_from_discharge
        for s in res.steps:
            assert [f.direction for f in s.fits] == ['discharge', 'charge']
            assert s.fits[0].current_a == pytest.approx(30.0, abs=0.1)  # Bitrode -30 A
            assert np.isfinite(s.rms_v) and s.rms_v < 2.5e-3  # every step's residual reported
        for d in DIRECTIONS:  # cell level: 1-4 mOhm
            assert np.all((res.result.ecm[d].r_s_ohm > 1e-3) & (res.result.ecm[d].r_s_ohm < 4e-3))


def test_leaf_headerless_file_gets_the_bitrode_layout() -> None:
    if not leaf_dir().is_dir():
        pytest.fail(f'real data not found at {leaf_dir()}')
    log = read_cycler_csv(leaf_dir() / LEAF[10.0])
    assert any('no header row: applied the Bitrode layout' in n for n in log.notes)
    assert any('discharge-negative' in n for n in log.notes)
    assert any('uneven sampling' in n for n in log.notes)


def test_leaf_series_resistance_falls_with_temperature(leaf: dict[float, ContinuousResult]
                                                       ) -> None:
    at_50 = [r_s_at(leaf[t], 0.5) for t in sorted(leaf)]
    assert at_50[0] > at_50[1] > at_50[2]
    # 10 C is far above 25 C (measured 2.74 vs 1.65 mOhm); 40 C a little below 25 C
    assert at_50[0] > 1.4 * at_50[1]
    mid = np.linspace(0.2, 0.9, 8)
    means = [np.mean([r_s_at(leaf[t], s) for s in mid]) for t in sorted(leaf)]
    assert means[0] > means[1] > means[2]


def test_leaf_25c_fit_reproduces_its_own_pulses(leaf: dict[float, ContinuousResult]) -> None:
    """The fitted maps in the twin's own kernel (battery_step, eq. 1/30/47) replayed over the
    SoC steps of the 25 C test whose pulses stay inside the map (all but the lowest, where the
    twin holds V_oc at the lowest rest point): RMS < 2 mV (measured 1.4 mV; worst the 17 % step,
    3.6 mV, which interpolates R_p towards the lowest step's), median step < 1 mV (measured
    0.73 mV); the fit's own residual over all ten steps < 1 mV (measured 0.75 mV). The cycler's
    10 mA rest current is set to 0: the twin picks charge parameters for any I < 0."""
    res = leaf[25.0]
    r = res.result
    p = BatteryParams(res.capacity_ah, r.soc, r.ocv_v,
                      *(getattr(r.ecm[d], k) for d in DIRECTIONS
                        for k in ('r_s_ohm', 'r_p_ohm', 'tau_p_s')))
    log = read_cycler_csv(leaf_dir() / LEAF[25.0])
    current = np.where(np.abs(log.current_a) < 0.6, 0.0, log.current_a)
    errors = []
    for s in res.steps[1:]:
        soc, v_p, err = s.soc, 0.0, []
        for i in range(s.rest_end + 1, s.stop):
            v_t, soc, v_p = battery_step(p, soc, v_p, current[i],
                                         log.time_s[i] - log.time_s[i - 1])
            err.append(v_t - log.voltage_v[i])
        errors.append(np.array(err))
    step_rms = [np.sqrt(np.mean(e ** 2)) for e in errors]
    assert np.sqrt(np.mean(np.concatenate(errors) ** 2)) < 2.0e-3
    assert np.median(step_rms) < 1.0e-3
    assert np.sqrt(np.mean([s.rms_v ** 2 for s in res.steps])) < 1.0e-3


def test_leaf_cli_three_temperatures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    if not leaf_dir().is_dir():
        pytest.fail(f'real data not found at {leaf_dir()}')
    argv = ['characterise', 'hppc', *(str(leaf_dir() / n) for n in LEAF.values())]
    for t in LEAF:
        argv += ['--temperature-c', f'{t:g}']
    out = tmp_path / 'out'
    assert main([*argv, '--out', str(out), '--json']) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert [t['temperature_c'] for t in doc['tests']] == [10.0, 25.0, 40.0]
    for test in doc['tests']:
        assert len(test['steps']) == 10 and 0 < test['rms_mv'] < 1.5
        assert all('rms_mv' in s and 'fit_s' in s for s in test['steps'])
    assert 'R_s against current' in captured.err and 'RMS voltage residual' in captured.err
    for t in ('10C', '25C', '40C'):
        frag = yaml.safe_load((out / f'battery_{t}.yaml').read_text())
        params = frag['battery']['ros__parameters']
        assert params['ocv_map_file'] == f'battery_ocv_{t}.csv'
        assert 29.0 < params['capacity_ah'] < 32.0
        ecm = (out / f'battery_ecm_{t}.csv').read_text()
        assert ecm.startswith('# provenance: ') and LEAF[float(t[:2])] in ecm.splitlines()[0]
    assert (out / 'hppc_fit.png').stat().st_size > 0


# --- synthetic continuous tests: exact Thevenin truth (eq. 1, eq. 30, eq. 47 per interval) ---
TRUTH = {'discharge': (2.0e-3, 1.5e-3, 20.0), 'charge': (1.8e-3, 1.0e-3, 10.0)}
CAPACITY_AH = 10.0


def ocv(soc: np.ndarray) -> np.ndarray:
    return 3.5 + 0.6 * soc


def synthetic_test(rng: np.random.Generator, charge: bool = True, currents=(30.0, 60.0),
                   steps: int = 4, step_rest_s: float = 900.0, pulse_s: float = 10.0,
                   repeats: int = 3) -> np.ndarray:
    """Rows time_s, current_a (+ discharge), voltage_v: per SoC step a rest, discharge pulses at
    each current with 60 s rests, a charge pulse, then 1 Ah at 10 A. Pulses logged at 0.1 s, rests
    at 0.5-5 s (uneven); `repeats` rows logged twice (repeated stamps)."""
    plan: list[tuple[float, float, float]] = []  # (duration_s, current_a, dt_s)
    for k in range(steps):
        plan.append((600.0 if k == 0 else step_rest_s, 0.0, -1.0))
        for i_a in currents:
            plan += [(pulse_s, i_a, 0.1), (60.0, 0.0, -1.0)]
        if charge:
            plan += [(pulse_s, -i_a / 2, 0.1), (60.0, 0.0, -1.0)]
        plan.append((360.0, 10.0, 1.0))
    plan.append((900.0, 0.0, -1.0))
    t, rows, soc, v_p = 0.0, [], 1.0, 0.0
    params = TRUTH['discharge']
    for duration, i_a, dt in plan:
        if i_a:
            params = TRUTH['discharge' if i_a > 0 else 'charge']
        end = t + duration
        while t < end - 1e-9:
            step = dt if dt > 0 else float(rng.uniform(0.5, 5.0))
            step = min(step, end - t)
            t += step
            r_s, r_p, tau = params
            a = np.exp(-step / tau)
            v_p = a * v_p + (1 - a) * r_p * i_a
            soc -= i_a * step / (CAPACITY_AH * 3600)
            rows.append((t, i_a, float(ocv(soc)) - i_a * r_s - v_p))
    data = np.array(rows)
    data[:, 2] += rng.normal(0, 2e-4, len(data))
    dup = rng.choice(len(data), repeats, replace=False)
    return data[np.sort(np.concatenate([np.arange(len(data)), dup]))]


def write_vendor(path: Path, data: np.ndarray) -> Path:
    """A vendor-style export: their names, mA, discharge negative."""
    with gzip.open(path, 'wt') as fh:
        fh.write('Test Time,Amps(mA),Volts\n')
        for t, i, v in data:
            fh.write(f'{t:.3f},{-1000 * i:.1f},{v:.5f}\n')
    return path


VENDOR = {'map': {'Test Time': 'time_s', 'Amps(mA)': 'current_a', 'Volts': 'voltage_v'},
          'current_unit': 'mA'}


def test_synthetic_uneven_repeats_several_currents(tmp_path: Path) -> None:
    path = write_vendor(tmp_path / 'test.csv.gz', synthetic_test(np.random.default_rng(1)))
    log = read_cycler_csv(path, VENDOR['map'], current_unit='mA')
    assert any('3 repeated time stamps' in n for n in log.notes)
    assert any('uneven sampling' in n for n in log.notes)
    assert any('discharge-negative' in n for n in log.notes)
    res = fit_continuous(log, Options(capacity_ah=CAPACITY_AH))
    assert len(res.steps) == 4
    per_step = (1.0 + (30 + 60 - 30) * 10 / 3600) / CAPACITY_AH  # 1 Ah move + pulses
    assert res.result.soc == pytest.approx([1 - k * per_step for k in (3, 2, 1, 0)], abs=1e-3)
    assert res.result.ocv_v == pytest.approx(ocv(res.result.soc), abs=1e-3)
    for s in res.steps:
        assert [round(f.current_a) for f in s.fits] == [30, 60, -30]
        assert s.rms_v < 5e-4
    for f in res.result.pulses:  # every pulse, at each current, recovers the truth
        r_s, r_p, tau = TRUTH[f.direction]
        assert f.r_s_ohm == pytest.approx(r_s, rel=0.03)
        assert f.r_p_ohm == pytest.approx(r_p, rel=0.15)
        assert f.tau_p_s == pytest.approx(tau, rel=0.25)


def test_synthetic_discharge_only(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_vendor(tmp_path / 'dis.csv.gz',
                        synthetic_test(np.random.default_rng(2), charge=False, currents=(40.0,)))
    argv = ['characterise', 'hppc', str(path), '--current-unit', 'mA', '--capacity-ah', '10',
            '--out', str(tmp_path / 'o')]
    for theirs, ours in VENDOR['map'].items():
        argv += ['--map', f'{theirs}={ours}']
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert 'DISCHARGE-ONLY test: the charge map is a copy of the discharge fit' in text
    ecm = np.loadtxt(tmp_path / 'o' / 'battery_ecm.csv', delimiter=',', skiprows=2)
    assert np.array_equal(ecm[:, 1:4], ecm[:, 4:7])
    assert ecm[:, 1] == pytest.approx(TRUTH['discharge'][0], rel=0.03)
    frag = yaml.safe_load((tmp_path / 'o' / 'battery.yaml').read_text())
    assert frag['battery']['ros__parameters']['capacity_ah'] == 10.0


def test_missing_column_names_the_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    path = write_vendor(tmp_path / 'v.csv.gz', synthetic_test(np.random.default_rng(3), steps=2))
    assert main(['characterise', 'hppc', str(path), '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err
    assert "missing column 'time_s'" in err and '--map THEIRS=time_s' in err
    assert err.count('\n') == 1 and not (tmp_path / 'o').exists()


@pytest.mark.parametrize('defect, message', [
    ('no_rest', 'follows only 0.0 s of rest'),
    ('short', 'too short to fit'),
])
def test_bad_tests_one_line_nothing_written(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            defect: str, message: str) -> None:
    rng = np.random.default_rng(4)
    if defect == 'no_rest':  # the second step's pulse right after the 10 A move: no OCV rest
        data = synthetic_test(rng, steps=2, step_rest_s=0.0, repeats=0)
    else:
        data = synthetic_test(rng, steps=2, pulse_s=1.0, repeats=0)
    path = write_vendor(tmp_path / f'{defect}.csv.gz', data)
    argv = ['characterise', 'hppc', str(path), '--current-unit', 'mA', '--capacity-ah', '10',
            '--out', str(tmp_path / 'o')]
    for theirs, ours in VENDOR['map'].items():
        argv += ['--map', f'{theirs}={ours}']
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error: ') and message in err and path.name in err
    assert err.count('\n') == 1 and not (tmp_path / 'o').exists()


def test_pulse_too_short_api(tmp_path: Path) -> None:
    data = synthetic_test(np.random.default_rng(5), steps=2, pulse_s=1.0, repeats=0)
    log = read_cycler_csv(write_vendor(tmp_path / 's.csv.gz', data), VENDOR['map'],
                          current_unit='mA')
    with pytest.raises(DtwinError, match=r'lasts 1\.00 s .* too short to fit'):
        fit_continuous(log, Options(capacity_ah=CAPACITY_AH))
    # with a shorter minimum the same pulses fit
    assert len(fit_continuous(log, Options(capacity_ah=CAPACITY_AH, min_pulse_s=0.5)).steps) == 2


def test_headerless_unknown_layout_asks_for_columns(tmp_path: Path) -> None:
    path = tmp_path / 'raw.csv'
    path.write_text('0,0,3.9\n1,0,3.9\n2,5,3.8\n')
    with pytest.raises(DtwinError, match='no header row and 3 columns.*--columns'):
        read_cycler_csv(path)
    log = read_cycler_csv(path, columns=['time_s', 'current_a', 'voltage_v'],
                          current_sign='discharge-positive')
    assert log.current_a.tolist() == [0, 0, 5]


def test_one_soc_directory_is_refused(tmp_path: Path) -> None:
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_hppc import thevenin_log, write_log

    from dtwin_ros.characterisation.hppc import fit_directory
    write_log(tmp_path / 'hppc_soc050.csv', thevenin_log(np.random.default_rng(6)))
    with pytest.raises(DtwinError, match=r'one SoC only \(50 %\).*>= 2 SoC points'):
        fit_directory(tmp_path)


def test_folder_with_one_continuous_test_is_fine(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / 'one'
    folder.mkdir()
    path = write_vendor(folder / 'test.csv.gz', synthetic_test(np.random.default_rng(7), steps=2))
    argv = ['characterise', 'hppc', str(folder), '--current-unit', 'mA', '--capacity-ah', '10',
            '--json']
    for theirs, ours in VENDOR['map'].items():
        argv += ['--map', f'{theirs}={ours}']
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['file'] == str(path) and len(doc['soc']) == 2


def test_continuous_test_with_one_soc_step_is_refused(tmp_path: Path) -> None:
    data = synthetic_test(np.random.default_rng(8), steps=1)
    log = read_cycler_csv(write_vendor(tmp_path / 'one.csv.gz', data), VENDOR['map'],
                          current_unit='mA')
    with pytest.raises(DtwinError, match='one SoC step only .* >= 2 SoC points'):
        fit_continuous(log, Options(capacity_ah=CAPACITY_AH))


def test_out_of_order_rows_are_sorted_and_counted(tmp_path: Path) -> None:
    path = tmp_path / 'shuffled.csv'
    path.write_text('time_s,current_a,voltage_v\n0,0,3.9\n2,5,3.8\n1,0,3.9\n3,5,3.8\n3,5,3.79\n')
    log = read_cycler_csv(path, current_sign='discharge-positive')
    assert log.time_s.tolist() == [0, 1, 2, 3] and log.voltage_v[-1] == 3.79
    assert any('1 out-of-order time stamps: rows sorted' in n for n in log.notes)
    assert any('1 repeated time stamps: kept the last row' in n for n in log.notes)
