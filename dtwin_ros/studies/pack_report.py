"""Pack sizing in a study's report: range against capacity with the pack's mass counted, and
where more pack stops paying back.

`payback(rows, parameter)`: per ride, the rows sorted by pack capacity (battery.capacity_ah or
battery.parallel_cells varied) with pack_mass_kg, gross_mass_kg, wh_per_km, range_km and, from
the second size on, the step's marginal return: (d range / range) / (d capacity / capacity),
1 when range grows in proportion to capacity (a massless pack), less as the added mass raises
Wh/km. More pack stops paying back at the first step whose return falls below PAYBACK_RETURN.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from html import escape
from typing import Any

PACK_PARAMETERS = ('battery.capacity_ah', 'battery.parallel_cells')
PAYBACK_RETURN = 0.9  # a step that returns < 90 % of its share of capacity as range


def _range(row: Mapping[str, Any]) -> float | None:
    for key in ('range_km', 'usable_range_km'):
        value = row.get(key)
        if isinstance(value, (int, float)) and math.isfinite(value):
            return float(value)
    return None


def _series(row: Mapping[str, Any], others: Sequence[str]) -> str:
    """The ride and the other varied parameters' values: one capacity series each."""
    rest = ', '.join(f'{p.rpartition(".")[2]}={row.get(p)}' for p in others)
    return f'{row.get("ride")} ({rest})' if rest else str(row.get('ride'))


def payback(rows: Sequence[Mapping[str, Any]], parameter: str,
            others: Sequence[str] = ()) -> dict[str, dict[str, Any]]:
    """{series: {'steps': [...], 'stops_at_ah': capacity or None}} (module docstring), a series
    per ride and combination of the `others` (the other varied parameters)."""
    out: dict[str, dict[str, Any]] = {}
    for series in dict.fromkeys(_series(r, others) for r in rows):
        mine = [r for r in rows if _series(r, others) == series and _range(r) is not None
                and isinstance(r.get('capacity_ah'), (int, float))]
        if len({r['capacity_ah'] for r in mine}) < 2:
            continue
        mine.sort(key=lambda r: r['capacity_ah'])
        steps, stops = [], None
        for i, r in enumerate(mine):
            step = {'variant': r.get('variant'), 'capacity_ah': r['capacity_ah'],
                    'pack_mass_kg': r.get('pack_mass_kg'), 'gross_mass_kg': r.get('gross_mass_kg'),
                    'wh_per_km': r.get('wh_per_km'), 'range_km': _range(r), 'return': None}
            if i > 0:
                p = mine[i - 1]
                d_cap = r['capacity_ah'] / p['capacity_ah'] - 1.0
                d_range = _range(r) / _range(p) - 1.0
                step['return'] = d_range / d_cap if d_cap > 0 else None
                if stops is None and step['return'] is not None \
                        and step['return'] < PAYBACK_RETURN:
                    stops = r['capacity_ah']
            steps.append(step)
        out[series] = {'parameter': parameter, 'steps': steps, 'stops_at_ah': stops}
    return out


def pack_figure(result: Mapping[str, Mapping[str, Any]]) -> Any:
    from matplotlib.figure import Figure  # Agg canvas, no pyplot state
    fig = Figure(figsize=(7.0, 3.6), layout='constrained')
    ax = fig.add_subplot(1, 1, 1)
    for ride, data in result.items():
        caps = [s['capacity_ah'] for s in data['steps']]
        ax.plot(caps, [s['range_km'] for s in data['steps']], 'o-', label=f'{ride} (mass counted)')
        first = data['steps'][0]
        ax.plot(caps, [first['range_km'] * c / caps[0] for c in caps], ':', color='grey')
        if data['stops_at_ah'] is not None:
            ax.axvline(data['stops_at_ah'], color='C3', lw=0.8)
    ax.set_xlabel('pack capacity, A h')
    ax.set_ylabel('range, km')
    ax.set_title('range against capacity (dotted: in proportion, a massless pack)', fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return fig


def pack_html(result: Mapping[str, Mapping[str, Any]]) -> str:
    parts = []
    for ride, data in result.items():
        stops = data['stops_at_ah']
        verdict = (f'more pack stops paying back at {stops:g} A h (that step returns less than '
                   f'{PAYBACK_RETURN:.0%} of its added capacity as range)' if stops is not None
                   else f'every step returns at least {PAYBACK_RETURN:.0%} of its added capacity '
                   'as range')
        rows = ''.join(
            f'<tr><td>{s["capacity_ah"]:.1f}</td><td>{_f(s["pack_mass_kg"], 1)}</td>'
            f'<td>{_f(s["gross_mass_kg"], 1)}</td><td>{_f(s["wh_per_km"], 2)}</td>'
            f'<td>{_f(s["range_km"], 1)}</td><td>{_f(s["return"], 3)}</td></tr>'
            for s in data['steps'])
        parts.append(f'<p class="meta payback">{escape(ride)}: '
                     f'{escape(verdict)}</p><table><tr><th>capacity A h</th><th>pack kg</th>'
                     '<th>gross kg</th><th>Wh/km</th><th>range km</th><th>return</th></tr>'
                     f'{rows}</table>')
    return '\n'.join(parts)


def _f(value: Any, digits: int) -> str:
    if isinstance(value, (int, float)) and math.isfinite(value):
        return f'{value:.{digits}f}'
    return '\u2013'
