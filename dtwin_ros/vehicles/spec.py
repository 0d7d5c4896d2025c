"""A twin's parameter file from a spec sheet: `design(VehicleSpec) -> Design` and
`write_design(design, out_yaml)` (the YAML and its five map CSVs beside it).

Inputs (units in the names): kind (KINDS), pack series/parallel count, cell (cells.py), pack
capacity, wheel diameter, gear ratio (motor turns per wheel turn; 1 for a hub motor), motor peak
shaft power, top speed, gross mass. The motor is a surface-magnet machine (L_d = L_q) with:
flux linkage so that the back-EMF at top speed is EMF_FRACTION of the mid-SoC pack voltage over
sqrt 3 (the SVM limit); a torque envelope min(T_peak, P_peak / omega) with its corner at
CORNER_FRACTION of top speed, tapering to zero near top speed so that the taper meets the road
load there (a speed governor, as light vehicles' firmware has); stator current limit from
T_peak; R_s from a copper loss of COPPER_FRACTION of the peak power at T_peak; L from
L i_max = INDUCTANCE_FRACTION lambda; torque requests at RIDER_RATE_HZ.
Every value carries its source: 'spec' (the sheet), a cell, 'kind default' or 'design rule'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import DEFAULT_CONFIG, SCHEMA, SHARED, read_csv_map
from dtwin_ros.vehicles.cells import Cell, load_cell

SQRT3 = math.sqrt(3.0)
G_MPS2 = 9.81
EMF_FRACTION = 0.75  # back-EMF at top speed / (V_pack,50% / sqrt 3): headroom for R i, sag
CORNER_FRACTION = 0.5  # constant-torque corner / top speed (the Roam Air: 1520 / 3050 rpm)
COPPER_FRACTION = 0.08  # copper loss at T_peak / P_peak (hub motors: 85-92 % at peak)
INDUCTANCE_FRACTION = 0.3  # L i_max / lambda of a surface-magnet hub motor
FRICTION_FRACTION = 0.02  # Coulomb friction loss at top speed / P_peak
RIDER_RATE_HZ = 50.0  # torque requests; at 1 Hz a light vehicle's power overshoots by a dt / v
CURRENT_LAG_S = 0.02  # torque response of a hub-motor controller (the Roam Air's 0.5 s is slow)
GOVERNOR_GAIN = 0.5  # rider-period gain of the speed governor: stable and without overshoot
GOVERNOR_MIN_BAND = 0.03  # the governor's taper, at least this x top speed
CURRENT_MARGIN = 1.2  # bus current limit / the current the peak power needs at the pack
INVERTER_EFFICIENCY = 0.95  # for sizing the current limit only (the map models the losses)
REGEN_TORQUE_FRACTION = 17.0 / 54.0  # the Roam Air's regen / peak torque (Section 4.3)
CHARGE_LIMIT_FRACTION = 50.0 / 80.0  # Table 6: charge / discharge current limit
ROAM_ENVELOPE = (54.0, 1520.0)  # peak torque N m and corner rpm of the bundled efficiency map


class Kind(NamedTuple):
    drag_coefficient: float
    frontal_area_m2: float
    rolling_resistance: float
    road_source: str
    gear_ratio: float
    pole_pairs: float
    rotating_mass_kg: float  # wheel + rotor, for the inertia 0.5 m r^2
    regen_min_speed_kmh: float


KINDS: dict[str, Kind] = {
    'motorcycle': Kind(0.68, 0.85, 0.010, 'Table 9 (Roam Air, upright rider; C_d A 0.58 m^2)',
                       4.0, 5.0, 12.0, 10.0),
    'scooter': Kind(1.10, 0.50, 0.015, 'estimate: standing rider C_d A 0.55 m^2 (upright cyclist '
                    'range, Wilson, Bicycling Science 3rd ed.); C_rr of 8-10 in tyres',
                    1.0, 15.0, 3.0, 5.0),
    'ebike': Kind(1.00, 0.55, 0.008, 'Wilson, Bicycling Science 3rd ed.: upright city bike '
                  'C_d A 0.5-0.6 m^2, C_rr 0.005-0.01', 1.0, 23.0, 3.5, 5.0),
    'unicycle': Kind(1.10, 0.45, 0.012, 'estimate: standing rider C_d A 0.5 m^2 (as a scooter); '
                     'C_rr of a wide 14-18 in tyre', 1.0, 20.0, 7.0, 1.0),
}
MAX_ELECTRICAL_STEP_RAD = 1.7  # omega_e dt at top speed (the Roam Air's is 1.6 at 1 kHz)


@dataclass(frozen=True)
class VehicleSpec:
    kind: str
    pack_series: int
    capacity_ah: float
    wheel_diameter_in: float
    motor_peak_power_w: float
    top_speed_kmh: float
    mass_kg: float
    pack_parallel: int | None = None
    cell: str = 'lg_m50'
    gear_ratio: float | None = None


Entry = tuple[object, str]  # (value, source comment)


@dataclass
class Design:
    nodes: dict[str, dict[str, Entry]]  # '/**' and the four nodes: key -> (value, source)
    maps: dict[str, tuple[str, list[str], np.ndarray]]  # suffix -> (provenance, header, rows)
    summary: dict[str, float]
    warnings: list[str]


def _check(spec: VehicleSpec) -> Kind:
    if spec.kind not in KINDS:
        raise DtwinError(f'--kind {spec.kind}: unknown (known: {", ".join(KINDS)})')
    for flag, value in (('--pack-series', spec.pack_series), ('--capacity-ah', spec.capacity_ah),
                        ('--wheel-diameter-in', spec.wheel_diameter_in),
                        ('--motor-peak-power-w', spec.motor_peak_power_w),
                        ('--top-speed-kmh', spec.top_speed_kmh), ('--mass-kg', spec.mass_kg),
                        ('--pack-parallel', spec.pack_parallel or 1),
                        ('--gear-ratio', spec.gear_ratio or 1.0)):
        if not math.isfinite(value) or value <= 0:
            raise DtwinError(f'{flag} {value}: must be a positive number')
    return KINDS[spec.kind]


def _pack_current_a(power_w: float, v_ocv: float, r_ohm: float, what: str) -> float:
    """The current drawing power_w from an OCV behind R: V I = P with V = OCV - R I."""
    disc = v_ocv * v_ocv - 4.0 * r_ohm * power_w
    if disc <= 0:
        raise DtwinError(f'{what}: the pack cannot deliver {power_w:.0f} W (OCV {v_ocv:.1f} V '
                         f'behind {r_ohm * 1000:.0f} mOhm gives at most '
                         f'{v_ocv * v_ocv / (4 * r_ohm):.0f} W)')
    return (v_ocv - math.sqrt(disc)) / (2.0 * r_ohm)


def design(spec: VehicleSpec) -> Design:
    """The parameters, map tables and a summary of a vehicle from its spec; DtwinError on an
    impossible sheet (the power cannot hold the top speed, the pack cannot give the power)."""
    kind = _check(spec)
    cell: Cell = load_cell(spec.cell)
    warnings: list[str] = []
    s = int(spec.pack_series)
    p_src = 'spec'
    if spec.pack_parallel is None:
        p = max(1, round(spec.capacity_ah / cell.capacity_ah))
        p_src = f'capacity / {cell.capacity_ah:g} A h per {cell.name} cell'
    else:
        p = int(spec.pack_parallel)
    gear = spec.gear_ratio if spec.gear_ratio is not None else kind.gear_ratio
    gear_src = 'spec' if spec.gear_ratio is not None else (
        'hub motor (kind default)' if kind.gear_ratio == 1.0 else 'kind default (Table 5)')
    r_wheel = spec.wheel_diameter_in * 0.0254 / 2.0
    v_top = spec.top_speed_kmh / 3.6
    w_top = v_top / r_wheel * gear  # motor shaft, rad/s
    pp = min(kind.pole_pairs, math.floor(MAX_ELECTRICAL_STEP_RAD / (w_top * 1e-3)))
    if pp < 1:
        raise DtwinError(f'--top-speed-kmh {spec.top_speed_kmh:g}: the motor turns too fast '
                         'for the 1 kHz fast loop')
    v_mid = s * cell.ocv_at(0.5)
    r_pack = cell.r_s_ohm * s / p
    lam = EMF_FRACTION * v_mid / SQRT3 / (pp * w_top)
    w_corner = CORNER_FRACTION * w_top
    power = spec.motor_peak_power_w
    t_peak = power / w_corner
    i_max = t_peak / (1.5 * pp * lam)
    r_s = COPPER_FRACTION * power / (1.5 * i_max * i_max)
    l_h = INDUCTANCE_FRACTION * lam / i_max
    tau_f = FRICTION_FRACTION * power / w_top
    rho = 1.204
    road_w = (kind.rolling_resistance * spec.mass_kg * G_MPS2 + 0.5 * rho * kind.drag_coefficient
              * kind.frontal_area_m2 * v_top ** 2) * v_top + tau_f * w_top
    if road_w > 0.97 * power:
        raise DtwinError(
            f'--motor-peak-power-w {power:g}: cannot hold --top-speed-kmh '
            f'{spec.top_speed_kmh:g} against the road load of a {spec.kind} of '
            f'{spec.mass_kg:g} kg (needs about {road_w / 0.97:.0f} W)')
    elec_w = (power * (1.0 + COPPER_FRACTION + FRICTION_FRACTION)) / INVERTER_EFFICIENCY
    i_peak = _pack_current_a(elec_w, v_mid, r_pack + cell.r_p_ohm * s / p,
                             f'--motor-peak-power-w {power:g}')
    i_upper = CURRENT_MARGIN * i_peak
    i_lower = CHARGE_LIMIT_FRACTION * i_upper
    if i_peak > cell.max_discharge_a * p:
        warnings.append(f'peak power needs {i_peak:.0f} A, above the {p} x '
                        f'{cell.max_discharge_a:g} A the {cell.name} cells are rated for')
    mass_inertia = kind.rotating_mass_kg * 0.5 * r_wheel ** 2 / gear ** 2
    kp_i = (t_peak / i_upper) / (ROAM_ENVELOPE[0] / 80.0)
    kp_v = 2.0 * t_peak / (r_pack * i_upper)
    cell_src = f'{cell.name} cell (config/cells/cells.yaml)'
    rule = 'design rule (dtwin_ros/vehicles/spec.py)'
    soc_floor = max(0.1, float(cell.soc[0]))
    nodes: dict[str, dict[str, Entry]] = {
        '/**': {
            'fast_rate_hz': (1000.0, 'Sections 3.1-3.3 fast loop (as the Roam Air)'),
            'rider_rate_hz': (RIDER_RATE_HZ, f'{rule}: torque requests at 50 Hz'),
            'wheel_radius_m': (r_wheel, f'spec: {spec.wheel_diameter_in:g} in wheel'),
            'sprocket_ratio': (gear, f'{gear_src}: motor turns per wheel turn'),
            'gross_mass_kg': (spec.mass_kg, 'spec: vehicle + rider'),
        },
        'battery': {
            'capacity_ah': (spec.capacity_ah, f'spec ({s}S{p}P, P from {p_src})'),
            'ocv_map_file': ('', f'{cell_src} OCV x {s} series'),
            'ecm_map_file': ('', f'{cell_src} R x {s} / {p}, constant over SoC'),
            'initial_soc': (0.9, 'estimate: a ride starts near full'),
            'temperature_c': (25.0, 'estimate: the maps are for one temperature'),
            'rest_current_a': (0.0, 'eq. 27-29 as printed'),
            'ecm_resistance_scale': (1.0, 'the map as is'),
            'cutoff_voltage_v': (s * cell.v_min_v, f'{cell_src}: {cell.v_min_v:g} V x {s}'),
            'cutoff_soc': (soc_floor, 'the OCV curve floor, at least 10 % (Section 4.1)'),
            'chemistry': (cell.chemistry.lower(), f'{cell_src} (the default ageing model)'),
            'series_cells': (float(s), 'spec'),
            'parallel_cells': (float(p), f'spec (P from {p_src})'),
            'cell_mass_kg': (0.0, 'unknown (the cell table has no mass): set it, or '
                             'specific_energy_wh_per_kg, to weigh the pack in a sweep'),
            'packaging_factor': (1.5, 'estimate: cells ~2/3 of a small pack (as the Roam Air)'),
            'specific_energy_wh_per_kg': (0.0, '0: the pack mass from its cells'),
        },
        'controller': {
            'current_lag_s': (CURRENT_LAG_S, f'{rule}: hub-motor controller torque response'),
            'current_feedback_gain': (1.0, 'Table 4'),
            'inverter_gain': (1.0, 'ideal modulator (as the Roam Air)'),
            'stator_current_max_a': (i_max, f'{rule}: T_peak = 1.5 P lambda i_max'),
            'base_speed_rpm': (w_corner * 30 / math.pi, f'{rule}: constant-torque corner'),
            'soc_threshold': (0.95, 'Section 4.3: no regeneration above 95 % SoC'),
            'regen_min_speed_kmh': (kind.regen_min_speed_kmh, 'kind default'),
            'propulsion_envelope_file': ('', f'{rule}: min(T_peak, P_peak/omega), governed'),
            'regen_envelope_file': ('', f'{rule}: {REGEN_TORQUE_FRACTION:.2f} T_peak (the Roam '
                                    'Air ratio, Section 4.3)'),
            'inverter_efficiency_file': ('', 'the bundled placeholder map, axes scaled to '
                                         'this motor'),
            'bus_current_upper_a': (i_upper, f'{rule}: {CURRENT_MARGIN:g} x the current of '
                                    'the peak power'),
            'bus_current_lower_a': (i_lower, 'Table 6 ratio: 50 / 80 of the discharge limit'),
            'bus_voltage_upper_v': (s * cell.v_max_v, f'{cell_src}: {cell.v_max_v:g} V x {s}'),
            'current_limit_kp_nm_per_a': (kp_i, 'Roam Air tuning scaled by T_peak / I_limit'),
            'current_limit_ki_nm_per_as': (10.0 * kp_i, 'same (k_i = 10 k_p)'),
            'voltage_limit_kp_nm_per_v': (kp_v, 'Roam Air rule: 2 / (dV/dtau = R_pack dI/dtau)'),
            'voltage_limit_ki_nm_per_vs': (2.0 * kp_v, 'same (k_i = 2 k_p)'),
        },
        'motor': {
            'coulomb_friction_nm': (tau_f, f'{rule}: {FRICTION_FRACTION:.0%} of P_peak at top '
                                    'speed'),
            'viscous_friction_nms': (0.0, 'Section 4.4: negligible'),
            'drivetrain_inertia_kgm2': (mass_inertia, f'estimate: 0.5 x {kind.rotating_mass_kg:g}'
                                        ' kg wheel and rotor x r^2 / N^2'),
            'initial_speed_rpm': (0.0, 'from rest'),
        },
        'vehicle': {
            'gravity_mps2': (G_MPS2, 'Table 5'),
            'rolling_resistance_coefficient': (kind.rolling_resistance, kind.road_source),
            'drag_coefficient': (kind.drag_coefficient, kind.road_source),
            'frontal_area_m2': (kind.frontal_area_m2, kind.road_source),
            'air_density_kgpm3': (rho, 'dry air, 20 deg C, sea level'),
            'brake_full_decel_mps2': (2.0, 'estimate: full brake demand = 0.2 g service braking '
                                      '(as the Roam Air)'),
        },
    }
    electrical = {
        'r_s_ohm': (r_s, f'{rule}: copper loss {COPPER_FRACTION:.0%} of P_peak at T_peak'),
        'l_d_h': (l_h, f'{rule}: surface magnets, L i_max = {INDUCTANCE_FRACTION:g} lambda'),
        'l_q_h': (l_h, 'surface magnets: L_q = L_d'),
        'lambda_pm_wb': (lam, f'{rule}: back-EMF at top speed {EMF_FRACTION:.0%} of '
                         'V_pack(50 % SoC) / sqrt 3'),
        'pole_pairs': (float(pp), 'kind default' + (' (capped: omega_e dt at top speed)'
                                                     if pp < kind.pole_pairs else '')),
    }
    nodes['controller'] = {**electrical, **nodes['controller']}
    nodes['motor'] = {**electrical, **nodes['motor']}
    # Governor: the envelope tapers linearly to zero over a band B ending at w_b, so that the
    # taper's torque equals the road load exactly at the top speed, B wide enough that one rider
    # period's speed change d tau / J stays GOVERNOR_GAIN of the error (no limit cycle).
    inertia = spec.mass_kg * (r_wheel / gear) ** 2 + mass_inertia
    t_top = power / w_top
    band = max(GOVERNOR_MIN_BAND * w_top, t_top / (inertia * GOVERNOR_GAIN * RIDER_RATE_HZ))
    fraction = road_w / power
    w_b = w_top + fraction * band
    governor = (max(w_b - band, 1.1 * w_corner), w_b)
    maps = _maps(cell, s, p, t_peak, power, governor, w_top, w_corner)
    _schema_defaults(nodes)
    summary = {'pack_ocv_mid_v': v_mid, 'pack_r_s_ohm': r_pack, 'peak_torque_nm': t_peak,
               'peak_battery_current_a': i_peak, 'road_load_at_top_speed_w': road_w,
               'pole_pairs': float(pp), 'lambda_pm_wb': lam, 'pack_parallel': float(p)}
    return Design(nodes, maps, summary, warnings)


def _schema_defaults(nodes: dict[str, dict[str, Entry]]) -> None:
    """Every key a sheet does not size takes its schema default (the thermal models off, the
    current loop at the fast rate), written out so the file is complete."""
    for node, specs in (('/**', SHARED), *SCHEMA.items()):
        for key, spec in specs.items():
            if key not in nodes[node] and spec.default is not None:
                nodes[node][key] = (spec.default, f'default: {spec.doc}')


def _maps(cell: Cell, s: int, p: int, t_peak: float, power: float,
          governor: tuple[float, float], w_top: float, w_corner: float
          ) -> dict[str, tuple[str, list[str], np.ndarray]]:
    soc = cell.soc
    ocv = np.column_stack([soc, s * cell.ocv_v])
    r = np.array([cell.r_s_ohm * s / p, cell.r_p_ohm * s / p, cell.tau_p_s] * 2)
    ecm = np.column_stack([soc, np.tile(r, (len(soc), 1))])
    n_top = w_top * 30.0 / math.pi
    n_a, n_b = (w * 30.0 / math.pi for w in governor)
    speeds = np.unique(np.concatenate([np.linspace(0.0, n_a, 60), np.linspace(n_a, n_b, 6),
                                       [1.5 * n_top]]))
    omega = speeds * math.pi / 30.0
    taper = np.clip((n_b - speeds) / (n_b - n_a), 0.0, 1.0)
    torque = np.minimum(t_peak, power / np.maximum(omega, 1e-9)) * taper
    prop = np.column_stack([speeds, torque])
    regen = np.array([[0.0, -REGEN_TORQUE_FRACTION * t_peak],
                      [1.5 * n_top, -REGEN_TORQUE_FRACTION * t_peak]])
    roam = read_csv_map(DEFAULT_CONFIG.parent / 'inverter_efficiency.csv', ('torque_nm',))
    roam_torque = roam.pop('torque_nm')
    head_rpm = np.array([float(k) for k in roam]) * (w_corner * 30 / math.pi) / ROAM_ENVELOPE[1]
    eff = np.column_stack([roam_torque * t_peak / ROAM_ENVELOPE[0], *roam.values()])
    src = f'{cell.name}: {cell.ocv_source}'
    return {
        'ocv': (f'{src}; x {s} series', ['soc', 'ocv_v'], ocv),
        'ecm': (f'{cell.name} cell defaults (config/cells/cells.yaml) x {s} / {p}',
                ['soc', 'r_s_discharge_ohm', 'r_p_discharge_ohm', 'tau_p_discharge_s',
                 'r_s_charge_ohm', 'r_p_charge_ohm', 'tau_p_charge_s'], ecm),
        'propulsion': (f'min({t_peak:.4g} N m, {power:g} W / omega), tapering linearly to zero '
                       f'from {n_a:.1f} to {n_b:.1f} rpm (speed governor; top speed '
                       f'{n_top:.1f} rpm)',
                       ['speed_rpm', 'torque_nm'], prop),
        'regen': (f'constant {REGEN_TORQUE_FRACTION:.3f} x peak torque (the Roam Air ratio)',
                  ['speed_rpm', 'torque_nm'], regen),
        'inverter': ('config/inverter_efficiency.csv (placeholder MOSFET loss model) with its '
                     f'torque axis x {t_peak / ROAM_ENVELOPE[0]:.4g} and speed axis x '
                     f'{w_corner * 30 / math.pi / ROAM_ENVELOPE[1]:.4g}',
                     ['torque_nm', *(f'{x:.6g}' for x in head_rpm)], eff),
    }


MAP_KEYS = {'ocv': ('battery', 'ocv_map_file'), 'ecm': ('battery', 'ecm_map_file'),
            'propulsion': ('controller', 'propulsion_envelope_file'),
            'regen': ('controller', 'regen_envelope_file'),
            'inverter': ('controller', 'inverter_efficiency_file')}


def _text(value: object) -> str:
    if isinstance(value, str):
        return value
    return f'{float(value):.6g}'


def write_design(d: Design, out: Path, header: str) -> list[Path]:
    """Write `out` (the parameter YAML, `header` as its first comment lines) and the map CSVs
    next to it (<stem>_<map>.csv); returns the files written."""
    out.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for suffix, (provenance, columns, rows) in d.maps.items():
        path = out.with_name(f'{out.stem}_{suffix}.csv')
        body = '\n'.join(','.join(f'{x:.6g}' for x in row) for row in rows)
        path.write_text(f'# provenance: {provenance}\n{",".join(columns)}\n{body}\n')
        node, key = MAP_KEYS[suffix]
        d.nodes[node][key] = (path.name, d.nodes[node][key][1])
        written.append(path)
    lines = [f'# {line}' for line in header.splitlines()]
    for node, values in d.nodes.items():
        lines += [f'{node}:', '  ros__parameters:']
        width = max(len(k) + len(_text(v)) for k, (v, _) in values.items()) + 2
        for key, (value, source) in values.items():
            item = f'{key}: {_text(value)}'
            lines.append(f'    {item:<{width}}  # {source}')
    out.write_text('\n'.join(lines) + '\n')
    return [out, *written]
