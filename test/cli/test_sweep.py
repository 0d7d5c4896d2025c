"""`dtwin sweep` and `dtwin compare`: files, the printed table, spec errors as one line + exit 2,
and `dtwin validate` on Dask workers scoring as in this process."""

import json
from pathlib import Path

import pytest
import yaml

from dtwin_ros.cli.main import main
from dtwin_ros.io.cycle import read_cycle
from dtwin_ros.studies.spec import load_spec
from dtwin_ros.studies.table import read_table

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def ride(tmp_path: Path) -> Path:
    """The first 60 s of WMTC part 1 (a launch to ~50 km/h)."""
    t, v, _ = read_cycle(ROOT / 'cycles' / 'wmtc_part1.csv')
    rows = [f'{a:g},{float(b)!r},0,0' for a, b in zip(t[:61], v[:61], strict=True)]
    path = tmp_path / 'wmtc60.csv'
    path.write_text('cycSecs,cycMps,cycGrade,cycRoadType\n' + '\n'.join(rows) + '\n')
    return path


def test_sweep_writes_tables_report_and_prints_a_summary(tmp_path, ride, capsys):
    spec = tmp_path / 'gear.yaml'
    spec.write_text(yaml.safe_dump({'rides': [ride.name], 'to_cutoff': False,
                                    'vary': {'/**.sprocket_ratio': [3.5, 4.5]}}))
    out = tmp_path / 'out'
    assert main(['sweep', str(spec), '--out', str(out), '--workers', '0']) == 0
    stdout = capsys.readouterr().out
    assert 'sprocket_ratio=3.5' in stdout and 'sprocket_ratio=4.5' in stdout
    assert '4 task(s) on this process' in stdout
    for name in ('results.csv', 'results.parquet', 'report.html', 'run.json', 'pareto.png',
                 'vs_sprocket_ratio.png', 'breakdown.png'):
        assert (out / name).is_file(), name
    rows = read_table(out / 'results.parquet')
    assert [r['/**.sprocket_ratio'] for r in rows] == [3.5, 4.5]


@pytest.mark.parametrize('body, message', [
    ({'vary': {'battery.capcity_ah': [30]}}, 'battery.capcity_ah: unknown parameter (closest: '
                                             'battery.capacity_ah'),
    ({'vary': {'battery.capacity_ah': {'from': 30, 'to': 60, 'steps': 0}}}, 'empty range'),
    ({'rides': ['nowhere.csv']}, 'nowhere.csv'),
    ({'vary': {'preset': ['pack_90ah']}}, "preset 'pack_90ah': not defined"),
])
def test_spec_errors_are_one_line_and_exit_2(tmp_path, ride, capsys, body, message):
    spec = tmp_path / 'bad.yaml'
    spec.write_text(yaml.safe_dump({'rides': [str(ride)], **body}))
    assert main(['sweep', str(spec), '--out', str(tmp_path / 'out'), '--workers', '0']) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error: ') and err.count('\n') == 1 and message in err


def test_the_bundled_example_specs_load():
    for name, n_variants in (('gear_and_pack', 12), ('pack_swap', 4)):
        spec = load_spec(ROOT / 'config' / 'studies' / f'{name}.yaml')
        assert len(spec.variants) == n_variants and spec.rides


def test_compare_prints_one_table_and_writes_csv_and_html(tmp_path, ride, capsys):
    geared = tmp_path / 'geared.yaml'
    geared.write_text('/**:\n  ros__parameters:\n    sprocket_ratio: 4.5\n')
    base = tmp_path / 'base.yaml'
    base.write_text('battery:\n  ros__parameters:\n    capacity_ah: 45.0\n')
    out = tmp_path / 'cmp'
    assert main(['compare', str(base), str(geared), str(ride), '--out', str(out),
                 '--no-cutoff', '--workers', '0']) == 0
    stdout = capsys.readouterr().out
    header, *lines = [ln for ln in stdout.splitlines() if ln.strip()]
    assert header.split()[:4] == ['ride', 'metric', 'base', 'geared']
    assert any(ln.startswith('wmtc60') and 'Wh/km' in ln for ln in lines)
    rows = {r['metric']: r for r in read_table(out / 'compare.csv')}
    assert rows['t_0_50_s']['geared'] < rows['t_0_50_s']['base']  # higher ratio: quicker
    assert rows['t_0_50_s']['change_pct'] < 0
    html = (out / 'compare.html').read_text()
    assert 'id="fig-compare"' in html and 'id="compare"' in html
    assert (out / 'results.parquet').is_file()


@pytest.mark.slow
def test_validate_on_dask_workers_scores_as_in_this_process(tmp_path, capsys):
    bag = ROOT / 'bags' / 'trip2_flat_low_speed.mcap'
    common = [str(bag), str(bag), '--engine', 'fused', '--no-outputs', '--duration', '20']
    assert main(['validate', *common, '--out', str(tmp_path / 'here'), '--workers', '0']) == 0
    assert main(['validate', *common, '--out', str(tmp_path / 'dask'), '--workers', '2']) == 0
    here, dask = (json.loads((tmp_path / d / 'summary.json').read_text()) for d in ('here', 'dask'))

    def scores(summary):
        return [{k: v for k, v in trip.items() if k not in ('sim', 'outputs')}
                for trip in summary['trips']]
    assert scores(here) == scores(dask) and len(scores(dask)) == 2
    assert here['summary'] == dask['summary']


@pytest.mark.slow
def test_validate_interrupted_on_workers_keeps_the_finished_trips(tmp_path, monkeypatch, capsys):
    import dtwin_ros.cli.validate as validate

    def one_then_ctrl_c(tasks, *, on_result, **kwargs):
        first = tasks[0]
        on_result(first, first.fn(*first.args, **first.kwargs))
        raise KeyboardInterrupt
    monkeypatch.setattr(validate, 'run_tasks', one_then_ctrl_c)
    bag = ROOT / 'bags' / 'trip2_flat_low_speed.mcap'
    argv = ['validate', str(bag), str(bag), '--engine', 'fused', '--no-outputs', '--duration',
            '5', '--out', str(tmp_path), '--workers', '2']
    assert main(argv) == 130
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert len(summary['trips']) == 1 and summary['summary']['complete'] is False
    assert '1 of 2 trip(s)' in capsys.readouterr().err
