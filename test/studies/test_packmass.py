"""The pack's mass in a study: cells x packaging or specific energy; a bigger pack weighs more
unless the spec holds the mass; the report finds where more pack stops paying back."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import load_config
from dtwin_ros.studies.pack_report import PAYBACK_RETURN, payback
from dtwin_ros.studies.packmass import pack_energy_wh, pack_mass_kg, sized_config
from dtwin_ros.studies.rides import ride_metrics, ride_spec
from dtwin_ros.studies.spec import load_spec
from dtwin_ros.studies.sweep_report import write_report


def write_spec(folder: Path, ride: Path, **body) -> Path:
    path = folder / 'study.yaml'
    path.write_text(yaml.safe_dump({'rides': [str(ride)], **body}))
    return path


def test_pack_mass_from_cells_or_specific_energy():
    config = load_config()
    b = config.node('battery')
    assert pack_mass_kg(config) == pytest.approx(
        b['series_cells'] * b['parallel_cells'] * b['cell_mass_kg'] * b['packaging_factor'])
    assert pack_mass_kg(config) == pytest.approx(20 * 9 * 0.069 * 1.5)
    by_energy = config.with_overrides({'battery': {'specific_energy_wh_per_kg': 150.0}})
    assert pack_mass_kg(by_energy) == pytest.approx(pack_energy_wh(config) / 150.0)
    assert 3000.0 < pack_energy_wh(config) < 3500.0  # 45 A h at ~72 V (Table 6)


def test_a_bigger_pack_weighs_more_unless_the_mass_is_held():
    base = load_config()
    m0 = base.node('vehicle')['gross_mass_kg']
    bigger = sized_config(base, base.with_overrides({'battery': {'capacity_ah': 60.0}}))
    assert bigger.node('battery')['parallel_cells'] == pytest.approx(12.0)  # same cells
    added = 20 * 3 * 0.069 * 1.5
    for node in ('battery', 'controller', 'motor', 'vehicle'):  # every node carrying it
        assert bigger.node(node)['gross_mass_kg'] == pytest.approx(m0 + added)
    by_cells = sized_config(base, base.with_overrides({'battery': {'parallel_cells': 6.0}}))
    assert by_cells.node('battery')['capacity_ah'] == pytest.approx(30.0)
    assert by_cells.node('vehicle')['gross_mass_kg'] == pytest.approx(m0 - added)
    held = sized_config(base, base.with_overrides({'battery': {'capacity_ah': 60.0}}),
                        hold_mass=True)
    assert held.node('vehicle')['gross_mass_kg'] == m0


def test_a_capacity_sweep_counts_the_mass_and_hold_mass_does_not(tmp_path, short_cycle):
    vary = {'battery.capacity_ah': [30.0, 60.0]}
    counted = [c for _, c in load_spec(write_spec(tmp_path, short_cycle, vary=vary)).configs()]
    held = [c for _, c in load_spec(write_spec(tmp_path, short_cycle, vary=vary,
                                               hold=['mass'])).configs()]
    assert counted[1].node('vehicle')['gross_mass_kg'] - counted[0].node('vehicle')[
        'gross_mass_kg'] == pytest.approx(20 * 6 * 0.069 * 1.5)
    assert held[0].node('vehicle')['gross_mass_kg'] == held[1].node('vehicle')['gross_mass_kg']
    ride = ride_spec(short_cycle, short_cycle.parent)
    light, heavy = (ride_metrics(c, ride, to_cutoff=False) for c in counted)
    assert heavy['pack_mass_kg'] > light['pack_mass_kg']
    assert heavy['wh_per_km'] > light['wh_per_km']  # the mass costs energy
    flat = [ride_metrics(c, ride, to_cutoff=False)['wh_per_km'] for c in held]
    assert heavy['wh_per_km'] - light['wh_per_km'] > abs(flat[1] - flat[0])
    with pytest.raises(DtwinError, match="hold: 'volume' unknown"):
        load_spec(write_spec(tmp_path, short_cycle, vary=vary, hold=['volume']))


def rows(ranges):
    return [{'variant': f'c{c:g}', 'ride': 'r', 'capacity_ah': c, 'pack_mass_kg': c / 2,
             'gross_mass_kg': 200 + c / 2, 'wh_per_km': 30.0, 'range_km': km}
            for c, km in ranges]


def test_payback_is_where_a_step_returns_less_than_its_share_of_capacity(tmp_path):
    result = payback(rows([(30, 60.0), (40, 79.0), (50, 92.0), (60, 100.0)]),
                     'battery.capacity_ah')['r']
    returns = [s['return'] for s in result['steps']]
    assert returns[0] is None
    assert returns[1] == pytest.approx((79 / 60 - 1) / (40 / 30 - 1))  # 0.95
    assert returns[2] < PAYBACK_RETURN
    assert result['stops_at_ah'] == 50
    always = payback(rows([(30, 60.0), (60, 119.0)]), 'battery.capacity_ah')['r']
    assert always['stops_at_ah'] is None
    path = write_report(tmp_path, rows([(30, 60.0), (40, 79.0), (50, 92.0)]),
                        ['battery.capacity_ah'], 'pack')
    html = path.read_text()
    assert 'id="fig-pack"' in html and 'stops paying back at 50 A h' in html


def test_payback_has_one_capacity_series_per_combination_of_the_other_parameters():
    aged = [{**r, 'ageing.years': 5, 'range_km': r['range_km'] * 0.8}
            for r in rows([(30, 60.0), (60, 119.0)])]
    new = [{**r, 'ageing.years': 0} for r in rows([(30, 60.0), (60, 100.0)])]
    result = payback(new + aged, 'battery.capacity_ah', ['ageing.years'])
    assert set(result) == {'r (years=0)', 'r (years=5)'}
    assert result['r (years=0)']['stops_at_ah'] == 60
    assert result['r (years=5)']['stops_at_ah'] is None
    assert [s['capacity_ah'] for s in result['r (years=5)']['steps']] == [30, 60]
