"""HPPC pulse fitting: OCV-SoC map and Thevenin ECM parameters (paper Section 4.1).

Input (per-SoC path; a continuous cycler test goes to hppc_continuous.py): one CSV per test,
`hppc_socNNN[_tag].csv[.gz]` (NNN = SoC in %), columns `time_s,current_a,voltage_v`, uniformly
sampled (1 kHz), current positive = discharge; files for at least two SoC values.
Several files for one SoC (e.g. `hppc_soc050_r2.csv.gz`) and several pulses per file are
repeats: their fits are averaged after outlier removal (median/MAD).

Method (paper Section 4.1):
- OCV = mean terminal voltage from the file start to just before the first pulse.
- Each pulse (|I| above a threshold, contiguous, >= 2 s) is fitted separately. The voltage is
  smoothed with a 0.037 s moving average (the paper's 37 samples at 1 kHz); the model (eq. 1
  with eq. 47) is smoothed with the same kernel, so the step at the pulse start is fitted, not
  cut away. V_oc is the rest voltage just before the pulse and V_p = 0 at the pulse start (rest
  before it); R_s, R_p and tau_p come from one scipy.optimize.least_squares fit. A rest shorter
  than ~3 tau_p before a pulse leaves some V_p and biases that pulse's R_p / tau_p (the 60 s
  rests of the protocol are enough).
- Pulses of different magnitudes in one direction are averaged alike: put only the pulses meant
  for the map (the paper used 40 A, 20 A where 40 A distorted) in the directory.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from dtwin_ros.characterisation.ecm_result import (
    DIRECTIONS,
    MIN_PULSE_S,
    PRE_PULSE_REST_S,
    EcmArrays,
    HppcResult,
    PulseFit,
    reject_outliers,
)
from dtwin_ros.csvfile import read_table
from dtwin_ros.errors import DtwinError

COLUMNS = ('time_s', 'current_a', 'voltage_v')
FILE_PATTERN = re.compile(r'^hppc_soc(\d{3})(?:_[A-Za-z0-9-]+)?\.csv(?:\.gz)?$')
FILTER_WINDOW_S = 0.037  # paper Section 4.1: a 37-sample moving average at 1 kHz


@dataclass(frozen=True)
class Pulse:
    """One current pulse: samples [start, stop) of its file."""

    start: int
    stop: int
    direction: str  # 'discharge' (I > 0) or 'charge' (I < 0)
    current_a: float  # mean current during the pulse, paper sign


class NonUniformSamplingError(DtwinError):
    """read_hppc_csv: the file is not uniformly sampled (fit_file then fits it in seconds)."""


def read_hppc_csv(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (time_s, current_a, voltage_v); DtwinError names the file on any defect."""
    table = read_table(path, header=True, what='HPPC CSV')
    if tuple(table.header or ()) != COLUMNS:
        raise DtwinError(f'{path}: expected columns {",".join(COLUMNS)}, '
                         f'got {",".join(table.header or ())}')
    if len(table.rows) < 2:
        raise DtwinError(f'{path}: need >= 2 rows of 3 columns, got {len(table.rows)} row(s)')
    data = table.numbers()
    time_s, current_a, voltage_v = data.T
    dt = np.diff(time_s)
    if np.any(dt <= 0) or np.ptp(dt) > 0.01 * np.median(dt):
        raise NonUniformSamplingError(f'{path}: time_s must be strictly increasing and uniformly '
                                 'sampled')
    return time_s, current_a, voltage_v


def filter_kernel(dt_s: float) -> int:
    """Samples in the FILTER_WINDOW_S moving average at this sampling interval (37 at 1 kHz)."""
    return max(1, int(round(FILTER_WINDOW_S / dt_s)))


def detect_pulses(current_a: np.ndarray, source: str, dt_s: float) -> list[Pulse]:
    """Contiguous runs of |I| above max(0.5 A, 10 % of the peak |I|), in time order."""
    peak_a = float(np.max(np.abs(current_a)))
    threshold_a = max(0.5, 0.1 * peak_a)
    on = np.abs(current_a) > threshold_a
    edges = np.flatnonzero(np.diff(np.concatenate(([0], on.astype(np.int8), [0]))))
    pulses = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        duration_s = (stop - start) * dt_s
        if duration_s < MIN_PULSE_S:
            raise DtwinError(f'{source}: pulse at {start * dt_s:.3f} s lasts {duration_s:.3f} s '
                             f'(< {MIN_PULSE_S} s)')
        mean_a = float(np.mean(current_a[start:stop]))
        pulses.append(Pulse(int(start), int(stop), 'discharge' if mean_a > 0 else 'charge',
                            mean_a))
    if not pulses:
        raise DtwinError(f'{source}: no current pulse found (peak |I| {peak_a:.3g} A)')
    # each pulse needs a rest before it: V_oc (PRE_PULSE_REST_S) and the filter's lead-in
    kernel = filter_kernel(dt_s)
    rest_n = max(int(round(PRE_PULSE_REST_S / dt_s)), kernel)
    for prev_stop, p in zip([0] + [q.stop for q in pulses[:-1]], pulses, strict=True):
        if p.start - prev_stop < rest_n:
            what = ('the first pulse, no OCV' if prev_stop == 0
                    else f'the pulse at {p.start * dt_s:.3f} s')
            raise DtwinError(f'{source}: less than {rest_n * dt_s:g} s of rest before {what}')
        if p.stop - p.start < 3 * kernel:
            raise DtwinError(f'{source}: pulse at {p.start * dt_s:.3f} s lasts '
                             f'{(p.stop - p.start) * dt_s:.3f} s (< 3 x the {kernel * dt_s:g} s '
                             'filter)')
    return pulses


