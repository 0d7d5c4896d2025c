"""Figure 18 of the paper for a trip bag: how the twin's predictions move with its estimated
environmental inputs (Section 5.4.1, trip 6: wind and road grade each changed by +-50 %).

Method, as the paper's: the trip replayed open loop (the recorded throttle and brake, Section
5.3's processed inputs: RideSpec mode 'replay'), one input at a time scaled by (1 + change/100)
for each change in `changes_pct` (grade as rise/run, wind as the headwind of eq. 43:
studies/rides.py), the other at its estimate; every run is compared with the unscaled replay.
Outputs per run: battery terminal energy (Wh), average speed (distance / ride time, km/h) and
their % change from the unscaled replay (`energy_change_pct`, `speed_change_pct`).

Input: a trip bag path, a TwinConfig (the trip's metadata is applied on top), the changes.
Runs: one task each (studies/runner.py run_tasks: this process, a LocalCluster or a scheduler).
Output: `figure18_rows` (plain dicts), `write_figure18` -> figure18.csv, figure18.md (with the
paper's maxima next to the changes at the extremes), figure18.png and figure18.svg (panels (a)
energy, (b) average speed, like the paper's). PAPER_MAX_PCT: the paper's "maximum changes".
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import TwinConfig
from dtwin_ros.studies.metrics import ride_metrics
from dtwin_ros.studies.rides import RideSpec
from dtwin_ros.studies.runner import Task, run_tasks

INPUTS = ('wind', 'grade')
CHANGES_PCT = (-50.0, -25.0, 0.0, 25.0, 50.0)
# Section 5.4.1: "a 50% change in wind speed results in maximum changes in energy consumption
# and average speed of -0.5% and 4.0%"; road gradient: -0.2% and 0.5%.
PAPER_MAX_PCT = {'wind': {'energy': -0.5, 'speed': 4.0}, 'grade': {'energy': -0.2, 'speed': 0.5}}
COLUMNS = ('input', 'change_pct', 'grade_scale', 'wind_scale', 'energy_wh', 'avg_speed_kmh',
           'wh_per_km', 'distance_km', 'energy_change_pct', 'speed_change_pct')


def figure18_rides(bag: str | Path, changes_pct: Sequence[float] = CHANGES_PCT
                   ) -> list[tuple[str, float, RideSpec]]:
    """(input, change %, RideSpec) for the unscaled replay first, then each input and change."""
    changes = sorted({float(c) for c in changes_pct} - {0.0})
    if not changes or any(not math.isfinite(c) or c <= -100.0 for c in changes):
        raise DtwinError(f'figure18: changes_pct {list(changes_pct)!r}: need non-zero changes '
                         'above -100 %')
    path = Path(bag)
    points = [('base', 0.0, RideSpec(path, 'replay'))]
    for name in INPUTS:
        for change in changes:
            scale = 1.0 + change / 100.0
            points.append((name, change, RideSpec(
                path, 'replay', grade_scale=scale if name == 'grade' else 1.0,
                wind_scale=scale if name == 'wind' else 1.0)))
    return points


def figure18_rows(config: TwinConfig, bag: str | Path, changes_pct: Sequence[float] = CHANGES_PCT,
                  *, scheduler: str | None = None, workers: int | None = 0,
                  progress: Any = None, engine: str = 'fused') -> list[dict[str, Any]]:
    """Run the study (the sweep's runner: workers 0 in this process, N a LocalCluster, or a
    scheduler) and return one row per (input, change), the base rows included."""
    points = figure18_rides(bag, changes_pct)
    tasks = [Task(f'figure18|{ride.name}', ride_metrics, (config, ride),
                  {'to_cutoff': False, 'engine': engine})
             for _, _, ride in points]
    results = run_tasks(tasks, scheduler=scheduler, workers=workers, progress=progress)
    base = results[0]
    rows = []
    for (name, change, ride), metrics in zip(points, results, strict=True):
        for inp in (INPUTS if name == 'base' else (name,)):  # the base row joins both lines
            rows.append({
                'input': inp, 'change_pct': change, 'grade_scale': ride.grade_scale,
                'wind_scale': ride.wind_scale, 'energy_wh': metrics['energy_wh'],
                'avg_speed_kmh': metrics['avg_speed_kmh'], 'wh_per_km': metrics['wh_per_km'],
                'distance_km': metrics['distance_km'],
                'energy_change_pct': 100.0 * (metrics['energy_wh'] / base['energy_wh'] - 1.0),
                'speed_change_pct': 100.0 * (metrics['avg_speed_kmh'] / base['avg_speed_kmh']
                                             - 1.0)})
    return sorted(rows, key=lambda r: (INPUTS.index(r['input']), r['change_pct']))


def extremes(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per input, the energy and speed changes (%) at its largest decrease and increase
    (keys energy_minus, energy_plus, speed_minus, speed_plus)."""
    out: dict[str, dict[str, float]] = {}
    for name in INPUTS:
        mine = sorted((r for r in rows if r['input'] == name), key=lambda r: r['change_pct'])
        out[name] = {f'{key}_{side}': row[f'{key}_change_pct']
                     for side, row in (('minus', mine[0]), ('plus', mine[-1]))
                     for key in ('energy', 'speed')}
    return out


