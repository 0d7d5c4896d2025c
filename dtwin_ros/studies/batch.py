"""ride_metrics for many variants of one ride, the first ride of each through the fused batch
entry (engines/fused_batch.py): `ride_metrics_batch(configs, ride, to_cutoff=True)` returns
[ride_metrics(config, ride, to_cutoff=to_cutoff) for config in configs], bit for bit.

Variants are grouped for the batch by what a batch shares: the fast and rider rates, the
record step, the ride's input series and the numba types of the parameters (a variant that
differs in one of these runs in its own group). The range to the cut-off (studies/cutoff.py)
rides a different number of laps per variant, so it runs per variant as in ride_metrics; with
to_cutoff it is most of the time of a row and the batch gains only on the first ride.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from dtwin_ros.engines.fused_batch import check_same_series, check_same_types, run_fused_batch
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.errors import DtwinError
from dtwin_ros.params import TwinConfig, TwinModels, rates
from dtwin_ros.studies.loading import LoadedRide, load_ride
from dtwin_ros.studies.metrics import record_every, ride_row
from dtwin_ros.studies.ridespec import RideSpec


def _fits(group: list[int], k: int, keys: list[tuple], models: list[TwinModels],
          loaded: list[LoadedRide]) -> bool:
    first = group[0]
    if keys[first] != keys[k]:
        return False
    try:
        check_same_types([models[first], models[k]])
        check_same_series([loaded[first].drive, loaded[k].drive])
    except DtwinError:
        return False
    return True


def batch_groups(keys: list[tuple], models: list[TwinModels],
                 loaded: list[LoadedRide]) -> list[list[int]]:
    """Indices of the variants that can share one batch call, in order of first appearance."""
    groups: list[list[int]] = []
    for k in range(len(models)):
        home = next((g for g in groups if _fits(g, k, keys, models, loaded)), None)
        if home is None:
            groups.append([k])
        else:
            home.append(k)
    return groups


def ride_metrics_batch(configs: Sequence[TwinConfig], ride: RideSpec, *,
                       to_cutoff: bool = True, threads: int | None = 1) -> list[dict[str, Any]]:
    """ride_metrics of each config on `ride` (module docstring). threads: numba threads of the
    batch (1 under a Dask worker, which is one single-threaded process a core)."""
    loaded = [load_ride(config, ride) for config in configs]
    models = [item.built_models() for item in loaded]
    keys = [(*rates(item.config), record_every(item.config)) for item in loaded]
    rows: list[dict[str, Any] | None] = [None] * len(loaded)
    for group in batch_groups(keys, models, loaded):
        dt_s, spr, every = keys[group[0]]
        request = RunRequest(None, loaded[group[0]].drive, dt_s, spr, record_every=every)
        results = run_fused_batch([models[k] for k in group], request, threads=threads,
                                  drives=[loaded[k].drive for k in group])
        for k, result in zip(group, results, strict=True):
            rows[k] = ride_row(ride, loaded[k], models[k], result, every, to_cutoff)
    return [row for row in rows if row is not None]
