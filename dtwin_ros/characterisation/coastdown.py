"""Coast-down fits: Coulomb friction, drag and rolling resistance (paper Section 4.4).

Input: one CSV per run, columns `time_s` and either `speed_mps` (bike speed, or the equivalent
wheel speed of a lifted wheel) or `motor_rpm`. Each run starts anywhere before the coast (its
fit starts at the peak speed) and must decelerate.

- Unloaded (rear wheel lifted): a line through motor speed vs time in the linear region gives
  alpha_m_avg; tau_f = -(J_drivetrain alpha_m_avg) (eq. 51).
- Loaded: -alpha_m = A v^2 + B (eq. 52) by linear least squares, with alpha_m from a
  Savitzky-Golay derivative of motor speed; C_d from A (eq. 53) and C_rr from B (eq. 54).
Runs (both directions) are averaged; the standard deviation is over runs (Table 9), so at least
two runs are needed, and two different ones: a file given twice (the same resolved path, or the
same content under another name) is rejected (`check_distinct`).
"""

from __future__ import annotations

import gzip
import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.signal import savgol_filter

from dtwin_ros.csvfile import read_table
from dtwin_ros.errors import DtwinError
from dtwin_ros.params import DEFAULT_CONFIG, TwinConfig, load_config

# Coast-down parameter -> (node, key) of the twin's parameter file (config/roam_air.yaml; Table 5,
# Table 9). J_loaded = m (r_wheel / N)^2 + J_drivetrain, reflected to the motor shaft.
CONFIG_KEYS: dict[str, tuple[str, str]] = {
    'mass_kg': ('vehicle', 'gross_mass_kg'),
    'frontal_area_m2': ('vehicle', 'frontal_area_m2'),
    'air_density_kgpm3': ('vehicle', 'air_density_kgpm3'),
    'wheel_radius_m': ('vehicle', 'wheel_radius_m'),
    'sprocket_ratio': ('vehicle', 'sprocket_ratio'),
    'drivetrain_inertia_kgm2': ('motor', 'drivetrain_inertia_kgm2'),
    'gravity_mps2': ('vehicle', 'gravity_mps2'),
    'coulomb_friction_nm': ('motor', 'coulomb_friction_nm'),
}
TIME_COLUMN = 'time_s'
SPEED_COLUMNS = ('speed_mps', 'motor_rpm')
LINEAR_REGION = (0.9, 0.2)  # unloaded: fit between 90 % and 20 % of the peak speed
COAST_START_FRAC = 0.98  # loaded: the coast starts below 98 % of the peak speed
MIN_LOADED_SPEED_MPS = 2.0  # loaded: drop the last metres (rider puts a foot down)
SAVGOL_WINDOW_S = 1.5


def params_from_config(config: TwinConfig | None = None) -> dict[str, float]:
    """The fit's vehicle parameters from a parameter file (default: config/roam_air.yaml)."""
    config = config if config is not None else load_config(DEFAULT_CONFIG)
    return {key: float(config.node(node)[name]) for key, (node, name) in CONFIG_KEYS.items()}


def loaded_inertia_kgm2(params: Mapping[str, float]) -> float:
    """Effective inertia of the loaded motorcycle at the motor shaft."""
    ratio_m = params['wheel_radius_m'] / params['sprocket_ratio']
    return params['mass_kg'] * ratio_m ** 2 + params['drivetrain_inertia_kgm2']


@dataclass
class RunFit:
    """One run: the samples used (time, motor speed, bike speed) and the fitted curve."""

    source: str
    time_s: np.ndarray = field(repr=False)
    omega_m_radps: np.ndarray = field(repr=False)
    v_bike_mps: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)  # unloaded: omega_m fit; loaded: -alpha_m fit
    measured: np.ndarray = field(repr=False)  # unloaded: omega_m;     loaded: -alpha_m
    alpha_m_radps2: float = float('nan')  # unloaded slope
    a_coef: float = float('nan')  # eq. 52 A, (rad/s^2)/(m/s)^2
    b_coef_radps2: float = float('nan')  # eq. 52 B
    tau_f_nm: float = float('nan')
    cd: float = float('nan')
    crr: float = float('nan')

    @property
    def rmse(self) -> float:
        return float(np.sqrt(np.mean((self.fitted - self.measured) ** 2)))