def _markdown(rows: list[dict[str, Any]], trip: str) -> str:
    lines = [f'# Figure 18 on {trip}: energy and average speed against wind and grade', '',
             'Open-loop replay of the recorded throttle and brake, one input scaled at a time '
             '(docs/SENSITIVITY.md).', '',
             '| input | change % | energy Wh | energy change % | avg speed km/h | '
             'speed change % |', '|---|---:|---:|---:|---:|---:|']
    for r in rows:
        lines.append(f"| {r['input']} | {r['change_pct']:+.0f} | {r['energy_wh']:.2f} | "
                     f"{r['energy_change_pct']:+.3f} | {r['avg_speed_kmh']:.2f} | "
                     f"{r['speed_change_pct']:+.3f} |")
    low, high = rows[0]['change_pct'], rows[-1]['change_pct']
    lines += ['', f'| input | energy change % at {low:+.0f} % / {high:+.0f} % | paper (max) | '
              f'speed change % at {low:+.0f} % / {high:+.0f} % | paper (max) |',
              '|---|---:|---:|---:|---:|']
    for name, got in extremes(rows).items():
        paper = PAPER_MAX_PCT[name]
        lines.append(f"| {name} | {got['energy_minus']:+.2f} / {got['energy_plus']:+.2f} | "
                     f"{paper['energy']:+.1f} | {got['speed_minus']:+.2f} / "
                     f"{got['speed_plus']:+.2f} | {paper['speed']:+.1f} |")
    return '\n'.join(lines) + '\n'


def _plot(rows: list[dict[str, Any]], trip: str, paths: Sequence[Path]) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, title in ((axes[0], 'energy_change_pct', '(a) predicted energy consumption'),
                           (axes[1], 'speed_change_pct', '(b) average vehicle speed')):
        for name, style in (('wind', 'o-'), ('grade', 's--')):
            mine = [r for r in rows if r['input'] == name]
            ax.plot([r['change_pct'] for r in mine], [r[key] for r in mine], style,
                    label=f'{name} speed' if name == 'wind' else 'road gradient')
        ax.axhline(0.0, color='black', lw=0.6)
        ax.set_xlabel('change in input (%)')
        ax.set_ylabel('change in output (%)')
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f'Effect of the approximated environmental inputs ({trip})', fontsize=10)
    fig.tight_layout()
    for path in paths:
        tmp = path.with_name(path.stem + '.tmp' + path.suffix)
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    plt.close(fig)


def write_figure18(out_dir: str | Path, rows: list[dict[str, Any]], trip: str
                   ) -> dict[str, Path]:
    """figure18.csv, figure18.md, figure18.png, figure18.svg in out_dir."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {'csv': out / 'figure18.csv', 'md': out / 'figure18.md',
             'png': out / 'figure18.png', 'svg': out / 'figure18.svg'}
    tmp = paths['csv'].with_suffix('.csv.tmp')
    with tmp.open('w', newline='', encoding='utf-8') as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, paths['csv'])
    tmp = paths['md'].with_suffix('.md.tmp')
    tmp.write_text(_markdown(rows, trip), encoding='utf-8')
    os.replace(tmp, paths['md'])
    _plot(rows, trip, (paths['png'], paths['svg']))
    return paths
