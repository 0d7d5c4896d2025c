"""`dtwin route` on real rides: DualEMobilityData (Dublin City University, MIT licence, see
data/real/dualemobility/LICENSE): 18 e-bike trips against the bike computer's odometer,
30 e-scooter trips, GPX round trips, bad input."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import re
from datetime import UTC, datetime, timedelta
from pathlib import Path

import gpxpy
import gpxpy.gpx
import numpy as np
import pytest

from dtwin_ros.cli.main import main
from dtwin_ros.io.route_input import read_route
from dtwin_ros.models.road import haversine_m

REPO = Path(__file__).resolve().parents[2]
KEYS = ('distance_m', 'ascent_m', 'descent_m', 'duration_s', 'energy_wh', 'wh_per_km',
        'soc_change_pct', 'range_km', 'max_grade_pct')
BIKE_MAP = ['--map', 'Wind speed=wind_speed_kmh']  # the weather service's km/h
SCOOTER_MAP = ['--map', 'Wind_speed=wind_speed_mps']  # data_summary.csv: wind_speed (m/s)


def real_dir() -> Path:
    """The DualEMobilityData copy in the repository."""
    return REPO / 'data' / 'real' / 'dualemobility'


def route_json(capsys: pytest.CaptureFixture[str], *args: str) -> dict:
    assert main(['route', *args, '--json']) == 0
    return json.loads(capsys.readouterr().out)


def trips(kind: str) -> list[Path]:
    return sorted((real_dir() / kind).glob('trip_*.csv'), key=lambda p: int(p.stem[5:]))


@pytest.fixture(scope='module')
def bike_reports() -> dict[str, dict]:
    out = {}
    for path in trips('e-bike'):
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(io.StringIO()):
            assert main(['route', str(path), *BIKE_MAP, '--json']) == 0
        out[path.stem] = json.loads(buffer.getvalue())
    assert len(out) == 18
    return out


def test_every_ebike_trip_within_3_percent_of_the_odometer(bike_reports):
    errors = {}
    for name, r in bike_reports.items():
        assert all(isinstance(r[k], float) and math.isfinite(r[k]) for k in KEYS), name
        errors[name] = 100.0 * (r['distance_m'] / r['recorded']['odometer_m'] - 1.0)
    worst = max(errors, key=lambda n: abs(errors[n]))
    gps_only = [100.0 * abs(r['gps_distance_m'] / r['recorded']['odometer_m'] - 1.0)
                for r in bike_reports.values()]
    print(f'\ne-bike distance vs odometer: worst {errors[worst]:+.2f} % ({worst}), median '
          f'{np.median(np.abs(list(errors.values()))):.2f} %; GPS alone: worst '
          f'{max(gps_only):.2f} %, median {np.median(gps_only):.2f} %')
    assert all(abs(e) < 3.0 for e in errors.values()), errors


def test_ebike_predictions_are_plausible_and_consistent(bike_reports):
    for name, r in bike_reports.items():
        assert r['energy_wh'] > 0 and 5.0 < r['wh_per_km'] < 100.0, name
        assert r['soc_change_pct'] < 0 and r['speed_rms_error_kmh'] < 4.0, name
        # range = usable pack energy at the ride's (OCV-side) consumption: a little above what
        # the terminal energy alone would give, never far
        ratio = r['range_km'] * r['wh_per_km'] / r['usable_pack_wh']
        assert 0.85 < ratio <= 1.0, (name, ratio)
        assert r['max_grade_pct'] <= 100 * math.tan(math.radians(10.0)) + 1e-9
    trip_18 = bike_reports['trip_18']  # 39 blank altitude cells
    assert any('altitude: 39 blank' in n for n in trip_18['notes'])
    assert bike_reports['trip_1']['wind'] == 'from the file'
    assert bike_reports['trip_5']['wind'] == 'none'  # this log has no wind direction column
    durations = {p.stem: _span_s(p) for p in trips('e-bike')}
    assert all(abs(r['duration_s'] - durations[n]) <= 1.0 for n, r in bike_reports.items())


def _span_s(path: Path) -> float:
    with open(path, newline='') as f:
        stamps = [row['timestamp'] for row in csv.DictReader(f)]
    return (datetime.fromisoformat(stamps[-1]) - datetime.fromisoformat(stamps[0])).seconds


def test_ascent_against_the_index_table(bike_reports):
    """The bike computer's Total Ascent (its own barometric smoothing) for the trips the Index
    Table describes (matched by start point and distance); reported, loosely checked."""
    with open(real_dir() / 'e-bike' / 'Index Table.csv', newline='', encoding='utf-8-sig') as f:
        index = list(csv.DictReader(f))
    pairs = []
    for path in trips('e-bike'):
        fixes = read_route(path)
        r = bike_reports[path.stem]
        for row in index:
            lat, lon = (float(x) for x in re.findall(r'-?\d+\.\d+', row['Starting Point'])[:2])
            same_start = haversine_m(fixes.lat_deg[0], fixes.lon_deg[0], lat, lon) < 1.0
            if same_start and abs(r['distance_m'] / 1000 / float(row['Distance(Km)']) - 1) < 0.05:
                pairs.append((path.stem, r['ascent_m'], float(row['Total Ascent(m)'])))
    print('\nascent ours / Index Table (m): '
          + ', '.join(f'{n} {a:.0f}/{b:.0f}' for n, a, b in pairs))
    ours, device = np.array([p[1] for p in pairs]), np.array([p[2] for p in pairs])
    print(f'ratio median {np.median(ours / np.maximum(device, 1.0)):.2f}, '
          f'r = {np.corrcoef(ours, device)[0, 1]:.3f}')
    assert len(pairs) >= 8
    assert np.corrcoef(ours, device)[0, 1] > 0.9
    assert np.all(ours >= device - 2.0)  # the device's smoothing only removes climb


def test_every_escooter_trip_runs(capsys):
    with open(real_dir() / 'e-scooter' / 'data_summary.csv', newline='') as f:
        summary = {row['trip_id']: row for row in csv.DictReader(f)}
    ratios = []
    for path in trips('e-scooter'):
        r = route_json(capsys, str(path), *SCOOTER_MAP)
        assert all(r[k] is not None and math.isfinite(r[k]) for k in KEYS), path.stem
        assert r['recorded']['soc_change_pct'] < 0 and r['energy_wh'] > 0, path.stem
        row = summary.get(f'{path.stem[5:]}.0')
        if row and row['distance (km)']:
            ratios.append(r['distance_m'] / 1000 / float(row['distance (km)']))
    print(f'\ne-scooter: 30 trips; distance / data_summary distance (0.1 km steps): median '
          f'{np.median(ratios):.2f}, range {min(ratios):.2f}-{max(ratios):.2f}')
    assert len(ratios) == 30 and 0.8 < np.median(ratios) < 1.1


def gpx_from_trip(path: Path, out: Path, times: bool) -> Path:
    fixes = read_route(path)
    gpx = gpxpy.gpx.GPX()
    track = gpxpy.gpx.GPXTrack()
    segment = gpxpy.gpx.GPXTrackSegment()
    gpx.tracks.append(track)
    track.segments.append(segment)
    start = datetime(2023, 7, 7, 7, 52, 3, tzinfo=UTC)
    for i in range(fixes.lat_deg.size):
        segment.points.append(gpxpy.gpx.GPXTrackPoint(
            float(fixes.lat_deg[i]), float(fixes.lon_deg[i]), elevation=float(fixes.alt_m[i]),
            time=start + timedelta(seconds=float(fixes.time_s[i])) if times else None))
    out.write_text(gpx.to_xml(version='1.1'))
    return out


def test_gpx_round_trip_with_and_without_timestamps(tmp_path, capsys):
    trip = real_dir() / 'e-bike' / 'trip_2.csv'
    odometer_m = read_route(trip).odometer_m[-1]
    timed = route_json(capsys, str(gpx_from_trip(trip, tmp_path / 'timed.gpx', True)))
    assert timed['speed_source'] == 'GPS speed'
    assert timed['distance_m'] == pytest.approx(odometer_m, rel=0.03)
    assert timed['duration_s'] == pytest.approx(_span_s(trip), abs=1.0)
    planned_gpx = gpx_from_trip(trip, tmp_path / 'planned.gpx', False)
    assert main(['route', str(planned_gpx), '--cruise-kmh', '20']) == 0
    captured = capsys.readouterr()
    assert 'no timestamps' in captured.out and 'no timestamps' in captured.err
    planned = route_json(capsys, str(planned_gpx), '--cruise-kmh', '20')
    assert 'no timestamps' in planned['speed_source']
    # the GPS path without the stop handling (no times to tell a stop): the raw path length
    assert planned['distance_m'] == pytest.approx(odometer_m, rel=0.05)
    assert planned['duration_s'] == pytest.approx(planned['distance_m'] / (20 / 3.6), rel=0.01)


def test_out_writes_the_report(tmp_path, capsys):
    out = tmp_path / 'out'
    trip = real_dir() / 'e-bike' / 'trip_3.csv'
    r = route_json(capsys, str(trip), *BIKE_MAP, '--out', str(out))
    assert sorted(p.name for p in out.iterdir()) == ['report.html', 'report.json', 'route.csv']
    assert json.loads((out / 'report.json').read_text()) == r
    html = (out / 'report.html').read_text()
    for svg_id in ('map', 'plot-elevation', 'plot-speed', 'plot-power', 'route-summary'):
        assert f'id="{svg_id}"' in html
    assert 'http' not in html.replace('http://www.w3.org/2000/svg', '')  # self-contained
    rows = (out / 'route.csv').read_text().splitlines()
    assert len(rows) == 1 + int(r['duration_s']) + 1
    # where the energy went (models/breakdown.py) and whether the rider kept up
    assert r['breakdown']['terminal_wh'] == pytest.approx(r['energy_wh'], rel=1e-12)
    assert r['breakdown']['aero_wh'] > 0 and r['breakdown']['rolling_wh'] > 0
    assert r['trace']['trace_missed'] is False
    # what it modelled, and the bike computer's odometer beside the prediction
    assert r['vehicle'] == {'parameter_files': ['roam_air.yaml'], 'gross_mass_kg': 229.2,
                            'pack_capacity_ah': 45.0, 'pack_ocv_v': pytest.approx([65.9, 84.0],
                                                                                  abs=0.1),
                            'pack_cutoff_v': 63.0}
    modelled = re.search(r'<p class="meta" id="modelled">(.*?)</p>', html).group(1)
    assert modelled.startswith('modelled: roam_air.yaml; gross mass 229.2 kg; pack 45 Ah, OCV ')
    recorded = re.search(r'<table id="recorded">.*?</table>', html).group(0)
    odometer = r['recorded']['odometer_m'] / 1000
    assert f'<th scope="row">distance (km)</th><td>{odometer:,.2f}</td>' in recorded
    assert 'SoC' not in recorded and 'id="plot-soc"' not in html  # the bike logs no SoC


def test_the_report_shows_the_recorded_soc_beside_the_predicted(tmp_path, capsys):
    out = tmp_path / 'out'
    trip = real_dir() / 'e-scooter' / 'trip_1.csv'
    r = route_json(capsys, str(trip), *SCOOTER_MAP, '--mass-kg', '100', '--out', str(out))
    assert r['vehicle']['gross_mass_kg'] == 100.0
    soc = [float(row['SoC']) for row in csv.DictReader(trip.open())]
    assert r['recorded']['soc_start_pct'] == soc[0] and r['recorded']['soc_end_pct'] == soc[-1]
    html = (out / 'report.html').read_text()
    assert 'gross mass 100.0 kg' in html
    recorded = re.search(r'<table id="recorded">.*?</table>', html).group(0)
    assert f'<th scope="row">SoC at the start (%)</th><td>{soc[0]:.1f}</td>' in recorded
    assert f'<td>{100 * r["soc_start"]:.1f}</td>' in recorded
    plot = re.search(r'<svg[^>]*id="plot-soc".*?</svg>', html, re.S).group(0)
    assert 'recorded by the vehicle' in plot and 'predicted' in plot


def test_mass_and_wind_change_the_energy_the_right_way(tmp_path, capsys):
    trip = str(real_dir() / 'e-bike' / 'trip_4.csv')
    light = route_json(capsys, trip, '--mass-kg', '200')
    heavy = route_json(capsys, trip, '--mass-kg', '300')
    assert heavy['energy_wh'] > light['energy_wh'] * 1.1
    rows = ['time,lat,lon,alt,speed,wind_from,wind_speed_kmh']
    for i in range(301):  # due north at 30 km/h for 2.5 km, flat
        lat = 53.0 + i * (30 / 3.6) / 111_195.0
        rows.append(f'{i},{lat:.8f},-6.0,50,30,{{d}},36')
    energy = {}
    for wind_from in ('N', 'S'):
        path = tmp_path / f'wind_{wind_from}.csv'
        path.write_text('\n'.join(rows).replace('{d}', wind_from) + '\n')
        energy[wind_from] = route_json(capsys, str(path))['energy_wh']
    assert energy['N'] > energy['S'] * 1.2  # a 10 m/s headwind against a 10 m/s tailwind


def test_a_recorded_speed_beyond_the_bike_is_a_missed_trace(tmp_path, capsys):
    rows = ['time,lat,lon,alt,speed']
    for i in range(121):  # due north at 130 km/h, flat: beyond the twin's ~85 km/h
        rows.append(f'{i},{53.0 + i * (130 / 3.6) / 111_195.0:.8f},-6.0,50,130')
    path = tmp_path / 'fast.csv'
    path.write_text('\n'.join(rows) + '\n')
    r = route_json(capsys, str(path))
    assert r['trace']['trace_missed'] is True and r['trace']['trace_shortfall_kmh'] > 40.0
    assert any('missed the recorded speed' in note for note in r['notes'])


def _one_line_error(capsys: pytest.CaptureFixture[str], *args: str) -> str:
    assert main(['route', *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('dtwin: error: ') and '\n' not in err and 'Traceback' not in err
    return err


def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / 'out'
    one = tmp_path / 'one.gpx'
    one.write_text('<?xml version="1.0"?><gpx version="1.1" creator="t" '
                   'xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>'
                   '<trkpt lat="53.38" lon="-6.25"><ele>50</ele></trkpt></trkseg></trk></gpx>')
    assert 'at least two' in _one_line_error(capsys, str(one), '--out', str(out))
    trip = real_dir() / 'e-bike' / 'trip_3.csv'
    lines = trip.read_text().splitlines()
    short = tmp_path / 'short.csv'
    short.write_text('\n'.join(lines[:2]) + '\n')
    assert 'at least two' in _one_line_error(capsys, str(short), '--out', str(out))
    renamed = tmp_path / 'renamed.csv'
    renamed.write_text('\n'.join([lines[0].replace('position_lat', 'gps_latitude'), *lines[1:]]))
    err = _one_line_error(capsys, str(renamed), '--out', str(out))
    assert 'no column for lat_deg' in err and '--map gps_latitude=lat_deg' in err
    assert 'unknown column' in _one_line_error(capsys, str(trip), '--map', 'x=latitude')
    assert not out.exists()  # nothing half-written
    assert main(['route', str(renamed), '--map', 'gps_latitude=lat_deg']) == 0


def test_config_fragments_layer_over_the_defaults(tmp_path, capsys):
    trip = str(real_dir() / 'e-bike' / 'trip_3.csv')
    fragment = tmp_path / 'heavy.yaml'
    fragment.write_text("'/**':\n  ros__parameters:\n    gross_mass_kg: 300.0\n")
    default = REPO / 'config' / 'roam_air.yaml'
    layered = route_json(capsys, trip, '--config', str(default), '--config', str(fragment))
    by_option = route_json(capsys, trip, '--mass-kg', '300')
    assert layered['gross_mass_kg'] == 300.0
    assert layered['energy_wh'] == pytest.approx(by_option['energy_wh'], rel=1e-9)
    fragment.write_text('vehicle:\n  ros__parameters:\n    no_such_key: 1\n')
    err = _one_line_error(capsys, trip, '--config', str(default), '--config', str(fragment))
    assert 'heavy.yaml' in err and 'no_such_key' in err
