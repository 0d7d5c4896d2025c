"""Global sensitivity designs with SALib: Morris elementary effects, Sobol indices, and the
one-at-a-time low/high swing, over the parameters a sweep spec varies.

Sampling: the designs register with the sweep (studies/variants.py DESIGNS) as `sample: {method:
morris | sobol | oat, n, seed, ...}` over the spec's `vary:` ranges `{from, to}`; options
`levels` (Morris grid, default 4) and `outputs` (what `analyze` ranks, default DEFAULT_OUTPUTS).
  morris: n trajectories x (k + 1) runs;  sobol: Saltelli, n (a power of 2) x (k + 2) runs;
  oat: the mid-range base, then each parameter at its low and its high end (2k + 1 runs; n unused).
Analysis: `design_of(method, ranges, matrix, options)` then `analyze(design, {ride: {output:
array over the variants}})`: one row per (ride, output, parameter):
  morris: mu_star, mu, sigma, mu_star_conf (output units per full range of the parameter);
  sobol:  S1, S1_conf, ST, ST_conf (fractions of the output variance);
  oat:    base (all mid-range), at_low, at_high (the output with one parameter at its low or
          high end, the others mid-range), swing = at_high - at_low.
`write_sensitivity` writes OUT/sensitivity.csv, sensitivity.json and tornado.png.
Why these choices: docs/SENSITIVITY.md.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.studies.variants import register_design

METHODS = ('morris', 'sobol', 'oat')
DEFAULT_OUTPUTS = ('wh_per_km', 'range_km', 't_0_50_s')
OPTIONS = {'morris': ('levels', 'outputs'), 'sobol': ('outputs',), 'oat': ('outputs',)}
INDEX_COLUMNS = {
    'morris': ('mu_star', 'mu', 'sigma', 'mu_star_conf'),
    'sobol': ('S1', 'S1_conf', 'ST', 'ST_conf'),
    'oat': ('base', 'at_low', 'at_high', 'swing'),
}
RANK_BY = {'morris': 'mu_star', 'sobol': 'ST', 'oat': 'swing'}
SIGNED = {'morris': 'mu', 'sobol': 'S1', 'oat': 'base'}  # printed beside RANK_BY


@dataclass(frozen=True)
class Factor:
    """One varied parameter: its spec name and the range sampled, low < high."""

    name: str
    low: float
    high: float

    @property
    def mid(self) -> float:
        return 0.5 * (self.low + self.high)


@dataclass(frozen=True)
class Design:
    """A sampled design: the method, the factors, the design matrix (one row per run, the
    factors' order) and the options of the analysis."""

    method: str
    factors: tuple[Factor, ...]
    matrix: np.ndarray
    levels: int = 4  # Morris grid levels p
    outputs: tuple[str, ...] = DEFAULT_OUTPUTS
    seed: int = 0  # the analysis' bootstrap (confidence intervals)

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.factors]

    def problem(self) -> dict[str, Any]:
        """SALib's problem dictionary."""
        return {'num_vars': len(self.factors), 'names': self.names,
                'bounds': [[f.low, f.high] for f in self.factors]}


def _factors(ranges: Mapping[str, tuple[float, float]]) -> tuple[Factor, ...]:
    factors = []
    for name, (low, high) in ranges.items():
        if not (math.isfinite(low) and math.isfinite(high)) or low >= high:
            raise DtwinError(f'vary: {name}: empty range (from {low:g} >= to {high:g})')
        factors.append(Factor(str(name), float(low), float(high)))
    if not factors:
        raise DtwinError('vary: a sampled design needs at least one {from, to} range')
    return tuple(factors)


def _levels(options: Mapping[str, Any]) -> int:
    levels = options.get('levels', 4)
    if isinstance(levels, bool) or not isinstance(levels, int) or levels < 2:
        raise DtwinError(f'sample: levels: expected a whole number >= 2, got {levels!r}')
    return levels


def _outputs(options: Mapping[str, Any]) -> tuple[str, ...]:
    outputs = options.get('outputs', list(DEFAULT_OUTPUTS))
    if isinstance(outputs, str):
        outputs = [outputs]
    if not isinstance(outputs, list) or not outputs or not all(
            isinstance(o, str) and o for o in outputs):
        raise DtwinError(f'sample: outputs: expected a list of output names, got {outputs!r}')
    return tuple(outputs)


def _check_options(method: str, options: Mapping[str, Any]) -> None:
    unknown = sorted(set(options) - set(OPTIONS[method]))
    if unknown:
        raise DtwinError(f'sample: {unknown[0]!r}: not an option of {method} '
                         f'(options: {", ".join(OPTIONS[method])})')