@dataclass
class CoastdownResult:
    unloaded: bool
    tau_f_nm: float
    tau_f_nm_std: float | None  # None when tau_f was an input (loaded runs)
    cd: float | None
    cd_std: float | None
    crr: float | None
    crr_std: float | None
    runs: list[RunFit]
    params: dict[str, float]

    def as_dict(self) -> dict[str, float | None]:
        keys = ('tau_f_nm', 'tau_f_nm_std', 'cd', 'cd_std', 'crr', 'crr_std')
        return {k: getattr(self, k) for k in keys}


def read_run(path: Path | str, params: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Return (time_s, omega_m_radps) of one log; speed_mps is converted with eq. 45."""
    path = Path(path)
    table = read_table(path, header=True, what='coast-down CSV')
    header = table.header or []
    speed_cols = [c for c in SPEED_COLUMNS if c in header]
    if TIME_COLUMN not in header or len(speed_cols) != 1:
        raise DtwinError(f'{path}: expected columns time_s and one of {"/".join(SPEED_COLUMNS)}, '
                         f'got {",".join(header)}')
    if not table.rows:
        raise DtwinError(f'{path}: need >= 10 rows with strictly increasing time_s')
    data = table.numbers()
    time_s = data[:, header.index(TIME_COLUMN)]
    speed = data[:, header.index(speed_cols[0])]
    if not (np.all(np.isfinite(time_s)) and np.all(np.isfinite(speed))):
        raise DtwinError(f'{path}: NaN or infinite value')
    if len(time_s) < 10 or np.any(np.diff(time_s) <= 0):
        raise DtwinError(f'{path}: need >= 10 rows with strictly increasing time_s')
    if speed_cols[0] == 'motor_rpm':
        return time_s, speed * 2.0 * np.pi / 60.0
    # eq. 45 inverted: omega_m = v_bike N_sprocket / r_wheel
    return time_s, speed * params['sprocket_ratio'] / params['wheel_radius_m']


def coast_segment(omega_radps: np.ndarray, lo_frac: float, hi_frac: float,
                  source: str) -> slice:
    """The coast: from the last sample above hi_frac of the peak speed (so a cruise at top speed
    before it is excluded) to the first sample after it below lo_frac of the peak."""
    smooth = np.convolve(omega_radps, np.ones(5) / 5, mode='same')  # peak robust to noise
    smooth[:2], smooth[-2:] = omega_radps[:2], omega_radps[-2:]
    peak = int(np.argmax(smooth))
    w0 = float(smooth[peak])
    after = smooth[peak:]
    if w0 <= 0 or np.min(after) > 0.8 * w0:
        raise DtwinError(f'{source}: no deceleration found (speed never falls 20 % below '
                         'its peak)')
    start = peak + int(np.flatnonzero(after > hi_frac * w0)[-1]) + 1 if hi_frac < 1 else peak
    below = np.flatnonzero(smooth[start:] < lo_frac * w0)
    stop = start + int(below[0]) if len(below) else len(smooth)
    if stop - start < 5:
        raise DtwinError(f'{source}: too few samples in the coast-down region')
    return slice(start, stop)


def fit_unloaded_run(path: Path | str, params: Mapping[str, float]) -> RunFit:
    """tau_f = -(J_drivetrain alpha_m_avg) (eq. 51), alpha from a line in the linear region."""
    time_s, omega = read_run(path, params)
    seg = coast_segment(omega, LINEAR_REGION[1], LINEAR_REGION[0], str(path))
    t, w = time_s[seg], omega[seg]
    slope, intercept = np.polyfit(t, w, 1)
    if slope >= 0:
        raise DtwinError(f'{path}: no deceleration (slope {slope:.3g} rad/s^2)')
    v = w * params['wheel_radius_m'] / params['sprocket_ratio']
    return RunFit(str(path), t, w, v, slope * t + intercept, w, alpha_m_radps2=float(slope),
                  tau_f_nm=float(-params['drivetrain_inertia_kgm2'] * slope))  # eq. 51


def fit_loaded_run(path: Path | str, params: Mapping[str, float]) -> RunFit:
    """-alpha_m = A v^2 + B (eq. 52) by least squares; C_d (eq. 53), C_rr (eq. 54)."""
    time_s, omega = read_run(path, params)
    r_m, n, j = params['wheel_radius_m'], params['sprocket_ratio'], loaded_inertia_kgm2(params)
    v_all = omega * r_m / n  # eq. 45
    peak_v = float(np.max(v_all))
    lo_frac = MIN_LOADED_SPEED_MPS / peak_v if peak_v > 0 else 0.0
    seg = coast_segment(omega, lo_frac, COAST_START_FRAC, str(path))
    dt_s = float(np.median(np.diff(time_s)))
    window = max(5, int(round(SAVGOL_WINDOW_S / dt_s)) | 1)
    if seg.stop - seg.start < window + 2:
        raise DtwinError(f'{path}: coast too short for a {SAVGOL_WINDOW_S} s derivative window')
    alpha = savgol_filter(omega, window, 2, deriv=1, delta=dt_s)[seg]
    w = savgol_filter(omega, window, 2)[seg]
    keep = slice(window // 2, len(w) - window // 2)  # drop the filter's edge samples
    t, w, alpha = time_s[seg][keep], w[keep], alpha[keep]
    v = w * r_m / n
    design = np.column_stack([v ** 2, np.ones_like(v)])
    (a_coef, b_coef), *_ = np.linalg.lstsq(design, -alpha, rcond=None)  # eq. 52
    if b_coef + a_coef * float(np.mean(v ** 2)) <= 0:
        raise DtwinError(f'{path}: no deceleration (mean -alpha_m <= 0)')
    # eq. 53: A = r rho C_d A_f / (2 N J)
    cd = 2.0 * n * j * a_coef / (r_m * params['air_density_kgpm3'] * params['frontal_area_m2'])
    # eq. 54: B = r C_rr m g / (N J) + tau_f / J
    crr = ((b_coef - params['coulomb_friction_nm'] / j) * n * j
           / (r_m * params['mass_kg'] * params['gravity_mps2']))
    return RunFit(str(path), t, w, v, design @ np.array([a_coef, b_coef]), -alpha,
                  a_coef=float(a_coef), b_coef_radps2=float(b_coef), cd=float(cd),
                  crr=float(crr))


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    return float(np.mean(values)), float(np.std(values, ddof=1))


def _content_digest(path: Path) -> bytes | None:
    """SHA-256 of the run's data (decompressed for .gz); None if unreadable (the reader then
    reports it)."""
    opener = gzip.open if path.suffix == '.gz' else open
    try:
        with opener(path, 'rb') as stream:
            return hashlib.file_digest(stream, 'sha256').digest()
    except (OSError, EOFError, gzip.BadGzipFile):
        return None


def check_distinct(paths: Sequence[Path | str]) -> None:
    """DtwinError naming the second of two runs that are one file (resolved path) or carry the
    same data: averaging a run with itself fakes a mean and a standard deviation."""
    seen_path: dict[Path, Path] = {}
    seen_data: dict[bytes, Path] = {}
    for given in map(Path, paths):
        resolved = given.resolve()
        if resolved in seen_path:
            raise DtwinError(f'{given}: given twice (the same file as {seen_path[resolved]}); '
                             'each coast-down run must be a different run')
        seen_path[resolved] = given
        digest = _content_digest(given)
        if digest is not None and digest in seen_data:
            raise DtwinError(f'{given}: the same data as {seen_data[digest]}; each coast-down '
                             'run must be a different run')
        if digest is not None:
            seen_data[digest] = given


def fit_runs(paths: Sequence[Path | str], unloaded: bool,
             overrides: Mapping[str, float] | None = None,
             config: TwinConfig | None = None) -> CoastdownResult:
    """Fit every run and average (mean and sample standard deviation over runs, Table 9).

    Vehicle parameters come from `config` (default config/roam_air.yaml, see CONFIG_KEYS);
    `overrides` replaces single values (the CLI flags).
    """
    params = params_from_config(config)
    for key, value in (overrides or {}).items():
        if key not in params:
            raise DtwinError(f'unknown coast-down parameter {key!r}; valid: {", ".join(params)}')
        if not value > 0:
            raise DtwinError(f'coast-down parameter {key} must be > 0, got {value}')
        params[key] = float(value)
    if len(paths) < 2:
        raise DtwinError(f'{paths[0] if paths else "coastdown"}: need >= 2 runs for a mean and '
                         f'standard deviation, got {len(paths)}')
    check_distinct(paths)
    if unloaded:
        runs = [fit_unloaded_run(p, params) for p in paths]
        tau, tau_std = _mean_std([r.tau_f_nm for r in runs])
        return CoastdownResult(True, tau, tau_std, None, None, None, None, runs, params)
    runs = [fit_loaded_run(p, params) for p in paths]
    cd, cd_std = _mean_std([r.cd for r in runs])
    crr, crr_std = _mean_std([r.crr for r in runs])
    return CoastdownResult(False, params['coulomb_friction_nm'], None, cd, cd_std, crr, crr_std,
                           runs, params)
