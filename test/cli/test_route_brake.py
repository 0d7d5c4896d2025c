"""`dtwin route` on a real e-bike ride with stops: the friction brake holds the bike, so the
speed never goes below zero, and its heat closes the energy balance (data/real/dualemobility)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from dtwin_ros.cli.main import main

REPO = Path(__file__).resolve().parents[2]
RIDES = REPO / 'data' / 'real' / 'dualemobility' / 'e-bike'


# trip_1: stops in town (rolled back to -0.20 m/s on regeneration alone); trip_5: hill starts
@pytest.mark.parametrize('trip', ['trip_1', 'trip_5'])
def test_stops_hold_and_the_brake_heat_is_counted(tmp_path, capsys, trip):
    out = tmp_path / 'out'
    assert main(['route', str(RIDES / f'{trip}.csv'), '--map', 'Wind speed=wind_speed_kmh',
                 '--out', str(out), '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    with open(out / 'route.csv', newline='', encoding='utf-8') as f:
        speeds = [float(row['vehicle_speed_mps']) for row in csv.DictReader(f)]
    assert min(speeds) >= 0.0  # no roll-back at the stops
    assert sum(1 for v in speeds if v == 0.0) > 10  # the ride has stops, held at zero
    b = report['breakdown']
    assert b['brake_wh'] > 0.0
    # the breakdown closes with the brake term: what is left is the motor's discretisation
    assert abs(b['residual_wh']) < 0.02 * b['terminal_wh']
    assert b['terminal_wh'] == pytest.approx(report['energy_wh'], rel=1e-12)
