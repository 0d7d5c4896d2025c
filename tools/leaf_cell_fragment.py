"""Write test/data/nissan_leaf_cell/: a cell-level battery fragment for `dtwin component battery`
tests on the real Nissan Leaf cell data (data/real/nissan_leaf_cell, ORNL, MIT licence,
doi:10.5281/zenodo.2580327): a hand fit, independent of the HPPC fitter, for component tests.

- OCV map: mean of the C/15 discharge and the following C/15 charge of cycle 2 of
  NissanLeaf-cell-Cycling-10C-24C-40C.csv.gz at equal SoC (the mean cancels the ohmic drop and
  most of the polarisation, which are equal and opposite at +-2.17 A); SoC = 1 - Ah / 33.1 from the
  full, rested cell; 0.10-1.00 in 0.05 steps.
- ECM: constants from the first -30 A discharge pulse of NissanLeaf-cell-Low-Current-HPPC-25C-2:
  R_s = instantaneous drop / 30 A, R_p and tau_p from the 30 s polarisation (one exponential
  through the drop at 30 s and at 10 s); the same values for charge.
Run: .venv/bin/python tools/leaf_cell_fragment.py
"""

from __future__ import annotations

import csv
import gzip
import math
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1] / 'data' / 'real' / 'nissan_leaf_cell'
OUT = Path(__file__).resolve().parents[1] / 'test' / 'data' / 'nissan_leaf_cell'
CAPACITY_AH = 33.1  # rated capacity (SOURCE_README.md)
CREDIT = ('Nissan Leaf cell data, Wiggins, Allu, Wang, ORNL, doi:10.5281/zenodo.2580327, MIT '
          '(see LICENSE here)')


def columns(name: str) -> dict[str, np.ndarray]:
    with gzip.open(DATA / name, 'rt') as fh:
        rows = list(csv.reader(fh))[1:]
    cols = {'t': 1, 'cycle': 2, 'step': 6, 'i': 8, 'v': 9, 'ah': 11}
    return {k: np.array([float(r[c]) for r in rows]) for k, c in cols.items()}


def ocv_map(soc: np.ndarray) -> np.ndarray:
    d = columns('NissanLeaf-cell-Cycling-10C-24C-40C.csv.gz')
    dis = (d['cycle'] == 2) & (d['step'] == 2)
    chg = (d['cycle'] == 2) & (d['step'] == 4)
    ah_dis = np.cumsum(np.r_[0.0, -d['i'][dis][1:] * np.diff(d['t'][dis]) / 3600.0])
    soc_dis = 1.0 - ah_dis / CAPACITY_AH
    soc_end = soc_dis[-1]
    ah_chg = np.cumsum(np.r_[0.0, d['i'][chg][1:] * np.diff(d['t'][chg]) / 3600.0])
    soc_chg = soc_end + ah_chg / CAPACITY_AH
    v_dis = np.interp(soc, soc_dis[::-1], d['v'][dis][::-1])
    v_chg = np.interp(soc, soc_chg, d['v'][chg])
    return 0.5 * (v_dis + v_chg)


def ecm() -> tuple[float, float, float]:
    d = columns('NissanLeaf-cell-Low-Current-HPPC-25C-2.csv.gz')
    k = int(np.flatnonzero(d['i'] < -25)[0])
    t, v = d['t'] - d['t'][k], d['v']
    v_rest = v[k - 1]
    r_s = (v_rest - v[k]) / 30.0
    drop10 = v[k] - np.interp(10.0, t[k:k + 70], v[k:k + 70])
    drop30 = v[k] - np.interp(29.5, t[k:k + 70], v[k:k + 70])
    # drop(t) = R_p I (1 - exp(-t/tau)): ratio of the drops at 10 s and 29.5 s gives tau
    ratio = drop10 / drop30
    tau = 5.0
    for _ in range(200):  # fixed point of (1 - e^(-10/tau)) / (1 - e^(-29.5/tau)) = ratio
        f = (1 - math.exp(-10 / tau)) / (1 - math.exp(-29.5 / tau))
        tau *= f / ratio
    r_p = drop30 / 30.0 / (1 - math.exp(-29.5 / tau))
    return r_s, r_p, tau


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    soc = np.round(np.arange(0.10, 1.0001, 0.05), 2)
    ocv = ocv_map(soc)
    assert np.all(np.diff(ocv) > 0), ocv
    r_s, r_p, tau = ecm()
    head = f'# provenance: tools/leaf_cell_fragment.py on {CREDIT}'
    lines = [head + '; OCV = mean of the C/15 discharge and charge of cycle 2 (Cycling file)',
             'soc,ocv_v'] + [f'{s:.2f},{v:.4f}' for s, v in zip(soc, ocv, strict=True)]
    (OUT / 'cell_ocv.csv').write_text('\n'.join(lines) + '\n')
    lines = [head + '; constants from the first -30 A pulse of the 25 C HPPC file',
             'soc,r_s_discharge_ohm,r_p_discharge_ohm,tau_p_discharge_s,r_s_charge_ohm,'
             'r_p_charge_ohm,tau_p_charge_s']
    lines += [f'{s:.2f},{r_s:.6f},{r_p:.6f},{tau:.3f},{r_s:.6f},{r_p:.6f},{tau:.3f}' for s in soc]
    (OUT / 'cell_ecm.csv').write_text('\n'.join(lines) + '\n')
    (OUT / 'cell.yaml').write_text(f"""\
# Single Nissan Leaf cell (2013, 33.1 Ah LMO/LNO pouch) as a battery fragment layered over
# config/roam_air.yaml: dtwin component battery ... --config test/data/nissan_leaf_cell/cell.yaml
# provenance: tools/leaf_cell_fragment.py on {CREDIT}
battery:
  ros__parameters:
    capacity_ah: {CAPACITY_AH}             # rated capacity, SOURCE_README.md
    ocv_map_file: cell_ocv.csv    # C/15 cycling mean (tools/leaf_cell_fragment.py)
    ecm_map_file: cell_ecm.csv    # first 25 C HPPC pulse, constant over SoC
""")
    print(f'R_s {r_s * 1e3:.3f} mOhm, R_p {r_p * 1e3:.3f} mOhm, tau_p {tau:.2f} s; OCV', ocv)


if __name__ == '__main__':
    main()
