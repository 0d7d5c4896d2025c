"""Write the six bundled synthetic trips (dtwin_ros/synthetic/table10.py) into bags/.

Usage: .venv/bin/python tools/make_bundled_trips.py [--out bags] [--only trip2_flat_low_speed]

Each trip is one zstd-compressed MCAP file, bags/<name>.mcap, read by
`dtwin_ros.io.bag.read_trip_bag`. Seeded: running it twice gives identical files. Prints a
summary per trip (Table 10's columns and the measured energy of Table 12) and rewrites the table
between the markers in bags/README.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dtwin_ros.io.bag import write_trip_bag
from dtwin_ros.params import load_config
from dtwin_ros.synthetic.generator import COULOMB_FRICTION_NM, GeneratedTrip, generate_trip
from dtwin_ros.synthetic.table10 import TRIPS

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = '<!-- trips table: tools/make_bundled_trips.py -->', '<!-- end trips table -->'


def table(trips: list[GeneratedTrip]) -> str:
    rows = ['| bag | distance km | avg km/h | max km/h | max slope deg | mass kg (true) | '
            'C_d (true) | C_rr (true) | A m^2 (true) | tau_f N m (true) | R_p2 mOhm | '
            'tau_p2 s | wind m/s (true mean) | energy Wh | Wh/km |',
            '|' + '---|' * 15]
    for trip in trips:
        s, t, m = trip.summary, trip.truth, trip.record.metadata
        rows.append(
            f'| {m["name"]}.mcap | {s["distance_km"]:.2f} | {s["avg_speed_kmh"]:.1f} | '
            f'{s["max_speed_kmh"]:.0f} | {s["max_slope_deg"]:.1f} | '
            f'{m["gross_mass_kg"]:.1f} ({t.mass_kg:.1f}) | {m["drag_coefficient"]:.2f} '
            f'({t.drag_coefficient:.3f}) | {m["rolling_resistance_coefficient"]:.3f} '
            f'({t.rolling_resistance_coefficient:.4f}) | {m["frontal_area_m2"]:.2f} '
            f'({t.frontal_area_m2:.3f}) | {COULOMB_FRICTION_NM[0]} ({t.coulomb_friction_nm:.3f}) | '
            f'{t.r_p2_ohm * 1000:.1f} | {t.tau_p2_s:.0f} | {t.wind_mean_mps:.2f} | '
            f'{s["energy_wh"]:.0f} | {s["wh_per_km"]:.1f} |')
    return '\n'.join(rows)


def update_readme(path: Path, text: str) -> None:
    if not path.exists():
        return
    readme = path.read_text()
    if BEGIN in readme and END in readme:
        head, rest = readme.split(BEGIN, 1)
        path.write_text(f'{head}{BEGIN}\n{text}\n{END}{rest.split(END, 1)[1]}')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', type=Path, default=ROOT / 'bags')
    parser.add_argument('--only', action='append', metavar='NAME', help='one trip (repeatable)')
    args = parser.parse_args(argv)
    config = load_config()
    specs = [s for s in TRIPS if not args.only or s.name in args.only]
    if not specs:
        parser.error(f'no trip named {args.only}; choose from {[s.name for s in TRIPS]}')
    trips = []
    for spec in specs:
        trip = generate_trip(spec, config)
        path = write_trip_bag(args.out / f'{spec.name}.mcap', trip.record, overwrite=True)
        s, mass_kg = trip.summary, trip.record.metadata['gross_mass_kg']
        print(f'{path.name}: {s["distance_km"]:.2f} km, {s["avg_speed_kmh"]:.1f} km/h, '
              f'max slope {s["max_slope_deg"]:.1f} deg, {mass_kg} kg, '
              f'{s["energy_wh"]:.0f} Wh, {s["wh_per_km"]:.1f} Wh/km, '
              f'{path.stat().st_size / 1e6:.2f} MB')
        trips.append(trip)
    if len(trips) == len(TRIPS):
        update_readme(args.out / 'README.md', table(trips))
    return 0


if __name__ == '__main__':
    sys.exit(main())
