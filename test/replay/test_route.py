"""Route files and their preprocessing (io/route_input.py, replay/route.py) on synthetic tracks
whose truth is known: a straight road at a known grade, with the faults real GPS logs have."""

from __future__ import annotations

import math
from pathlib import Path

import gpxpy
import gpxpy.gpx
import numpy as np
import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.route_input import COMPASS_DEG, parse_map, read_route
from dtwin_ros.models.road import EARTH_RADIUS_M
from dtwin_ros.replay.route import CRUISE_KMH, drop_jumps, profile_route

LAT0, LON0 = 53.385, -6.256
M_PER_DEG_LAT = EARTH_RADIUS_M * math.pi / 180.0


def straight_ride(seconds: int = 200, speed_mps: float = 5.0, grade: float = 0.02,
                  heading_deg: float = 0.0) -> dict[str, np.ndarray]:
    """1 Hz fixes along a straight road: known distance, speed and grade (rise/run)."""
    t = np.arange(seconds + 1, dtype=float)
    s = speed_mps * t
    north, east = s * math.cos(math.radians(heading_deg)), s * math.sin(math.radians(heading_deg))
    lat = LAT0 + north / M_PER_DEG_LAT
    lon = LON0 + east / (M_PER_DEG_LAT * math.cos(math.radians(LAT0)))
    return {'time': t, 'lat_deg': lat, 'lon_deg': lon, 'alt_m': 50.0 + grade * s,
            'speed_kmh': np.full(t.size, speed_mps * 3.6)}


def write_csv(path: Path, columns: dict[str, np.ndarray], drop: tuple[str, ...] = (),
              sep: str = ',') -> Path:
    names = [n for n in columns if n not in drop]
    rows = [sep.join(names)]
    for i in range(len(columns['time'])):
        cells = (columns[n][i] for n in names)
        rows.append(sep.join(repr(float(c)) if isinstance(c, float | np.floating) else str(c)
                             for c in cells))
    path.write_text('\n'.join(rows) + '\n')
    return path


def test_straight_road_distance_grade_and_ascent(tmp_path):
    ride = straight_ride()
    p = profile_route(read_route(write_csv(tmp_path / 'r.csv', ride)))
    assert p.distance_m[-1] == pytest.approx(1000.0, rel=0.005)
    assert p.speed_source == 'recorded speed'
    assert np.median(p.grade_rad) == pytest.approx(math.atan(0.02), rel=0.02)  # eq. 25
    assert p.ascent_m == pytest.approx(20.0, rel=0.05) and p.descent_m < 0.5
    assert np.allclose(p.heading_deg[1:], 0.0, atol=0.5) or np.allclose(
        np.mod(p.heading_deg[1:] + 180, 360) - 180, 0.0, atol=0.5)
    assert p.notes == []


def test_a_jump_is_left_out(tmp_path):
    ride = straight_ride()
    ride['lat_deg'][100] += 500.0 / M_PER_DEG_LAT  # one fix 500 m off, back the next second
    fixes = read_route(write_csv(tmp_path / 'r.csv', ride))
    assert not drop_jumps(fixes.time_s, fixes.lat_deg, fixes.lon_deg)[100]
    p = profile_route(fixes)
    assert p.distance_m[-1] == pytest.approx(1000.0, rel=0.01)
    assert any('jump' in n for n in p.notes)


def test_a_stopped_rider_with_gps_wander_adds_no_distance(tmp_path):
    ride = straight_ride(seconds=200)
    rng = np.random.default_rng(1)
    stop = slice(80, 140)  # 60 s stopped: the position wanders by ~2 m, the speed reads 0
    for key in ride:
        if key != 'time':
            ride[key][stop.start:] = np.concatenate(
                [np.full(stop.stop - stop.start, ride[key][stop.start]),
                 ride[key][stop.start:ride[key].size - (stop.stop - stop.start)]])
    ride['speed_kmh'][stop] = 0.0
    ride['lat_deg'][stop] += rng.normal(0, 2.0, 60) / M_PER_DEG_LAT
    p = profile_route(read_route(write_csv(tmp_path / 'r.csv', ride)))
    assert p.distance_m[-1] == pytest.approx(5.0 * 140, abs=8.0)  # wander would add ~200 m
    gps_only = profile_route(read_route(write_csv(tmp_path / 'g.csv', ride, drop=('speed_kmh',))))
    assert gps_only.gps_distance_m > 5.0 * 140 + 100.0  # the wander, uncorrected
    assert gps_only.distance_m[-1] == pytest.approx(5.0 * 140, abs=25.0)
    assert any('stopped' in n for n in gps_only.notes)


