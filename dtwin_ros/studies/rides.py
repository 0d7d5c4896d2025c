"""The rides of a design study, in one place: `RideSpec` (what to ride, how) and `ride_spec` (one
`rides:` entry of a spec; studies/ridespec.py), `load_ride` (the engine inputs of a ride on a
configuration; studies/loading.py) and the per-ride metrics `ride_metrics` and
`performance_metrics` (studies/metrics.py), importable from here or from their homes.

Three kinds, by file:
- trip bag (.mcap or a bag directory; replay/prepare.py prepare_trip, the trip's metadata and
  initial state applied to the config). mode 'follow': the rider model (models/rider.py) follows
  the bag's measured speed (motor speed through the recording bike's r_wheel / N_sprocket, the
  bundled config/roam_air.yaml, Table 5), so a design change (sprocket, mass) changes the ride as
  it would for a real rider; 'replay': the recorded throttle and brake, open loop;
  trip_metadata False keeps the config's mass and road-load coefficients instead of the bag's;
- drive cycle CSV (io/cycle.py read_cycle, the format of `dtwin cycle`): follow only;
- route (GPX, or a ride CSV: io/route_input.py, replay/route.py profile_route): follow only.
Cycles and routes start at the config's battery.initial_soc.

grade_scale multiplies the grade's rise/run (tan theta), wind_scale the headwind (eq. 43): the
Figure 18 study. The trace (`LoadedRide.trace_mps`) is the target on the rider grid t_0..t_n; the
bike's speed at t_j+1 is scored against trace[j+1] (the rider aims at it during period j).
"""

from __future__ import annotations

from dtwin_ros.studies.loading import LoadedRide, fused_run, load_ride
from dtwin_ros.studies.metrics import performance_metrics, ride_metrics
from dtwin_ros.studies.ridespec import (
    MODES,
    OPTIONS,
    PACKAGE_ROOT,
    SCALE_RANGE,
    RideSpec,
    ride_kind,
    ride_spec,
)

__all__ = ['MODES', 'OPTIONS', 'PACKAGE_ROOT', 'SCALE_RANGE', 'LoadedRide', 'RideSpec',
           'fused_run', 'load_ride', 'performance_metrics', 'ride_kind', 'ride_metrics',
           'ride_spec']
