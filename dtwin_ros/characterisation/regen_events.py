"""Braking and coasting events in telemetry bags and their regenerative torque (Section 4.3).

Input: trip bags (docs/ARCHITECTURE.md). Every signal is put on the motor-speed time base:
omega_m, battery V and I (paper sign, I < 0 charging), SoC (logged, else coulomb counting from
the metadata's initial_soc, eq. 30), and the throttle and brake held from the last rider sample.

Events (faster than MIN_ONSET_KMH when they start):
- braking: brake pressed (Joy buttons[0] = 1);
- coasting: brake released and throttle 0 for at least MIN_COAST_S.

Regenerative torque, Newton's second law (eq. 38 solved for tau_e) on a flat road without wind:
    tau_regen = J d(omega_m)/dt + tau_f + B omega_m + tau_l(v),
    tau_l(v) = r_wheel / N_sprocket (C_rr m g + 1/2 rho_air C_d A v^2)      (eq. 41-46),
with J = m (r_wheel / N_sprocket)^2 + J_drivetrain and tau_f, B, C_rr, C_d, A, rho_air from the
parameter file (m: the trip metadata's gross_mass_kg when present). d(omega_m)/dt is the
least-squares slope of omega_m over the event's window: the samples between its initial speed and
5 km/h below it (Section 4.3). The initial speed is taken where the regeneration has built up: the
first sample at which the electrical regen torque -V I / omega_m reaches SETTLE_FRAC of its peak
in the first SETTLE_SEARCH_S of the event. (The controller's current loop lags the request,
T_i = 0.5 s in Table 4, so the first samples after the brake is pressed carry a partial torque;
without such a lag this is the brake onset, which is reported too.)

An event regenerates when its mean charging current over the window is >= REGEN_MIN_A (a coast:
when its smoothed charging current ever is). Its cut-off speed is where the electrical regen
torque began to decay while the brake was still held; one rider period earlier (Algorithm 1 runs
at the rider rate, 1 Hz) regeneration was still commanded, so the speed threshold lies between the
two speeds (regen.py turns these into the minimum speed of regeneration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.io.bag import read_trip_bag
from dtwin_ros.params import TwinConfig

WINDOW_KMH = 5.0  # Section 4.3: from the initial speed to 5 km/h below it
BIN_KMH = 10.0  # Section 4.3: initial speeds in 10 km/h increments
MIN_ONSET_KMH = 12.0  # events starting slower are ignored
MIN_COAST_S = 1.5
SMOOTH_S = 0.1  # moving average of the electrical regen torque and the speed
SETTLE_FRAC = 0.98
SETTLE_SEARCH_S = 3.0
G_MIN_KMH = 5.0  # -V I / omega is only formed above this speed (noise grows as 1/omega)
REGEN_PEAK_MIN_NM = 2.0  # an electrical regen torque below this is no build-up to wait for
REGEN_MIN_A = 1.0  # mean charging current of a regenerating window
FULL_REGEN_PCT = 90.0
CUTOFF_HALF = 0.5  # regen has ended where -V I / omega falls below half its window mean ...
CUTOFF_FRAC = 0.95  # ... and it began to fall at the last sample >= 95 % of its level ...
CUTOFF_LOOKBACK_S = 0.6  # ... this long before (a T_i = 0.5 s lag takes 0.35 s to halve)
MIN_HOLD_S = 0.5  # brake still held this long after a cut-off for it to count
MIN_WINDOW_SAMPLES = 5


class RegenParams(NamedTuple):
    """Vehicle and drivetrain parameters of eq. 38 and eq. 41-46 (parameter-file values)."""

    mass_kg: float
    gravity_mps2: float
    rolling_resistance_coefficient: float
    drag_coefficient: float
    frontal_area_m2: float
    air_density_kgpm3: float
    wheel_radius_m: float
    sprocket_ratio: float
    drivetrain_inertia_kgm2: float
    coulomb_friction_nm: float
    viscous_friction_nms: float
    capacity_ah: float  # for coulomb counting when the bag has no SoC

    @classmethod
    def from_config(cls, config: TwinConfig) -> RegenParams:
        v, m = config.node('vehicle'), config.node('motor')
        return cls(v['gross_mass_kg'], v['gravity_mps2'], v['rolling_resistance_coefficient'],
                   v['drag_coefficient'], v['frontal_area_m2'], v['air_density_kgpm3'],
                   v['wheel_radius_m'], v['sprocket_ratio'], m['drivetrain_inertia_kgm2'],
                   m['coulomb_friction_nm'], m['viscous_friction_nms'],
                   config.node('battery')['capacity_ah'])

    @property
    def inertia_kgm2(self) -> float:
        """J of the loaded motorcycle at the motor shaft (eq. 38)."""
        return self.mass_kg * (self.wheel_radius_m / self.sprocket_ratio) ** 2 \
            + self.drivetrain_inertia_kgm2

    def load_torque_nm(self, v_mps: np.ndarray) -> np.ndarray:
        """tau_l on a flat road without wind (eq. 41-46); zero at standstill (eq. 46)."""
        force_n = (self.rolling_resistance_coefficient * self.mass_kg * self.gravity_mps2
                   + 0.5 * self.air_density_kgpm3 * self.drag_coefficient * self.frontal_area_m2
                   * v_mps * np.abs(v_mps))
        return np.where(v_mps > 0, self.wheel_radius_m / self.sprocket_ratio * force_n, 0.0)


@dataclass
class Telemetry:
    """One bag on the motor-speed time base."""

    source: str
    params: RegenParams
    t_s: np.ndarray = field(repr=False)
    omega_radps: np.ndarray = field(repr=False)
    v_kmh: np.ndarray = field(repr=False)  # smoothed bike speed (eq. 45)
    current_a: np.ndarray = field(repr=False)  # paper sign, < 0 charging
    soc: np.ndarray = field(repr=False)
    throttle: np.ndarray = field(repr=False)
    brake: np.ndarray = field(repr=False)
    g_nm: np.ndarray = field(repr=False)  # smoothed -V I / omega_m, > 0 regenerating
    rider_period_s: float = 1.0  # the controller samples speed and brake at the rider rate

    def samples(self, seconds: float) -> int:
        return max(1, int(round(seconds / float(np.median(np.diff(self.t_s))))))


@dataclass
class Event:
    source: str
    kind: str  # 'brake' | 'coast'
    t_onset_s: float
    onset_kmh: float
    soc: float  # at onset, fraction (NaN: unknown)
    start_kmh: float = math.nan  # the window: initial speed ...
    end_kmh: float = math.nan  # ... and 5 km/h below it
    torque_nm: float = math.nan  # eq. 38 over the window
    electrical_torque_nm: float = math.nan  # mean -V I / omega_m over the window
    charge_current_a: float = math.nan  # mean -I over the window, > 0 charging
    peak_charge_current_a: float = math.nan  # max of the smoothed -I over the whole event
    regen: bool = False
    regen_pct: float = math.nan
    cutoff_kmh: float = math.nan  # regen ended here, the brake held ...
    cutoff_prior_kmh: float = math.nan  # ... and was still commanded one rider period earlier
    note: str = ''

    @property
    def bin_kmh(self) -> float:
        return BIN_KMH * round(self.start_kmh / BIN_KMH)


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    n = max(1, n) | 1
    if n == 1 or x.size < n:
        return x.copy()
    padded = np.pad(x, n // 2, mode='edge')
    return np.convolve(padded, np.ones(n) / n, mode='valid')


def _held(t_src: np.ndarray, values: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """values of the last sample at or before each t_s (the first one before it starts)."""
    idx = np.clip(np.searchsorted(t_src, t_s, side='right') - 1, 0, t_src.size - 1)
    return values[idx]


def load_telemetry(path: Path | str, params: RegenParams, mass_kg: float | None = None,
                   rider_period_s: float = 1.0) -> Telemetry:
    """Read a trip bag (one-line DtwinError for a bad one) and resample it on the motor times."""
    trip = read_trip_bag(path)
    mass = mass_kg or trip.metadata.get('gross_mass_kg') or params.mass_kg
    params = params._replace(mass_kg=float(mass))
    t_s, omega = trip.motor.t_s, trip.motor.speed_rad_s
    if t_s.size < 20 or np.any(np.diff(t_s) <= 0):
        raise DtwinError(f'{path}: /telemetry/motor: need >= 20 samples at increasing times')
    bat = trip.battery
    voltage = np.interp(t_s, bat.t_s, bat.voltage_v)
    current = np.interp(t_s, bat.t_s, bat.current_a)
    logged = np.isfinite(bat.soc)
    if np.any(logged):
        soc = np.interp(t_s, bat.t_s[logged], bat.soc[logged])
    elif 'initial_soc' in trip.metadata:  # coulomb counting (eq. 30) from the metadata
        charge_ah = np.concatenate([[0.0], np.cumsum(np.diff(t_s) * current[1:])]) / 3600.0
        soc = trip.metadata['initial_soc'] - charge_ah / params.capacity_ah
    else:
        soc = np.full(t_s.size, np.nan)
    throttle = _held(trip.rider.t_s, trip.rider.throttle, t_s)
    brake = _held(trip.rider.t_s, trip.rider.brake, t_s).astype(bool)
    n = max(1, int(round(SMOOTH_S / float(np.median(np.diff(t_s))))))
    r_n = params.wheel_radius_m / params.sprocket_ratio
    v_kmh = _smooth(omega, n) * r_n * 3.6  # eq. 45
    g = np.where(v_kmh > G_MIN_KMH, -voltage * current / np.maximum(np.abs(omega), 1e-9), 0.0)
    return Telemetry(str(path), params, t_s, omega, v_kmh, current, soc, throttle, brake,
                     _smooth(g, n), rider_period_s)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def _window(tel: Telemetry, ev: Event, i0: int, stop: int, regen_peak_nm: float = 0.0
            ) -> int | None:
    """Fill the eq. 38 torque over [i0, i1] (5 km/h below v[i0]); return i1 or None.

    With regen_peak_nm > 0 the regeneration must last the whole window (no cut-off inside)."""
    v0 = float(tel.v_kmh[i0])
    below = np.flatnonzero(tel.v_kmh[i0:stop] <= v0 - WINDOW_KMH)
    if not len(below) or below[0] + 1 < MIN_WINDOW_SAMPLES:
        ev.note = f'no {WINDOW_KMH:g} km/h of deceleration before the event ends'
        return None
    i1 = i0 + int(below[0])
    w = slice(i0, i1 + 1)
    if regen_peak_nm > 0 and np.min(tel.g_nm[w]) < CUTOFF_HALF * regen_peak_nm:
        ev.note = f'regeneration ended within {WINDOW_KMH:g} km/h of the initial speed'
        return None
    p = tel.params
    slope_radps2 = np.polyfit(tel.t_s[w] - tel.t_s[i0], tel.omega_radps[w], 1)[0]
    omega = tel.omega_radps[w]
    tau_l = p.load_torque_nm(omega * p.wheel_radius_m / p.sprocket_ratio)
    ev.start_kmh, ev.end_kmh = v0, float(tel.v_kmh[i1])
    ev.torque_nm = float(p.inertia_kgm2 * slope_radps2 + p.coulomb_friction_nm
                         + p.viscous_friction_nms * np.mean(omega) + np.mean(tau_l))  # eq. 38
    ev.electrical_torque_nm = float(np.mean(tel.g_nm[w]))
    ev.charge_current_a = float(np.mean(-tel.current_a[w]))
    ev.regen = ev.charge_current_a >= REGEN_MIN_A
    return i1


def _cutoff(tel: Telemetry, ev: Event, i0: int, i1: int, stop: int) -> None:
    """Speed at which the regen torque began to decay while the brake was still held, and the
    speed one controller sampling period (rider_period_s) before it."""
    half = np.flatnonzero(tel.g_nm[i1:stop] < CUTOFF_HALF * ev.electrical_torque_nm)
    if not len(half):
        return
    i50 = i1 + int(half[0])
    if stop - i50 < tel.samples(MIN_HOLD_S):
        return  # the brake was released: not the speed threshold
    i_ref = max(i0, i50 - tel.samples(CUTOFF_LOOKBACK_S))
    level = CUTOFF_FRAC * tel.g_nm[i_ref]
    onset = i_ref + int(np.flatnonzero(tel.g_nm[i_ref:i50 + 1] >= level)[-1])
    ev.cutoff_kmh = float(tel.v_kmh[onset])
    t_prior_s = tel.t_s[onset] - tel.rider_period_s
    if t_prior_s >= tel.t_s[i0]:
        ev.cutoff_prior_kmh = float(np.interp(t_prior_s, tel.t_s, tel.v_kmh))


def _peak_charge(tel: Telemetry, ev: Event, a: int, b: int) -> None:
    ev.peak_charge_current_a = float(np.max(_smooth(-tel.current_a[a:b], tel.samples(SMOOTH_S))))


def braking_events(tel: Telemetry) -> list[Event]:
    events = []
    for a, b in _runs(tel.brake):
        if tel.v_kmh[a] < MIN_ONSET_KMH:
            continue
        ev = Event(tel.source, 'brake', float(tel.t_s[a]), float(tel.v_kmh[a]), float(tel.soc[a]))
        search = slice(a, min(b, a + tel.samples(SETTLE_SEARCH_S)))
        peak_nm = float(np.max(tel.g_nm[search]))
        i0 = a
        if peak_nm >= REGEN_PEAK_MIN_NM:
            i0 = a + int(np.flatnonzero(tel.g_nm[search] >= SETTLE_FRAC * peak_nm)[0])
        i1 = _window(tel, ev, i0, b, peak_nm if peak_nm >= REGEN_PEAK_MIN_NM else 0.0)
        if i1 is not None and ev.regen:
            _cutoff(tel, ev, i0, i1, b)
        _peak_charge(tel, ev, a, b)
        events.append(ev)
    return events


def coasting_events(tel: Telemetry) -> list[Event]:
    """Coasts: does any regeneration occur without the brake (Section 4.3: none does)?"""
    events = []
    coasting = ~tel.brake & (tel.throttle <= 0.0)
    for a, b in _runs(coasting):
        if tel.v_kmh[a] < MIN_ONSET_KMH or tel.t_s[b - 1] - tel.t_s[a] < MIN_COAST_S:
            continue
        ev = Event(tel.source, 'coast', float(tel.t_s[a]), float(tel.v_kmh[a]), float(tel.soc[a]))
        # the propulsion torque decays first (current-loop lag): start where it has gone
        settled = np.flatnonzero(np.abs(tel.g_nm[a:b]) < REGEN_PEAK_MIN_NM / 2)
        if len(settled):
            _window(tel, ev, a + int(settled[0]), b)
        _peak_charge(tel, ev, a, b)
        ev.regen = ev.peak_charge_current_a >= REGEN_MIN_A  # any regeneration at all
        events.append(ev)
    return events
