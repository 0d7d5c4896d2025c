"""The one scorer (nodes/validation/scorer.py): fed whole series, in chunks or sample by sample it
gives the same scores; it equals metrics.score on the aligned series; stale samples are dropped
and counted, never an exception."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dtwin_ros.models import metrics
from dtwin_ros.nodes.validation.scorer import Scorer
from dtwin_ros.params import battery_params, load_config

BATTERY = battery_params(load_config())


def series(seed: int = 1) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    t_p = np.arange(0.0, 20.0, 0.01)  # predicted records, 100 Hz
    t_m = np.sort(rng.uniform(-0.5, 20.5, 900))  # measured stamps, jittered ~45 Hz
    v_p = 78.0 - 0.2 * np.sin(t_p)
    i_p = 20.0 + 5.0 * np.cos(0.5 * t_p)
    v_m = 78.0 - 0.2 * np.sin(t_m) + rng.normal(0, 0.05, t_m.size)
    i_m = 20.0 + 5.0 * np.cos(0.5 * t_m) + rng.normal(0, 0.5, t_m.size)
    return {'t_p': t_p, 'p_p': v_p * i_p, 'v_p': v_p, 'rpm_p': 3000 + 100 * np.sin(t_p),
            't_m': t_m, 'v_m': v_m, 'i_m': i_m, 'rpm_m': 3000 + 100 * np.sin(t_m) + 5.0}


def feed(s: dict[str, np.ndarray], chunks: int) -> Scorer:
    scorer = Scorer(BATTERY)
    cuts_p = np.array_split(np.arange(s['t_p'].size), chunks)
    cuts_m = np.array_split(np.arange(s['t_m'].size), chunks)
    for ip, im in zip(cuts_p, cuts_m, strict=True):
        scorer.measured_battery(s['t_m'][im], s['v_m'][im], s['i_m'][im])
        scorer.measured_motor(s['t_m'][im], s['rpm_m'][im])
        scorer.predicted_battery(s['t_p'][ip], s['p_p'][ip], s['v_p'][ip])
        scorer.predicted_motor(s['t_p'][ip], s['rpm_p'][ip])
        scorer.flush()
    return scorer


def test_chunked_feeding_gives_the_scores_of_one_batch() -> None:
    s = series()
    whole = feed(s, 1)
    for chunks in (7, 300):
        part = feed(s, chunks)
        for name, values in whole.scores().items():
            for key, value in values.items():
                assert part.scores()[name][key] == pytest.approx(value, rel=1e-9, nan_ok=True)
        assert part.energy(1000.0)['predicted_wh'] == pytest.approx(
            whole.energy(1000.0)['predicted_wh'], rel=1e-12)


def test_scores_equal_metrics_on_the_aligned_series() -> None:
    s = series(2)
    scores = feed(s, 1).scores()
    _, p, m = metrics.align(s['t_p'], s['p_p'], s['t_m'], s['v_m'] * s['i_m'])
    expected = metrics.score(p, m)
    for key, value in expected.items():
        assert scores['battery_power'][key] == pytest.approx(value, rel=1e-9)
    assert scores['battery_power']['n'] == p.size  # the measured stamps inside 0..19.99 s
    assert scores['terminal_voltage']['n'] == s['t_m'].size  # the battery alone: every sample


def test_stale_and_early_samples_are_dropped_and_counted() -> None:
    scorer = Scorer()
    scorer.measured_battery(-1.0, 78.0, 10.0)  # before the first record
    scorer.predicted_battery(np.array([0.0, 1.0, 2.0]), np.full(3, 780.0), np.full(3, 78.0))
    scorer.measured_battery(np.array([0.5, 1.5]), np.full(2, 78.0), np.full(2, 10.0))
    scorer.flush()
    scorer.measured_battery(np.array([1.0, 1.8, 1.2]), np.full(3, 78.0), np.full(3, 10.0))
    scorer.flush()  # 1.0 is older than 1.5 (already paired), 1.2 older than 1.8 in its batch
    assert scorer.scores()['battery_power']['n'] == 3
    assert scorer.dropped == 3
    assert scorer.scores()['battery_power']['mae'] == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(scorer.scores()['terminal_voltage']['mae'])  # no battery parameters
