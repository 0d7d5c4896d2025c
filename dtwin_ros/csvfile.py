"""The one CSV reading layer: every CSV or .csv.gz the package reads goes through `read_table`.

Input: a path to a delimited text file, optionally gzip-compressed (`.gz`), UTF-8 (a BOM is
dropped). Blank lines and lines starting with '#' are skipped. The delimiter is sniffed among
`,` `;` and tab from the first line. A first row that is mostly numbers is no header
(`CsvTable.header` is then None). Output: `CsvTable` (header, string rows, delimiter), or a
numeric view through `CsvTable.column` / `numbers`. Every failure (missing file, bad gzip,
non-UTF-8 bytes, empty file) is a one-line `DtwinError` naming the file.
"""

from __future__ import annotations

import csv
import difflib
import gzip
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError

DELIMITERS = ',;\t'


def is_number(cell: str) -> bool:
    """True when `cell` parses as a float (NaN and inf included)."""
    try:
        float(cell)
    except ValueError:
        return False
    return True


def to_float(cells: Sequence[str]) -> np.ndarray:
    """Cells as float64, NaN for blank or non-numeric cells."""
    try:
        return np.array(cells, dtype=np.float64)
    except ValueError:
        out = np.full(len(cells), np.nan)
        for i, cell in enumerate(cells):
            try:
                out[i] = float(cell)
            except ValueError:
                pass  # blank or text: missing
        return out


def looks_like_header(row: Sequence[str]) -> bool:
    """A row is a header when at most half of its non-blank cells are numbers."""
    cells = [c.strip() for c in row if c.strip()]
    return bool(cells) and sum(is_number(c) for c in cells) <= len(cells) // 2


def closest(name: str, known: Sequence[str]) -> str:
    """" (did you mean 'x'?)" for the closest of `known`, else ''."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ''


def check_map_targets(column_map: Mapping[str, str], known: Sequence[str]) -> None:
    """DtwinError for a --map THEIRS=OURS whose OURS is none of `known`, with the closest name."""
    for theirs, ours in column_map.items():
        if ours not in known:
            raise DtwinError(f'--map {theirs}={ours}: unknown column {ours!r}'
                             f'{closest(ours, known)}; known: {", ".join(known)}')


def read_lines(path: str | Path, what: str = 'CSV') -> list[tuple[int, str]]:
    """(1-based line number, text) of the non-blank, non-comment lines of a text file or .gz;
    DtwinError naming the file when it cannot be read."""
    path = Path(path)
    opener: Any = gzip.open if path.suffix == '.gz' else open
    try:
        with opener(path, 'rt', newline='', encoding='utf-8-sig') as stream:
            lines = [(n, line) for n, line in enumerate(stream, 1)
                     if line.strip() and not line.startswith('#')]
    except FileNotFoundError:
        raise DtwinError(f'{path}: {what} file not found') from None
    except IsADirectoryError:
        raise DtwinError(f'{path}: is a directory, expected a {what} file') from None
    except UnicodeDecodeError as exc:
        raise DtwinError(f'{path}: cannot read {what}: not UTF-8 text (byte '
                         f'0x{exc.object[exc.start]:02x} at offset {exc.start}); '
                         'save it as UTF-8') from None
    except (OSError, EOFError) as exc:
        raise DtwinError(f'{path}: cannot read {what} ({exc.__class__.__name__}: {exc})'
                         .splitlines()[0]) from None
    return lines


@dataclass
class CsvTable:
    """A CSV's header (None when the first row is numbers), its data rows and its delimiter."""

    path: Path
    header: list[str] | None
    rows: list[list[str]]
    delimiter: str
    line_numbers: list[int]  # file line number (1-based) of each row

    def where(self, k: int) -> str:
        """'file:line' of row k."""
        return f'{self.path}:{self.line_numbers[k]}'

    def index(self, name: str) -> int | None:
        """Position of the first header cell named `name` (stripped), None if absent."""
        if self.header is None:
            return None
        try:
            return self.header.index(name)
        except ValueError:
            return None

    def cells(self, position: int) -> list[str]:
        """The stripped cells of one column ('' where a row is short)."""
        return [row[position].strip() if position < len(row) else '' for row in self.rows]

    def column(self, position: int) -> np.ndarray:
        """One column as float64 (NaN for blank or non-numeric cells)."""
        return to_float(self.cells(position))

    def numbers(self, what: str = 'value') -> np.ndarray:
        """All rows as a float matrix; DtwinError naming the row of the first ragged or
        non-numeric or non-finite cell."""
        width = len(self.header) if self.header is not None else len(self.rows[0])
        for k, row in enumerate(self.rows):
            if len(row) != width:
                raise DtwinError(f'{self.path}: line {self.line_numbers[k]}: {len(row)} {what}s, '
                                 f'expected {width}')
        try:
            data = np.array(self.rows, dtype=np.float64).reshape(len(self.rows), width)
        except ValueError:  # a text cell somewhere: find it below
            data = np.array([to_float(row) for row in self.rows]).reshape(len(self.rows), width)
        bad = ~np.isfinite(data)
        if np.any(bad):
            k, j = (int(x[0]) for x in np.nonzero(bad))
            name = self.header[j] if self.header is not None else f'#{j + 1}'
            raise DtwinError(f'{self.path}: column {name}: NaN, infinite or non-numeric value '
                             f'{self.rows[k][j].strip()!r} (line {self.line_numbers[k]})')
        return data


def read_table(path: str | Path, *, header: bool | None = None, what: str = 'CSV',
               delimiters: str = DELIMITERS) -> CsvTable:
    """Read a CSV/.csv.gz (see module doc). `header`: True = the first row is the header,
    False = there is none, None = detect (`looks_like_header`)."""
    path = Path(path)
    numbered = read_lines(path, what)
    if not numbered:
        raise DtwinError(f'{path}: empty {what} (expected a header row and data rows)')
    numbers = [n for n, _ in numbered]
    lines = [text for _, text in numbered]
    try:
        dialect: Any = csv.Sniffer().sniff(lines[0], delimiters=delimiters)
    except csv.Error:
        dialect = csv.excel
    delimiter = str(getattr(dialect, 'delimiter', ','))
    try:
        rows = list(csv.reader(lines, delimiter=delimiter))
    except csv.Error as exc:
        raise DtwinError(f'{path}: not a readable {what} ({exc})') from None
    if len(rows) != len(lines):  # a quoted cell spanning lines: numbers no longer line up
        numbers = list(range(1, len(rows) + 1))
    has_header = looks_like_header(rows[0]) if header is None else header
    if has_header:
        return CsvTable(path, [c.strip() for c in rows[0]], rows[1:], delimiter, numbers[1:])
    return CsvTable(path, None, rows, delimiter, numbers)
