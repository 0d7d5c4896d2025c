"""Pack ageing on NREL's BLAST-Lite (`blast-lite`): capacity fade and resistance growth from the
twin's own duty, and the range of the aged pack ridden to the cut-off (studies/cutoff.py).

`ride_duty(result, capacity_ah, ambient_c)`: the ride's SoC (0-1) and pack temperature (deg C)
against time (s) from a run's records; the temperature is the run's pack-temperature channel
(TEMPERATURE_CHANNELS) when it has one, else the ambient.
`day_profile(duty, rides_per_day, ambient_c, charge_c_rate)`: one day of use from a full pack:
the ride N times, evenly spread, each from where the last ended, then a charge at charge_c_rate
back to full; rest at the ambient. BLAST-Lite repeats this day for the years asked
(`is_constant_input`), deriving its stressors (SoC, depth of discharge, C-rate, temperature).
`age_pack(model, profile, years)`: AgeingCurve (days, capacity retention q, resistance growth r;
r is None when the cell model predicts capacity only).
`aged_config(config, q, r)`: battery.capacity_ah x q, battery.ecm_resistance_scale x r.
Every ride here is ridden in the climate (`in_climate`: the thermal ambient and the pack's
starting temperature at ambient_c), new and aged alike.
`age_ride(config, ride, ...)`: all of it for one ride (the `dtwin age` report).
`aged_ride_metrics(config, ride, use)`: a sweep row (studies/metrics.py ride_metrics) of the pack
aged by `use` {years, ambient_c, rides_per_day, model} on this ride's duty, with
capacity_retention, resistance_growth and ageing_model; years 0 is the new pack.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.run import CHANNELS, RunResult
from dtwin_ros.params import TwinConfig, build_models
from dtwin_ros.studies.cutoff import RANGE_START_SOC
from dtwin_ros.studies.loading import fused_run, load_ride
from dtwin_ros.studies.metrics import record_every, ride_metrics, ride_row
from dtwin_ros.studies.ridespec import RideSpec

# BLAST-Lite's cell model per chemistry (battery.chemistry); each predicts capacity, the three
# marked (r) also resistance. nmc: NMC111/graphite 18650 (Sanyo), cylindrical NMC as the Roam
# Air's 21700 cells (Table 6), with resistance growth; Nmc811_GrSi_LGM50_5Ah_Battery is the
# 21700 format itself but predicts capacity only.
DEFAULT_MODELS = {
    'nmc': 'Nmc111_Gr_Sanyo2Ah_Battery',  # (r)
    'lfp': 'Lfp_Gr_SonyMurata3Ah_Battery',  # (r)
    'nca': 'Nca_Gr_Panasonic3Ah_Battery',
    'lmo': 'Lmo_Gr_NissanLeaf66Ah_2ndLife_Battery',
    'lto': 'Nmc_Lto_10Ah_Battery',
}
TEMPERATURE_CHANNELS = ('battery_temperature_c', 'pack_temperature_c')  # first present is used
DUTY_STEP_S = 1.0  # the ride's SoC and temperature resampled at this step for BLAST-Lite
REST_STEP_S = 600.0  # rest and charge sampled at this step
DAY_S = 86400.0
CHARGE_C_RATE = 0.3  # estimate: a ~1 kW charger on the 3.2 kWh pack (about 3.5 h from 10 %)
YEAR_POINTS = 6  # ranges ridden at this many ages, 0..years, for the plot
AMBIENT_RANGE_C = (-30.0, 60.0)
DAYS_PER_YEAR = 365.0


def available_models() -> tuple[str, ...]:
    """BLAST-Lite's cell models (class names)."""
    return tuple(_blast_models().available_models())


def _blast_models() -> Any:
    import numpy
    if not hasattr(numpy, 'trapz'):  # BLAST-Lite 1.1.1 calls np.trapz, named trapezoid in 2.x
        numpy.trapz = numpy.trapezoid
    from blast import models
    return models


