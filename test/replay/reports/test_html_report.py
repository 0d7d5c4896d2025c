"""report.html: self-contained, the expected elements, and a page that renders in headless
Chromium (a screenshot that is not blank, in several colours; the DOM after rendering)."""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from PIL import Image

from dtwin_ros.params import load_config
from dtwin_ros.replay.prepare import prepare_trip
from dtwin_ros.replay.reports import svg
from dtwin_ros.replay.reports.html_report import (
    gps_track_of,
    render_html,
    series_from_replay,
    table_id,
    write_html_report,
)

REPO = Path(__file__).resolve().parents[3]
IDS = ('plot-voltage', 'plot-power', 'plot-speed', 'map', 'table-11', 'table-12', 'table-13',
       'table-14', 'table-twin')


def load_browser() -> ModuleType:
    spec = importlib.util.spec_from_file_location('dtwin_test_browser',
                                                  REPO / 'test' / 'browser.py')
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def scores(mae: float, rmse: float, span: float, r: float) -> dict[str, float]:
    return {'mae': mae, 'rmse': rmse, 'range': span, 'nrmse': rmse / span, 'r': r}


def sample_report(complete: bool = True) -> dict[str, Any]:
    return {
        'trip': 'trip 1 <flat>', 'engine': 'composed', 'complete': complete,
        'sim': {'steps': 600_000, 'wall_s': 120.5, 'realtime_factor': 4.98},
        'terminal_voltage': scores(1.1, 1.232, 7.08, 0.9158),
        'terminal_voltage_twin': scores(0.5, 0.6, 7.08, 0.97),
        'battery_power': scores(337.0, 706.0, 10232.0, 0.9705),
        'motor_speed': scores(158.0, 176.0, 1286.0, 0.9728),
        'energy': {'predicted_wh': 209.0, 'measured_wh': 203.0, 'predicted_wh_per_km': 71.03,
                   'measured_wh_per_km': 69.16, 'error_wh_per_km': 1.87, 'error_pct': 2.71},
        'soc': {'predicted_change_pct': -6.0, 'measured_change_pct': math.nan,
                'twin_change_pct': -6.4},
    }


def sample_series() -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    t = np.arange(0.0, 300.0, 0.01)  # 30 000 samples: drawn as an envelope
    tm = np.arange(0.0, 300.0, 0.02)
    wave = np.sin(t / 20.0)
    return {
        'terminal_voltage': {'measured': (tm, 76.0 - 2.0 * np.sin(tm / 20.0)),
                             'predicted': (t, 76.3 - 2.0 * wave)},
        'battery_power': {'measured': (tm, 4000.0 * np.sin(tm / 20.0)),
                          'predicted': (t, 3900.0 * wave)},
        'motor_speed': {'measured': (tm, 2500.0 + 800.0 * np.sin(tm / 20.0)),
                        'predicted': (t, 2450.0 + 800.0 * wave)},
    }


def sample_track() -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0.0, 2.0 * math.pi, 500)
    return -33.9321 + 0.01 * np.sin(a), 18.8602 + 0.015 * (1.0 - np.cos(a))


def test_page_is_self_contained_with_the_expected_elements(tmp_path: Path) -> None:
    path = write_html_report(tmp_path / 'out', sample_report(), sample_series(), sample_track())
    assert path == tmp_path / 'out' / 'report.html'
    page = path.read_text(encoding='utf-8')
    for element_id in IDS:
        assert f'id="{element_id}"' in page, element_id
    assert not re.search(r'<script|<link|<img|<iframe|@import|url\(', page)
    assert set(re.findall(r'https?://[^\s"\')]+', page)) <= {'http://www.w3.org/2000/svg'}
    assert 'trip 1 &lt;flat&gt;' in page  # names are escaped
    assert len(page) < 400_000  # the envelope keeps 30 000-sample series small


def test_tables_carry_the_report_values_in_the_paper_layout() -> None:
    page = render_html(sample_report(), sample_series(), sample_track())
    table_12 = re.search(r'<table id="table-12".*?</table>', page, re.S).group(0)
    for text in ('71.03', '69.16', '1.87', '2.71', '209', '203'):
        assert f'<td>{text}</td>' in table_12
    table_13 = re.search(r'<table id="table-13".*?</table>', page, re.S).group(0)
    assert '<td>10,232</td>' in table_13 and '<td>0.9705</td>' in table_13
    table_11 = re.search(r'<table id="table-11".*?</table>', page, re.S).group(0)
    assert '<td>\u22126.0</td>' in table_11 and '<td>\u2013</td>' in table_11  # NaN: a dash
    assert 'id="incomplete"' not in page
    assert 'id="incomplete"' in render_html(sample_report(complete=False), {}, None)
    assert table_id('Energy consumption results (Table 12)') == 'table-12'


