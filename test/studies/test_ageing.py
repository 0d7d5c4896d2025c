"""Pack ageing on BLAST-Lite (studies/ageing.py): the day of use, the curve, the aged range."""

from __future__ import annotations

import numpy as np
import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import load_config
from dtwin_ros.studies.ageing import (
    DAY_S,
    DEFAULT_MODELS,
    Duty,
    age_pack,
    age_ride,
    aged_config,
    available_models,
    day_profile,
    in_climate,
)
from dtwin_ros.studies.rides import ride_metrics, ride_spec


def duty(swing=0.05, ride_s=600.0, temperature_c=30.0) -> Duty:
    t = np.arange(0.0, ride_s + 1.0)
    return Duty(t, 0.8 - swing * t / ride_s, np.full(t.size, temperature_c), 'ambient', 0.5, 2.0)


def test_day_of_use_goes_from_full_through_the_rides_and_back():
    p = day_profile(duty(swing=0.05), 3, 25.0, cutoff_soc=0.1)
    t, soc = p['Time_s'], p['SOC']
    assert t[0] == 0.0 and t[-1] == DAY_S and np.all(np.diff(t) > 0)
    assert soc[0] == pytest.approx(1.0) and soc[-1] == pytest.approx(1.0)
    assert soc.min() == pytest.approx(1.0 - 3 * 0.05)  # each ride from where the last ended
    assert np.all(p['Temperature_C'][t > 23 * 3600] == 25.0)  # rests at the ambient
    with pytest.raises(DtwinError, match='rides-per-day'):
        day_profile(duty(swing=0.2), 5, 25.0, cutoff_soc=0.1)  # below the SoC floor


def test_every_default_model_is_blast_lites():
    assert set(DEFAULT_MODELS.values()) <= set(available_models())


def test_retention_falls_with_the_years_and_faster_in_the_heat_and_with_use():
    model = DEFAULT_MODELS['nmc']
    mild = age_pack(model, day_profile(duty(), 1, 20.0, 0.1), 5.0)
    assert mild.days[-1] >= 5 * 365
    assert np.all(np.diff(mild.q) <= 1e-12) and mild.q[-1] < 1.0  # monotonic in years
    assert np.all(np.diff(mild.r) >= -1e-12) and mild.r[-1] > 1.0
    q1, q5 = mild.at(1.0)[0], mild.at(5.0)[0]
    assert 1.0 > q1 > q5 > 0.5
    hot = age_pack(model, day_profile(duty(temperature_c=40.0), 1, 40.0, 0.1), 5.0)
    assert hot.at(5.0)[0] < q5
    busy = age_pack(model, day_profile(duty(swing=0.25), 3, 20.0, 0.1), 5.0)
    assert busy.at(5.0)[0] < q5
    assert age_pack('Nmc811_GrSi_LGM50_5Ah_Battery', day_profile(duty(), 1, 20.0, 0.1),
                    1.0).r is None  # capacity only


def test_bad_years_and_unknown_models_are_one_line_errors():
    profile = day_profile(duty(), 1, 20.0, 0.1)
    with pytest.raises(DtwinError, match='--years 0'):
        age_pack(DEFAULT_MODELS['nmc'], profile, 0.0)
    with pytest.raises(DtwinError, match='unknown BLAST-Lite cell model'):
        age_pack('NoSuchCell', profile, 1.0)


def test_aged_config_scales_capacity_and_resistance():
    config = load_config()
    aged = aged_config(config, 0.8, 1.3)
    assert aged.node('battery')['capacity_ah'] == pytest.approx(0.8 * 45.0)
    assert aged.node('battery')['ecm_resistance_scale'] == pytest.approx(1.3)
    assert aged_config(config, 0.8, None).node('battery')['ecm_resistance_scale'] == 1.0


def test_ageing_reduces_the_range(short_cycle):
    ride = ride_spec(short_cycle, short_cycle.parent)
    report = age_ride(load_config(), ride, years=4.0, rides_per_day=2, ambient_c=30.0, points=2)
    assert 0.5 < report['capacity_retention'] < 1.0
    assert report['resistance_growth'] > 1.0
    assert 0.0 < report['range_km_aged'] < report['range_km_new']
    # the aged range is the ride to the cut-off on the aged pack, not a scaled estimate
    aged = aged_config(load_config(), report['capacity_retention'], report['resistance_growth'])
    assert report['range_km_aged'] == ride_metrics(in_climate(aged, 30.0), ride)['range_km']
    assert report['duty']['temperature_c_mean'] == pytest.approx(30.0)  # the pack at ambient
    assert [row['years'] for row in report['over_years']] == [0.0, 4.0]


def test_a_sweep_varies_age_climate_and_use(tmp_path, short_cycle):
    import yaml

    from dtwin_ros.studies.ageing import aged_ride_metrics
    from dtwin_ros.studies.spec import load_spec
    from dtwin_ros.studies.sweep import study_tasks
    path = tmp_path / 'study.yaml'
    path.write_text(yaml.safe_dump({'rides': [str(short_cycle)], 'to_cutoff': False, 'vary': {
        'ageing.years': [0, 3], 'ageing.ambient_c': [20, 40]}}))
    spec = load_spec(path)
    assert set(spec.parameters) == {'ageing.years', 'ageing.ambient_c'}
    configs = [c for _, c in spec.configs()]
    assert all(c.nodes == configs[0].nodes for c in configs)  # not config values
    tasks, _ = study_tasks(spec)
    rides = [t for t in tasks if not t.key.endswith('|performance')]
    assert {t.fn.__name__ for t in rides} == {'aged_ride_metrics'}
    ride = spec.rides[0]
    rows = {(t.args[2]['years'], t.args[2]['ambient_c']): aged_ride_metrics(*t.args, **t.kwargs)
            for t in rides}
    assert rows[(0, 20)]['capacity_retention'] == 1.0
    assert rows[(3, 40)]['capacity_retention'] < rows[(3, 20)]['capacity_retention'] < 1.0
    assert rows[(0, 20)]['wh_per_km'] == ride_metrics(load_config(), ride,
                                                      to_cutoff=False)['wh_per_km']
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({'rides': [str(short_cycle)], 'vary': {'ageing.decades': [1]}}))
    with pytest.raises(DtwinError, match='ageing.decades: unknown parameter'):
        load_spec(bad)
