"""config battery.temperature_c and maps with a temperature_c column (params.battery_params)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import DEFAULT_CONFIG, battery_params, load_config

HEAD = ('temperature_c,soc,r_s_discharge_ohm,r_p_discharge_ohm,tau_p_discharge_s,'
        'r_s_charge_ohm,r_p_charge_ohm,tau_p_charge_s')


@pytest.fixture
def config(tmp_path: Path) -> Path:
    for f in DEFAULT_CONFIG.parent.iterdir():
        if f.suffix in ('.yaml', '.csv'):
            shutil.copy(f, tmp_path / f.name)
    (tmp_path / 'ocv_t.csv').write_text('temperature_c,soc,ocv_v\n'
                                        + ''.join(f'{t},{s},{v + dv}\n'
                                                  for t, dv in ((0, 0.0), (40, 1.0))
                                                  for s, v in ((0.0, 66.0), (1.0, 84.0))))
    (tmp_path / 'ecm_t.csv').write_text(HEAD + '\n' + ''.join(
        f'{t},{s},{r},0.03,15,{r},0.02,10\n' for t, r in ((0, 0.09), (40, 0.05))
        for s in (0.0, 1.0)))
    return tmp_path


def set_battery(path: Path, **values: object) -> Path:
    doc = yaml.safe_load((path / 'roam_air.yaml').read_text())
    doc['battery']['ros__parameters'].update(values)
    (path / 'roam_air.yaml').write_text(yaml.safe_dump(doc))
    return path / 'roam_air.yaml'


def test_default_config_has_one_temperature() -> None:
    p = battery_params(load_config())
    assert p.temperature_c == 25.0 and p.temperature_axis_c.size == 0


@pytest.mark.parametrize('temp, r_s, ocv_0', [(0.0, 0.09, 66.0), (20.0, 0.07, 66.5),
                                              (40.0, 0.05, 67.0), (60.0, 0.05, 67.0)])
def test_maps_interpolated_at_the_pack_temperature(config: Path, temp: float, r_s: float,
                                                   ocv_0: float) -> None:
    path = set_battery(config, ocv_map_file='ocv_t.csv', ecm_map_file='ecm_t.csv',
                       temperature_c=temp)
    p = battery_params(load_config(path))
    assert p.temperature_axis_c.tolist() == [0.0, 40.0]
    assert p.r_s_discharge_ohm == pytest.approx([r_s, r_s])
    assert p.ocv_v[0] == pytest.approx(ocv_0)


def test_temperature_axes_must_agree(config: Path) -> None:
    text = (config / 'ecm_t.csv').read_text().replace('\n40,', '\n30,')
    (config / 'ecm_t.csv').write_text(text)
    path = set_battery(config, ocv_map_file='ocv_t.csv', ecm_map_file='ecm_t.csv')
    with pytest.raises(DtwinError, match='ecm_t.csv: temperature_c values must match ocv_t.csv'):
        load_config(path)


def test_soc_axis_per_temperature_must_agree(config: Path) -> None:
    text = (config / 'ocv_t.csv').read_text().replace('40,1.0,', '40,0.9,')
    (config / 'ocv_t.csv').write_text(text)
    path = set_battery(config, ocv_map_file='ocv_t.csv', ecm_map_file='ecm_t.csv')
    with pytest.raises(DtwinError, match='soc column at temperature_c 40 must match'):
        load_config(path)


def test_fitted_leaf_fragment_lays_over_the_defaults(config: Path) -> None:
    """characterise hppc --out on the three Leaf temperatures: battery.yaml over roam_air.yaml."""
    from dtwin_ros.cli.main import main
    leaf = Path(__file__).resolve().parents[1] / 'data' / 'real' / 'nissan_leaf_cell'
    files = [str(leaf / f'NissanLeaf-cell-Low-Current-HPPC-{t}.csv.gz')
             for t in ('10C', '25C-2', '40C-1')]
    assert main(['characterise', 'hppc', *files, '--temperature-c', '10', '--temperature-c',
                 '25', '--temperature-c', '40', '--out', str(config)]) == 0
    frag = yaml.safe_load((config / 'battery.yaml').read_text())['battery']['ros__parameters']
    path = set_battery(config, **frag)
    p = battery_params(load_config(path))
    assert p.temperature_axis_c.tolist() == [10.0, 25.0, 40.0] and p.temperature_c == 25.0
    cold = battery_params(load_config(set_battery(config, temperature_c=10.0)))
    assert np.all(cold.r_s_discharge_ohm > p.r_s_discharge_ohm)