def test_distance_comes_from_the_wheel_speed_gps_gives_grade(tmp_path):
    """A slow ride (3 m/s) whose fixes scatter 1.5 m sideways, with a 120 s stop whose GPS
    drifts 0.4 m/s away and 4 % of fixes blank: GPS steps zig-zag and drift (the path is
    longer), the distance is the recorded speed's; the grade still comes from GPS."""
    ride = straight_ride(seconds=400, speed_mps=3.0)
    for key in ride:
        if key != 'time':
            ride[key][150:] = np.concatenate([np.full(120, ride[key][150]),
                                              ride[key][150:-120]])
    ride['speed_kmh'][150:270] = 0.0
    ride['lat_deg'][150:270] += 0.4 * np.arange(120) / M_PER_DEG_LAT  # 48 m of drift
    ride['lat_deg'][270:] += 48.0 / M_PER_DEG_LAT
    east_m = np.random.default_rng(3).normal(0.0, 1.5, ride['time'].size)
    ride['lon_deg'] += east_m / (M_PER_DEG_LAT * math.cos(math.radians(LAT0)))
    lat = ride['lat_deg'].astype(object)
    lat[np.arange(5, 400, 25)] = ''  # 16 of 401 rows: no fix, the speed still logged
    ride['lat_deg'] = lat
    p = profile_route(read_route(write_csv(tmp_path / 'r.csv', ride)))
    truth_m = 3.0 * (400 - 120)
    assert p.gps_distance_m > 1.1 * truth_m  # zig-zag and drift, in the GPS path
    assert p.distance_m[-1] == pytest.approx(truth_m, rel=0.005)
    moving = p.recorded_speed_mps > 1.0
    assert np.median(p.grade_rad[moving]) == pytest.approx(math.atan(0.02), rel=0.1)


def test_a_frozen_fix_takes_the_recorded_speed(tmp_path):
    ride = straight_ride()
    ride['lat_deg'][150:160] = ride['lat_deg'][150]  # the receiver repeats its fix for 10 s
    csv_path = write_csv(tmp_path / 'r.csv', ride)
    assert profile_route(read_route(csv_path)).distance_m[-1] == pytest.approx(1000.0, rel=0.01)


def test_a_dropout_while_moving_keeps_the_straight_line(tmp_path):
    ride = straight_ride()
    keep = np.r_[0:60, 90:201]  # 30 s without fixes (a tunnel)
    ride = {k: v[keep] for k, v in ride.items()}
    p = profile_route(read_route(write_csv(tmp_path / 'r.csv', ride, drop=('speed_kmh',))))
    assert p.distance_m[-1] == pytest.approx(1000.0, rel=0.01)
    assert p.time_s[-1] == 200.0


