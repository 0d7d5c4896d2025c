"""Sensitivity designs (studies/sensitivity.py) on cheap models whose answer is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.studies.sensitivity import analyze, design_of, write_sensitivity
from dtwin_ros.studies.variants import DESIGNS, sampled

RANGES = {'a': (0.0, 1.0), 'b': (10.0, 20.0), 'c': (-1.0, 1.0)}


def cheap_model(x: np.ndarray) -> np.ndarray:
    """Only a matters much, b a little (0.1 over its range), c not at all."""
    return 5.0 * x[:, 0] + 0.01 * x[:, 1]


def design(method: str, n: int = 10, seed: int = 1, **options):
    """Sampled as the sweep samples (variants.sampled over the registered design), then the
    Design rebuilt from the variants' values, as `dtwin sensitivity` does."""
    variants = sampled(RANGES, n, seed, method, options)
    matrix = [[v.values[name] for name in RANGES] for v in variants]
    return design_of(method, RANGES, matrix, {**options, 'outputs': ['y']}, seed)


def by_parameter(rows):
    return {r['parameter']: r for r in rows}


def test_morris_ranks_the_one_parameter_that_matters_first():
    d = design('morris', n=10, levels=4, seed=1)
    assert d.matrix.shape == (10 * (3 + 1), 3)
    lows, highs = d.matrix.min(axis=0), d.matrix.max(axis=0)
    assert np.all(lows >= [0, 10, -1]) and np.all(highs <= [1, 20, 1])
    rows = analyze(d, {'toy': {'y': cheap_model(d.matrix)}})
    assert [r['parameter'] for r in rows] == ['a', 'b', 'c']
    got = by_parameter(rows)
    # elementary effects in output units over the full range: 5 for a, 0.01 * 10 for b
    assert got['a']['mu_star'] == pytest.approx(5.0) and got['a']['sigma'] == pytest.approx(0.0)
    assert got['b']['mu_star'] == pytest.approx(0.1) and got['c']['mu_star'] == 0.0


def test_morris_sees_an_interaction_in_sigma():
    d = design('morris', n=12, levels=4, seed=3)
    x = d.matrix
    rows = by_parameter(analyze(d, {'toy': {'y': x[:, 0] * x[:, 2]}}))
    assert rows['a']['sigma'] > 0.1 and rows['c']['sigma'] > 0.1
    assert rows['b']['mu_star'] == 0.0


def test_sobol_gives_the_variance_to_the_parameter_that_matters():
    d = design('sobol', n=128, seed=2)
    rows = analyze(d, {'toy': {'y': cheap_model(d.matrix)}})
    assert rows[0]['parameter'] == 'a'
    assert rows[0]['ST'] == pytest.approx(1.0, abs=0.1)
    assert by_parameter(rows)['c']['ST'] == pytest.approx(0.0, abs=1e-9)


def test_oat_swings_and_the_files(tmp_path):
    d = design('oat')
    rows = analyze(d, {'toy': {'y': cheap_model(d.matrix)}})
    got = by_parameter(rows)
    assert got['a']['swing'] == pytest.approx(5.0) and got['b']['swing'] == pytest.approx(0.1)
    assert got['a']['base'] == pytest.approx(5.0 * 0.5 + 0.01 * 15.0)
    paths = write_sensitivity(tmp_path, d, rows)
    assert paths['tornado'].read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert paths['csv'].read_text().splitlines()[0].startswith('ride,output,rank,parameter')


def test_an_output_not_finite_everywhere_gets_nan_indices():
    d = design('morris', n=4, seed=1)
    y = cheap_model(d.matrix)
    y[3] = math.inf
    rows = analyze(d, {'toy': {'y': y}})
    assert all(math.isnan(r['mu_star']) and r['runs_nonfinite'] == 1 for r in rows)


def test_the_designs_are_registered_with_the_sweep():
    assert {'morris', 'sobol', 'oat'} <= set(DESIGNS)
    a = sampled(RANGES, 3, 7, 'morris', {'levels': 6})
    b = sampled(RANGES, 3, 7, 'morris', {'levels': 6})
    assert [v.values for v in a] == [v.values for v in b]  # the seed fixes the design


@pytest.mark.parametrize(('method', 'ranges', 'n', 'options', 'message'), [
    ('morris', {'a': (2.0, 1.0)}, 4, {}, 'vary: a: empty range'),
    ('morris', {'a': (1.0, 1.0)}, 4, {}, 'vary: a: empty range'),
    ('morris', RANGES, 1, {}, 'Morris needs at least 2 trajectories'),
    ('morris', RANGES, 4, {'levels': 1}, 'sample: levels'),
    ('morris', RANGES, 4, {'trajectories': 3}, "'trajectories': not an option of morris"),
    ('sobol', RANGES, 100, {}, 'Sobol needs a power of 2'),
])
def test_bad_designs_are_one_line_errors(method, ranges, n, options, message):
    with pytest.raises(DtwinError, match=message) as info:
        sampled(ranges, n, 1, method, options)
    assert '\n' not in str(info.value)
