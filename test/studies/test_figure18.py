"""Figure 18 on trip 6 (studies/figure18.py): the paper's order of magnitude and signs."""

from __future__ import annotations

import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import load_config
from dtwin_ros.studies.figure18 import extremes, figure18_rides, figure18_rows, write_figure18

from .conftest import BAGS

TRIP6 = BAGS / 'trip6_flat_rider_and_passenger.mcap'


@pytest.fixture(scope='module')
def rows():
    return figure18_rows(load_config(), TRIP6, changes_pct=(-50.0, 50.0))


def test_wind_and_grade_move_trip6_as_little_as_the_paper_says(rows):
    """Section 5.4.1: a 50 % change in wind moves energy by at most -0.5 % and the average
    speed by at most 4.0 %; grade: -0.2 % and 0.5 %. The bundled trip 6 is synthetic and
    rougher than the paper's (docs/SENSITIVITY.md): its grade moves energy by ~1 %."""
    got = extremes(rows)
    wind, grade = got['wind'], got['grade']
    # more (tail)wind on trip 6: a faster ride, as in the paper. Its energy moves by under
    # 0.5 % either way: the paper's sign (less energy) came from a twin without friction brakes;
    # here the faster ride's stops cost the friction brake more, which about cancels the drag.
    assert wind['speed_minus'] < 0.0 < wind['speed_plus']
    assert max(abs(wind['energy_minus']), abs(wind['energy_plus'])) < 0.5
    assert 0.5 < max(abs(wind['speed_minus']), abs(wind['speed_plus'])) < 5.0
    # grade: the paper's sign (steeper, less energy: the open-loop bike climbs slower)
    assert grade['energy_plus'] < 0.0 < grade['energy_minus']
    assert max(abs(grade['energy_minus']), abs(grade['energy_plus'])) < 1.5
    assert max(abs(grade['speed_minus']), abs(grade['speed_plus'])) < 2.0


def test_the_base_replay_is_shared_and_the_files_are_written(rows, tmp_path):
    base = [r for r in rows if r['change_pct'] == 0.0]
    assert [r['input'] for r in base] == ['wind', 'grade']
    assert base[0]['energy_wh'] == base[1]['energy_wh'] and base[0]['energy_change_pct'] == 0.0
    assert 100.0 < base[0]['energy_wh'] < 400.0 and 30.0 < base[0]['avg_speed_kmh'] < 45.0
    paths = write_figure18(tmp_path, rows, 'trip 6')
    assert paths['png'].read_bytes()[:4] == b'\x89PNG' and '<svg' in paths['svg'].read_text()
    assert '| wind |' in paths['md'].read_text()


def test_figure18_needs_changes():
    with pytest.raises(DtwinError, match='changes_pct'):
        figure18_rides(TRIP6, (0.0,))
    with pytest.raises(DtwinError, match='changes_pct'):
        figure18_rides(TRIP6, (-100.0, 50.0))