def default_model(chemistry: str) -> str:
    if chemistry not in DEFAULT_MODELS:
        raise DtwinError(f'battery.chemistry {chemistry!r}: no default ageing model (known: '
                         f'{", ".join(DEFAULT_MODELS)}); give --model')
    return DEFAULT_MODELS[chemistry]


def check_model(name: str) -> str:
    known = available_models()
    if name not in known:
        raise DtwinError(f'--model {name}: unknown BLAST-Lite cell model (known: '
                         f'{", ".join(known)})')
    return name


@dataclass(frozen=True)
class Duty:
    t_s: np.ndarray  # from 0, DUTY_STEP_S apart
    soc: np.ndarray  # 0-1
    temperature_c: np.ndarray
    temperature_source: str  # the channel, or 'ambient'
    c_rate_rms: float  # |I| / C, root mean square over the ride
    c_rate_max: float

    @property
    def soc_swing(self) -> float:
        return float(self.soc[0] - self.soc[-1])


def ride_duty(result: RunResult, capacity_ah: float, ambient_c: float) -> Duty:
    """The ride's duty from its records (module docstring)."""
    t_s = result['time_s'] - result['time_s'][0]
    grid = np.arange(0.0, t_s[-1] + 1e-9, DUTY_STEP_S)
    soc = np.interp(grid, t_s, result['soc'])
    source = next((name for name in TEMPERATURE_CHANNELS if name in CHANNELS), None)
    if source is None:
        temperature = np.full(grid.size, float(ambient_c))
    else:
        temperature = np.interp(grid, t_s, result[source])
    c_rate = np.abs(result['battery_current_a']) / capacity_ah
    return Duty(grid, soc, temperature, source or 'ambient', float(np.sqrt(np.mean(c_rate ** 2))),
                float(np.max(c_rate)))


def day_profile(duty: Duty, rides_per_day: int, ambient_c: float, cutoff_soc: float,
                charge_c_rate: float = CHARGE_C_RATE) -> dict[str, np.ndarray]:
    """One day of use (module docstring) as BLAST-Lite's input: Time_s, SOC, Temperature_C."""
    swing = duty.soc_swing
    ride_s = float(duty.t_s[-1])
    gap_s = DAY_S / rides_per_day
    lowest = RANGE_START_SOC - rides_per_day * max(swing, 0.0)
    if lowest < cutoff_soc or ride_s > gap_s:
        raise DtwinError(f'--rides-per-day {rides_per_day}: {rides_per_day} rides of '
                         f'{ride_s / 60:.0f} min and {100 * swing:.1f} % SoC each do not fit a day '
                         f'from a full pack down to the {100 * cutoff_soc:.0f} % floor')
    charge_s = (RANGE_START_SOC - lowest) / (charge_c_rate / 3600.0)
    last_end = (rides_per_day - 1) * gap_s + ride_s
    if last_end + charge_s > DAY_S:
        raise DtwinError(f'--rides-per-day {rides_per_day}: no time left in the day to charge '
                         f'{100 * (RANGE_START_SOC - lowest):.0f} % at {charge_c_rate:g} C')
    t, soc, temp = [], [], []
    level = RANGE_START_SOC
    for i in range(rides_per_day):
        start = i * gap_s
        if t and start > t[-1][-1]:  # rest until this ride
            rest = np.arange(t[-1][-1] + REST_STEP_S, start, REST_STEP_S)
            t.append(rest)
            soc.append(np.full(rest.size, level))
            temp.append(np.full(rest.size, float(ambient_c)))
        t.append(start + duty.t_s)
        soc.append(level - (duty.soc[0] - duty.soc))
        temp.append(duty.temperature_c)
        level = float(soc[-1][-1])
    charge_t = np.linspace(0.0, charge_s, max(2, int(math.ceil(charge_s / REST_STEP_S)) + 1))[1:]
    t.append(last_end + charge_t)
    soc.append(level + (RANGE_START_SOC - level) * charge_t / charge_s)
    temp.append(np.full(charge_t.size, float(ambient_c)))
    rest = np.arange(t[-1][-1] + REST_STEP_S, DAY_S, REST_STEP_S)
    t.append(np.r_[rest, DAY_S])
    soc.append(np.full(rest.size + 1, RANGE_START_SOC))
    temp.append(np.full(rest.size + 1, float(ambient_c)))
    return {'Time_s': np.concatenate(t), 'SOC': np.clip(np.concatenate(soc), 0.0, 1.0),
            'Temperature_C': np.concatenate(temp)}


