"""The compared span: scores, plots (report.html, PNG) cover it only, and a short one is said to
be short on the terminal, in report.json, report.md and report.html."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.cli.main import main
from dtwin_ros.engines.fused import run_fused
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.replay.prepare import prepare_trip
from dtwin_ros.replay.reports.html_report import series_from_replay
from dtwin_ros.replay.reports.report import notes, trip_figure
from dtwin_ros.replay.scoring import (
    SHORT_SPAN_S,
    battery_only_voltage,
    compared_stop_s,
    score_run,
    span_info,
)

REPO = Path(__file__).resolve().parents[2]
TRIP3 = REPO / 'bags' / 'trip3_constant_uphill.mcap'


@pytest.fixture(scope='module')
def trip3_30s():
    prepared = prepare_trip(TRIP3, load_config())
    dt_s, steps_per_rider = rates(prepared.config)
    result = run_fused(build_models(prepared.config), prepared.drive, dt_s, steps_per_rider,
                       duration_s=30.0, record_every=10)
    return prepared, result


def test_span_info_flags_short_spans_only() -> None:
    assert span_info(266.0, 266.0)['short'] is False and span_info(266.0, 266.0)['note'] is None
    assert span_info(SHORT_SPAN_S, 266.0)['short'] is False
    cut = span_info(30.0, 266.0)
    assert cut['short'] is True and cut['rider_steps'] == 30
    assert '30 s compared' in cut['note'] and '--duration' in cut['note']
    whole = span_info(60.0, 60.0)  # a short trip replayed whole: nothing to rerun
    assert whole['short'] is True and 'whole trip' in whole['note']
    assert '--duration' not in whole['note']
    assert span_info(0.0, 266.0)['note'].startswith('nothing was compared')


def test_30_s_of_trip3_is_scored_and_plotted_on_30_s(trip3_30s) -> None:
    prepared, result = trip3_30s
    assert prepared.duration_s > 250.0  # the trip is much longer than the replay
    report = score_run(prepared, result)
    assert report['compared_s'] == pytest.approx(30.0)
    assert report['span']['short'] is True and '30 s' in report['span']['note']
    assert any('30 s compared' in line for line in notes([report]))
    series = series_from_replay(prepared, result, battery_only_voltage(prepared))
    for lines in series.values():
        for t, _ in lines.values():
            assert float(np.max(t)) <= 30.0 + 1e-6
    t, _ = series['motor_speed']['measured']
    assert float(np.max(t)) > 29.0  # the measured series reaches the end of the span
    fig = trip_figure(prepared, result, battery_only_voltage(prepared))
    for ax in fig.axes:
        assert ax.get_xlim() == pytest.approx((0.0, 30.0))
        for line in ax.get_lines():
            assert float(np.max(line.get_xdata())) <= 30.0 + 1e-6
    assert compared_stop_s(prepared, None) == 0.0


def test_png_power_in_watts_ticks_and_legends_off_the_data(trip3_30s) -> None:
    prepared, result = trip3_30s
    fig = trip_figure(prepared, result, battery_only_voltage(prepared))
    ax_v, ax_p, ax_n = fig.axes
    assert ax_p.get_ylabel() == 'battery power (W)'  # W as in report.html and the tables
    assert max(float(np.max(line.get_ydata())) for line in ax_p.get_lines()) > 1000.0
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    for ax in fig.axes:
        legend = ax.get_legend().get_window_extent(renderer)
        frame = ax.get_window_extent(renderer)
        assert legend.y0 >= frame.y1 - 1.0, 'the legend covers the plot area'
        for axis, (low, high) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            shown = [v for v in axis.get_majorticklocs() if low - 1e-9 <= v <= high + 1e-9]
            assert 5 <= len(shown) <= 8, (ax.get_ylabel(), shown)


def test_cli_replay_says_the_span_is_short(tmp_path: Path, capsys) -> None:
    out = tmp_path / 'out'
    code = main(['replay', str(TRIP3), '--duration', '30', '--engine', 'fused', '--out',
                 str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert re.search(r'note: trip3_constant_uphill: only 30 s compared .*266 s trip', printed)
    report = json.loads((out / 'report.json').read_text())
    assert report['span']['short'] is True and report['span']['compared_s'] == 30.0
    assert 'Note:** only 30 s compared' in (out / 'report.md').read_text()
    page = (out / 'report.html').read_text()
    assert 'id="short-span"' in page and 'only 30 s compared' in page
    # the plotted time axis ends at the compared span: the last x tick of each plot is 30
    for svg_id in ('plot-voltage', 'plot-power', 'plot-speed'):
        body = re.search(rf'<svg id="{svg_id}".*?</svg>', page, re.S).group(0)
        labels = re.findall(r'text-anchor="middle">([0-9.,]+)</text>', body)
        assert labels and float(labels[-1].replace(',', '')) == 30.0, labels
