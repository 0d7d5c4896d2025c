"""Regenerative braking envelope and thresholds from telemetry bags (paper Section 4.3, Figure 14).

The events and their eq. 38 torque come from `regen_events`. From them:
- torque-speed envelope (Figure 14a): braking events with full regeneration, binned by initial
  speed in 10 km/h steps and averaged; written as config/torque_envelope_regen.csv is
  (speed_rpm,torque_nm, constant beyond the measured bins);
- regen strength (regen_pct, Figure 14b): an event's electrical regen torque -V I / omega_m as a
  percentage of the strongest event in its speed bin (the paper: regen current in % of the maximum
  at 40 km/h);
- soc_threshold (Algorithm 1 SoC_th): midway between the highest SoC with regeneration and the
  lowest SoC above it without (braking from >= 5 km/h above the minimum speed);
- full_regen_below_soc: the highest SoC at and below which every such braking event regenerated
  at >= FULL_REGEN_PCT (above it regeneration is limited, by the battery voltage in the paper);
- min_speed (Algorithm 1 omega_th, as a bike speed): Algorithm 1 checks the speed at the rider
  rate (1 Hz), so each event brackets the threshold between its cut-off speed and its speed one
  rider period earlier; over events the bracket is (highest cut-off, lowest earlier speed] and
  min_speed its middle (the highest cut-off alone if the brackets disagree);
- coasting: Section 4.3 found no regeneration without the brake; `coasting_regen` says whether
  any coast charged the battery.
The test is ridden on the electrical brake alone, as the paper's was: an event in which the
friction brake also acted decelerates beyond eq. 38's regen torque, so its torque reads high.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.characterisation.regen_events import (
    FULL_REGEN_PCT,
    MIN_ONSET_KMH,
    REGEN_MIN_A,
    WINDOW_KMH,
    Event,
    RegenParams,
    braking_events,
    coasting_events,
    load_telemetry,
)
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.record import TOPIC_RIDER
from dtwin_ros.params import DEFAULT_CONFIG, TwinConfig, load_config

TOPIC_HINT = f'{TOPIC_RIDER} buttons[0] (brake)'
ENVELOPE_TOP_RPM = 6000.0  # as config/torque_envelope_regen.csv: beyond the motor's top speed


@dataclass
class RegenResult:
    speed_kmh: list[float]  # bin centres
    torque_nm: list[float]  # mean eq. 38 torque per bin (< 0)
    torque_std_nm: list[float]  # NaN for a single event
    events_per_bin: list[int]
    soc_threshold: float | None
    soc_threshold_bracket: tuple[float, float] | None
    full_regen_below_soc: float | None
    min_speed_kmh: float | None
    min_speed_bracket_kmh: tuple[float, float] | None
    braking: list[Event]
    coasting: list[Event]
    params: RegenParams
    warnings: list[str]

    @property
    def coasting_regen(self) -> bool:
        return any(e.regen for e in self.coasting)

    def as_dict(self) -> dict[str, Any]:
        def pct(x: float | None) -> float | None:
            return None if x is None else round(100.0 * x, 4)  # SoC is float32 on the wire

        measured = [e for e in self.braking if math.isfinite(e.torque_nm)]
        coast_torque = [e.torque_nm for e in self.coasting if math.isfinite(e.torque_nm)]
        return {
            'speed_kmh': self.speed_kmh,
            'torque_nm': self.torque_nm,
            'torque_std_nm': [None if math.isnan(s) else s for s in self.torque_std_nm],
            'events_per_bin': self.events_per_bin,
            'soc_threshold_pct': pct(self.soc_threshold),
            'soc_threshold_bracket_pct': (None if self.soc_threshold_bracket is None
                                          else [pct(s) for s in self.soc_threshold_bracket]),
            'full_regen_below_soc_pct': pct(self.full_regen_below_soc),
            'min_speed_kmh': self.min_speed_kmh,
            'min_speed_bracket_kmh': (None if self.min_speed_bracket_kmh is None
                                      else list(self.min_speed_bracket_kmh)),
            'braking_events': len(self.braking),
            'braking_events_measured': len(measured),
            'braking_events_regen': sum(e.regen for e in measured),
            'coasting_events': len(self.coasting),
            'coasting_regen': self.coasting_regen,
            'coasting_max_charge_current_a': max(
                (e.peak_charge_current_a for e in self.coasting), default=None),
            'coasting_torque_nm': float(np.mean(coast_torque)) if coast_torque else None,
        }


def _soc_thresholds(measured: list[Event], min_speed_kmh: float | None, warnings: list[str]
                    ) -> tuple[float | None, tuple[float, float] | None, float | None]:
    """(soc_threshold, its bracket, full_regen_below_soc) from events with a known SoC."""
    floor_kmh = min_speed_kmh or 0.0  # slower braking would not regenerate at any SoC
    known = sorted((e for e in measured if math.isfinite(e.soc) and e.end_kmh >= floor_kmh),
                   key=lambda e: e.soc)
    regen = [e for e in known if e.regen]
    if not regen:
        return None, None, None
    highest_regen = regen[-1].soc
    none_above = [e.soc for e in known if not e.regen and e.soc > highest_regen]
    for e in known:
        if not e.regen and e.soc <= highest_regen:
            warnings.append(f'{e.source}: no regeneration at t={e.t_onset_s:.1f} s with SoC '
                            f'{e.soc:.1%}, below {highest_regen:.1%} where others regenerated')
    bracket = (highest_regen, min(none_above)) if none_above else None
    threshold = 0.5 * (bracket[0] + bracket[1]) if bracket else None
    full = None
    for e in known:
        if not (e.regen and e.regen_pct >= FULL_REGEN_PCT):
            break
        full = e.soc
    return threshold, bracket, full


def _min_speed(regen: list[Event], warnings: list[str]
               ) -> tuple[float | None, tuple[float, float] | None]:
    cutoffs = [e.cutoff_kmh for e in regen if math.isfinite(e.cutoff_kmh)]
    priors = [e.cutoff_prior_kmh for e in regen if math.isfinite(e.cutoff_prior_kmh)]
    if not cutoffs:
        return None, None
    if not priors:
        return max(cutoffs), None
    low, high = max(cutoffs), min(priors)
    if low > high:
        warnings.append(f'minimum speed: cut-offs up to {low:.1f} km/h but regeneration stopped '
                        f'within a rider period of {high:.1f} km/h; using {low:.1f} km/h')
        return low, None
    return 0.5 * (low + high), (low, high)


def characterise(paths: Sequence[Path | str], config: TwinConfig | None = None,
                 mass_kg: float | None = None) -> RegenResult:
    """Events of every bag -> envelope, SoC thresholds, minimum speed, coasting check."""
    if not paths:
        raise DtwinError('characterise regen: no bags given')
    if mass_kg is not None and not mass_kg > 0:
        raise DtwinError(f'characterise regen: --mass-kg must be > 0, got {mass_kg:g}')
    config = config if config is not None else load_config(DEFAULT_CONFIG)
    params = RegenParams.from_config(config)
    rider_period_s = 1.0 / config.node('controller')['rider_rate_hz']
    braking: list[Event] = []
    coasting: list[Event] = []
    for path in paths:
        tel = load_telemetry(path, params, mass_kg, rider_period_s)
        braking += braking_events(tel)
        coasting += coasting_events(tel)
    where = paths[0] if len(paths) == 1 else f'{len(paths)} bags'
    if not braking:
        raise DtwinError(f'{where}: no braking events ({TOPIC_HINT} never pressed above '
                         f'{MIN_ONSET_KMH:g} km/h)')
    measured = [e for e in braking if math.isfinite(e.torque_nm)]
    if not measured:
        raise DtwinError(f'{where}: no braking event decelerates {WINDOW_KMH:g} km/h with the '
                         'brake held')
    regen = [e for e in measured if e.regen]
    if not regen:
        raise DtwinError(f'{where}: no braking event regenerates (mean charging current never '
                         f'>= {REGEN_MIN_A:g} A in {len(measured)} events; SoC above the '
                         'threshold?)')
    strongest: dict[float, float] = {}
    for e in regen:
        strongest[e.bin_kmh] = max(strongest.get(e.bin_kmh, 0.0), e.electrical_torque_nm)
    overall = max(strongest.values())
    for e in measured:
        e.regen_pct = 100.0 * e.electrical_torque_nm / strongest.get(e.bin_kmh, overall)
    warnings: list[str] = []
    min_speed, speed_bracket = _min_speed(regen, warnings)
    threshold, bracket, full = _soc_thresholds(measured, min_speed, warnings)
    used = [e for e in regen if e.regen_pct >= FULL_REGEN_PCT
            and (full is None or not e.soc > full)]
    bins = sorted({e.bin_kmh for e in used if e.bin_kmh > 0})
    torque = [[e.torque_nm for e in used if e.bin_kmh == b] for b in bins]
    return RegenResult(
        bins, [float(np.mean(t)) for t in torque],
        [float(np.std(t, ddof=1)) if len(t) > 1 else math.nan for t in torque],
        [len(t) for t in torque], threshold, bracket, full, min_speed, speed_bracket, braking,
        coasting,
        params, warnings)


def envelope_rows(res: RegenResult) -> list[tuple[float, float]]:
    """(speed_rpm, torque_nm) rows: 0 rpm, the bins, ENVELOPE_TOP_RPM (constant at the ends)."""
    p = res.params
    rpm_per_kmh = p.sprocket_ratio / p.wheel_radius_m / 3.6 * 30.0 / math.pi  # eq. 45
    torque = [min(t, 0.0) for t in res.torque_nm]  # the envelope is <= 0 (params._envelope)
    rows = [(0.0, torque[0])] + [(s * rpm_per_kmh, t) for s, t in
                                 zip(res.speed_kmh, torque, strict=True)]
    rows.append((max(ENVELOPE_TOP_RPM, rows[-1][0] + 1.0), torque[-1]))
    return rows


def write_envelope_csv(res: RegenResult, path: Path, provenance: str) -> Path:
    """The regen torque-speed envelope in the format of config/torque_envelope_regen.csv."""
    lines = [f'# provenance: {provenance}', 'speed_rpm,torque_nm']
    lines += [f'{rpm:.1f},{torque:.3f}' for rpm, torque in envelope_rows(res)]
    path.write_text('\n'.join(lines) + '\n')
    return path


def write_events_csv(res: RegenResult, path: Path) -> Path:
    keys = ('source', 'kind', 't_onset_s', 'onset_kmh', 'soc', 'start_kmh', 'end_kmh',
            'torque_nm', 'electrical_torque_nm', 'charge_current_a', 'peak_charge_current_a',
            'regen', 'regen_pct', 'cutoff_kmh', 'cutoff_prior_kmh', 'note')
    lines = [f'# provenance: dtwin characterise regen, events (Section 4.3), {res.params}',
             ','.join(keys)]
    for e in res.braking + res.coasting:
        lines.append(','.join(str(getattr(e, k)).replace(',', ';') for k in keys))
    path.write_text('\n'.join(lines) + '\n')
    return path