def design_of(method: str, ranges: Mapping[str, tuple[float, float]], matrix: Any,
              options: Mapping[str, Any] | None = None, seed: int = 0) -> Design:
    """The Design of a sampled study (its variants' values as `matrix`, factor order)."""
    if method not in METHODS:
        raise DtwinError(f'sample: method {method!r}: not a sensitivity design (expected one '
                         f'of {", ".join(METHODS)})')
    options = dict(options or {})
    _check_options(method, options)
    factors = _factors(ranges)
    x = np.asarray(matrix, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(factors):
        raise DtwinError(f'{method}: design matrix of shape {x.shape} for {len(factors)} '
                         'parameters')
    return Design(method, factors, x, _levels(options), _outputs(options), int(seed))


def sample_design(method: str, ranges: Mapping[str, tuple[float, float]], n: int,
                  rng: np.random.Generator, **options: Any) -> np.ndarray:
    """The design matrix of `method` (the sweep's design-function signature)."""
    _check_options(method, options)
    factors = _factors(ranges)
    problem = {'num_vars': len(factors), 'names': [f.name for f in factors],
               'bounds': [[f.low, f.high] for f in factors]}
    if method == 'oat':  # mid-range base, then each factor at its low and high end
        mid = np.array([f.mid for f in factors])
        rows = [mid]
        for i, f in enumerate(factors):
            for value in (f.low, f.high):
                row = mid.copy()
                row[i] = value
                rows.append(row)
        return np.array(rows)
    if method == 'morris':
        if n < 2:
            raise DtwinError(f'sample: n {n}: Morris needs at least 2 trajectories')
        from SALib.sample import morris as morris_sample
        return morris_sample.sample(problem, n, num_levels=_levels(options), seed=rng)
    if n < 2 or n & (n - 1):
        raise DtwinError(f'sample: n {n}: Sobol needs a power of 2 (e.g. 64)')
    from SALib.sample import sobol as sobol_sample
    return sobol_sample.sample(problem, n, calc_second_order=False, seed=rng)


for _method in METHODS:  # sample: {method: morris | sobol | oat} in a sweep spec
    register_design(_method)(partial(sample_design, _method))


def _indices(design: Design, y: np.ndarray) -> dict[str, np.ndarray]:
    problem, x = design.problem(), design.matrix
    if design.method == 'oat':
        k = len(design.factors)
        low, high = y[1::2][:k], y[2::2][:k]
        return {'base': np.full(k, y[0]), 'at_low': low, 'at_high': high, 'swing': high - low}
    if design.method == 'morris':
        from SALib.analyze import morris as morris_analyze
        si = morris_analyze.analyze(problem, x, y, num_levels=design.levels, seed=design.seed)
    else:
        from SALib.analyze import sobol as sobol_analyze
        si = sobol_analyze.analyze(problem, y, calc_second_order=False, seed=design.seed)
    return {key: np.asarray(si[key], dtype=float) for key in INDEX_COLUMNS[design.method]}


def analyze(design: Design, outputs: Mapping[str, Mapping[str, Sequence[float]]]
            ) -> list[dict[str, Any]]:
    """One row per (ride, output, parameter), ranked within each (ride, output) by mu_star,
    ST or |swing|. An output that is not finite in every run gets NaN indices and `runs_nonfinite`
    says in how many."""
    n_runs = len(design.matrix)
    rows: list[dict[str, Any]] = []
    for ride, by_output in outputs.items():
        for output in design.outputs:
            if output not in by_output:
                raise DtwinError(f'sample: outputs: {output!r} is not a result of the runs '
                                 f'(have: {", ".join(sorted(by_output))})')
            y = np.asarray(by_output[output], dtype=float)
            if y.shape != (n_runs,):
                raise DtwinError(f'{ride}: {output}: {y.size} results for {n_runs} runs')
            bad = int(np.count_nonzero(~np.isfinite(y)))
            k = len(design.factors)
            nan = np.full(k, np.nan)
            si = ({c: nan for c in INDEX_COLUMNS[design.method]} if bad
                  else _indices(design, y))
            key = np.abs(si[RANK_BY[design.method]])
            order = np.argsort(-np.nan_to_num(key, nan=-1.0), kind='stable')
            for rank, i in enumerate(order, start=1):
                row = {'ride': ride, 'output': output, 'parameter': design.factors[i].name,
                       'low': design.factors[i].low, 'high': design.factors[i].high,
                       'rank': rank}
                row.update({c: float(si[c][i]) for c in INDEX_COLUMNS[design.method]})
                row['runs'] = n_runs
                row['runs_nonfinite'] = bad
                rows.append(row)
    return rows


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + '.tmp')
    tmp.write_text(text, encoding='utf-8')
    os.replace(tmp, path)


def write_tables(out_dir: Path, design: Design, rows: list[dict[str, Any]]) -> dict[str, Path]:
    """sensitivity.csv (one row per ride, output, parameter) and sensitivity.json (the design
    and the same rows)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    columns = ['ride', 'output', 'rank', 'parameter', 'low', 'high',
               *INDEX_COLUMNS[design.method], 'runs', 'runs_nonfinite']
    csv_path = out_dir / 'sensitivity.csv'
    tmp = csv_path.with_suffix('.csv.tmp')
    with tmp.open('w', newline='', encoding='utf-8') as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, csv_path)
    meta = {'method': design.method, 'seed': design.seed, 'runs': len(design.matrix),
            'factors': [{'name': f.name, 'low': f.low, 'high': f.high} for f in design.factors],
            'outputs': list(design.outputs), 'rank_by': RANK_BY[design.method]}
    k = len(design.factors)
    if design.method == 'morris':
        meta.update(trajectories=len(design.matrix) // (k + 1), levels=design.levels)
    if design.method == 'sobol':
        meta.update(samples=len(design.matrix) // (k + 2))
    json_path = out_dir / 'sensitivity.json'
    _atomic_write(json_path, json.dumps({'design': meta, 'rows': rows}, indent=1,
                                        allow_nan=True) + '\n')
    return {'csv': csv_path, 'json': json_path}


def write_sensitivity(out_dir: str | Path, design: Design, rows: list[dict[str, Any]]
                      ) -> dict[str, Path]:
    """The tables and tornado.png in out_dir."""
    from dtwin_ros.studies.tornado import plot_tornado
    out = Path(out_dir)
    paths = write_tables(out, design, rows)
    paths['tornado'] = plot_tornado(out / 'tornado.png', design.method, rows)
    return paths
