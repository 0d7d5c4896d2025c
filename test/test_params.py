"""Parameter file and map validation: every problem is one error naming the file and key."""

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import DEFAULT_CONFIG, build_models, config_layers, load_config, rates


@pytest.fixture
def config_dir(tmp_path: Path) -> Path:
    for f in DEFAULT_CONFIG.parent.iterdir():
        if f.suffix in ('.yaml', '.csv'):
            shutil.copy(f, tmp_path / f.name)
    return tmp_path


def edit_yaml(path: Path, node: str, key: str, value) -> None:
    doc = yaml.safe_load(path.read_text())
    if value is None:
        del doc[node]['ros__parameters'][key]
    else:
        doc[node]['ros__parameters'][key] = value
    path.write_text(yaml.safe_dump(doc))


def test_default_config_loads_with_provenance_on_every_value():
    config = load_config()
    assert rates(config) == (0.001, 1000)
    models = build_models(config)
    assert models.motor.inertia_kgm2 == pytest.approx(229.2 * (0.2953 / 4) ** 2 + 0.03)
    for line in DEFAULT_CONFIG.read_text().splitlines():
        if ':' in line and not line.strip().startswith('#') and 'ros__parameters' not in line \
                and not line.rstrip().endswith(':'):
            assert '#' in line, f'no provenance comment: {line}'


@pytest.mark.parametrize('node,key,value,message', [
    ('motor', 'r_s_ohm', -0.1, 'motor.r_s_ohm: must be > 0'),
    ('battery', 'initial_soc', 1.5, 'battery.initial_soc: must be within 0-1'),
    ('vehicle', 'drag_coefficient', 'high', 'vehicle.drag_coefficient: expected a number'),
    ('controller', 'bogus_gain', 1.0, 'controller.bogus_gain: unknown parameter'),
    ('motor', 'pole_pairs', None, 'motor.pole_pairs: missing parameter'),
    ('motor', 'l_d_h', float('nan'), 'motor.l_d_h: must be finite'),
])
def test_bad_parameters_are_named(config_dir, node, key, value, message):
    path = config_dir / 'roam_air.yaml'
    edit_yaml(path, node, key, value)
    with pytest.raises(DtwinError, match=message) as info:
        load_config(path)
    assert str(path) in str(info.value) and '\n' not in str(info.value)


def test_non_monotonic_axis_in_a_map_is_named(config_dir):
    path = config_dir / 'battery_ocv.csv'
    lines = path.read_text().splitlines()
    i = next(n for n, ln in enumerate(lines) if ln.startswith('0.30'))
    lines[i], lines[i + 1] = lines[i + 1], lines[i]
    path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(DtwinError, match=r'battery_ocv.csv: column soc: axis must be strictly'):
        load_config(config_dir / 'roam_air.yaml')


def set_cell(path: Path, row_prefix: str, column: int, value: str) -> None:
    lines = path.read_text().splitlines()
    i = next(n for n, ln in enumerate(lines) if ln.startswith(row_prefix))
    cells = lines[i].split(',')
    cells[column] = value
    lines[i] = ','.join(cells)
    path.write_text('\n'.join(lines) + '\n')


def test_nan_and_negative_resistance_in_ecm_map_are_named(config_dir):
    path = config_dir / 'battery_ecm.csv'
    set_cell(path, '0.50', 1, 'nan')
    with pytest.raises(DtwinError, match=r'battery_ecm.csv: column r_s_discharge_ohm: NaN'):
        load_config(config_dir / 'roam_air.yaml')
    set_cell(path, '0.50', 1, '-0.05')
    with pytest.raises(DtwinError, match=r'r_s_discharge_ohm: values must be > 0'):
        load_config(config_dir / 'roam_air.yaml')


def test_missing_map_file_and_bad_yaml(config_dir):
    (config_dir / 'inverter_efficiency.csv').unlink()
    with pytest.raises(DtwinError, match='inverter_efficiency.csv: map file not found'):
        load_config(config_dir / 'roam_air.yaml')
    (config_dir / 'roam_air.yaml').write_text('battery: [unclosed')
    with pytest.raises(DtwinError, match='not valid YAML'):
        load_config(config_dir / 'roam_air.yaml')


def test_overrides_are_validated_too():
    config = load_config()
    heavier = config.with_overrides({'*': {'gross_mass_kg': 313.2}})
    assert build_models(heavier).vehicle.mass_kg == 313.2
    assert build_models(heavier).motor.inertia_kgm2 > build_models(config).motor.inertia_kgm2
    with pytest.raises(DtwinError, match='vehicle.frontal_area_m2: must be > 0'):
        config.with_overrides({'vehicle': {'frontal_area_m2': 0.0}})