def test_the_energy_breakdown_table() -> None:
    report = sample_report()
    assert 'id="table-breakdown"' not in render_html(report, {}, None)  # an older report
    terms = dict(aero_wh=90.0, rolling_wh=50.0, grade_wh=-3.0, friction_wh=38.0, copper_wh=7.0,
                 inverter_wh=4.0, battery_loss_wh=10.0, kinetic_wh=1.5, bus_wh=0.0,
                 residual_wh=0.01, regen_wh=22.0)
    report['breakdown'] = {**terms, 'terminal_wh': 187.51, 'ocv_side_wh': 197.51}
    table = re.search(r'<table id="table-breakdown".*?</table>', render_html(report, {}, None),
                      re.S).group(0)
    assert 'aerodynamic drag (eq. 43)' in table and '<td>90.0</td>' in table
    assert '<td>\u22123.0</td>' in table  # downhill: negative
    assert '<td>197.5</td><td>100.0</td>' in table  # the pack's energy is the 100 %


@pytest.mark.slow
def test_renders_in_headless_chromium(tmp_path: Path) -> None:
    browser = load_browser()
    page = write_html_report(tmp_path, sample_report(), sample_series(), sample_track())
    png = browser.screenshot(page, tmp_path / 'report.png')
    with Image.open(png) as image:
        rgb = np.asarray(image.convert('RGB'), dtype=np.int32)
    not_white = np.any(rgb < 235, axis=2)
    assert not_white.mean() > 0.03  # text, axes, lines: not a blank page
    colours = {tuple(c) for c in (rgb[not_white] // 32).tolist()}
    assert len(colours) >= 8  # measured dark, series blue/orange, red track, green land ...
    blue = (np.abs(rgb - np.array([31, 119, 180])).sum(axis=2) < 60).sum()
    red = (np.abs(rgb - np.array([214, 39, 40])).sum(axis=2) < 60).sum()
    assert blue > 500 and red > 200  # the predicted lines and the GPS track were drawn
    dom = browser.dump_dom(page)
    for element_id in IDS:
        assert f'id="{element_id}"' in dom, element_id
    for svg_id in ('plot-voltage', 'plot-power', 'plot-speed'):
        body = re.search(rf'<svg id="{svg_id}".*?</svg>', dom, re.S).group(0)
        assert body.count('<polyline') == 2
    assert re.search(r'<svg id="map".*?class="track".*?class="scale-bar"', dom, re.S)


def test_series_and_track_from_a_bundled_trip() -> None:
    bags = sorted((REPO / 'bags').glob('*.mcap'))
    assert bags, 'the bundled trips are part of the repository'
    prepared = prepare_trip(bags[0], load_config())
    series = series_from_replay(prepared, None)
    t, v = series['terminal_voltage']['measured']
    assert t.size == v.size > 100 and 60.0 < float(np.median(v)) < 90.0
    lat, lon = gps_track_of(prepared)
    assert lat.size == lon.size > 10 and np.all(np.abs(lat) <= 90.0)


def test_svg_helpers() -> None:
    assert svg.nice_step(100.0, 5) == 20.0 and svg.nice_step(7.0, 6) == 2.0
    assert svg.ticks(0.3, 9.7, 5) == [2.0, 4.0, 6.0, 8.0]
    assert svg.nice_floor(2600.0) == 2000.0 and svg.nice_floor(480.0) == 200.0
    t = np.linspace(0.0, 10.0, 100_001)
    v = np.sin(t)
    v[50_000] = 5.0  # a one-sample spike survives the reduction
    et, ev = svg.envelope(t, v, 0.0, 10.0, 500)
    assert et.size <= 1000 and ev.max() == 5.0 and ev.min() == pytest.approx(-1.0, abs=1e-6)
    east, north = svg.enu_m(np.array([0.0, 0.001]), np.array([0.0, 0.0]))
    assert float(north[1] - north[0]) == pytest.approx(111.2, abs=0.2)  # m per 0.001 deg
    assert float(east[1] - east[0]) == 0.0
