"""Run a sensitivity study: a spec's sampled design over the twin, then the analysis and files.

Input: a `SensitivityStudy` (base config, rides, Design) or a spec file (`load_study`: the sweep
spec's `config`, `rides` and `vary` keys plus a `design:` block, studies/sensitivity.py).
For each sampled variant (`Design.variants()`) and ride: `ride_metrics` on the variant's config
(range to the cut-off only when range_km is an output), plus `performance_metrics` once per
variant when top_speed_kmh or t_0_50_s is; the runs go through `runner(func, *iterables)`, a
map (default: the builtin one, in this process; the CLI passes the sweep's Dask runner).
Output: `{ride: {output: array over the variants}}` for `analyze`, and `run_study` writes
OUT/sensitivity.csv, sensitivity.json, tornado.png and runs.csv (one row per variant and ride:
the sampled values and the outputs).
"""

from __future__ import annotations

import csv
import os
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import TwinConfig, load_config
from dtwin_ros.studies.metrics import performance_metrics, ride_metrics
from dtwin_ros.studies.rides import PACKAGE_ROOT, RideSpec, ride_spec
from dtwin_ros.studies.sensitivity import Design, analyze, parse_design, write_sensitivity

PERFORMANCE_OUTPUTS = ('top_speed_kmh', 't_0_50_s', 'top_speed_drift_kmh')
Runner = Callable[..., Iterable[Any]]  # map(func, *iterables) -> results in order


def apply_variant(config: TwinConfig, variant: Mapping[str, Any]) -> TwinConfig:
    """{'node.key' or '/**.key': value} applied to config (stand-in for the sweep's
    studies/variants.py apply_variant until that branch lands)."""
    for name, value in variant.items():
        node, _, key = str(name).rpartition('.')
        if not node or not key:
            raise DtwinError(f'vary.{name}: expected node.parameter or /**.parameter')
        node = '*' if node == '/**' else node
        if node != '*' and node not in config.nodes:
            raise DtwinError(f'vary.{name}: unknown node {node!r}')
        try:
            config = config.with_overrides({node: {key: value}})
        except DtwinError as exc:
            raise DtwinError(f'vary.{name}: {str(exc).split(": ", 1)[-1]}') from None
    return config


@dataclass(frozen=True)
class SensitivityStudy:
    config: TwinConfig
    rides: tuple[RideSpec, ...]
    design: Design


def _config(spec: Mapping[str, Any], base_dir: Path, where: str) -> TwinConfig:
    layers = spec.get('config', [])
    if isinstance(layers, (str, Path)):
        layers = [layers]
    if not isinstance(layers, list):
        raise DtwinError(f'{where}: config: expected a list of parameter files')
    paths = []
    for layer in layers:
        path = Path(layer)
        found = [p for p in ((path,) if path.is_absolute() else (
            base_dir / path, PACKAGE_ROOT / path, Path(sys.prefix) / 'share' / 'dtwin_ros' / path))
                 if p.is_file()]
        if not found:
            raise DtwinError(f'{where}: config: {layer}: parameter file not found')
        paths.append(found[0])
    return load_config(*paths) if paths else load_config()


def study_from_spec(spec: Any, base_dir: Path, where: str) -> SensitivityStudy:
    """The study of a parsed spec mapping (DtwinError, one line, on a bad key)."""
    if not isinstance(spec, Mapping):
        raise DtwinError(f'{where}: expected a mapping with config, rides, vary, design')
    for key in ('rides', 'vary', 'design'):
        if key not in spec:
            raise DtwinError(f'{where}: missing key {key!r}')
    rides = spec['rides'] if isinstance(spec['rides'], list) else [spec['rides']]
    if not rides:
        raise DtwinError(f'{where}: rides: at least one ride')
    config = _config(spec, base_dir, where)
    design = parse_design(spec['design'], spec['vary'])
    probe = {f.name: f.mid for f in design.factors}
    apply_variant(config, probe)  # an unknown parameter fails here, before any run
    for factor in design.factors:  # and so does a range the parameter cannot take
        for value in (factor.low, factor.high):
            apply_variant(config, {**probe, factor.name: value})
    return SensitivityStudy(config, tuple(ride_spec(r, base_dir) for r in rides), design)


def load_study(path: str | Path) -> SensitivityStudy:
    path = Path(path)
    try:
        spec = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise DtwinError(f'{path}: spec file not found') from None
    except IsADirectoryError:
        raise DtwinError(f'{path}: is a directory, expected a spec file') from None
    except yaml.YAMLError as exc:
        raise DtwinError(f'{path}: not valid YAML ({str(exc).splitlines()[0]})') from None
    return study_from_spec(spec, path.parent, str(path))


def _ride_task(config: TwinConfig, variant: dict[str, float], ride: RideSpec,
               to_cutoff: bool) -> dict[str, Any]:
    return ride_metrics(apply_variant(config, variant), ride, to_cutoff=to_cutoff)


def _performance_task(config: TwinConfig, variant: dict[str, float]) -> dict[str, Any]:
    return performance_metrics(apply_variant(config, variant))


def evaluate(study: SensitivityStudy, runner: Runner = map
             ) -> tuple[list[dict[str, Any]], dict[str, dict[str, np.ndarray]]]:
    """Run every variant on every ride: (the run rows, {ride: {output: values by variant}})."""
    design, variants = study.design, study.design.variants()
    outputs = design.outputs
    to_cutoff = 'range_km' in outputs
    n, rides = len(variants), study.rides
    configs = [study.config] * (n * len(rides))
    task_variants = [v for v in variants for _ in rides]
    task_rides = [r for _ in variants for r in rides]
    results = list(runner(_ride_task, configs, task_variants, task_rides,
                          [to_cutoff] * len(configs)))
    perf: list[dict[str, Any]] = [{}] * n
    if any(o in PERFORMANCE_OUTPUTS for o in outputs):
        perf = list(runner(_performance_task, [study.config] * n, variants))
    rows = []
    for i, (variant, ride, metrics) in enumerate(zip(task_variants, task_rides, results,
                                                     strict=True)):
        rows.append({'variant': i // len(rides), 'ride': ride.name, **variant, **metrics,
                     **perf[i // len(rides)]})
    by_ride: dict[str, dict[str, np.ndarray]] = {}
    for ride in rides:
        mine = [r for r in rows if r['ride'] == ride.name]
        by_ride[ride.name] = {o: np.array([r.get(o, np.nan) for r in mine], dtype=float)
                              for o in outputs if o in mine[0]}
    return rows, by_ride


def _write_runs(path: Path, design: Design, rows: list[dict[str, Any]]) -> Path:
    columns = ['variant', 'ride', *design.names,
               *[o for o in design.outputs if o not in design.names]]
    tmp = path.with_suffix('.csv.tmp')
    with tmp.open('w', newline='', encoding='utf-8') as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction='ignore')
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)
    return path


def run_study(study: SensitivityStudy, out_dir: str | Path, runner: Runner = map
              ) -> tuple[list[dict[str, Any]], dict[str, Path]]:
    """Evaluate, analyze and write the files; (the sensitivity rows, their paths)."""
    runs, by_ride = evaluate(study, runner)
    rows = analyze(study.design, by_ride)
    out = Path(out_dir)
    paths = write_sensitivity(out, study.design, rows)
    paths['runs'] = _write_runs(out / 'runs.csv', study.design, runs)
    return rows, paths
