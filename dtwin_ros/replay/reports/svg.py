"""Inline SVG for the HTML report, drawn here with numpy (no network, no fonts, no scripts):
a time-series line plot and a map of a GPS track in a local east-north projection.

Long series are reduced to a min/max envelope per horizontal pixel, so a 10-minute 100 Hz run
draws as a few thousand points that still show every peak. Axes carry 5-8 ticks at 1, 2, 2.5
or 5 x 10^k (`nice_ticks`); the legend sits in a row above the plot area, never over the data.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape

import numpy as np

from dtwin_ros.models.road import EARTH_RADIUS_M

MEASURED_COLOUR = '#222222'
COLOURS = ('#1f77b4', '#ff7f0e', '#2ca02c', '#d62728')
Line = tuple[str, np.ndarray, np.ndarray]  # (label, time_s, values)


def nice_step(span: float, target_ticks: int = 6) -> float:
    """A 1, 2 or 5 x 10^k step giving about target_ticks ticks over span."""
    if not span > 0 or not math.isfinite(span):
        return 1.0
    raw = span / target_ticks
    power = 10.0 ** math.floor(math.log10(raw))
    return next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= raw)


def nice_floor(value: float) -> float:
    """The largest 1, 2 or 5 x 10^k not above value (a scale bar's length)."""
    power = 10.0 ** math.floor(math.log10(value))
    return next(m * power for m in (5.0, 2.0, 1.0) if m * power <= value * (1 + 1e-12))


def ticks(low: float, high: float, target_ticks: int = 6) -> list[float]:
    step = nice_step(high - low, target_ticks)
    return _ticks_at(low, high, step)


def _ticks_at(low: float, high: float, step: float) -> list[float]:
    first = math.ceil(low / step - 1e-9) * step
    return [first + i * step for i in range(int((high - first) / step + 1e-9) + 1)]


MIN_TICKS, MAX_TICKS = 5, 8


def nice_ticks(low: float, high: float) -> tuple[list[float], float]:
    """(ticks, step): the 1, 2, 2.5 or 5 x 10^k step giving MIN_TICKS-MAX_TICKS ticks inside
    [low, high], the count nearest 6.5 (on a tie 1, 2 or 5 before 2.5, then the larger step)."""
    if not (high > low and math.isfinite(low) and math.isfinite(high)):
        return [low], 1.0
    power = 10.0 ** math.floor(math.log10((high - low) / 6.5))
    steps = [m * power * scale for scale in (0.1, 1.0, 10.0) for m in (1.0, 2.0, 2.5, 5.0)]

    def m_of(step: float) -> float:
        return round(step / 10.0 ** math.floor(math.log10(step) + 1e-9), 6)
    best = min(steps, key=lambda step: (
        not MIN_TICKS <= len(_ticks_at(low, high, step)) <= MAX_TICKS,
        len(_ticks_at(low, high, step)) > MAX_TICKS,  # else: fewer ticks, `nice_axis` widens
        abs(len(_ticks_at(low, high, step)) - 6.5), m_of(step) == 2.5, -step))
    return _ticks_at(low, high, best), best


def nice_axis(low: float, high: float) -> tuple[float, float, list[float], float]:
    """(low, high, ticks, step) for a value axis: `nice_ticks`, and where no step gives
    MIN_TICKS ticks inside [low, high] the range widened by at most a step each way to do so."""
    found, step = nice_ticks(low, high)
    if len(found) >= MIN_TICKS or not high > low:
        return low, high, found, step
    while len(found) < MIN_TICKS:
        if found[0] - low <= high - found[-1]:
            low = min(low, found[0] - step)
        else:
            high = max(high, found[-1] + step)
        found = _ticks_at(low, high, step)
    return low, high, found, step


def _label(value: float, step: float) -> str:
    digits = 0
    while digits < 6 and abs(round(step, digits) - step) > 1e-9 * step:
        digits += 1
    if abs(value) < 1e-9 * step:
        value = 0.0
    return f'{value:,.{digits}f}'.replace('-', '\u2212')


LEGEND_CHAR_PX = 6.2  # a generous width of one 11 px legend character


def envelope(t: np.ndarray, v: np.ndarray, t0: float, t1: float,
             columns: int) -> tuple[np.ndarray, np.ndarray]:
    """At most 2 points per pixel column (its min and max), finite values only."""
    keep = np.isfinite(t) & np.isfinite(v)
    t, v = t[keep], v[keep]
    if t.size <= 2 * columns or t1 <= t0:
        return t, v
    column = np.clip(((t - t0) / (t1 - t0) * columns).astype(np.int64), 0, columns - 1)
    starts = np.flatnonzero(np.diff(column, prepend=-1))
    centre_s = t0 + (column[starts] + 0.5) * (t1 - t0) / columns
    low = np.minimum.reduceat(v, starts)
    high = np.maximum.reduceat(v, starts)
    return np.repeat(centre_s, 2), np.column_stack((low, high)).ravel()


def _points(xs: np.ndarray, ys: np.ndarray) -> str:
    return ' '.join(f'{x:.1f},{y:.1f}' for x, y in zip(xs.tolist(), ys.tolist(), strict=True))


def legend_layout(labels: Sequence[str], x0: float, width_px: float) -> list[tuple[float, int]]:
    """(x, row) of each legend item, left to right, wrapping into rows within width_px."""
    placed, x, row = [], x0, 0
    for label in labels:
        item_px = 28 + LEGEND_CHAR_PX * len(label) + 18
        if x > x0 and x + item_px > x0 + width_px:
            x, row = x0, row + 1
        placed.append((x, row))
        x += item_px
    return placed


def line_plot(svg_id: str, title: str, y_label: str, lines: Sequence[Line],
              width_px: int = 1000, height_px: int = 280) -> str:
    """An SVG line plot; the first line is the measured one (dark), the others coloured.
    The legend is a row (or rows) between the title and the plot area."""
    left, right, bottom = 72, 16, 38
    legend_at = legend_layout([label for label, _, _ in lines], left, width_px - left - right)
    rows = 1 + max((row for _, row in legend_at), default=0)
    top = 28 + 16 * rows
    height_px += 16 * (rows - 1)
    plot_w, plot_h = width_px - left - right, height_px - top - bottom
    finite = [(t[np.isfinite(v)], v[np.isfinite(v)]) for _, t, v in lines]
    all_t = np.concatenate([t for t, _ in finite]) if finite else np.zeros(0)
    all_v = np.concatenate([v for _, v in finite]) if finite else np.zeros(0)
    t0, t1 = (float(all_t.min()), float(all_t.max())) if all_t.size else (0.0, 1.0)
    v0, v1 = (float(all_v.min()), float(all_v.max())) if all_v.size else (0.0, 1.0)
    if t1 <= t0:
        t1 = t0 + 1.0
    pad = 0.05 * (v1 - v0) if v1 > v0 else max(abs(v0) * 0.05, 1.0)
    v0, v1 = v0 - pad, v1 + pad

    def x_px(t: np.ndarray | float) -> np.ndarray | float:
        return left + (np.asarray(t) - t0) / (t1 - t0) * plot_w

    def y_px(v: np.ndarray | float) -> np.ndarray | float:
        return top + (v1 - np.asarray(v)) / (v1 - v0) * plot_h

    parts = [f'<svg id="{escape(svg_id)}" class="plot" xmlns="http://www.w3.org/2000/svg" '
             f'viewBox="0 0 {width_px} {height_px}" width="{width_px}" height="{height_px}" '
             f'role="img" aria-label="{escape(title)}">',
             f'<title>{escape(title)}</title>',
             f'<rect x="{left}" y="{top}" width="{plot_w}" height="{plot_h}" class="frame"/>']
    x_ticks, x_step = nice_ticks(t0, t1)
    v0, v1, y_ticks, y_step = nice_axis(v0, v1)
    for t in x_ticks:
        x = float(x_px(t))
        parts.append(f'<line x1="{x:.1f}" y1="{top}" x2="{x:.1f}" y2="{top + plot_h}" '
                     f'class="grid"/><text x="{x:.1f}" y="{top + plot_h + 15}" '
                     f'class="tick" text-anchor="middle">{_label(t, x_step)}</text>')
    for v in y_ticks:
        y = float(y_px(v))
        parts.append(f'<line x1="{left}" y1="{y:.1f}" x2="{left + plot_w}" y2="{y:.1f}" '
                     f'class="grid"/><text x="{left - 6}" y="{y + 4:.1f}" class="tick" '
                     f'text-anchor="end">{_label(v, y_step)}</text>')
    parts.append(f'<text x="{left + plot_w / 2:.0f}" y="{height_px - 4}" class="axis" '
                 f'text-anchor="middle">time (s)</text>')
    parts.append(f'<text x="14" y="{top + plot_h / 2:.0f}" class="axis" text-anchor="middle" '
                 f'transform="rotate(-90 14 {top + plot_h / 2:.0f})">{escape(y_label)}</text>')
    parts.append(f'<text x="{left}" y="16" class="title">{escape(title)}</text>')
    legend = ['<g class="legend-box">']
    for i, (label, t, v) in enumerate(lines):
        colour = MEASURED_COLOUR if i == 0 else COLOURS[(i - 1) % len(COLOURS)]
        et, ev = envelope(np.asarray(t, float), np.asarray(v, float), t0, t1, plot_w)
        if et.size:
            parts.append(f'<polyline class="series" data-label="{escape(label)}" fill="none" '
                         f'stroke="{colour}" stroke-width="{1.3 if i == 0 else 1.1}" '
                         f'points="{_points(x_px(et), y_px(ev))}"/>')
        lx, row = legend_at[i]
        ly = 36 + 16 * row
        legend.append(f'<line x1="{lx:.1f}" y1="{ly - 4}" x2="{lx + 22:.1f}" y2="{ly - 4}" '
                      f'stroke="{colour}" stroke-width="2.5"/><text x="{lx + 28:.1f}" y="{ly}" '
                      f'class="legend">{escape(label)}</text>')
    parts += [*legend, '</g>', '</svg>']
    return '\n'.join(parts)


def enu_m(lat_deg: np.ndarray, lon_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """East and north offsets (m) from the track's mid-point (equirectangular, fine for a
    few tens of kilometres)."""
    lat0 = math.radians(float(np.mean(lat_deg)))
    lon0 = float(np.mean(lon_deg))
    east = EARTH_RADIUS_M * math.cos(lat0) * np.radians(np.asarray(lon_deg) - lon0)
    north = EARTH_RADIUS_M * np.radians(np.asarray(lat_deg) - math.degrees(lat0))
    return east, north


def _distance_label(metres: float) -> str:
    return f'{metres / 1000:g} km' if metres >= 1000 else f'{metres:g} m'


def track_map(svg_id: str, lat_deg: np.ndarray, lon_deg: np.ndarray, width_px: int = 640,
              height_px: int = 440) -> str:
    """The GPS track as a polyline (equal scale east and north), start/end marks, scale bar."""
    lat, lon = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
    keep = np.isfinite(lat) & np.isfinite(lon)
    east, north = enu_m(lat[keep], lon[keep])
    margin = 30
    span_m = max(float(np.ptp(east)), float(np.ptp(north)) * (width_px - 2 * margin)
                 / (height_px - 2 * margin), 1.0)
    scale = (width_px - 2 * margin) / span_m  # px per metre
    cx, cy = (east.max() + east.min()) / 2, (north.max() + north.min()) / 2
    xs = width_px / 2 + (east - cx) * scale
    ys = height_px / 2 - (north - cy) * scale
    stride = max(1, xs.size // 3000)
    bar_m = nice_floor(span_m / 4)
    bar_px = bar_m * scale
    parts = [f'<svg id="{escape(svg_id)}" class="map" xmlns="http://www.w3.org/2000/svg" '
             f'viewBox="0 0 {width_px} {height_px}" width="{width_px}" height="{height_px}" '
             'role="img" aria-label="GPS track">', '<title>GPS track</title>',
             f'<rect x="0" y="0" width="{width_px}" height="{height_px}" class="land"/>',
             f'<polyline class="track" fill="none" stroke="{COLOURS[3]}" stroke-width="2.5" '
             f'stroke-linejoin="round" points="{_points(xs[::stride], ys[::stride])}"/>',
             f'<circle class="start" cx="{xs[0]:.1f}" cy="{ys[0]:.1f}" r="6" fill="#2ca02c"/>',
             f'<rect class="end" x="{xs[-1] - 5:.1f}" y="{ys[-1] - 5:.1f}" width="10" '
             'height="10" fill="#222"/>',
             f'<g class="scale-bar"><line x1="{margin}" y1="{height_px - 18}" '
             f'x2="{margin + bar_px:.1f}" y2="{height_px - 18}" stroke="#222" stroke-width="3"/>'
             f'<text x="{margin + bar_px / 2:.1f}" y="{height_px - 24}" class="tick" '
             f'text-anchor="middle">{_distance_label(bar_m)}</text></g>',
             f'<g class="north"><line x1="{width_px - 24}" y1="44" x2="{width_px - 24}" y2="16" '
             f'stroke="#222" stroke-width="2"/><text x="{width_px - 24}" y="58" class="tick" '
             'text-anchor="middle">N</text></g>', '</svg>']
    return '\n'.join(parts)
