"""A pack temperature in the config reaches the battery node and the fused engine: with maps at
two temperatures the node alone matches the kernel at that temperature, and a cold pack sags
more than a warm one in a full fused ride."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from dtwin_ros.engines.component import run_component
from dtwin_ros.engines.fused import run_fused
from dtwin_ros.models.battery import battery_step, terminal_voltage
from dtwin_ros.nodes.contract import f32
from dtwin_ros.params import DEFAULT_CONFIG, build_models, load_config, rates
from dtwin_ros.synthetic.demo_ride import synthetic_ride

R_SCALE = {0.0: 1.6, 40.0: 0.8}  # resistances at 0 and 40 C relative to the default maps


def two_temperature_config(tmp_path: Path, temperature_c: float) -> Path:
    for f in DEFAULT_CONFIG.parent.iterdir():
        if f.suffix in ('.yaml', '.csv'):
            shutil.copy(f, tmp_path / f.name)
    ocv = [ln for ln in (tmp_path / 'battery_ocv.csv').read_text().splitlines()
           if ln and not ln.startswith('#')]
    ecm = [ln for ln in (tmp_path / 'battery_ecm.csv').read_text().splitlines()
           if ln and not ln.startswith('#')]
    ocv_rows, ecm_rows = ['temperature_c,' + ocv[0]], ['temperature_c,' + ecm[0]]
    for t, scale in R_SCALE.items():
        ocv_rows += [f'{t:g},{row}' for row in ocv[1:]]
        for row in ecm[1:]:
            v = [float(x) for x in row.split(',')]
            for i in (1, 2, 4, 5):  # R_s, R_p per direction; tau_p unchanged
                v[i] *= scale
            ecm_rows.append(f'{t:g},' + ','.join(repr(x) for x in v))
    (tmp_path / 'ocv_t.csv').write_text('\n'.join(ocv_rows) + '\n')
    (tmp_path / 'ecm_t.csv').write_text('\n'.join(ecm_rows) + '\n')
    doc = yaml.safe_load((tmp_path / 'roam_air.yaml').read_text())
    doc['battery']['ros__parameters'].update(ocv_map_file='ocv_t.csv', ecm_map_file='ecm_t.csv',
                                             temperature_c=temperature_c)
    (tmp_path / 'roam_air.yaml').write_text(yaml.safe_dump(doc))
    return tmp_path / 'roam_air.yaml'


def test_battery_node_uses_the_pack_temperature(tmp_path: Path) -> None:
    config = load_config(two_temperature_config(tmp_path, 10.0))
    p = build_models(config).battery
    assert p.temperature_axis_c.tolist() == [0.0, 40.0] and p.temperature_c == 10.0
    time_s = np.arange(0.0, 1.0005, 0.02)
    current_a = np.full(time_s.size, 80.0)
    out = run_component('battery', config, {'current_a': current_a}, time_s, initial_soc=0.7)
    soc, v_p = 0.7, 0.0
    expected = [f32(terminal_voltage(p, soc, v_p, 0.0))]
    for _ in range(1, out['voltage_v'].size):
        v_t, soc, v_p = battery_step(p, soc, v_p, f32(80.0), 0.001)
        expected.append(f32(v_t))
    assert np.array_equal(out['voltage_v'], np.array(expected))


def test_cold_pack_sags_more_in_a_fused_ride(tmp_path: Path) -> None:
    sags = {}
    for t in (0.0, 40.0):
        d = tmp_path / f't{t:g}'
        d.mkdir()
        config = load_config(two_temperature_config(d, t))
        dt_s, spr = rates(config)
        sags[t] = run_fused(build_models(config), synthetic_ride(60.0), dt_s, spr)
    cold, warm = sags[0.0], sags[40.0]
    # the same ride: the cold pack's voltage sags lower and it draws more charge for it
    assert cold['battery_voltage_v'].min() < warm['battery_voltage_v'].min() - 3.0  # 70.3, 75.4 V
    assert cold['soc'][-1] < warm['soc'][-1]
    assert cold['motor_speed_rad_s'][-1] == pytest.approx(warm['motor_speed_rad_s'][-1], rel=0.05)
