"""ride_spec and load_ride: every kind of ride loads; bad entries are one-line DtwinErrors."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import load_config
from dtwin_ros.studies.rides import RideSpec, load_ride, ride_spec

from .conftest import BAGS, ROOT

TRIP6 = BAGS / 'trip6_flat_rider_and_passenger.mcap'


def write_route(path: Path, seconds: int = 60, speed_mps: float = 10.0,
                climb: float = 0.03) -> Path:
    """A straight ride north at a steady speed up a steady grade, one fix a second (CSV)."""
    t = np.arange(seconds + 1)
    north_m = speed_mps * t
    lat = 45.0 + north_m / 111_195.0
    rows = [f'{int(s)},{la:.8f},7.00000000,{100.0 + climb * n:.3f},{3.6 * speed_mps:.2f}'
            for s, la, n in zip(t, lat, north_m, strict=True)]
    path.write_text('time,lat,lon,alt,speed\n' + '\n'.join(rows) + '\n')
    return path


def test_a_cycle_loads_with_its_trace(short_cycle):
    ride = ride_spec(short_cycle.name, short_cycle.parent)
    assert ride == RideSpec(short_cycle) and ride.kind == 'cycle' and ride.name == 'wmtc1_120s'
    assert ride_spec(ride, Path('/')) == ride  # a RideSpec passes, checked again
    loaded = load_ride(load_config(), ride)
    assert loaded.drive.rider_steps == 120 and loaded.trace_mps.size == 121
    assert np.array_equal(loaded.drive.target_speed_mps, loaded.trace_mps[1:])


def test_the_bundled_cycles_resolve_from_anywhere(tmp_path):
    ride = ride_spec('cycles/wmtc_part2.csv', tmp_path)  # not under tmp_path: the bundled one
    assert ride.path == ROOT / 'cycles' / 'wmtc_part2.csv'
    assert (ROOT / 'cycles' / 'LICENSE').is_file() and (ROOT / 'cycles' / 'NOTICE').is_file()


def test_a_trip_loads_in_follow_and_replay_mode():
    config = load_config()
    follow = load_ride(config, ride_spec(TRIP6.name, BAGS))
    replay = load_ride(config, ride_spec({'path': str(TRIP6), 'mode': 'replay'}, ROOT))
    assert follow.kind == replay.kind == 'trip' and replay.name.endswith('@replay')
    # follow: the rider model on the measured speed; replay: the recorded throttle
    assert follow.drive.target_speed_mps is not None and not follow.drive.throttle.any()
    assert replay.drive.target_speed_mps is None and replay.drive.throttle.max() > 0.5
    assert np.array_equal(follow.trace_mps, replay.trace_mps)
    assert 30.0 < 3.6 * follow.trace_mps.mean() < 50.0  # Table 10: trip 6 averages ~39 km/h
    # the trip's metadata (313.2 kg: rider and passenger) applies unless the spec says not
    assert follow.config.node('vehicle')['gross_mass_kg'] == pytest.approx(313.2)
    own = load_ride(config, ride_spec({'path': str(TRIP6), 'trip_metadata': False}, ROOT))
    assert own.config.node('vehicle')['gross_mass_kg'] == pytest.approx(229.2)


def test_a_design_change_leaves_the_followed_trace_alone():
    geared = load_config().with_overrides({'*': {'sprocket_ratio': 4.5}})
    base = load_ride(load_config(), ride_spec(str(TRIP6), ROOT))
    other = load_ride(geared, ride_spec(str(TRIP6), ROOT))
    assert np.array_equal(base.trace_mps, other.trace_mps)  # the bag's bike, not the variant


def test_a_route_csv_and_its_grade_scale_load(tmp_path):
    path = write_route(tmp_path / 'climb.csv')
    ride = ride_spec({'path': path.name, 'grade_scale': 1.5, 'wind_scale': 0.5}, tmp_path)
    assert ride.kind == 'route' and ride.name == 'climb@g1.5,w0.5'
    base = load_ride(load_config(), ride_spec(path.name, tmp_path))
    scaled = load_ride(load_config(), ride)
    assert np.median(base.drive.target_speed_mps) == pytest.approx(10.0, rel=0.05)
    middle = slice(20, 40)  # clear of the smoothing at the ends
    assert np.median(np.tan(base.drive.grade_rad[middle])) == pytest.approx(0.03, rel=0.1)
    assert np.tan(scaled.drive.grade_rad) == pytest.approx(1.5 * np.tan(base.drive.grade_rad))


def test_a_gpx_route_loads(tmp_path):
    import gpxpy.gpx

    csv_path = write_route(tmp_path / 'climb.csv')
    gpx = gpxpy.gpx.GPX()
    track, segment = gpxpy.gpx.GPXTrack(), gpxpy.gpx.GPXTrackSegment()
    gpx.tracks.append(track)
    track.segments.append(segment)
    start = datetime(2025, 5, 1, 8, 0, tzinfo=UTC)
    for line in csv_path.read_text().splitlines()[1:]:
        t_s, lat, lon, alt, _ = (float(x) for x in line.split(','))
        segment.points.append(gpxpy.gpx.GPXTrackPoint(
            lat, lon, elevation=alt, time=start + timedelta(seconds=t_s)))
    path = tmp_path / 'climb.gpx'
    path.write_text(gpx.to_xml(version='1.1'))
    ride = ride_spec(path.name, tmp_path)
    loaded = load_ride(load_config(), ride)
    assert ride.kind == 'route' and loaded.kind == 'route' and loaded.drive.rider_steps == 60
    assert np.median(loaded.drive.target_speed_mps) == pytest.approx(10.0, rel=0.05)


@pytest.mark.parametrize('entry, match', [
    ('nope.csv', 'nope.csv: ride file not found'),
    ({'path': 'cycles/wmtc_part1.csv', 'speed': 2}, "unknown option 'speed'"),
    ({'path': 'cycles/wmtc_part1.csv', 'mode': 'replay'}, 'mode replay needs a trip bag'),
    ({'path': 'cycles/wmtc_part1.csv', 'mode': 'fast'}, "mode 'fast' unknown"),
    ({'path': 'cycles/wmtc_part1.csv', 'grade_scale': -1}, 'grade_scale -1 outside 0-10'),
    ({'path': 'cycles/wmtc_part1.csv', 'wind_scale': 'big'}, 'wind_scale must be a number'),
    ({'path': 'cycles/wmtc_part1.csv', 'trip_metadata': False}, 'trip bags only'),
    ({'mode': 'follow'}, 'needs a path'),
    (3, 'expected a path or a mapping'),
])
def test_bad_entries_are_one_line_errors(tmp_path, entry, match):
    with pytest.raises(DtwinError, match=match) as info:
        ride_spec(entry, tmp_path)
    assert '\n' not in str(info.value)


def test_an_unknown_kind_of_file_is_named(tmp_path):
    (tmp_path / 'ride.txt').write_text('0,0\n')
    with pytest.raises(DtwinError, match='ride.txt: unknown kind of ride'):
        ride_spec('ride.txt', tmp_path)


def test_a_scale_that_breaks_the_road_is_named(short_cycle):
    steep = short_cycle.with_name('steep.csv')
    steep.write_text(short_cycle.read_text().replace(',0.0,0\n', ',0.3,0\n'))
    ride = ride_spec({'path': str(steep), 'grade_scale': 10}, short_cycle.parent)
    with pytest.raises(DtwinError, match='grade_rad beyond'):
        load_ride(load_config(), ride)
    assert math.isclose(ride.grade_scale, 10.0)


def test_rides_is_the_one_import_for_the_study_api():
    from dtwin_ros.studies import loading, metrics, rides, ridespec
    assert rides.ride_metrics is metrics.ride_metrics
    assert rides.performance_metrics is metrics.performance_metrics
    assert rides.RideSpec is ridespec.RideSpec and rides.load_ride is loading.load_ride