def test_layers_override_key_by_key_and_a_fragment_alone_layers_over_defaults(tmp_path):
    fragment = tmp_path / 'fitted' / 'battery.yaml'
    fragment.parent.mkdir()
    fragment.write_text('battery:\n  ros__parameters:\n    capacity_ah: 40.0\n'
                        '/**:\n  ros__parameters:\n    gross_mass_kg: 300.0\n')
    with pytest.raises(DtwinError, match=r'battery.yaml: battery.fast_rate_hz: missing'):
        load_config(fragment)  # alone it is not a whole parameter set
    config = load_config(*config_layers([fragment]))
    assert config.node('battery')['capacity_ah'] == 40.0
    assert config.node('battery')['initial_soc'] == 0.8  # from the defaults
    assert all(config.node(n)['gross_mass_kg'] == 300.0 for n in ('motor', 'vehicle'))
    assert config.layers == (DEFAULT_CONFIG, fragment)
    later = tmp_path / 'later.yaml'
    later.write_text('battery:\n  ros__parameters:\n    capacity_ah: 41.0\n')
    assert load_config(*config_layers([fragment, later])).node('battery')['capacity_ah'] == 41.0
    assert load_config(*config_layers([later, fragment])).node('battery')['capacity_ah'] == 40.0


def test_map_files_resolve_from_the_file_that_names_them(tmp_path):
    # a copied roam_air.yaml without its maps finds the bundled ones (an earlier layer)
    copy = tmp_path / 'copy' / 'roam_air.yaml'
    copy.parent.mkdir()
    shutil.copy(DEFAULT_CONFIG, copy)
    config = load_config(*config_layers([copy]))
    assert config.map_path('battery', 'ocv_map_file') == DEFAULT_CONFIG.parent / 'battery_ocv.csv'
    # a fragment naming its own fitted map finds it next to itself, not next to the defaults
    fitted = tmp_path / 'fitted'
    fitted.mkdir()
    ocv = (DEFAULT_CONFIG.parent / 'battery_ocv.csv').read_text().splitlines()
    shifted = [ln if not ln[:1].isdigit() else
               f'{ln.split(",")[0]},{float(ln.split(",")[1]) + 1.0}' for ln in ocv]
    (fitted / 'battery_ocv.csv').write_text('\n'.join(shifted) + '\n')
    (fitted / 'battery.yaml').write_text('battery:\n  ros__parameters:\n'
                                         '    ocv_map_file: battery_ocv.csv\n')
    layered = load_config(*config_layers([copy, fitted / 'battery.yaml']))
    assert layered.map_path('battery', 'ocv_map_file') == fitted / 'battery_ocv.csv'
    base, moved = build_models(config).battery, build_models(layered).battery
    assert np.allclose(moved.ocv_v, base.ocv_v + 1.0)
    # the ECM map is still the bundled one, named by the copy
    assert layered.map_path('battery', 'ecm_map_file') == DEFAULT_CONFIG.parent / 'battery_ecm.csv'
    (fitted / 'battery.yaml').write_text('battery:\n  ros__parameters:\n'
                                         '    ocv_map_file: nowhere.csv\n')
    with pytest.raises(DtwinError, match=r'fitted/nowhere.csv: map file not found'):
        load_config(*config_layers([fitted / 'battery.yaml']))


def test_a_bad_value_in_a_later_layer_names_that_file(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('motor:\n  ros__parameters:\n    r_s_ohm: -1.0\n')
    with pytest.raises(DtwinError, match=r'bad.yaml: motor.r_s_ohm: must be > 0'):
        load_config(*config_layers([bad]))


def test_ecm_resistance_scale_multiplies_r_s_and_r_p_only(config_dir):
    base = build_models(load_config()).battery
    scaled = build_models(load_config().with_overrides(
        {'battery': {'ecm_resistance_scale': 1.5}})).battery
    for name in ('r_s_discharge_ohm', 'r_p_discharge_ohm', 'r_s_charge_ohm', 'r_p_charge_ohm'):
        assert np.array_equal(getattr(scaled, name), 1.5 * getattr(base, name)), name
    for name in ('tau_p_discharge_s', 'tau_p_charge_s', 'ocv_v'):
        assert np.array_equal(getattr(scaled, name), getattr(base, name)), name
    # a parameter file without the key gets the default 1 (the map as fitted)
    path = config_dir / 'roam_air.yaml'
    edit_yaml(path, 'battery', 'ecm_resistance_scale', None)
    assert load_config(path).node('battery')['ecm_resistance_scale'] == 1.0
    assert np.array_equal(build_models(load_config(path)).battery.r_s_discharge_ohm,
                          base.r_s_discharge_ohm)
    with pytest.raises(DtwinError, match='ecm_resistance_scale'):
        load_config().with_overrides({'battery': {'ecm_resistance_scale': 0.0}})
