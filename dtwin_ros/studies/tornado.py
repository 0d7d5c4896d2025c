"""The tornado plot of a sensitivity study (matplotlib, Agg): one panel per (ride, output), one
horizontal bar per parameter, the most influential on top.

Input: the rows of `studies.sensitivity.analyze` and the method. Bars: Morris mu_star with its
confidence interval and sigma as a marker; Sobol total-order ST with first-order S1 inside it;
one-at-a-time the output's change from the mid-range base at each parameter's low and high end.
Output: the PNG path (written to a temporary name, then renamed).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.studies.variants import display_name


def _panels(rows: list[dict[str, Any]]) -> list[tuple[str, str, list[dict[str, Any]]]]:
    panels: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in rows:
        panels.setdefault((row['ride'], row['output']), []).append(row)
    return [(ride, output, sorted(group, key=lambda r: r['rank']))
            for (ride, output), group in panels.items()]


def _draw(ax: Any, method: str, group: list[dict[str, Any]]) -> None:
    names = [r['parameter'] for r in group][::-1]  # rank 1 at the top
    y = np.arange(len(names))
    col = {c: np.array([r[c] for r in group][::-1], dtype=float)
           for c in group[0] if isinstance(group[0][c], float)}
    if method == 'morris':
        ax.barh(y, col['mu_star'], xerr=col['mu_star_conf'], color='tab:blue', capsize=3,
                label='mu* (mean |elementary effect|)')
        ax.plot(col['sigma'], y, 'o', mfc='none', color='tab:red', label='sigma')
        ax.set_xlabel('change over the parameter range')
    elif method == 'sobol':
        ax.barh(y, col['ST'], xerr=col['ST_conf'], color='tab:blue', capsize=3,
                label='ST (total order)')
        ax.barh(y, col['S1'], height=0.4, color='tab:orange', label='S1 (first order)')
        ax.set_xlabel('share of the output variance')
    else:
        base = col['base']
        ax.barh(y, col['at_low'] - base, color='tab:blue', label='parameter at low end')
        ax.barh(y, col['at_high'] - base, color='tab:orange', label='parameter at high end')
        ax.axvline(0.0, color='black', lw=0.8)
        ax.set_xlabel(f'change from base {base[0]:.4g}')
    ax.set_yticks(y, [f"{display_name(r['parameter'])}\n[{r['low']:g}, {r['high']:g}]"
                      for r in group][::-1],
                  fontsize=8)
    ax.grid(axis='x', alpha=0.3)


def plot_tornado(path: str | Path, method: str, rows: list[dict[str, Any]]) -> Path:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    path = Path(path)
    panels = _panels(rows)
    n = max(len(panels), 1)
    cols = min(n, 3)
    k = max((len(g) for _, _, g in panels), default=1)
    fig, axes = plt.subplots(math.ceil(n / cols), cols, squeeze=False,
                             figsize=(4.8 * cols, 0.9 + 0.55 * k * math.ceil(n / cols) + 0.8))
    for ax, (ride, output, group) in zip(axes.flat, panels, strict=False):
        if group and not group[0]['runs_nonfinite']:
            _draw(ax, method, group)
        else:
            ax.text(0.5, 0.5, 'not finite in every run', ha='center', transform=ax.transAxes)
        ax.set_title(f'{output} - {ride}', fontsize=9)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc='lower center', ncol=len(handles), fontsize=8)
    fig.suptitle(f'Sensitivity ({method}), most influential on top', fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    tmp = path.with_name(path.stem + '.tmp.png')
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path
