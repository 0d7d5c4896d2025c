"""Reading a text file a user named, with every failure as one line.

`read_text(path, what)` -> the file's text (UTF-8); DtwinError naming the file and `what` it
should be (e.g. 'parameter file') when it is missing, a directory, unreadable or not UTF-8
(with the offset of the first bad byte). Imports nothing of the package but errors.
"""

from __future__ import annotations

from pathlib import Path

from dtwin_ros.errors import DtwinError


def read_text(path: str | Path, what: str) -> str:
    path = Path(path)
    try:
        return path.read_text(encoding='utf-8')
    except FileNotFoundError:
        raise DtwinError(f'{path}: {what} not found') from None
    except IsADirectoryError:
        raise DtwinError(f'{path}: is a directory, expected a {what}') from None
    except UnicodeDecodeError as exc:
        bad = exc.object[exc.start:exc.start + 1].hex()
        raise DtwinError(f'{path}: not UTF-8 text (byte 0x{bad} at offset {exc.start}), '
                         f'expected a {what}') from None
    except OSError as exc:
        raise DtwinError(f'{path}: cannot read the {what} ({exc.strerror or exc})') from None
