"""What `dtwin component` prints and writes, for every component: the score line or JSON, notes
on stderr, and OUT/ (predicted.csv, score.json, the plot) moved into place only when complete."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def note(text: str) -> None:
    print(f'dtwin component: {text}', file=sys.stderr, flush=True)


def report(args: argparse.Namespace, result: dict[str, Any], notes: list[str], line: str) -> None:
    for text in notes:
        note(text)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(line)


def write_outputs(out: Path, result: dict[str, Any], series: dict[str, np.ndarray],
                  plot: Any) -> list[Path]:
    """predicted.csv, component_<role>.png and score.json, written into a temporary folder
    and moved in at the end, so an interrupted run leaves no half-written file behind."""
    out.mkdir(parents=True, exist_ok=True)
    role = result['component']
    names = ['predicted.csv', f'component_{role}.png', 'score.json']
    with tempfile.TemporaryDirectory(dir=out, prefix='.partial-') as tmp:
        tmp_dir = Path(tmp)
        header = ','.join(series)
        table = np.column_stack(list(series.values()))
        np.savetxt(tmp_dir / names[0], table, delimiter=',', header=header, comments='',
                   fmt='%.9g')
        plot(tmp_dir / names[1], series, result)
        (tmp_dir / names[2]).write_text(json.dumps(result, indent=2) + '\n')
        for name in names:
            os.replace(tmp_dir / name, out / name)
    return [out / n for n in names]




