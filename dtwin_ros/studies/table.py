"""The results table of a study: OUT/results.csv (appended row by row as tasks finish, so a
Ctrl-C keeps them) and OUT/results.parquet (pyarrow; written by `close`, at the end or on an
interrupt). Both are replaced atomically at `close` (rows then sorted in the study's order).

Columns: variant, ride, each varied parameter under its spec name, then METRICS, then the other
keys of the rows (ride_metrics' breakdown, flags) in sorted order. Numbers are written with
repr() so the CSV holds the same doubles as the Parquet file. `read_table(path)` reads either
back as a list of row dicts.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from dtwin_ros.csvfile import read_table as read_csv_table
from dtwin_ros.errors import DtwinError

KEY_COLUMNS = ('variant', 'ride')
METRICS = ('wh_per_km', 'energy_wh', 'range_km', 'top_speed_kmh', 't_0_50_s', 'peak_current_a',
           'peak_power_w', 'soc_end', 'trace_rms_kmh')
CSV_NAME = 'results.csv'
PARQUET_NAME = 'results.parquet'


def column_order(parameters: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> list[str]:
    first = [*KEY_COLUMNS, *parameters, *METRICS]
    rest = sorted({k for row in rows for k in row} - set(first))
    return [*first, *rest]


def _cell(value: Any) -> str:
    if value is None:
        return ''
    if isinstance(value, float):
        return repr(value)  # round-trips the double; nan, inf as such
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


class ResultsTable:
    """Rows as they come: `add(row)` appends to results.csv (flushed); `close(order)` writes
    results.parquet and rewrites results.csv sorted by `order` (a list of (variant, ride))."""

    def __init__(self, out_dir: str | Path, parameters: Sequence[str],
                 metadata: Mapping[str, Any] | None = None) -> None:
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.parameters = tuple(parameters)
        self.metadata = dict(metadata or {})
        self.rows: list[dict[str, Any]] = []
        self.csv_path = self.out_dir / CSV_NAME
        self.parquet_path = self.out_dir / PARQUET_NAME
        self._file = self.csv_path.open('w', newline='')
        self._writer: csv.writer | None = None
        self._columns: list[str] = []

    def add(self, row: Mapping[str, Any]) -> None:
        row = dict(row)
        self.rows.append(row)
        if self._writer is None:
            self._columns = column_order(self.parameters, [row])
            self._writer = csv.writer(self._file)
            self._writer.writerow(self._columns)
        self._writer.writerow([_cell(row.get(c)) for c in self._columns])
        self._file.flush()

    def close(self, order: Sequence[tuple[str, str]] | None = None) -> None:
        if not self._file.closed:
            self._file.close()
        rows = self.rows
        if order is not None:
            rank = {key: i for i, key in enumerate(order)}
            rows = sorted(rows, key=lambda r: rank.get((r['variant'], r['ride']), len(rank)))
        write_csv(self.csv_path, self.parameters, rows)
        write_parquet(self.parquet_path, self.parameters, rows, self.metadata)

    def __enter__(self) -> ResultsTable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _replace(path: Path, write: Any) -> None:
    tmp = path.with_name(path.name + '.tmp')
    write(tmp)
    os.replace(tmp, path)


def write_csv(path: Path, parameters: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> None:
    columns = column_order(parameters, rows)

    def write(tmp: Path) -> None:
        with tmp.open('w', newline='') as f:
            writer = csv.writer(f)
            writer.writerow(columns)
            writer.writerows([_cell(row.get(c)) for c in columns] for row in rows)
    _replace(path, write)


def write_parquet(path: Path, parameters: Sequence[str], rows: Sequence[Mapping[str, Any]],
                  metadata: Mapping[str, Any] | None = None) -> None:
    columns = column_order(parameters, rows)
    arrays = {}
    for c in columns:
        values = [row.get(c) for row in rows]
        try:
            arrays[c] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed types (a preset name and a number)
            arrays[c] = pa.array([None if v is None else str(v) for v in values])
    table = pa.table(arrays) if columns else pa.table({})
    meta = {'dtwin.parameters': json.dumps(list(parameters)),
            **{f'dtwin.{k}': json.dumps(v) for k, v in (metadata or {}).items()}}
    table = table.replace_schema_metadata(meta)
    _replace(path, lambda tmp: pq.write_table(table, tmp))


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """The rows of results.parquet or results.csv (CSV cells parsed as numbers where they are)."""
    path = Path(path)
    if not path.is_file():
        raise DtwinError(f'{path}: results table not found')
    if path.suffix == '.parquet':
        try:
            return pq.read_table(path).to_pylist()
        except pa.ArrowException as exc:
            raise DtwinError(f'{path}: not a readable Parquet file ({exc})') from None
    table = read_csv_table(path, header=True, what='results CSV', delimiters=',')
    header = table.header or []
    return [{name: _parse(row[i] if i < len(row) else '') for i, name in enumerate(header)}
            for row in table.rows]


def parameters_of(path: str | Path) -> list[str]:
    """The varied parameters recorded in a results.parquet's metadata."""
    meta = pq.read_schema(path).metadata or {}
    return json.loads(meta.get(b'dtwin.parameters', b'[]'))


def _parse(text: str) -> Any:
    if text == '':
        return None
    if text in ('true', 'false'):
        return text == 'true'
    try:
        return float(text)
    except ValueError:
        return text