@dataclass(frozen=True)
class AgeingCurve:
    model: str
    days: np.ndarray
    q: np.ndarray  # capacity retention, 1 = new
    r: np.ndarray | None  # resistance growth, 1 = new (None: the model predicts capacity only)

    def at(self, years: float) -> tuple[float, float | None]:
        """(retention, resistance growth) after `years`."""
        d = years * DAYS_PER_YEAR
        q = float(np.interp(d, self.days, self.q))
        return q, (None if self.r is None else float(np.interp(d, self.days, self.r)))


def age_pack(model: str, profile: Mapping[str, np.ndarray], years: float) -> AgeingCurve:
    """BLAST-Lite's cell model run on the repeated day for `years` (daily outputs)."""
    if not years > 0 or not math.isfinite(years):
        raise DtwinError(f'--years {years:g}: must be > 0')
    cell = getattr(_blast_models(), check_model(model))()
    cell.simulate_battery_life(dict(profile), threshold_time=float(years),
                               is_constant_input=True)
    days = np.asarray(cell.stressors['t_days'], dtype=float)
    q = np.asarray(cell.outputs['q'], dtype=float)
    r = np.asarray(cell.outputs['r'], dtype=float) if 'r' in cell.outputs else None
    return AgeingCurve(model, days, q, r)


def aged_config(config: TwinConfig, q: float, r: float | None) -> TwinConfig:
    """The configuration of the aged pack: capacity x q, ECM resistances x r."""
    battery = config.node('battery')
    overrides = {'capacity_ah': battery['capacity_ah'] * q}
    if r is not None:
        overrides['ecm_resistance_scale'] = battery['ecm_resistance_scale'] * r
    return config.with_overrides({'battery': overrides})


def in_climate(config: TwinConfig, ambient_c: float) -> TwinConfig:
    """The configuration ridden at `ambient_c`: the thermal models' ambient, and the pack
    starting at it (held there when its thermal model is off)."""
    return config.with_overrides({'*': {'ambient_temperature_c': float(ambient_c)},
                                  'battery': {'temperature_c': float(ambient_c)}})


def check_use(years: float, rides_per_day: float, ambient_c: float) -> None:
    if not math.isfinite(years) or years <= 0:
        raise DtwinError(f'--years {years:g}: must be > 0')
    if rides_per_day < 1 or rides_per_day != int(rides_per_day):
        raise DtwinError(f'--rides-per-day {rides_per_day:g}: must be a whole number >= 1')
    low, high = AMBIENT_RANGE_C
    if not low <= ambient_c <= high:
        raise DtwinError(f'--ambient-c {ambient_c:g}: outside {low:g} to {high:g} deg C')


