"""dtwin_ros/vehicles: a spec sheet's twin reaches its stated top speed and peak power on a flat
full-throttle run (studies/metrics.py measures top speed); impossible sheets are refused."""

from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import DriveInputs
from dtwin_ros.params import SCHEMA, SHARED, build_models, load_config, rates, read_yaml
from dtwin_ros.studies.loading import fused_run
from dtwin_ros.studies.metrics import PERF_DURATION_S, performance_metrics, record_every
from dtwin_ros.vehicles.cells import cell_names, load_cell
from dtwin_ros.vehicles.spec import KINDS, VehicleSpec, design, write_design

SHEETS = {  # plausible spec sheets of each kind (gross mass: vehicle + rider)
    'motorcycle': VehicleSpec('motorcycle', 20, 45.0, 23.25, 8600.0, 85.0, 229.2,
                              gear_ratio=4.0),
    'scooter': VehicleSpec('scooter', 10, 12.8, 8.5, 600.0, 25.0, 90.0,
                           cell='panasonic_18650pf'),
    'ebike': VehicleSpec('ebike', 10, 12.5, 28.0, 250.0, 25.0, 100.0),
    'unicycle': VehicleSpec('unicycle', 16, 14.0, 16.0, 2000.0, 35.0, 95.0, cell='lfp_26650',
                            pack_parallel=6),
}


def _write(tmp_path: Path, sheet: VehicleSpec) -> Path:
    out = tmp_path / f'{sheet.kind}.yaml'
    write_design(design(sheet), out, 'test')
    return out


@pytest.mark.parametrize('kind', list(SHEETS))
def test_each_kind_reaches_its_top_speed_and_peak_power(tmp_path, kind):
    sheet = SHEETS[kind]
    config = load_config(_write(tmp_path, sheet))  # loads alone: the file is complete
    perf = performance_metrics(config)
    assert perf['top_speed_kmh'] == pytest.approx(sheet.top_speed_kmh, rel=0.05)
    assert abs(perf['top_speed_drift_kmh']) < 0.05 * sheet.top_speed_kmh
    dt_s, spr = rates(config)
    n = int(round(PERF_DURATION_S / (dt_s * spr)))
    soc0 = config.node('battery')['initial_soc']
    drive = DriveInputs(np.ones(n), np.zeros(n), np.zeros(n), np.zeros(n), soc0, name='wot')
    result = fused_run(build_models(config), config, drive, record_every(config))
    shaft_w = result['motor_torque_nm'] * result['motor_speed_rad_s']
    assert shaft_w.max() == pytest.approx(sheet.motor_peak_power_w, rel=0.05)
    # the pack stays inside its own limits on the way
    assert result['battery_voltage_v'].min() > config.node('battery')['cutoff_voltage_v']
    assert (result['battery_current_a'].max()
            <= 1.02 * config.node('controller')['bus_current_upper_a'])


def test_file_has_every_parameter_with_a_source(tmp_path):
    out = _write(tmp_path, SHEETS['unicycle'])
    raw = read_yaml(out, 'parameter file')
    for node, specs in SCHEMA.items():
        assert set(raw[node]['ros__parameters']) == set(specs), node
    assert set(raw['/**']['ros__parameters']) == set(SHARED)
    lines = [ln for ln in out.read_text().splitlines() if ln.startswith('    ')]
    assert lines and all('  # ' in ln and ln.split('  # ', 1)[1].strip() for ln in lines)
    for suffix in ('ocv', 'ecm', 'propulsion', 'regen', 'inverter'):
        assert (tmp_path / f'unicycle_{suffix}.csv').read_text().startswith('# provenance: ')


def test_pack_and_motor_follow_the_sheet(tmp_path):
    sheet = SHEETS['unicycle']
    config = load_config(_write(tmp_path, sheet))
    models = build_models(config)
    cell = load_cell('lfp_26650')
    assert models.battery.ocv_v == pytest.approx(16 * cell.ocv_v, rel=1e-5)
    assert models.battery.r_s_discharge_ohm == pytest.approx(cell.r_s_ohm * 16 / 6, rel=1e-5)
    assert config.node('battery')['capacity_ah'] == sheet.capacity_ah
    m = config.node('motor')
    assert m['sprocket_ratio'] == 1.0 and m['l_d_h'] == m['l_q_h']  # hub motor, surface magnets
    assert config.node('vehicle')['wheel_radius_m'] == pytest.approx(16 * 0.0254 / 2)
    # peak torque at the corner needs i_s,max: T = 1.5 P lambda i (eq. 37 with L_d = L_q)
    c = config.node('controller')
    t_peak = 1.5 * c['pole_pairs'] * c['lambda_pm_wb'] * c['stator_current_max_a']
    assert models.controller.prop_torque_nm.max() == pytest.approx(t_peak, rel=1e-4)


def test_impossible_sheets_are_refused():
    with pytest.raises(DtwinError, match='cannot hold --top-speed-kmh 60'):
        design(VehicleSpec('ebike', 10, 12.5, 28.0, 250.0, 60.0, 100.0))
    with pytest.raises(DtwinError, match='the pack cannot deliver'):
        design(VehicleSpec('motorcycle', 3, 2.5, 17.0, 20000.0, 100.0, 200.0,
                           cell='lfp_26650'))
    with pytest.raises(DtwinError, match='unknown cell'):
        design(VehicleSpec('ebike', 10, 12.5, 28.0, 250.0, 25.0, 100.0, cell='nope'))
    with pytest.raises(DtwinError, match='--mass-kg'):
        design(VehicleSpec('ebike', 10, 12.5, 28.0, 250.0, 25.0, -1.0))


def test_catalogue_cells_load_and_kinds_are_sane():
    assert {'lg_m50', 'panasonic_18650pf', 'nissan_leaf_lmo', 'lfp_26650'} <= set(cell_names())
    for name in cell_names():
        cell = load_cell(name)
        assert cell.v_min_v < cell.ocv_v[0] + 0.5 and cell.ocv_v[-1] <= cell.v_max_v + 0.05
        assert cell.ocv_source
    for kind in KINDS.values():
        assert 0.2 < kind.drag_coefficient * kind.frontal_area_m2 < 1.0
        assert 0.003 < kind.rolling_resistance < 0.03
