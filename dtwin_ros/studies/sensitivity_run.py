"""Run a sensitivity study: a sweep spec whose `sample:` is a sensitivity design (morris, sobol,
oat: studies/sensitivity.py), run by the sweep, then analysed.

`load_sensitivity(path)` -> (StudySpec, Design): the spec parsed by the sweep (studies/spec.py;
the designs are registered there, so the variants are the design's rows, in order) and the
Design rebuilt from the spec's ranges, the variants' values and the `sample:` options.
`run_sensitivity(spec, design, out_dir, ...)`: the sweep's run_study (Dask tasks: every variant
on every ride plus its full-throttle run; OUT/results.csv, results.parquet, run.json), then per
ride and output the analysis -> OUT/sensitivity.csv, sensitivity.json, tornado.png.
range_km needs the spec's `to_cutoff: true` (the default), which rides each variant down to the
pack's cut-off (the costly part).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.breakdown import BREAKDOWN_TERMS
from dtwin_ros.params import read_yaml
from dtwin_ros.studies.runner import RunStats
from dtwin_ros.studies.sensitivity import METHODS, Design, analyze, design_of, write_sensitivity
from dtwin_ros.studies.spec import StudySpec, load_spec
from dtwin_ros.studies.sweep import ride_names, run_study
from dtwin_ros.studies.table import METRICS
from dtwin_ros.studies.variants import range_bounds

# What a sensitivity study can rank: the numeric results of ride_metrics and performance_metrics
# (studies/metrics.py, cutoff.py), checked before any run.
OUTPUTS = (*METRICS, 'distance_km', 'avg_speed_kmh', 'duration_s', 'soc_start',
           'time_at_current_limit_s', 'trace_max_kmh', 'trace_shortfall_s', 'usable_range_km',
           'range_cutoff_km', 'range_laps', 'range_ocv_wh', 'range_soc_end',
           'range_voltage_end_v', 'ocv_side_wh', 'top_speed_drift_kmh',
           *(f'{term}_wh' for term in BREAKDOWN_TERMS))


def load_sensitivity(path: str | Path) -> tuple[StudySpec, Design]:
    path = Path(path)
    spec = load_spec(path)  # every error of the spec, one line
    raw = read_yaml(path, 'spec file')
    sample = raw.get('sample')
    if not isinstance(sample, dict) or sample.get('method') not in METHODS:
        method = sample.get('method') if isinstance(sample, dict) else None
        raise DtwinError(f'{path}: sample: method {method!r}: dtwin sensitivity needs '
                         f'{", ".join(METHODS)} (a grid or lhs study is `dtwin sweep`)')
    ranges = {name: range_bounds(name, raw['vary'][name], f'{path}: vary')
              for name in spec.parameters}
    matrix = np.array([[v.values[name] for name in spec.parameters] for v in spec.variants])
    options = {k: v for k, v in sample.items() if k not in ('n', 'seed', 'method')}
    design = design_of(sample['method'], ranges, matrix, options, int(sample.get('seed', 0)))
    unknown = [o for o in design.outputs if o not in OUTPUTS]
    if unknown:
        raise DtwinError(f'{path}: sample: outputs: {unknown[0]!r} unknown (expected some of '
                         f'{", ".join(OUTPUTS)})')
    if 'range_km' in design.outputs and not spec.to_cutoff:
        raise DtwinError(f'{path}: sample: outputs: range_km needs to_cutoff: true')
    return spec, design


def outputs_by_ride(spec: StudySpec, design: Design, rows: list[dict[str, Any]]
                    ) -> dict[str, dict[str, np.ndarray]]:
    """{ride: {output: values in the variants' order}} from the sweep's rows (NaN if missing)."""
    at = {(r['variant'], r['ride']): r for r in rows}
    out: dict[str, dict[str, np.ndarray]] = {}
    for ride in ride_names(spec.rides):
        out[ride] = {}
        for output in design.outputs:
            values = [at.get((v.name, ride), {}).get(output) for v in spec.variants]
            if all(x is None for x in values):
                continue  # not a result at all: analyze names it
            out[ride][output] = np.array([np.nan if x is None else float(x) for x in values])
    return out


def run_sensitivity(spec: StudySpec, design: Design, out_dir: str | Path, *,
                    scheduler: str | None = None, workers: int | None = None,
                    progress: Any = None, stats: RunStats | None = None
                    ) -> tuple[list[dict[str, Any]], dict[str, Path]]:
    """The sweep's runs, then the analysis and its files: (sensitivity rows, paths)."""
    out = Path(out_dir)
    runs = run_study(spec, out, scheduler=scheduler, workers=workers, progress=progress,
                     stats=stats)
    rows = analyze(design, outputs_by_ride(spec, design, runs))
    paths = write_sensitivity(out, design, rows)
    paths['results'] = out / 'results.csv'
    return rows, paths
