"""Global sensitivity designs with SALib: Morris elementary effects, Sobol indices, and the
one-at-a-time low/high swing, over parameters named as in a sweep spec.

Input: a spec's `design:` mapping (`method: morris | sobol | oat`, `trajectories`, `levels`,
`seed`, `samples`, `outputs`) and its `vary:` ranges `{spec name: {from: LOW, to: HIGH}}`
(`parse_design`). `Design.variants()` gives one `{spec name: value}` per model run, in SALib's
sample order; run them (the sweep's runner, or any loop) and hand the outputs back as
`{ride: {output: array over the variants}}` to `analyze`, which returns one row per (ride,
output, parameter):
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
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError

METHODS = ('morris', 'sobol', 'oat')
DEFAULT_OUTPUTS = ('wh_per_km', 'range_km', 't_0_50_s')
DESIGN_KEYS = {'method', 'trajectories', 'levels', 'seed', 'samples', 'outputs'}
INDEX_COLUMNS = {
    'morris': ('mu_star', 'mu', 'sigma', 'mu_star_conf'),
    'sobol': ('S1', 'S1_conf', 'ST', 'ST_conf'),
    'oat': ('base', 'at_low', 'at_high', 'swing'),
}
RANK_BY = {'morris': 'mu_star', 'sobol': 'ST', 'oat': 'swing'}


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
    method: str
    factors: tuple[Factor, ...]
    trajectories: int = 10  # Morris: trajectories (SALib's N)
    levels: int = 4  # Morris: grid levels p
    samples: int = 64  # Sobol: base samples N (a power of 2)
    seed: int = 1
    outputs: tuple[str, ...] = DEFAULT_OUTPUTS

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.factors]

    def problem(self) -> dict[str, Any]:
        """SALib's problem dictionary."""
        return {'num_vars': len(self.factors), 'names': self.names,
                'bounds': [[f.low, f.high] for f in self.factors]}

    @cached_property
    def matrix(self) -> np.ndarray:
        """The design matrix, one row per model run (computed once, deterministic in seed)."""
        return _sample(self)

    def variants(self) -> list[dict[str, float]]:
        return [{name: float(x) for name, x in zip(self.names, row, strict=True)}
                for row in self.matrix]


def _int_option(design: Mapping[str, Any], key: str, default: int, minimum: int) -> int:
    value = design.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise DtwinError(f'design.{key}: expected an integer >= {minimum}, got {value!r}')
    return value


def _factor(name: str, entry: Any) -> Factor:
    if not isinstance(entry, Mapping) or not {'from', 'to'} <= set(entry):
        raise DtwinError(f'vary.{name}: a sampled design needs a range {{from: LOW, to: HIGH}}, '
                         f'got {entry!r}')
    extra = set(entry) - {'from', 'to', 'steps'}
    if extra:
        raise DtwinError(f'vary.{name}: unknown key {sorted(extra)[0]!r} (expected from, to)')
    try:
        low, high = float(entry['from']), float(entry['to'])
    except (TypeError, ValueError):
        raise DtwinError(f'vary.{name}: from and to must be numbers') from None
    if not (math.isfinite(low) and math.isfinite(high)) or low >= high:
        raise DtwinError(f'vary.{name}: empty range (from {low:g} >= to {high:g})')
    return Factor(str(name), low, high)


def parse_design(design: Any, vary: Any) -> Design:
    """The `design:` mapping and the `vary:` ranges of a spec as a Design; DtwinError (one line,
    naming the key) on an unknown method or key, a bad count, or an empty range."""
    if not isinstance(design, Mapping):
        raise DtwinError(f'design: expected a mapping (method: morris, ...), got {design!r}')
    unknown = set(design) - DESIGN_KEYS
    if unknown:
        raise DtwinError(f'design: unknown key {sorted(unknown)[0]!r} '
                         f'(expected one of: {", ".join(sorted(DESIGN_KEYS))})')
    method = design.get('method')
    if method not in METHODS:
        raise DtwinError(f'design.method: {method!r} is not one of {", ".join(METHODS)}')
    if not isinstance(vary, Mapping) or not vary:
        raise DtwinError('vary: a sampled design needs at least one parameter range')
    factors = tuple(_factor(name, entry) for name, entry in vary.items())
    outputs = design.get('outputs', list(DEFAULT_OUTPUTS))
    if isinstance(outputs, str):
        outputs = [outputs]
    if not outputs or not all(isinstance(o, str) and o for o in outputs):
        raise DtwinError(f'design.outputs: expected a list of output names, got {outputs!r}')
    samples = _int_option(design, 'samples', 64, 2)
    if method == 'sobol' and samples & (samples - 1):
        raise DtwinError(f'design.samples: Sobol needs a power of 2, got {samples}')
    return Design(method=method, factors=factors,
                  trajectories=_int_option(design, 'trajectories', 10, 2),
                  levels=_int_option(design, 'levels', 4, 2),
                  samples=samples, seed=_int_option(design, 'seed', 1, 0),
                  outputs=tuple(outputs))


def _sample(design: Design) -> np.ndarray:
    if design.method == 'oat':  # mid-range base, then each factor at its low and high end
        mid = np.array([f.mid for f in design.factors])
        rows = [mid]
        for i, f in enumerate(design.factors):
            for value in (f.low, f.high):
                row = mid.copy()
                row[i] = value
                rows.append(row)
        return np.array(rows)
    if design.method == 'morris':
        from SALib.sample import morris as morris_sample
        return morris_sample.sample(design.problem(), design.trajectories,
                                    num_levels=design.levels, seed=design.seed)
    from SALib.sample import sobol as sobol_sample
    return sobol_sample.sample(design.problem(), design.samples, calc_second_order=False,
                               seed=design.seed)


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
                raise DtwinError(f'design.outputs: {output!r} is not a result of the runs '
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
    if design.method == 'morris':
        meta.update(trajectories=design.trajectories, levels=design.levels)
    if design.method == 'sobol':
        meta.update(samples=design.samples)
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
