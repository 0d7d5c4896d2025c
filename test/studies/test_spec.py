"""Study specs: grids, ranges, listed and sampled variants, presets, parameter names; every bad
spec is one DtwinError line naming the key."""

from pathlib import Path

import pytest
import yaml

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import load_config
from dtwin_ros.studies.spec import load_spec
from dtwin_ros.studies.variants import DESIGNS, apply_variant, parse_parameter, register_design


def write_spec(folder: Path, ride: Path, **body) -> Path:
    path = folder / 'study.yaml'
    path.write_text(yaml.safe_dump({'rides': [str(ride)], **body}))
    return path


def test_grid_is_the_product_of_lists_and_ranges(tmp_path, short_cycle):
    spec = load_spec(write_spec(tmp_path, short_cycle, vary={
        '/**.sprocket_ratio': [3.5, 4.0, 4.5],
        'battery.capacity_ah': {'from': 30, 'to': 60, 'steps': 4}}))
    assert spec.parameters == ('/**.sprocket_ratio', 'battery.capacity_ah')
    assert len(spec.variants) == 12
    assert [v.values['battery.capacity_ah'] for v in spec.variants[:4]] == [30, 40, 50, 60]
    assert spec.variants[0].name == 'sprocket_ratio=3.5,capacity_ah=30'
    configs = dict((v.name, c) for v, c in spec.configs())
    last = configs['sprocket_ratio=4.5,capacity_ah=60']
    for node in ('battery', 'controller', 'motor', 'vehicle'):  # /** reaches every node
        assert last.node(node)['sprocket_ratio'] == 4.5
    assert last.node('battery')['capacity_ah'] == 60.0
    assert [r.name for r in spec.rides] == [short_cycle.stem]


def test_listed_variants_presets_and_config_layers_resolve_from_the_spec(tmp_path, short_cycle):
    (tmp_path / 'heavy.yaml').write_text('/**:\n  ros__parameters:\n    gross_mass_kg: 313.2\n')
    (tmp_path / 'pack60.yaml').write_text('battery:\n  ros__parameters:\n    capacity_ah: 60.0\n')
    spec = load_spec(write_spec(
        tmp_path, short_cycle, config=['heavy.yaml'], presets={'pack_60ah': ['pack60.yaml']},
        variants=[{'name': 'low_drag', 'vehicle.drag_coefficient': 0.5},
                  {'name': 'big_pack', 'preset': 'pack_60ah', 'battery.ecm_resistance_scale': 2}]))
    (low, c_low), (big, c_big) = spec.configs()
    assert (low.name, big.name) == ('low_drag', 'big_pack')
    assert set(spec.parameters) == {'vehicle.drag_coefficient', 'preset',
                                    'battery.ecm_resistance_scale'}
    assert low.values['preset'] == 'base' and big.values['vehicle.drag_coefficient'] == 0.68
    assert c_low.node('vehicle')['drag_coefficient'] == 0.5
    assert c_low.node('vehicle')['gross_mass_kg'] == 313.2  # the spec's config layer
    assert c_big.node('battery')['capacity_ah'] == 60.0 and c_big.node('battery')[
        'ecm_resistance_scale'] == 2.0
    # the preset layers over the base; its 60 A h pack (12 cells in parallel, not 9) weighs
    # 20 x 3 x 69 g x 1.5 more (studies/packmass.py)
    assert c_big.node('vehicle')['gross_mass_kg'] == pytest.approx(313.2 + 20 * 3 * 0.069 * 1.5)
    assert c_big.node('vehicle')['drag_coefficient'] == 0.68


def test_sampled_designs_are_reproducible_and_within_the_ranges(tmp_path, short_cycle):
    body = {'vary': {'battery.capacity_ah': {'from': 30, 'to': 60},
                     'vehicle.drag_coefficient': {'from': 0.5, 'to': 0.8}},
            'sample': {'n': 8, 'seed': 3, 'method': 'lhs'}}
    a = load_spec(write_spec(tmp_path, short_cycle, **body)).variants
    b = load_spec(write_spec(tmp_path, short_cycle, **body)).variants
    assert a == b and len(a) == 8 and a[0].name == 's000'
    capacity = sorted(v.values['battery.capacity_ah'] for v in a)
    assert all(30 + 3.75 * i <= c < 30 + 3.75 * (i + 1) for i, c in enumerate(capacity))  # LHS
    assert all(0.5 <= v.values['vehicle.drag_coefficient'] <= 0.8 for v in a)


def test_a_registered_design_is_used_by_name(tmp_path, short_cycle):
    @register_design('corners_for_test')
    def corners(ranges, n, rng, **options):
        return [[lo for lo, _ in ranges.values()], [hi for _, hi in ranges.values()]]
    try:
        spec = load_spec(write_spec(tmp_path, short_cycle,
                                    vary={'battery.capacity_ah': {'from': 30, 'to': 60}},
                                    sample={'n': 2, 'method': 'corners_for_test'}))
        assert [v.values['battery.capacity_ah'] for v in spec.variants] == [30.0, 60.0]
    finally:
        DESIGNS.pop('corners_for_test')