def age_ride(config: TwinConfig, ride: RideSpec, *, years: float, rides_per_day: int,
             ambient_c: float, model: str | None = None, points: int = YEAR_POINTS,
             progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """The ageing report of one ride (module docstring): the duty, BLAST-Lite's curve, and the
    range to the cut-off new, after `years`, and at `points` ages between (for the plot)."""
    new, curve, duty = _duty_curve(config, ride, years, rides_per_day, ambient_c, model)
    battery = config.node('battery')
    ages = np.linspace(0.0, years, max(2, points))
    table = []
    for i, age in enumerate(ages):
        q, r = curve.at(float(age))
        if i == 0:
            km = new['range_km']
        else:
            km = ride_metrics(in_climate(aged_config(config, q, r), ambient_c), ride,
                              to_cutoff=True)['range_km']
        table.append({'years': float(age), 'capacity_retention': q, 'resistance_growth': r,
                      'range_km': km})
        if progress is not None:
            progress(i + 1, len(ages))
    q, r = curve.at(years)
    return {
        'ride': ride.name, 'model': curve.model, 'chemistry': str(battery['chemistry']),
        'years': float(years), 'rides_per_day': int(rides_per_day), 'ambient_c': float(ambient_c),
        'duty': {'soc_swing': duty.soc_swing, 'ride_s': float(duty.t_s[-1]),
                 'c_rate_rms': duty.c_rate_rms, 'c_rate_max': duty.c_rate_max,
                 'temperature_c_mean': float(np.mean(duty.temperature_c)),
                 'temperature_source': duty.temperature_source,
                 'equivalent_full_cycles_per_day': rides_per_day * max(duty.soc_swing, 0.0),
                 'charge_c_rate': CHARGE_C_RATE},
        'capacity_retention': q,
        'resistance_growth': r,
        'range_km_new': new['range_km'],
        'range_km_aged': table[-1]['range_km'],
        'wh_per_km_new': new['wh_per_km'],
        'over_years': table,
        'note': None if r is not None else f'{curve.model} predicts capacity only: the aged range '
                'keeps the new pack\'s resistance',
    }


def _duty_curve(config: TwinConfig, ride: RideSpec, years: float, rides_per_day: int,
                ambient_c: float, model: str | None,
                new_to_cutoff: bool = True) -> tuple[dict[str, Any], AgeingCurve, Duty]:
    """The new pack's ride row (new_to_cutoff: with its range), BLAST-Lite's curve for its
    duty, and the duty."""
    check_use(years, rides_per_day, ambient_c)
    battery = config.node('battery')
    model = check_model(model) if model else default_model(str(battery['chemistry']))
    loaded = load_ride(in_climate(config, ambient_c), ride)
    models = build_models(loaded.config)
    every = record_every(loaded.config)
    result = fused_run(models, loaded.config, loaded.drive, every)
    new = ride_row(ride, loaded, models, result, every, to_cutoff=new_to_cutoff)
    duty = ride_duty(result, float(loaded.config.node('battery')['capacity_ah']), ambient_c)
    profile = day_profile(duty, int(rides_per_day), ambient_c, float(battery['cutoff_soc']))
    return new, age_pack(model, profile, years), duty


def aged_ride_metrics(config: TwinConfig, ride: RideSpec, use: Mapping[str, Any], *,
                      to_cutoff: bool = True, engine: str = 'fused') -> dict[str, Any]:
    """One sweep row of the aged pack (module docstring)."""
    years = float(use['years'])
    model = None if use.get('model') in (None, 'default') else str(use['model'])
    if years == 0.0:
        chemistry = str(config.node('battery')['chemistry'])
        row = ride_metrics(in_climate(config, float(use['ambient_c'])), ride,
                           to_cutoff=to_cutoff, engine=engine)
        return {**row, 'capacity_retention': 1.0, 'resistance_growth': 1.0,
                'ageing_model': model or default_model(chemistry)}
    _, curve, _ = _duty_curve(config, ride, years, int(use['rides_per_day']),
                              float(use['ambient_c']), model, new_to_cutoff=False)
    q, r = curve.at(years)
    row = ride_metrics(in_climate(aged_config(config, q, r), float(use['ambient_c'])), ride,
                       to_cutoff=to_cutoff, engine=engine)
    return {**row, 'capacity_retention': q, 'resistance_growth': math.nan if r is None else r,
            'ageing_model': curve.model}
