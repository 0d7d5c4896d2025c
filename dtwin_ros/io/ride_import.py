"""A `RideLog` -> trip bag: what the ride logged, nothing made up.

`ride_to_trip(ride, metadata)`: the battery log (pack V, I with the paper sign, SoC where
logged), the wheel log (`/telemetry/wheel`: the vehicle's own speed, trip distance where logged)
and a GPS track when the log has fixes (rows with a fix; altitude 0 m and metadata
`gps_altitude: 'not logged'` when it has none). No rider or motor log: the replay follows the
wheel speed with the rider model. Metadata: name, synthetic = False, `ride_log` = {format,
ride, n_rides, rows_read, dropped} (the cleaning summary of ride_log.py).
`import_ride(path, out, ...)` reads a log (`read_ride_log` options) and writes the bag.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.io import checks
from dtwin_ros.io.bag import write_trip_bag
from dtwin_ros.io.record import BatteryLog, GpsTrack, TripRecord, WheelLog
from dtwin_ros.io.ride_log import RideLog, read_ride_log


def ride_to_trip(ride: RideLog, metadata: Mapping[str, Any] | None = None) -> TripRecord:
    """The trip bag contents of one ride (module doc)."""
    t = ride.t_s
    n = t.size
    soc = ride.soc if ride.soc is not None else np.full(n, np.nan)
    distance = ride.distance_m if ride.distance_m is not None else np.full(n, np.nan)
    meta: dict[str, Any] = {
        'name': Path(ride.source).stem if ride.n_rides == 1 else
        f'{Path(ride.source).stem}_ride{ride.ride}',
        'synthetic': False,
        'ride_log': {'format': ride.format, 'ride': ride.ride, 'n_rides': ride.n_rides,
                     'rows_read': ride.rows_read, 'dropped': dict(ride.dropped)},
    }
    gps = None
    if ride.lat_deg is not None and ride.lon_deg is not None:
        fix = np.isfinite(ride.lat_deg) & np.isfinite(ride.lon_deg)
        if np.count_nonzero(fix) >= 2:
            alt = ride.alt_m if ride.alt_m is not None else np.zeros(n)
            if ride.alt_m is None:
                meta['gps_altitude'] = 'not logged'
            fix &= np.isfinite(alt)
            gps = GpsTrack(t[fix], ride.lat_deg[fix], ride.lon_deg[fix], alt[fix])
    meta.update(metadata or {})
    checks.check_metadata(meta, f'{ride.source}: metadata')
    return TripRecord(
        gps=gps, rider=None, motor=None,
        battery=BatteryLog(t, ride.pack_voltage_v, ride.pack_current_a, soc),
        wheel=WheelLog(t, ride.speed_mps, distance),
        metadata=meta,
        start_time_ns=int(round(ride.start_unix_s * 1e9)),
    )


def import_ride(path: str | Path, out_path: str | Path, *, overwrite: bool = False,
                compress: bool = True, metadata: Mapping[str, Any] | None = None,
                **read_options: Any) -> list[tuple[RideLog, Path]]:
    """Read a ride log and write its ride (or, with all_rides, one bag per ride: OUT_rideK)."""
    out_path = Path(out_path)
    rides = read_ride_log(path, **read_options)
    many = isinstance(rides, list)
    rides = rides if isinstance(rides, list) else [rides]
    written = []
    for ride in rides:
        target = out_path
        if many:
            suffix = out_path.suffix if out_path.suffix == '.mcap' else ''
            stem = out_path.name[:-len(suffix)] if suffix else out_path.name
            target = out_path.with_name(f'{stem}_ride{ride.ride}{suffix}')
        if target.exists() and not overwrite:
            raise DtwinError(f'{target}: exists already; rerun with --force to replace it')
        write_trip_bag(target, ride_to_trip(ride, metadata), compress=compress,
                       overwrite=overwrite)
        written.append((ride, target))
    return written
