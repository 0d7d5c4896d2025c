"""Characterise -> config -> replay: parameters fitted from twin-made test data, written into a
copy of config/roam_air.yaml, make the twin reproduce the truth run; the defaults do not.

Known bias (not hidden here): the twin evaluates the road load at the rider rate (1 Hz, as the
paper's vehicle block) from the speed at the start of each period, so a coast-down of the twin
decelerates a little faster than eq. 52 with the true C_d predicts and the continuous-time fit
returns C_d ~4 % high (0.4 % at a 10 Hz rider rate). Replaying the fitted C_d adds that excess
again; from 60 km/h this stays well inside the 0.5 km/h RMS asked for.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from twin_runs import BRAKING_RIDE, BRAKING_START_KMH, drive, write_bag

from dtwin_ros.cli.main import main
from dtwin_ros.models.run import RunResult
from dtwin_ros.params import DEFAULT_CONFIG, TwinConfig, load_config

COAST_S = 70
COAST_START_KMH = 60.0
TRUE_VEHICLE = {'drag_coefficient': 0.55, 'rolling_resistance_coefficient': 0.016}  # vs 0.68, 0.01
TRUE_REGEN_NM = -21.0  # vs -17 N m
TRUE_CONTROLLER = {'soc_threshold': 0.90, 'regen_min_speed_kmh': 15.0}  # vs 0.95, 10 km/h


def config_copy(directory: Path, fragments: list[Path] = (), files: list[Path] = (),
                values: dict[str, dict] | None = None) -> TwinConfig:
    """config/ copied to `directory`, with YAML fragments (and their map files) merged in."""
    shutil.copytree(DEFAULT_CONFIG.parent, directory)
    raw = yaml.safe_load((directory / DEFAULT_CONFIG.name).read_text())
    for fragment in fragments:
        for node, block in yaml.safe_load(fragment.read_text()).items():
            raw[node]['ros__parameters'].update(block['ros__parameters'])
    for node, block in (values or {}).items():
        raw[node]['ros__parameters'].update(block)
    for path in files:
        shutil.copy(path, directory / path.name)
    (directory / DEFAULT_CONFIG.name).write_text(yaml.safe_dump(raw))
    return load_config(directory / DEFAULT_CONFIG.name)


def characterise(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    assert main(['characterise', *argv, '--json']) == 0
    return json.loads(capsys.readouterr().out)


def rms_kmh(a: RunResult, b: RunResult) -> float:
    return float(np.sqrt(np.mean((3.6 * (a['vehicle_speed_mps'] - b['vehicle_speed_mps'])) ** 2)))


def coast(config: TwinConfig, headwind_mps: float = 0.0) -> RunResult:
    return drive(config, [(0, 0, COAST_S)], 0.7, COAST_START_KMH, headwind_mps=headwind_mps)


def test_coastdown_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    truth = load_config().with_overrides({'vehicle': TRUE_VEHICLE})
    rng = np.random.default_rng(11)
    paths = []
    for k, wind_mps in enumerate((0.5, -0.5, 0.5, -0.5)):  # both directions
        run = coast(truth, wind_mps)
        keep = slice(None, None, 5)  # 10 Hz, speed sensor noise 0.05 m/s
        t_s = run['time_s'][keep]
        v = np.maximum(run['vehicle_speed_mps'][keep] + rng.normal(0, 0.05, t_s.size), 0.0)
        paths.append(tmp_path / f'coast{k}.csv')
        np.savetxt(paths[-1], np.column_stack([t_s, v]), delimiter=',',
                   header='time_s,speed_mps', comments='')
    out = tmp_path / 'fit'
    res = characterise(capsys, ['coastdown', *map(str, paths), '--out', str(out)])
    assert res['cd'] == pytest.approx(TRUE_VEHICLE['drag_coefficient'], rel=0.06)
    assert res['crr'] == pytest.approx(TRUE_VEHICLE['rolling_resistance_coefficient'], rel=0.05)
    fitted = config_copy(tmp_path / 'config', [out / 'vehicle.yaml'])
    assert fitted.node('vehicle')['drag_coefficient'] == pytest.approx(res['cd'], rel=1e-6)
    reference = coast(truth)
    fitted_rms, default_rms = rms_kmh(coast(fitted), reference), rms_kmh(coast(load_config()),
                                                                          reference)
    print(f'coast-down: C_d {res["cd"]:.4f}, C_rr {res["crr"]:.5f}; replay RMS fitted '
          f'{fitted_rms:.3f}, default {default_rms:.3f} km/h')
    assert fitted_rms < 0.5
    assert default_rms > 1.0 and default_rms > 3 * fitted_rms


@pytest.mark.slow
def test_regen_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    envelope = tmp_path / 'truth_envelope.csv'
    envelope.write_text(f'# provenance: test truth\nspeed_rpm,torque_nm\n0,{TRUE_REGEN_NM}\n'
                        f'6000,{TRUE_REGEN_NM}\n')
    truth = config_copy(tmp_path / 'truth', files=[envelope], values={
        'controller': {**TRUE_CONTROLLER, 'regen_envelope_file': envelope.name}})
    rng = np.random.default_rng(5)
    bags = [write_bag(tmp_path / f'bag{round(100 * soc)}', truth, BRAKING_RIDE, soc, start_kmh,
                      rng)  # start speeds vary where the 1 Hz speed checks fall (Algorithm 1)
            for soc, start_kmh in ((0.70, 58.0), (0.85, 55.0), (0.88, 52.0), (0.92, 58.0))]
    out = tmp_path / 'fit'
    res = characterise(capsys, ['regen', *map(str, bags), '--out', str(out)])
    assert res['torque_nm'] == pytest.approx([TRUE_REGEN_NM] * len(res['torque_nm']), rel=0.05)
    low_kmh, high_kmh = res['min_speed_bracket_kmh']  # width: how the 1 Hz checks fell
    assert low_kmh < TRUE_CONTROLLER['regen_min_speed_kmh'] <= high_kmh
    assert res['min_speed_kmh'] == pytest.approx(TRUE_CONTROLLER['regen_min_speed_kmh'], abs=1.5)
    low, high = res['soc_threshold_bracket_pct']
    assert low < 100 * TRUE_CONTROLLER['soc_threshold'] <= high
    fitted = config_copy(tmp_path / 'config', [out / 'controller_regen.yaml'],
                         [out / 'torque_envelope_regen.csv'])
    for soc in (0.70, 0.92):  # regenerating, and above the true threshold
        reference = drive(truth, BRAKING_RIDE, soc, BRAKING_START_KMH)
        fitted_rms = rms_kmh(drive(fitted, BRAKING_RIDE, soc, BRAKING_START_KMH), reference)
        default_rms = rms_kmh(drive(load_config(), BRAKING_RIDE, soc, BRAKING_START_KMH),
                              reference)
        print(f'regen replay SoC {soc}: RMS fitted {fitted_rms:.3f}, default {default_rms:.3f}')
        assert fitted_rms < 0.5, soc
        assert default_rms > 1.0 and default_rms > 3 * fitted_rms, soc
