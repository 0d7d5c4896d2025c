"""The `--map THEIRS=OURS` hint for a CSV whose header lacks our column names.

`map_hint(header, wanted)` proposes a map for an OUR column only where one of THEIR header
names carries a word that names the quantity (e.g. 'Vbat', 'Battery Voltage (V)' for a pack
voltage), or ends in its unit; no column is proposed twice; columns with no likely match are
said so and THEIR columns are listed instead. Our names end in their unit (`_v`, `_a`, `_mps`),
and the words are matched whole, so 'roll' never proposes throttle nor 'date' latitude.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

# our column -> words that name it (lower case, whole words of their header name)
WORDS: dict[str, tuple[str, ...]] = {
    'time_s': ('time', 'timestamp', 'datetime', 'seconds', 'sec', 'secs', 'elapsed',
               'ms_today', 't'),
    'speed_mps': ('speed', 'velocity', 'vel', 'spd'),
    'speed_kmh': ('speed', 'velocity', 'spd'),
    'battery_voltage_v': ('voltage', 'volt', 'volts', 'vbat', 'vbatt', 'vin', 'vpack', 'v'),
    'pack_voltage_v': ('voltage', 'volt', 'volts', 'vbat', 'vbatt', 'vin', 'vpack', 'v'),
    'battery_current_a': ('current', 'amps', 'amp', 'ibat', 'ibatt', 'iin', 'ipack', 'a'),
    'pack_current_a': ('current', 'amps', 'amp', 'ibat', 'ibatt', 'iin', 'ipack', 'a'),
    'lat_deg': ('lat', 'latitude'),
    'lon_deg': ('lon', 'lng', 'long', 'longitude'),
    'alt_m': ('alt', 'altitude', 'elevation', 'elev'),
    'throttle': ('throttle', 'gas', 'accelerator', 'pedal'),
    'brake': ('brake', 'braking'),
    'motor_rpm': ('rpm',),
    'soc': ('soc', 'battery_level', 'charge', 'percentage'),
    'power_w': ('power', 'watts', 'w'),
    'distance_m': ('distance', 'odometer', 'odo', 'trip', 'tacho_abs_meters'),
    'temperature_c': ('temperature', 'temp', 'system_temp'),
    'wind_speed_mps': ('wind_speed', 'windspeed'),
    'wind_from_deg': ('wind_direction', 'winddirection', 'wind_from'),
}
# words that make a column another quantity even when a WORD matches (motor-side current, ...)
NOT: dict[str, tuple[str, ...]] = {
    'battery_current_a': ('phase', 'motor', 'd', 'q'),
    'pack_current_a': ('phase', 'motor', 'd', 'q'),
    'battery_voltage_v': ('d', 'q', 'cell', 'phase'),
    'pack_voltage_v': ('d', 'q', 'cell', 'phase'),
    'speed_mps': ('wind', 'gps', 'erpm'),
    'speed_kmh': ('wind', 'gps', 'erpm'),
    'motor_rpm': ('erpm', 'cadence', 'wheel'),
    'time_s': ('setup', 'imu', 'gnss', 'postime'),
    'power_w': ('phase',),
}


def words(name: str) -> set[str]:
    """Lower-case words of a header name ('BatteryVoltage(V)' -> battery, voltage, v), with the
    whole name (lower case, spaces as '_') too."""
    spaced = re.sub(r'([a-z])([A-Z])', r'\1 \2', name)
    parts = {w for w in re.split(r'[^a-z0-9]+', spaced.lower()) if w}
    return parts | {re.sub(r'\s+', '_', name.strip().lower())}


def _score(ours: str, name: str) -> int:
    found = words(name)
    if found & set(NOT.get(ours, ())):
        return 0
    hits = found & set(WORDS.get(ours, ()))
    if not hits:
        return 0
    # a word that names the quantity beats a bare unit letter
    return 2 if any(len(w) > 1 for w in hits) else 1


def propose(header: Sequence[str], wanted: Sequence[str]) -> dict[str, str]:
    """OUR column -> THEIR column, only where likely (module doc); each theirs used once."""
    taken: set[str] = set()
    out: dict[str, str] = {}
    for ours in wanted:
        best, best_score = '', 0
        for name in header:
            if not name or name in taken:
                continue
            score = _score(ours, name)
            if score > best_score:
                best, best_score = name, score
        if best_score:
            out[ours] = best
            taken.add(best)
    return out


def _unit_variant(ours: str, theirs: str) -> str:
    """speed_kmh for a speed column named in km/h (ride logs take both)."""
    found = words(theirs)
    if ours == 'speed_mps' and ('kmh' in found or {'km', 'h'} <= found or 'kph' in found):
        return 'speed_kmh'
    return ours


def map_hint(header: Sequence[str], wanted: Sequence[str]) -> str:
    """'try --map 'Vbat=pack_voltage_v' ...; no likely column for X (map it with --map
    THEIRS=X)' for the columns `wanted`."""
    header = [h.strip() for h in header]
    found = propose(header, wanted)
    parts = []
    if found:
        parts.append('try ' + ' '.join(f"--map '{theirs}={_unit_variant(ours, theirs)}'"
                                       for ours, theirs in found.items()))
    rest = [ours for ours in wanted if ours not in found]
    if rest:
        parts.append(f'no likely column for {", ".join(rest)} (name it with --map THEIRS='
                     f'{rest[0]}; columns: {", ".join(h for h in header if h) or "none"})')
    return '; '.join(parts)