def moving_average(x: np.ndarray, kernel: int) -> np.ndarray:
    """'valid' moving average: output i averages x[i:i+kernel] (len(x) - kernel + 1 values)."""
    c = np.cumsum(np.concatenate(([0.0], x)))
    return (c[kernel:] - c[:-kernel]) / kernel


def thevenin_voltage(v_oc_v: float, current_a: np.ndarray, r_s_ohm: float, r_p_ohm: float,
                     tau_p_s: float, dt_s: float) -> np.ndarray:
    """Terminal voltage, eq. 1: V_t = V_oc - I R_s - V_p, with V_p from eq. 47 and V_p[0] = 0."""
    a = np.exp(-dt_s / tau_p_s)
    # eq. 47: V_p[i] = a V_p[i-1] + (1 - a) R_p I[i-1]  (a one-pole filter of I, delayed a sample)
    v_p = lfilter([0.0, (1.0 - a) * r_p_ohm], [1.0, -a], current_a)
    return v_oc_v - current_a * r_s_ohm - v_p


def fit_pulse(time_s: np.ndarray, current_a: np.ndarray, voltage_v: np.ndarray, pulse: Pulse,
              source: str, soc: float) -> PulseFit:
    """Least-squares fit of R_s, R_p, tau_p to one pulse (eq. 1, eq. 47)."""
    dt_s = float(np.median(np.diff(time_s)))
    k = filter_kernel(dt_s)
    rest_n = int(round(PRE_PULSE_REST_S / dt_s))
    v_oc_v = float(np.mean(voltage_v[pulse.start - rest_n:pulse.start]))
    lo = pulse.start - (k - 1)  # window = (k-1) rest samples + the pulse
    i_w = current_a[lo:pulse.stop]
    v_f = moving_average(voltage_v[lo:pulse.stop], k)
    i_mean = pulse.current_a

    # initial guess: instantaneous step for R_s, end of pulse for R_s + R_p
    edge_n = max(1, (pulse.stop - pulse.start) // 50)  # 2 % of the pulse at each end
    r_s0 = max((v_oc_v - float(np.mean(voltage_v[pulse.start + 1:pulse.start + 1 + edge_n])))
               / i_mean, 1e-4)
    r_tot0 = (v_oc_v - float(np.mean(voltage_v[pulse.stop - edge_n:pulse.stop]))) / i_mean
    r_p0 = max(r_tot0 - r_s0, 1e-4)
    duration_s = (pulse.stop - pulse.start) * dt_s

    def residual(x: np.ndarray) -> np.ndarray:
        model = thevenin_voltage(v_oc_v, i_w, x[0], x[1], x[2], dt_s)
        return moving_average(model, k) - v_f

    ma_i = moving_average(i_w, k)

    def jacobian(x: np.ndarray) -> np.ndarray:
        """Exact derivatives of the filtered eq. 1 + eq. 47 model (the filter is linear)."""
        a = np.exp(-dt_s / x[2])
        g = lfilter([0.0, 1.0 - a], [1.0, -a], i_w)  # V_p per ohm of R_p
        # d V_p[i] / da = a dV_p[i-1]/da + V_p[i-1] - R_p I[i-1]
        dv_p_da = lfilter([0.0, 1.0], [1.0, -a], x[1] * (g - i_w))
        da_dtau = a * dt_s / x[2] ** 2
        return np.column_stack([-ma_i, -moving_average(g, k),
                                -moving_average(dv_p_da, k) * da_dtau])

    best = None
    for tau0_s in (duration_s / 10.0, duration_s / 3.0, duration_s):
        sol = least_squares(residual, [r_s0, r_p0, tau0_s],
                            bounds=([0.0, 0.0, 2.0 * dt_s], [10.0, 10.0, 1e4]),
                            x_scale=[r_s0, r_p0, tau0_s], method='trf', jac=jacobian,
                            ftol=1e-12, xtol=1e-12, gtol=1e-12)
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    r_s_ohm, r_p_ohm, tau_p_s = (float(v) for v in best.x)
    model_f = moving_average(thevenin_voltage(v_oc_v, i_w, r_s_ohm, r_p_ohm, tau_p_s, dt_s), k)
    return PulseFit(source, soc, pulse.direction, i_mean, r_s_ohm, r_p_ohm, tau_p_s,
                    float(np.sqrt(np.mean(best.fun ** 2))),
                    time_s[lo + k // 2:pulse.stop - k // 2], v_f, model_f)


def fit_file(path: Path, soc: float, notes: list[str] | None = None
             ) -> tuple[float, list[PulseFit]]:
    """OCV (mean voltage before the first pulse) and the fits of every pulse in one file.

    A file with uneven sampling or repeated stamps is fitted sample by sample with windows in
    seconds (hppc_continuous.fit_single_file); what was handled goes to `notes`."""
    try:
        time_s, current_a, voltage_v = read_hppc_csv(path)
    except NonUniformSamplingError:
        from dtwin_ros.characterisation.hppc_continuous import fit_single_file
        return fit_single_file(path, soc, notes if notes is not None else [])
    dt_s = float(np.median(np.diff(time_s)))
    pulses = detect_pulses(current_a, str(path), dt_s)
    ocv_v = float(np.mean(voltage_v[:pulses[0].start]))
    return ocv_v, [fit_pulse(time_s, current_a, voltage_v, p, str(path), soc) for p in pulses]



def hppc_files(directory: Path) -> dict[int, list[Path]]:
    """HPPC files in a directory, grouped by SoC in percent."""
    if not directory.is_dir():
        raise DtwinError(f'{directory}: not a directory')
    groups: dict[int, list[Path]] = {}
    for path in sorted(directory.iterdir()):
        m = FILE_PATTERN.match(path.name)
        if m:
            groups.setdefault(int(m.group(1)), []).append(path)
    if not groups:
        raise DtwinError(f'{directory}: no hppc_socNNN.csv or .csv.gz files (a continuous '
                         'cycler test: give the file itself, or a folder holding only it)')
    return groups


def fit_directory(directory: Path | str) -> HppcResult:
    """Fit every HPPC file of a directory; one row per SoC, both current directions."""
    directory = Path(directory)
    socs, ocvs, pulses, notes = [], [], [], []
    table: dict[str, list[list[float]]] = {d: [] for d in DIRECTIONS}
    groups = sorted(hppc_files(directory).items())
    fitted = []
    for soc_pct, paths in groups:
        file_ocvs, soc_fits = [], []
        for path in paths:
            ocv_v, fits = fit_file(path, soc_pct / 100.0, notes)
            file_ocvs.append(ocv_v)
            soc_fits.extend(fits)
        fitted.append((soc_pct, paths, file_ocvs, soc_fits))
    charge_from_discharge = not any(f.direction == 'charge' for *_, fs in fitted for f in fs)
    if charge_from_discharge:
        notes.append('DISCHARGE-ONLY test: the charge map is a copy of the discharge fit')
    for soc_pct, paths, file_ocvs, soc_fits in fitted:
        soc = soc_pct / 100.0
        pulses.extend(soc_fits)
        for direction in DIRECTIONS:
            wanted = 'discharge' if charge_from_discharge else direction
            kept = reject_outliers([f for f in soc_fits if f.direction == wanted])
            if not kept:
                raise DtwinError(f'{paths[0]}: no {direction} pulse at SoC {soc_pct} %')
            table[direction].append([float(np.mean([f.r_s_ohm for f in kept])),
                                     float(np.mean([f.r_p_ohm for f in kept])),
                                     float(np.mean([f.tau_p_s for f in kept]))])
        socs.append(soc)
        ocvs.append(float(np.mean(file_ocvs)))
    if len(socs) < 2:
        raise DtwinError(f'{directory}: HPPC files for one SoC only ({round(100 * socs[0])} %): '
                         'an OCV map needs >= 2 SoC points (add files, or give one continuous '
                         'test file)')
    ecm = {d: EcmArrays(*np.array(rows).T) for d, rows in table.items()}
    return HppcResult(np.array(socs), np.array(ocvs), ecm, pulses, notes)


def write_config_csvs(result: HppcResult, out_dir: Path | str,
                      provenance: str) -> tuple[Path, Path]:
    """Write battery_ocv.csv and battery_ecm.csv, each headed by `# provenance: ...`."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ocv_path, ecm_path = out_dir / 'battery_ocv.csv', out_dir / 'battery_ecm.csv'
    head = f'# provenance: {provenance}\n'
    with open(ocv_path, 'w') as fh:
        fh.write(head + 'soc,ocv_v\n')
        for soc, ocv_v in zip(result.soc, result.ocv_v, strict=True):
            fh.write(f'{soc:.2f},{ocv_v:.4f}\n')
    cols = ['soc'] + [f'{p}_{d}_{u}' for d in DIRECTIONS
                      for p, u in (('r_s', 'ohm'), ('r_p', 'ohm'), ('tau_p', 's'))]
    with open(ecm_path, 'w') as fh:
        fh.write(head + ','.join(cols) + '\n')
        for i, soc in enumerate(result.soc):
            vals = [f'{soc:.2f}']
            for d in DIRECTIONS:
                e = result.ecm[d]
                vals += [f'{e.r_s_ohm[i]:.6g}', f'{e.r_p_ohm[i]:.6g}', f'{e.tau_p_s[i]:.6g}']
            fh.write(','.join(vals) + '\n')
    return ocv_path, ecm_path
