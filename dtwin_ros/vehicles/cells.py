"""The cells a vehicle's pack can be built of: config/cells/cells.yaml (per cell: OCV curve file,
capacity, one-RC Thevenin defaults, limits, each with its source) and its OCV CSVs.

`cell_names()` lists them; `load_cell(name) -> Cell` reads one (OCV in V per cell, SoC 0-1,
resistances in ohm per cell). A pack of S series and P parallel cells has S x OCV, R x S / P and
P x capacity (`Cell.pack`).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import read_csv_map, read_yaml

CELLS_DIR = Path(__file__).resolve().parents[2] / 'config' / 'cells'
CELL_KEYS = ('description', 'chemistry', 'ocv_file', 'capacity_ah', 'r_s_ohm', 'r_p_ohm',
             'tau_p_s', 'max_discharge_a', 'v_min_v', 'v_max_v')


class Cell(NamedTuple):
    name: str
    description: str
    chemistry: str
    soc: np.ndarray  # 0-1, ascending
    ocv_v: np.ndarray  # per cell
    ocv_source: str  # the curve's provenance line
    capacity_ah: float
    r_s_ohm: float
    r_p_ohm: float
    tau_p_s: float
    max_discharge_a: float
    v_min_v: float
    v_max_v: float

    def ocv_at(self, soc: float) -> float:
        return float(np.interp(soc, self.soc, self.ocv_v))


def _index() -> dict:
    raw = read_yaml(CELLS_DIR / 'cells.yaml', 'cell list')
    if not isinstance(raw, dict):
        raise DtwinError(f'{CELLS_DIR / "cells.yaml"}: expected one mapping per cell')
    return raw


def cell_names() -> list[str]:
    return sorted(_index())


def load_cell(name: str) -> Cell:
    index = _index()
    if name not in index:
        raise DtwinError(f'--cell {name}: unknown cell (known: {", ".join(sorted(index))})')
    entry = index[name]
    missing = [k for k in CELL_KEYS if k not in entry]
    if missing:
        raise DtwinError(f'{CELLS_DIR / "cells.yaml"}: {name}.{missing[0]}: missing')
    path = CELLS_DIR / entry['ocv_file']
    table = read_csv_map(path, ('soc', 'ocv_v'))
    if np.any(np.diff(table['soc']) <= 0) or np.any(np.diff(table['ocv_v']) <= 0):
        raise DtwinError(f'{path}: soc and ocv_v must rise together')
    first = path.read_text().splitlines()[0]
    source = first.lstrip('# ').removeprefix('provenance: ') if first.startswith('#') else ''
    return Cell(name, str(entry['description']), str(entry['chemistry']), table['soc'],
                table['ocv_v'], source, *(float(entry[k]) for k in CELL_KEYS[3:]))
