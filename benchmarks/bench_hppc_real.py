"""HPPC fits on the real Nissan Leaf cell (Bitrode exports, data/real/nissan_leaf_cell).

Prints per temperature: read time, fit time per SoC step (median and max, after one warm-up fit
that compiles the numba kernel), RMS voltage residual of the fit, R_s at 50 % SoC (cell level,
mOhm), and for 25 C the RMS of the twin's own battery kernel replayed with the fitted maps over
the SoC steps inside the map. Data: Oak Ridge National Laboratory (Wiggins, Allu, Wang), "Nissan
Leaf cell data", doi:10.5281/zenodo.2580327, MIT licence.

Run: .venv/bin/python benchmarks/bench_hppc_real.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from dtwin_ros.characterisation.cycler import read_cycler_csv
from dtwin_ros.characterisation.hppc_continuous import fit_continuous
from dtwin_ros.models.battery import BatteryParams, battery_step

REPO = Path(__file__).resolve().parents[1]
LEAF = REPO / 'data' / 'real' / 'nissan_leaf_cell'
FILES = {10: 'NissanLeaf-cell-Low-Current-HPPC-10C.csv.gz',
         25: 'NissanLeaf-cell-Low-Current-HPPC-25C-2.csv.gz',
         40: 'NissanLeaf-cell-Low-Current-HPPC-40C-1.csv.gz'}
DIRECTIONS = ('discharge', 'charge')


def replay_rms_v(log, fit) -> float:  # noqa: ANN001
    r = fit.result
    p = BatteryParams(fit.capacity_ah, r.soc, r.ocv_v,
                      *(getattr(r.ecm[d], k) for d in DIRECTIONS
                        for k in ('r_s_ohm', 'r_p_ohm', 'tau_p_s')))
    current = np.where(np.abs(log.current_a) < 0.6, 0.0, log.current_a)  # 10 mA rest noise
    errors = []
    for s in fit.steps[1:]:  # the lowest step's pulses leave the map
        soc, v_p = s.soc, 0.0
        for i in range(s.rest_end + 1, s.stop):
            v_t, soc, v_p = battery_step(p, soc, v_p, current[i],
                                         log.time_s[i] - log.time_s[i - 1])
            errors.append(v_t - log.voltage_v[i])
    return float(np.sqrt(np.mean(np.square(errors))))


def main() -> None:
    fit_continuous(read_cycler_csv(LEAF / FILES[25]))  # warm-up: numba compile or cache load
    print('temp_c  read_s  steps  fit_ms/step(median,max)  rms_mv  r_s_50_mohm(dis,ch)  '
          'capacity_ah')
    for temp, name in FILES.items():
        start = time.perf_counter()
        log = read_cycler_csv(LEAF / name)
        read_s = time.perf_counter() - start
        fit = fit_continuous(log)
        r = fit.result
        times = [s.fit_s * 1e3 for s in fit.steps]
        rms = np.sqrt(np.mean([s.rms_v ** 2 for s in fit.steps])) * 1e3
        r_s = [np.interp(0.5, r.soc, r.ecm[d].r_s_ohm) * 1e3 for d in DIRECTIONS]
        print(f'{temp:6d}  {read_s:6.2f}  {len(fit.steps):5d}  {np.median(times):8.1f} '
              f'{max(times):8.1f}          {rms:6.2f}  {r_s[0]:6.3f} {r_s[1]:6.3f}          '
              f'{fit.capacity_ah:.2f}')
        if temp == 25:
            replay = replay_rms_v(log, fit) * 1e3
    print(f'25 C maps in the twin kernel over their own pulses: RMS {replay:.2f} mV')


if __name__ == '__main__':
    main()