def test_blank_cells_repeated_stamps_and_compass_wind(tmp_path):
    ride = straight_ride(seconds=60)
    text = ['time,lat,lon,altitude,speed,Wind Direction,wind_speed_kmh,weather']
    for i in range(61):
        alt = '' if i in (10, 11) else f'{ride["alt_m"][i]:.3f}'
        lat = '' if i == 20 else f'{ride["lat_deg"][i]:.8f}'
        speed = '' if i == 30 else '18'
        text.append(f'{int(ride["time"][i])},{lat},{ride["lon_deg"][i]:.8f},{alt},{speed},'
                    f'WSW,10.8,{"Dry" if i < 30 else "Wet"}')
    text.insert(41, text[41])  # a repeated stamp
    path = tmp_path / 'blank.csv'
    path.write_text('\n'.join(text) + '\n')
    fixes = read_route(path)
    assert fixes.wind_from_deg is not None and np.all(fixes.wind_from_deg == 247.5)
    assert np.allclose(fixes.wind_speed_mps, 3.0) and fixes.weather == ['Dry', 'Wet']
    assert np.all(np.isfinite(fixes.alt_m)) and np.all(fixes.speed_mps == 5.0)
    joined = ' | '.join(fixes.notes)
    assert 'altitude: 2 blank' in joined and 'speed: 1 blank' in joined
    assert '1 fix(es) without a valid position' in joined and '1 repeated time stamp' in joined
    p = profile_route(fixes)
    assert p.distance_m[-1] == pytest.approx(300.0, rel=0.01)
    # WSW wind against a northward heading: cos(247.5 deg) of 3 m/s, a slight tailwind
    assert np.median(p.headwind_mps) == pytest.approx(3.0 * math.cos(math.radians(247.5)),
                                                      abs=0.05)


def test_compass_points_and_unknown_letters(tmp_path):
    assert COMPASS_DEG['N'] == 0 and COMPASS_DEG['E'] == 90 and COMPASS_DEG['SSW'] == 202.5
    ride = straight_ride(seconds=30)
    ride['wind_from'] = np.array(['WE'] * 31)
    ride['wind_speed_mps'] = np.full(31, 4.0)
    fixes = read_route(write_csv(tmp_path / 'r.csv', ride))
    assert fixes.wind_speed_mps is None  # no direction: no wind, and the notes say why
    assert any("'WE' is not a compass point" in n for n in fixes.notes)


def test_semicolons_decimal_commas_iso_times_and_a_map(tmp_path):
    ride = straight_ride(seconds=40)
    lines = ['Zeit;Breite;Laenge;Hoehe;v']
    for i in range(41):
        stamp = f'2024-05-01T10:00:{int(ride["time"][i]):02d}Z'
        lines.append(f'{stamp};{ride["lat_deg"][i]:.8f};{ride["lon_deg"][i]:.8f};'
                     f'{ride["alt_m"][i]:.2f};5,0'.replace('.', ','))
    path = tmp_path / 'de.csv'
    path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(DtwinError, match=r'no column for time .*--map'):
        read_route(path)
    fixes = read_route(path, parse_map(['Zeit=time', 'Breite=lat_deg', 'Laenge=lon_deg',
                                        'Hoehe=alt_m', 'v=speed_mps']))
    assert fixes.time_s[-1] == 40.0 and np.all(fixes.speed_mps == 5.0)
    assert profile_route(fixes).distance_m[-1] == pytest.approx(200.0, rel=0.01)


def test_bad_files_are_one_line_errors(tmp_path):
    ride = straight_ride(seconds=20)
    with pytest.raises(DtwinError, match='at least two'):
        read_route(write_csv(tmp_path / 'one.csv', {k: v[:1] for k, v in ride.items()}))
    back = {k: v.copy() for k, v in ride.items()}
    back['time'][10] = 3.0
    with pytest.raises(DtwinError, match=r'line 12: time runs backwards'):
        read_route(write_csv(tmp_path / 'back.csv', back))
    with pytest.raises(DtwinError, match=r"no column for lat_deg .*--map gps_latitude=lat_deg"):
        renamed = {('gps_latitude' if k == 'lat_deg' else k): v for k, v in ride.items()}
        read_route(write_csv(tmp_path / 'renamed.csv', renamed))
    with pytest.raises(DtwinError, match=r"unknown column 'lat' \(did you mean 'lat_deg'"):
        parse_map(['Breite=lat'])
    with pytest.raises(DtwinError, match='route file not found'):
        read_route(tmp_path / 'missing.csv')
    still = {k: (np.full_like(v, v[0]) if k in ('lat_deg', 'lon_deg') else v)
             for k, v in ride.items()}
    still['speed_kmh'][:] = 0.0
    with pytest.raises(DtwinError, match='never moves'):
        profile_route(read_route(write_csv(tmp_path / 'still.csv', still)))
    (tmp_path / 'bad.gpx').write_text('<gpx><trk><trkseg><trkpt lat="1"')
    with pytest.raises(DtwinError, match='not a readable GPX'):
        read_route(tmp_path / 'bad.gpx')


