"""`dtwin cycle`: WMTC part 1 through the twin with the rider model; report.json, report.html,
cycle.png; bad CSVs."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.cli.cycle import read_cycle
from dtwin_ros.cli.main import main
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.breakdown import ocv_energy_wh as usable_energy_wh
from dtwin_ros.params import build_models, load_config
from dtwin_ros.replay.reports import cycle_outputs

WMTC1 = Path(__file__).resolve().parents[1] / 'data' / 'wmtc_part1.csv'  # see test/data/README.md
WMTC2 = Path(__file__).resolve().parents[2] / 'cycles' / 'wmtc_part2.csv'  # bundled, cycles/


@pytest.fixture(scope='module')
def wmtc_out(tmp_path_factory):
    out = tmp_path_factory.mktemp('cycle')
    assert main(['cycle', str(WMTC1), '--out', str(out)]) == 0
    return out


@pytest.fixture(scope='module')
def wmtc_report(wmtc_out):
    return json.loads((wmtc_out / 'report.json').read_text())


def slice_csv(path: Path, seconds: int, kmh: bool = False) -> Path:
    """The first `seconds` of WMTC part 1, as FASTSim columns or as time_s,speed_kmh."""
    t, v, _ = read_cycle(WMTC1)
    keep = slice(0, seconds + 1)
    if kmh:
        rows = [f'{a:g},{float(b) * 3.6!r}' for a, b in zip(t[keep], v[keep], strict=True)]
        path.write_text('time_s,speed_kmh\n' + '\n'.join(rows) + '\n')
    else:
        rows = [f'{a:g},{float(b)!r},0,0' for a, b in zip(t[keep], v[keep], strict=True)]
        path.write_text('cycSecs,cycMps,cycGrade,cycRoadType\n' + '\n'.join(rows) + '\n')
    return path


def test_wmtc_part1_report_has_every_key_and_follows_the_trace(wmtc_report):
    r = wmtc_report
    assert set(r) >= {'trip', 'engine', 'sim', 'energy', 'range_km', 'trace', 'complete'}
    assert set(r['sim']) >= {'steps', 'wall_s', 'realtime_factor'}
    assert set(r['energy']) >= {'predicted_wh', 'predicted_wh_per_km'}
    assert set(r['trace']) >= {'rms_error_kmh', 'max_error_kmh', 'time_outside_2kmh_s'}
    assert r['trip'] == 'wmtc_part1' and r['engine'] == 'fused' and r['complete'] is True
    assert r['sim']['steps'] == 600_000  # 600 s at 1 kHz
    assert r['trace']['rms_error_kmh'] < 2.0
    assert r['trace']['time_outside_2kmh_s'] < 0.25 * 600
    assert r['distance_km'] == pytest.approx(4.066, rel=0.05)  # the trace's own distance
    assert 10.0 < r['energy']['predicted_wh_per_km'] < 80.0
    # range = usable pack energy / consumption at the same (OCV) footing
    usable = r['energy']['usable_pack_wh']
    assert r['range_km'] == pytest.approx(
        r['distance_km'] * usable / r['energy']['ocv_side_wh'], rel=1e-9)
    assert 40.0 < r['range_km'] < 250.0


def test_wmtc_part1_writes_its_time_series_plot_and_breakdown(wmtc_out, wmtc_report):
    rows = (wmtc_out / 'timeseries.csv').read_text().splitlines()
    assert rows[0].startswith('time_s,target_speed_kmh,speed_kmh,battery_voltage_v')
    assert len(rows) == 1 + 6001  # 10 Hz over 600 s, the initial state first
    assert (wmtc_out / 'cycle.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert not list(wmtc_out.glob('*.partial'))
    b = wmtc_report['breakdown']
    assert b['terminal_wh'] == pytest.approx(wmtc_report['energy']['predicted_wh'], rel=1e-12)
    assert all(b[k] > 0 for k in ('aero_wh', 'rolling_wh', 'friction_wh', 'copper_wh',
                                  'inverter_wh', 'battery_loss_wh', 'regen_wh'))
    assert wmtc_report['trace']['missed'] is False and wmtc_report['range']['to_cutoff_km'] is None


@pytest.mark.parametrize('mass_kg, missed', [(229.2, False), (313.2, True)])
def test_wmtc_part2_flags_the_missed_trace_at_313_kg(tmp_path, capsys, mass_kg, missed):
    assert main(['cycle', str(WMTC2), '--mass-kg', str(mass_kg), '--out', str(tmp_path)]) == 0
    report = json.loads((tmp_path / 'report.json').read_text())
    out, err = capsys.readouterr()
    assert report['trace']['missed'] is missed
    assert ('TRACE MISSED' in out) is missed and ('TRACE MISSED' in err) is missed
    if missed:  # the shortfall and its duration are in the report, named
        assert report['trace']['shortfall_kmh'] > 15.0 and report['trace']['shortfall_s'] >= 30
        assert 'not comparable' in report['trace']['missed_reason']
    html = (tmp_path / 'report.html').read_text()
    assert ('id="missed"' in html) is missed
    assert f'gross mass {mass_kg:.1f} kg' in html


def test_wmtc_part1_writes_an_html_report_like_the_others(wmtc_out, wmtc_report):
    html = (wmtc_out / 'report.html').read_text()
    for element in ('table id="cycle-summary"', 'table id="breakdown"', 'p class="meta" '
                    'id="modelled"', 'svg id="plot-speed"', 'svg id="plot-power"',
                    'svg id="plot-voltage"', 'svg id="plot-soc"'):
        assert f'<{element}' in html, element
    assert 'http' not in html.replace('http://www.w3.org/2000/svg', '')  # self-contained
    wh_per_km = wmtc_report['energy']['predicted_wh_per_km']
    assert f'<th scope="row">consumption (Wh/km)</th><td>{wh_per_km:,.1f}</td>' in html
    assert re.search(r'modelled: roam_air\.yaml; gross mass 229\.2 kg; pack 45 Ah', html)
    assert wmtc_report['vehicle']['gross_mass_kg'] == 229.2
    assert 'id="missed"' not in html and 'id="incomplete"' not in html


def test_cycle_png_has_a_legend_on_every_panel(tmp_path, monkeypatch):
    figures = []
    build = cycle_outputs.cycle_figure
    monkeypatch.setattr(cycle_outputs, 'cycle_figure',
                        lambda *a, **k: figures.append(build(*a, **k)) or figures[-1])
    assert main(['cycle', str(slice_csv(tmp_path / 'c.csv', 60)), '--out', str(tmp_path)]) == 0
    speed, power, voltage, soc = figures[0].axes  # soc: the voltage panel's right axis
    labels = {name: [t.get_text() for t in ax.get_legend().get_texts()]
              for name, ax in (('speed', speed), ('power', power), ('voltage', soc))}
    assert labels['speed'][:2] == ['trace', 'twin (rider model)']
    assert labels['power'] == ['battery power (+ discharging)']
    assert labels['voltage'] == ['terminal voltage (left)', 'SoC (right)']
    assert voltage.get_legend() is None  # one legend for the panel's two axes


def test_to_cutoff_rides_the_cycle_down_to_the_cutoff(tmp_path):
    small = tmp_path / 'small_pack.yaml'
    small.write_text('battery:\n  ros__parameters:\n    capacity_ah: 0.5\n')
    cycle = slice_csv(tmp_path / 'c.csv', 120)
    out = tmp_path / 'o'
    assert main(['cycle', str(cycle), '--config', str(small), '--to-cutoff', '--out',
                 str(out)]) == 0
    r = json.loads((out / 'report.json').read_text())['range']
    assert r['stop'] in ('cut-off voltage', 'SoC floor') and r['laps'] > 1.0
    assert 0.0 < r['to_cutoff_km'] < r['usable_estimate_km'] * 1.2


def test_usable_energy_integrates_the_ocv_map():
    bp = build_models(load_config()).battery
    grid = np.linspace(0.1, 1.0, 20001)
    expected = bp.capacity_ah * np.trapezoid(np.interp(grid, bp.soc_axis, bp.ocv_v), grid)
    assert usable_energy_wh(bp, 0.1, 1.0) == pytest.approx(expected, rel=1e-6)
    assert 2500.0 < expected < 3500.0  # 45 Ah x ~75 V x 0.9


def test_time_s_speed_kmh_columns_give_the_same_ride(tmp_path):
    a_out, b_out = tmp_path / 'a', tmp_path / 'b'
    a = slice_csv(tmp_path / 'fastsim.csv', 60)
    b = slice_csv(tmp_path / 'kmh.csv', 60, kmh=True)
    assert main(['cycle', str(a), '--out', str(a_out)]) == 0
    assert main(['cycle', str(b), '--out', str(b_out), '--mass-kg', '313.2']) == 0
    ra = json.loads((a_out / 'report.json').read_text())
    rb = json.loads((b_out / 'report.json').read_text())
    assert rb['distance_km'] == pytest.approx(ra['distance_km'], rel=0.05)
    assert rb['energy']['predicted_wh'] > ra['energy']['predicted_wh']  # heavier bike


def test_missing_speed_column_is_named(tmp_path, capsys):
    bad = tmp_path / 'bad.csv'
    bad.write_text('cycSecs,velocity\n0,0\n1,1\n2,2\n')
    with pytest.raises(DtwinError, match='missing speed column.*cycMps.*speed_kmh'):
        read_cycle(bad)
    assert main(['cycle', str(bad), '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error:') and 'speed column' in err and len(err.splitlines()) == 1


@pytest.mark.parametrize('text, match', [
    ('speed_mps\n0\n1\n2\n', 'missing time column'),
    ('time_s,speed_mps\n0,0\n1,x\n2,2\n', 'line 3: column speed_mps: not a number'),
    ('time_s,speed_mps\n0,0\n2,1\n1,2\n', 'column time_s: time must increase'),
    ('time_s,speed_mps\n0,0\n1,-1\n2,2\n', 'column speed_mps: negative speed'),
    ('time_s,speed_mps,grade\n0,0,0\n1,1,5\n2,2,0\n', 'column grade: grade beyond'),
    ('time_s,speed_mps\n0,0\n', 'at least two samples'),
])
def test_bad_cycles_are_named(tmp_path, text, match):
    path = tmp_path / 'c.csv'
    path.write_text(text)
    with pytest.raises(DtwinError, match=match):
        read_cycle(path)


def test_missing_file_is_a_one_line_error(tmp_path):
    with pytest.raises(DtwinError, match='cycle file not found'):
        read_cycle(tmp_path / 'nope.csv')
