"""Design studies end to end: the same rows from a LocalCluster and in this process, the physics
of a gear and a pack sweep, the table's columns, the report, Ctrl-C keeping finished rows."""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from dtwin_ros.studies.spec import load_spec
from dtwin_ros.studies.sweep import run_study
from dtwin_ros.studies.sweep_report import (
    breakdown_figure,
    parameter_figure,
    pareto_front,
    write_report,
)
from dtwin_ros.studies.table import METRICS, parameters_of, read_table

ROOT = Path(__file__).resolve().parents[2]


def spec_file(folder: Path, ride: Path, vary: dict, **more) -> Path:
    path = folder / 'study.yaml'
    path.write_text(yaml.safe_dump({'rides': [str(ride)], 'vary': vary, **more}))
    return path


def same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a)
                      and math.isnan(b))


def test_gear_sweep_same_bits_on_a_local_cluster_and_quicker_launch_with_more_ratio(
        tmp_path, short_cycle):
    spec = load_spec(spec_file(tmp_path, short_cycle, {'/**.sprocket_ratio': [3.5, 4.5]},
                               to_cutoff=False))
    here = run_study(spec, tmp_path / 'here', workers=0)
    there = run_study(spec, tmp_path / 'cluster', workers=2)
    assert [r['variant'] for r in here] == ['sprocket_ratio=3.5', 'sprocket_ratio=4.5']
    assert len(here) == len(there) == 2
    for a, b in zip(here, there, strict=True):
        assert a.keys() == b.keys()
        assert all(same(a[k], b[k]) for k in a), [k for k in a if not same(a[k], b[k])]
    low, high = here
    assert high['t_0_50_s'] < low['t_0_50_s']  # more torque at the wheel (eq. 40-41)
    assert not low['trace_missed'] and not high['trace_missed']
    # the table: key columns, the varied parameter, the metrics, then the rest
    table = read_table(tmp_path / 'cluster' / 'results.parquet')
    columns = list(table[0])
    assert columns[:3] == ['variant', 'ride', '/**.sprocket_ratio']
    assert columns[3:3 + len(METRICS)] == list(METRICS)
    assert {'aero_wh', 'regen_wh', 'trace_missed', 'time_at_current_limit_s'} <= set(columns)
    assert parameters_of(tmp_path / 'cluster' / 'results.parquet') == ['/**.sprocket_ratio']
    csv_rows = read_table(tmp_path / 'cluster' / 'results.csv')
    assert [r['wh_per_km'] for r in csv_rows] == [r['wh_per_km'] for r in table]  # repr()
    run = yaml.safe_load((tmp_path / 'cluster' / 'run.json').read_text())
    assert run['complete'] and run['workers'] == 2 and run['tasks_done'] == 4


def test_capacity_sweep_gives_a_longer_range_to_the_cutoff_for_a_larger_pack(tmp_path,
                                                                            short_cycle):
    # small packs: the ride to the cut-off is a few laps of the 2-minute cycle
    spec = load_spec(spec_file(tmp_path, short_cycle, {'battery.capacity_ah': [2.0, 4.0]}))
    small, large = run_study(spec, tmp_path / 'out', workers=0)
    assert large['range_km'] > 1.8 * small['range_km'] > 0
    assert large['wh_per_km'] == pytest.approx(small['wh_per_km'], rel=0.05)


def test_report_has_the_plots_and_flags_a_missed_trace(tmp_path):
    rows = [{'variant': v, 'ride': ride, 'p': p, 'wh_per_km': 30 + p, 'range_km': 100 - 5 * p,
             't_0_50_s': 8 - p, 'distance_km': 2.0, 'aero_wh': 20.0, 'regen_wh': 3.0,
             'trace_missed': v == 'b' and ride == 'hill'}
            for v, p in (('a', 1.0), ('b', 2.0), ('c', 0.5)) for ride in ('flat', 'hill')]
    rows.append({**rows[0], 'variant': 'd', 't_0_50_s': 9.0, 'range_km': 50.0})  # dominated
    path = write_report(tmp_path, rows, ['p'], 'test study')
    html = path.read_text()
    for selector in ('id="fig-vs_p"', 'id="fig-pareto"', 'id="fig-breakdown"', 'id="results"',
                     'id="missed"', 'class="missed"'):
        assert selector in html
    assert 'b on hill' in html
    assert set(pareto_front([('a', 7.0, 95.0), ('b', 6.0, 90.0), ('d', 9.0, 50.0)])) == {'a', 'b'}


