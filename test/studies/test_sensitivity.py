"""Sensitivity designs (studies/sensitivity.py) on cheap models whose answer is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.studies.sensitivity import analyze, parse_design, write_sensitivity

VARY = {'a': {'from': 0.0, 'to': 1.0}, 'b': {'from': 10.0, 'to': 20.0},
        'c': {'from': -1.0, 'to': 1.0}}


def cheap_model(x: np.ndarray) -> np.ndarray:
    """Only a matters much, b a little (0.1 over its range), c not at all."""
    return 5.0 * x[:, 0] + 0.01 * x[:, 1]


def design(method: str, **options):
    return parse_design({'method': method, 'outputs': ['y'], **options}, VARY)


def by_parameter(rows):
    return {r['parameter']: r for r in rows}


def test_morris_ranks_the_one_parameter_that_matters_first():
    d = design('morris', trajectories=10, levels=4, seed=1)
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
    d = design('morris', trajectories=12, levels=4, seed=3)
    x = d.matrix
    rows = by_parameter(analyze(d, {'toy': {'y': x[:, 0] * x[:, 2]}}))
    assert rows['a']['sigma'] > 0.1 and rows['c']['sigma'] > 0.1
    assert rows['b']['mu_star'] == 0.0


def test_sobol_gives_the_variance_to_the_parameter_that_matters():
    d = design('sobol', samples=128, seed=2)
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
    d = design('morris', trajectories=4, seed=1)
    y = cheap_model(d.matrix)
    y[3] = math.inf
    rows = analyze(d, {'toy': {'y': y}})
    assert all(math.isnan(r['mu_star']) and r['runs_nonfinite'] == 1 for r in rows)


@pytest.mark.parametrize(('design_block', 'vary', 'message'), [
    ({'method': 'morris'}, {'a': {'from': 2.0, 'to': 1.0}}, 'vary.a: empty range'),
    ({'method': 'morris'}, {'a': {'from': 1.0, 'to': 1.0}}, 'vary.a: empty range'),
    ({'method': 'morris'}, {'a': [1, 2, 3]}, 'vary.a: a sampled design needs a range'),
    ({'method': 'anova'}, VARY, 'design.method'),
    ({'method': 'morris', 'trajectory': 3}, VARY, "design: unknown key 'trajectory'"),
    ({'method': 'morris', 'levels': 1}, VARY, 'design.levels'),
    ({'method': 'sobol', 'samples': 100}, VARY, 'design.samples: Sobol needs a power of 2'),
])
def test_bad_designs_are_one_line_errors(design_block, vary, message):
    with pytest.raises(DtwinError, match=message) as info:
        parse_design(design_block, vary)
    assert '\n' not in str(info.value)
