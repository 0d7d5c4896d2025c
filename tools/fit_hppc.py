"""Fit the HPPC data in data/hppc_pybamm_20s9p and write config/battery_ocv.csv, battery_ecm.csv.

Usage: .venv/bin/python tools/fit_hppc.py [HPPC_DIR | TEST_FILE] [OUT_DIR]
Defaults: HPPC_DIR = <repo>/data/hppc_pybamm_20s9p, OUT_DIR = <repo>/config.
A TEST_FILE is one continuous cycler test (e.g. a Bitrode export, see README "HPPC from real
cyclers"); its maps are written the same way. All fitting lives in dtwin_ros.characterisation
(one implementation, also behind `dtwin characterise hppc`, which has the options).
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from dtwin_ros.characterisation.cycler import read_cycler_csv  # noqa: E402
from dtwin_ros.characterisation.hppc import fit_directory, write_config_csvs  # noqa: E402
from dtwin_ros.characterisation.hppc_continuous import fit_continuous  # noqa: E402

PROVENANCE = ('tools/fit_hppc.py on data/hppc_pybamm_20s9p (simulated PyBaMM Chen2020 20S9P '
              'pack, see data/README.md); paper Section 4.1 method: OCV = mean rest voltage '
              'before the first pulse; 37-sample moving average; Thevenin eq. 1 + eq. 47 fitted '
              'per pulse with scipy least_squares; repeats averaged after MAD outlier removal')


def default_hppc_dir() -> Path:
    return REPO / 'data' / 'hppc_pybamm_20s9p'


def main(argv: list[str]) -> int:
    hppc_dir = Path(argv[0]) if argv else default_hppc_dir()
    out_dir = Path(argv[1]) if len(argv) > 1 else REPO / 'config'
    if hppc_dir.is_file():
        log = read_cycler_csv(hppc_dir)
        fit = fit_continuous(log)
        print('\n'.join(f'note: {n}' for n in log.notes + fit.notes))
        print(f'capacity_ah: {fit.capacity_ah:.3f} (measured; set battery.capacity_ah)')
        result, provenance = fit.result, (f'tools/fit_hppc.py on {hppc_dir.name} (one continuous '
                                          'cycler test, dtwin_ros.characterisation.'
                                          'hppc_continuous)')
    else:
        result, provenance = fit_directory(hppc_dir), PROVENANCE
    for path in write_config_csvs(result, out_dir, provenance):
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