@pytest.mark.parametrize('body, message', [
    ({'vary': {'battery.capacity': [30]}}, r'battery\.capacity: unknown parameter \(closest: '
                                            r'battery\.capacity_ah'),
    ({'vary': {'/**.sprocket': [4]}}, r'/\*\*\.sprocket: unknown parameter \(closest: '
                                      r'/\*\*\.sprocket_ratio'),
    ({'vary': {'battery.ocv_map_file': ['x.csv']}}, 'ocv_map_file: unknown parameter'),
    ({'vary': {'battery.capacity_ah': {'from': 30, 'to': 60, 'steps': 0}}}, 'empty range'),
    ({'vary': {'battery.capacity_ah': []}}, 'empty list'),
    ({'vary': {'battery.capacity_ah': {'from': 30}}}, 'range needs from and to'),
    ({'vary': {'battery.capacity_ah': [-5]}}, r'battery\.capacity_ah: must be > 0'),
    ({'vary': {'preset': ['base', 'pack_90ah']}}, "preset 'pack_90ah': not defined"),
    ({'presets': {'bad': ['missing.yaml']}}, r'presets: bad: .*missing\.yaml'),
    ({'rides': ['no_such_ride.csv']}, r'rides\[0\]: .*no_such_ride\.csv'),
    ({'rides': []}, 'name at least one ride'),
    ({'varry': {}}, "unknown key 'varry'"),
    ({'sample': {'n': 4}, 'vary': {'battery.capacity_ah': [30, 40]}}, 'needs {from, to}'),
    ({'sample': {'n': 4, 'method': 'sobolx'}, 'vary': {'battery.capacity_ah': {
        'from': 1, 'to': 2}}}, "method 'sobolx': unknown"),
])
def test_bad_specs_are_one_line_naming_the_key(tmp_path, short_cycle, body, message):
    path = write_spec(tmp_path, short_cycle, **body)
    with pytest.raises(DtwinError, match=message) as info:
        load_spec(path)
    assert '\n' not in str(info.value) and str(path) in str(info.value)


def test_parameter_names_and_apply_variant():
    assert parse_parameter('/**.gross_mass_kg') == ('*', 'gross_mass_kg')
    assert parse_parameter('motor.lambda_pm_wb') == ('motor', 'lambda_pm_wb')
    config = apply_variant(load_config(), {'motor.lambda_pm_wb': 0.021,
                                           '/**.gross_mass_kg': 300.0})
    assert config.node('motor')['lambda_pm_wb'] == 0.021
    assert config.node('controller')['lambda_pm_wb'] == 0.02  # only the node named
    assert config.node('vehicle')['gross_mass_kg'] == 300.0
    with pytest.raises(DtwinError, match='closest'):
        parse_parameter('motor.lambda_pm')


def test_varying_what_a_trip_bag_sets_itself_is_refused(tmp_path):
    bag = Path(__file__).resolve().parents[2] / 'bags' / 'trip6_flat_rider_and_passenger.mcap'
    path = write_spec(tmp_path, bag, vary={'/**.gross_mass_kg': [229.2, 313.2]})
    with pytest.raises(DtwinError, match='takes gross_mass_kg from the bag.*trip_metadata'):
        load_spec(path)
    path.write_text(yaml.safe_dump({'rides': [{'path': str(bag), 'trip_metadata': False}],
                                    'vary': {'/**.gross_mass_kg': [229.2, 313.2]}}))
    assert len(load_spec(path).variants) == 2


def test_a_preset_changing_what_a_bag_sets_gets_a_note(tmp_path):
    from dtwin_ros.studies.spec import ignored_on_trips
    bag = Path(__file__).resolve().parents[2] / 'bags' / 'trip6_flat_rider_and_passenger.mcap'
    (tmp_path / 'heavy.yaml').write_text('/**:\n  ros__parameters:\n    gross_mass_kg: 313.2\n')
    path = write_spec(tmp_path, bag, presets={'heavy': ['heavy.yaml']},
                      vary={'preset': ['base', 'heavy']})
    (note,) = ignored_on_trips(load_spec(path))
    assert 'takes gross_mass_kg from the bag' in note
    # a bigger pack weighs more (studies/packmass.py), but the bag sets the mass: a note
    path = write_spec(tmp_path, bag, vary={'battery.capacity_ah': [30, 60]})
    (note,) = ignored_on_trips(load_spec(path))
    assert 'takes gross_mass_kg from the bag' in note
    path = write_spec(tmp_path, bag, vary={'battery.capacity_ah': [30, 60]}, hold=['mass'])
    assert ignored_on_trips(load_spec(path)) == []