def gpx_of(ride: dict[str, np.ndarray], times: bool) -> str:
    gpx = gpxpy.gpx.GPX()
    track = gpxpy.gpx.GPXTrack()
    segment = gpxpy.gpx.GPXTrackSegment()
    gpx.tracks.append(track)
    track.segments.append(segment)
    from datetime import UTC, datetime, timedelta
    start = datetime(2024, 5, 1, 10, 0, tzinfo=UTC)
    for i in range(ride['time'].size):
        segment.points.append(gpxpy.gpx.GPXTrackPoint(
            float(ride['lat_deg'][i]), float(ride['lon_deg'][i]),
            elevation=float(ride['alt_m'][i]),
            time=start + timedelta(seconds=float(ride['time'][i])) if times else None))
    return gpx.to_xml(version='1.1')


def test_gpx_with_and_without_times(tmp_path):
    ride = straight_ride()
    (tmp_path / 'timed.gpx').write_text(gpx_of(ride, True))
    timed = profile_route(read_route(tmp_path / 'timed.gpx'))
    assert timed.speed_source == 'GPS speed'
    assert timed.distance_m[-1] == pytest.approx(1000.0, rel=0.005)
    assert np.median(timed.speed_mps) == pytest.approx(5.0, rel=0.01)
    (tmp_path / 'planned.gpx').write_text(gpx_of(ride, False))
    planned = profile_route(read_route(tmp_path / 'planned.gpx'))
    assert 'no timestamps' in planned.speed_source
    assert planned.distance_m[-1] == pytest.approx(1000.0, rel=0.01)
    assert planned.time_s[-1] == pytest.approx(1000.0 / (CRUISE_KMH / 3.6), abs=1.0)
    assert np.all(planned.speed_mps == pytest.approx(CRUISE_KMH / 3.6))
    assert np.median(planned.grade_rad) == pytest.approx(math.atan(0.02), rel=0.05)


def test_grade_baseline_is_eq_25_when_every_step_is_5_m_or_more():
    from dtwin_ros.models.road import grade_rad
    from dtwin_ros.replay.route import grade_over_baseline
    rng = np.random.default_rng(0)
    dx = np.r_[0.0, rng.uniform(5.0, 20.0, 300)]  # a motorcycle at 18-72 km/h, 1 Hz
    h = 50.0 + np.cumsum(rng.normal(0.0, 0.3, 301))
    assert np.allclose(grade_over_baseline(np.cumsum(dx), h), grade_rad(dx, h), atol=1e-12)
    # a bike at 4 m/s: the 2-sample baseline sees the true 3 % slope at every sample
    x = 4.0 * np.arange(100.0)
    assert np.allclose(grade_over_baseline(x, 0.03 * x)[2:], math.atan(0.03))


def test_a_speed_in_the_wrong_unit_is_an_error_naming_the_map(tmp_path):
    ride = straight_ride()
    ride['speed'] = ride.pop('speed_kmh') / 3.6  # m/s under a name read as km/h
    with pytest.raises(DtwinError, match=r"column speed \(as speed_kmh\).*0\.28x.*"
                                         r"km/h-m/s.*--map 'speed=speed_mps'"):
        profile_route(read_route(write_csv(tmp_path / 'r.csv', ride)))
    fixed = profile_route(read_route(tmp_path / 'r.csv', parse_map(['speed=speed_mps'])))
    assert fixed.distance_m[-1] == pytest.approx(1000.0, rel=0.005)


def test_an_altitude_of_exactly_zero_is_a_dropout(tmp_path):
    ride = straight_ride()
    ride['alt_m'][0] = 0.0  # a phone app's first fix before the altitude is known
    fixes = read_route(write_csv(tmp_path / 'r.csv', ride))
    assert fixes.alt_m[0] == pytest.approx(50.0, abs=0.2)
    assert profile_route(fixes).ascent_m == pytest.approx(20.0, rel=0.05)
    assert any('exactly 0' in n for n in fixes.notes)
