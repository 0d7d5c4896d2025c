"""report.html as a reader sees it: a headline with Wh/km, the reason of an incomplete run,
legends off the data, 5-8 nice ticks per axis."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

from dtwin_ros.replay.reports import svg
from dtwin_ros.replay.reports.html_report import render_html
from dtwin_ros.replay.reports.report import report_markdown, run_status

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_html_report import sample_report, sample_series, sample_track  # noqa: E402


def full_report(**changes):
    report = sample_report()
    report['distance'] = {'predicted_m': 2950.0, 'measured_m': 2939.0}
    report.update(compared_s=294.0, duration_s=294.0, **changes)
    return report


def test_headline_gives_wh_per_km_energy_distance_and_time() -> None:
    page = render_html(full_report(), sample_series(), sample_track())
    head = re.search(r'<section class="headline" id="headline">.*?</section>', page, re.S)
    assert head, 'no headline block'
    text = re.sub(r'<[^>]+>', ' ', head.group(0))
    assert '71.0 / 69.2 Wh/km' in text and 'error 2.7 %' in text
    assert '209.0 / 203.0 Wh' in text and '2.94 km' in text and '294 s' in text
    assert page.index('id="headline"') < page.index('id="plot-voltage"')  # before the plots


@pytest.mark.parametrize(('changes', 'expected'), [
    ({'interrupted': True}, 'interrupted by Ctrl-C after 120.0 s of 294.0 s'),
    ({'aborted': 'battery: no /controller/dc_bus message for step 2 (t = 0.002 s) within 5 s '
                 '(published by controller)'},
     'stopped by an error after 120.0 s of 294.0 s: battery: no /controller/dc_bus message'),
    ({}, 'the engine stopped early, after 120.0 s of 294.0 s'),
])
def test_an_incomplete_run_says_why(changes, expected) -> None:
    report = full_report(complete=False, **changes)
    report['compared_s'] = 120.0
    assert expected in run_status(report)
    banner = re.search(r'<p class="banner" id="incomplete">(.*?)</p>',
                       render_html(report, sample_series(), None), re.S).group(1)
    assert expected in banner
    assert expected in report_markdown(report)
    assert run_status(full_report()) is None


def legend_and_frame(page: str, svg_id: str) -> tuple[list[float], float, float]:
    body = re.search(rf'<svg id="{svg_id}".*?</svg>', page, re.S).group(0)
    frame = re.search(r'<rect x="\d+" y="(\d+)" width="(\d+)" height="\d+" class="frame"', body)
    legend = re.search(r'<g class="legend-box">(.*?)</g>', body, re.S).group(1)
    ys = [float(y) for y in re.findall(r'<text x="[\d.]+" y="([\d.]+)"', legend)]
    right = [float(x) + svg.LEGEND_CHAR_PX * len(label) for x, label in
             re.findall(r'<text x="([\d.]+)" y="[\d.]+" class="legend">([^<]*)</text>', legend)]
    return ys, float(frame.group(1)), max(right)


def test_legends_sit_above_the_plot_area() -> None:
    series = sample_series()
    series['terminal_voltage']['battery model (measured current)'] = \
        series['terminal_voltage']['predicted']
    series['terminal_voltage']['full twin of the motorcycle, a long label to wrap'] = \
        series['terminal_voltage']['predicted']
    page = render_html(full_report(), series, None)
    for svg_id in ('plot-voltage', 'plot-power', 'plot-speed'):
        ys, frame_top, right = legend_and_frame(page, svg_id)
        assert ys and max(ys) < frame_top, svg_id  # text baselines above the frame
        assert right < 1000.0, svg_id  # within the image


def test_nice_ticks_give_5_to_8_round_ticks() -> None:
    rng = np.random.default_rng(4)
    for _ in range(2000):
        low = float(rng.uniform(-1e4, 1e4))
        high = low + float(10.0 ** rng.uniform(-2, 5))
        found, step = svg.nice_ticks(0.0, high - low)  # a time axis from 0
        assert 5 <= len(found) <= 8, (high - low, found)
        new_low, new_high, found, step = svg.nice_axis(low, high)  # a value axis
        assert 5 <= len(found) <= 8, (low, high, found)
        assert new_low <= low and new_high >= high and new_high - new_low <= high - low + 2 * step
        mantissa = step / 10.0 ** np.floor(np.log10(step))
        assert any(abs(mantissa - m) < 1e-9 for m in (1.0, 2.0, 2.5, 5.0))
        assert new_low - 1e-9 * step <= found[0] and found[-1] <= new_high + 1e-9 * step
    assert svg.nice_ticks(0.0, 30.0) == ([0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0], 5.0)
    assert svg._label(2.5, 2.5) == '2.5' and svg._label(-0.0, 0.25) == '0.00'


def test_every_plot_of_the_page_has_5_to_8_ticks_per_axis() -> None:
    page = render_html(full_report(), sample_series(), None)
    for svg_id in ('plot-voltage', 'plot-power', 'plot-speed'):
        body = re.search(rf'<svg id="{svg_id}".*?</svg>', page, re.S).group(0)
        x_labels = re.findall(r'class="tick" text-anchor="middle">', body)
        y_labels = re.findall(r'class="tick" text-anchor="end">', body)
        assert 5 <= len(x_labels) <= 8 and 5 <= len(y_labels) <= 8, svg_id
        assert '(V)' in body or '(W)' in body or '(rpm)' in body  # a unit on the value axis
        assert 'time (s)' in body


@pytest.mark.slow
def test_headline_and_notes_render_in_headless_chromium(tmp_path: Path) -> None:
    from test_html_report import load_browser

    report = full_report(complete=False, interrupted=True)
    report['compared_s'] = 30.0
    report['span'] = {'note': 'only 30 s compared (of the 294 s trip; 30 rider steps)'}
    page = tmp_path / 'report.html'
    page.write_text(render_html(report, sample_series(), sample_track()), encoding='utf-8')
    dom = load_browser().dump_dom(page)
    for element_id in ('headline-wh-per-km', 'headline-energy', 'headline-distance',
                       'headline-duration', 'incomplete', 'short-span'):
        assert f'id="{element_id}"' in dom, element_id
    assert 'interrupted by Ctrl-C after 30.0 s of 294.0 s' in dom