def test_report_axes_and_breakdown_labels_are_readable(tmp_path):
    """Axes name the parameter as a user writes it, without the `/**.` of a shared key; the
    breakdown's bars carry each variant's full name, horizontally, once per variant."""
    names = [f'gross_mass_kg={m:g},capacity_ah={c:g}' for m in (229.2, 313.2) for c in (30, 45)]
    rows = [{'variant': v, 'ride': ride, '/**.gross_mass_kg': float(v.split(',')[0][14:]),
             'battery.capacity_ah': 30.0, 'wh_per_km': 40.0 + i, 'range_km': 80.0 - i,
             'distance_km': 2.0, 'aero_wh': 20.0, 'rolling_wh': 10.0, 'regen_wh': 3.0}
            for i, v in enumerate(names) for ride in ('flat', 'hill')]
    fig = parameter_figure(rows, '/**.gross_mass_kg')
    assert [ax.get_xlabel() for ax in fig.axes] == ['gross_mass_kg', 'gross_mass_kg']
    fig = breakdown_figure(rows)
    first, second = fig.axes
    ticks = [t.get_text() for t in first.get_yticklabels()]
    assert sorted(ticks) == sorted(n.replace('=', ' = ').replace(',', ', ') for n in names)
    top = max(zip(first.get_yticks(), ticks, strict=True))[1]
    assert top == 'gross_mass_kg = 229.2, capacity_ah = 30'  # the first variant at the top
    assert all(t.get_rotation() == 0 for t in first.get_yticklabels())
    assert {t.get_text() for t in second.get_yticklabels()} == {''}  # shared rows, named once
    assert first.get_xlabel() == 'energy per km (Wh/km)'
    html = write_report(tmp_path, rows, ['/**.gross_mass_kg', 'battery.capacity_ah'],
                        'labels').read_text()
    assert '/**.' not in html and 'against gross_mass_kg' in html
    assert '<th>battery.capacity_ah</th>' in html


def test_ctrl_c_keeps_the_rows_already_finished(tmp_path):
    ride = ROOT / 'cycles' / 'wmtc_part1.csv'  # 600 s a ride: the sweep outlasts the interrupt
    spec = spec_file(tmp_path, ride, {'vehicle.drag_coefficient': [0.5 + 0.02 * i
                                                                   for i in range(12)]},
                     to_cutoff=False)
    out = tmp_path / 'out'
    env = {**os.environ, 'PYTHONUNBUFFERED': '1'}
    proc = subprocess.Popen([sys.executable, '-m', 'dtwin_ros.cli.main', 'sweep', str(spec),
                             '--out', str(out), '--workers', '1'], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        csv_path = out / 'results.csv'
        while time.monotonic() < deadline and proc.poll() is None:
            if csv_path.exists() and len(csv_path.read_text().splitlines()) >= 2:
                break
            time.sleep(0.1)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert 'interrupted' in stderr
    rows = read_table(out / 'results.parquet')
    assert 1 <= len(rows) < 12
    assert all(r['wh_per_km'] > 0 and r['ride'] == 'wmtc_part1' for r in rows)
    assert [r['variant'] for r in read_table(out / 'results.csv')] == [r['variant'] for r in rows]
    assert 'id="incomplete"' in (out / 'report.html').read_text()


def test_a_running_scheduler_gives_the_same_bits_as_this_process(tmp_path, short_cycle):
    # a cluster started apart from the sweep, joined by its address as `--scheduler` would be
    from distributed import LocalCluster

    from dtwin_ros.errors import DtwinError

    spec = load_spec(spec_file(tmp_path, short_cycle, {'/**.sprocket_ratio': [3.5, 4.5]},
                               to_cutoff=False))
    here = run_study(spec, tmp_path / 'here', workers=0)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host='127.0.0.1',
                      dashboard_address=None) as cluster:
        there = run_study(spec, tmp_path / 'there', scheduler=cluster.scheduler_address)
        with pytest.raises(DtwinError, match='give one or the other'):
            run_study(spec, tmp_path / 'both', scheduler=cluster.scheduler_address, workers=2)
    assert len(here) == len(there) == 2
    for a, b in zip(here, there, strict=True):
        assert all(same(a[k], b[k]) for k in a), [k for k in a if not same(a[k], b[k])]
