"""ride_metrics_batch is ride_metrics per variant, to the bit (studies/batch.py)."""

from __future__ import annotations

import pickle
from typing import Any

from dtwin_ros.params import build_models, load_config
from dtwin_ros.studies.batch import batch_groups, ride_metrics_batch
from dtwin_ros.studies.loading import load_ride
from dtwin_ros.studies.metrics import ride_metrics
from dtwin_ros.studies.rides import ride_spec

BAGS_TRIP4 = 'bags/trip4_constant_downhill.mcap'


def same_bits(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Equal to the bit, NaN included."""
    return pickle.dumps({k: a[k] for k in sorted(a)}) == pickle.dumps({k: b[k] for k in sorted(b)})


def _configs(**capacities):
    base = load_config()
    return [base.with_overrides({'*': {'sprocket_ratio': 4.5}}),
            *(base.with_overrides({'battery': {'capacity_ah': c}}) for c in capacities.values())]


def test_batch_rows_are_the_single_rows_on_a_cycle(short_cycle):
    ride = ride_spec(short_cycle, short_cycle.parent)
    configs = _configs(a=30.0, b=60.0)
    rows = ride_metrics_batch(configs, ride, to_cutoff=False, threads=2)
    singles = [ride_metrics(c, ride, to_cutoff=False) for c in configs]
    assert all(same_bits(r, s) for r, s in zip(rows, singles, strict=True))
    assert rows[1]['soc_end'] < rows[2]['soc_end']  # the smaller pack ends lower


def test_batch_rows_with_the_range_to_cutoff(short_cycle):
    ride = ride_spec(short_cycle, short_cycle.parent)
    configs = _configs(a=0.5, b=0.8)[1:]  # tiny packs: a few laps to the cut-off
    rows = ride_metrics_batch(configs, ride, to_cutoff=True)
    singles = [ride_metrics(c, ride, to_cutoff=True) for c in configs]
    assert all(same_bits(r, s) for r, s in zip(rows, singles, strict=True))
    assert rows[1]['range_km'] > rows[0]['range_km']


def test_a_replayed_trip_and_grouping_by_rates():
    ride = ride_spec({'path': BAGS_TRIP4, 'mode': 'replay'}, load_config().path.parents[1])
    base = load_config()
    configs = [base, base.with_overrides({'battery': {'capacity_ah': 60.0}})]
    rows = ride_metrics_batch(configs, ride, to_cutoff=False)
    singles = [ride_metrics(c, ride, to_cutoff=False) for c in configs]
    assert all(same_bits(r, s) for r, s in zip(rows, singles, strict=True))
    loaded = [load_ride(c, ride) for c in configs]
    models = [build_models(item.config) for item in loaded]
    assert batch_groups([(1,), (1,)], models, loaded) == [[0, 1]]
    assert batch_groups([(1,), (2,)], models, loaded) == [[0], [1]]  # other rates: apart
