"""Load and validate the twin's parameter file (ROS 2 form) and its CSV lookup maps.

`load_config(path, *more)` returns a `TwinConfig`: the flat per-node parameter dicts (with the
shared `/**` block merged into every node) after checking every key against `SCHEMA`; several
files are layered, later over earlier (`config_layers` gives a --config flag's files: the bundled
defaults first). Map files are found relative to the file that names them. `build_models()`
turns it into the models' parameter tuples. Every problem raises `DtwinError` naming the file and
the key or column.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml

from dtwin_ros.csvfile import read_table as read_csv_file
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.models.controller import ControllerParams, mtpa_tables
from dtwin_ros.models.motor import MotorParams
from dtwin_ros.models.vehicle import VehicleParams, motor_inertia_kgm2
from dtwin_ros.textfile import read_text

DEFAULT_CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'roam_air.yaml'
NODES = ('battery', 'controller', 'motor', 'vehicle')


class Spec(NamedTuple):
    kind: type
    check: str  # 'positive' | 'nonneg' | 'fraction' | 'file' | 'any'
    doc: str
    default: Any = None  # a parameter file may leave out a key with a default


def _p(doc: str) -> Spec:
    return Spec(float, 'positive', doc)


SHARED = {
    'fast_rate_hz': _p('fast loop rate (battery, controller, motor), Hz'),
    'rider_rate_hz': _p('rider input, grade, wind and vehicle rate, Hz'),
    'wheel_radius_m': _p('rear wheel radius r_wheel, m'),
    'sprocket_ratio': _p('sprocket ratio N_sprocket'),
    'gross_mass_kg': _p('gross vehicle mass m, kg'),
    'ambient_temperature_c': Spec(float, 'any', 'ambient (air) temperature of the thermal '
                                  'models (pack, winding, inverter), deg C', 25.0),
}
MOTOR_ELECTRICAL = {
    'r_s_ohm': _p('stator resistance per phase, ohm'),
    'l_d_h': _p('d-axis inductance, H'),
    'l_q_h': _p('q-axis inductance, H'),
    'lambda_pm_wb': _p('permanent-magnet flux linkage, Wb'),
    'pole_pairs': _p('pole pairs P'),
}
SCHEMA: dict[str, dict[str, Spec]] = {
    'battery': {
        'capacity_ah': _p('aged capacity C_aged, A h'),
        'ocv_map_file': Spec(str, 'file', 'CSV soc,ocv_v'),
        'ecm_map_file': Spec(str, 'file', 'CSV soc + R_s, R_p, tau_p per direction'),
        'temperature_c': Spec(float, 'any', 'pack temperature, deg C: picks the maps when they '
                              'have a temperature_c column (interpolated), else unused'),
        'initial_soc': Spec(float, 'fraction', 'initial state of charge, 0-1'),
        'rest_current_a': Spec(float, 'nonneg', '|I| below this is rest: the RC branch relaxes '
                               'with the maps of the direction that polarised it, A'),
        'ecm_resistance_scale': Spec(float, 'positive', 'multiplies R_s and R_p of the ECM map '
                                     '(both directions; design studies), 1 = the map', 1.0),
        'cutoff_voltage_v': _p('lower operating voltage: a ride to the cut-off ends when the '
                               'terminal voltage falls below it, V'),
        'cutoff_soc': Spec(float, 'fraction', 'SoC floor: a ride to the cut-off ends below it, '
                           '0-1'),
        'chemistry': Spec(str, 'any', 'cell chemistry (nmc, lfp, nca, lmo, lto): the default '
                          'ageing model (studies/ageing.py)', 'nmc'),
        'series_cells': Spec(float, 'positive', 'cells in series', 20.0),
        'parallel_cells': Spec(float, 'positive', 'cells in parallel (at capacity_ah)', 9.0),
        'cell_mass_kg': Spec(float, 'nonneg', 'mass of one cell, kg', 0.069),
        'packaging_factor': Spec(float, 'positive', 'pack mass over its cells\' mass', 1.5),
        'specific_energy_wh_per_kg': Spec(float, 'nonneg', 'pack specific energy, Wh/kg: > 0 '
                                          'sizes the pack mass by it instead of its cells', 0.0),
        'heat_capacity_j_per_k': Spec(float, 'nonneg', 'lumped heat capacity m c_p of the pack '
                                      '(or cell), J/K; 0 = no thermal model (temperature_c '
                                      'held)', 0.0),
        'heat_transfer_w_per_k': Spec(float, 'nonneg', 'h A to the ambient at rest, W/K', 0.0),
        'heat_transfer_w_per_k_per_mps': Spec(float, 'nonneg', 'rise of h A with bike speed '
                                              '(airflow), W/K per m/s', 0.0),
    },
    'controller': {
        **MOTOR_ELECTRICAL,
        'current_lag_s': _p('PI current-loop lag T_i, s'),
        'current_feedback_gain': _p('feedback current gain K_i'),
        'current_loop_hz': Spec(float, 'nonneg', 'current-loop (and motor plant) rate, Hz: a '
                                'whole multiple of fast_rate_hz, sub-stepped inside each fast '
                                'step; 0 = the fast rate', 0.0),
        'inverter_gain': _p('inverter gain K_r'),
        'stator_current_max_a': _p('maximum stator current i_s,max (peak), A'),
        'base_speed_rpm': _p('motor base speed, rpm'),
        'soc_threshold': Spec(float, 'fraction', 'SoC above which regeneration is disabled'),
        'regen_min_speed_kmh': Spec(float, 'nonneg', 'minimum speed of regeneration, km/h'),
        'propulsion_envelope_file': Spec(str, 'file', 'CSV speed_rpm,torque_nm (>= 0)'),
        'regen_envelope_file': Spec(str, 'file', 'CSV speed_rpm,torque_nm (<= 0)'),
        'inverter_efficiency_file': Spec(str, 'file', 'CSV grid torque_nm x speed_rpm'),
        'bus_current_upper_a': _p('battery discharge current limit, A'),
        'bus_current_lower_a': _p('battery charge current limit (magnitude), A'),
        'bus_voltage_upper_v': _p('battery upper voltage limit, V'),
        'current_limit_kp_nm_per_a': Spec(float, 'nonneg', 'current-limit PI K_p, N m/A'),
        'current_limit_ki_nm_per_as': Spec(float, 'nonneg', 'current-limit PI K_i, N m/(A s)'),
        'voltage_limit_kp_nm_per_v': Spec(float, 'nonneg', 'voltage-limit PI K_p, N m/V'),
        'voltage_limit_ki_nm_per_vs': Spec(float, 'nonneg', 'voltage-limit PI K_i, N m/(V s)'),
        'winding_heat_capacity_j_per_k': Spec(float, 'nonneg', 'lumped heat capacity of the '
                                              'stator winding (thermal observer), J/K; 0 = off',
                                              0.0),
        'winding_heat_transfer_w_per_k': Spec(float, 'nonneg', 'winding h A to the ambient, '
                                              'W/K', 0.0),
        'inverter_heat_capacity_j_per_k': Spec(float, 'nonneg', 'lumped heat capacity of the '
                                               'inverter power stage, J/K; 0 = off', 0.0),
        'inverter_heat_transfer_w_per_k': Spec(float, 'nonneg', 'inverter h A to the ambient, '
                                               'W/K', 0.0),
        'winding_derate_start_c': Spec(float, 'any', 'winding temperature where torque '
                                       'derating starts, deg C', 140.0),
        'winding_limit_c': Spec(float, 'any', 'winding temperature of zero torque, deg C',
                                160.0),
        'inverter_derate_start_c': Spec(float, 'any', 'inverter temperature where torque '
                                        'derating starts, deg C', 85.0),
        'inverter_limit_c': Spec(float, 'any', 'inverter temperature of zero torque, deg C',
                                 100.0),
        'pack_derate_start_c': Spec(float, 'any', 'pack temperature where torque derating '
                                    'starts, deg C', 55.0),
        'pack_limit_c': Spec(float, 'any', 'pack temperature of zero torque, deg C', 65.0),
    },
    'motor': {
        **MOTOR_ELECTRICAL,
        'coulomb_friction_nm': Spec(float, 'nonneg', 'Coulomb friction torque tau_f, N m'),
        'viscous_friction_nms': Spec(float, 'nonneg', 'viscous friction B, N m s'),
        'drivetrain_inertia_kgm2': Spec(float, 'nonneg', 'rotating parts at the motor, kg m^2'),
        'initial_speed_rpm': Spec(float, 'nonneg', 'initial motor speed, rpm'),
    },
    'vehicle': {
        'gravity_mps2': _p('gravitational acceleration g, m/s^2'),
        'rolling_resistance_coefficient': Spec(float, 'nonneg', 'C_rr'),
        'drag_coefficient': Spec(float, 'nonneg', 'C_d'),
        'frontal_area_m2': _p('frontal area A, m^2'),
        'air_density_kgpm3': _p('air density rho_air, kg/m^3'),
        'brake_full_decel_mps2': Spec(float, 'nonneg',
                                      'deceleration of a full brake demand, m/s^2', 2.0),
    },
}


def check_value(where: str, spec: Spec, value: Any) -> Any:
    """Return `value` coerced to the spec's type, or raise DtwinError naming `where`."""
    if spec.kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DtwinError(f'{where}: expected a number, got {value!r}')
        value = float(value)
        if not math.isfinite(value):
            raise DtwinError(f'{where}: must be finite, got {value}')
        if spec.check == 'positive' and value <= 0.0:
            raise DtwinError(f'{where}: must be > 0, got {value:g}')
        if spec.check == 'nonneg' and value < 0.0:
            raise DtwinError(f'{where}: must be >= 0, got {value:g}')
        if spec.check == 'fraction' and not 0.0 <= value <= 1.0:
            raise DtwinError(f'{where}: must be within 0-1, got {value:g}')
        return value
    if not isinstance(value, str) or not value:
        raise DtwinError(f'{where}: expected a file name, got {value!r}')
    return value


@dataclass
class TwinConfig:
    """Validated per-node parameters.

    `path` is the last parameter file loaded (relative map files of overrides resolve from its
    folder); `map_files` holds each map file resolved from the file that named it; `layers` all
    the files loaded, first to last.
    """

    path: Path
    nodes: dict[str, dict[str, Any]] = field(default_factory=dict)
    map_files: dict[tuple[str, str], Path] = field(default_factory=dict)
    layers: tuple[Path, ...] = ()

    def node(self, name: str) -> dict[str, Any]:
        return self.nodes[name]

    def with_overrides(self, overrides: dict[str, dict[str, Any]]) -> TwinConfig:
        """A copy with `{node: {key: value}}` applied (key '*' node = every node that has it)."""
        nodes = {n: dict(v) for n, v in self.nodes.items()}
        map_files = dict(self.map_files)
        for node_name, values in overrides.items():
            targets = NODES if node_name == '*' else (node_name,)
            for key, value in values.items():
                hit = False
                for target in targets:
                    specs = {**SHARED, **SCHEMA[target]}
                    if key in specs:
                        nodes[target][key] = check_value(
                            f'override {target}.{key}', specs[key], value)
                        map_files.pop((target, key), None)
                        hit = True
                if not hit:
                    raise DtwinError(f'override {node_name}.{key}: unknown parameter')
        return TwinConfig(self.path, nodes, map_files, self.layers)

    def map_path(self, node: str, key: str) -> Path:
        found = self.map_files.get((node, key))
        if found is not None:
            return found
        return (self.path.parent / self.nodes[node][key]).resolve()


def read_yaml(path: Path, what: str) -> Any:
    """The YAML content of `path` (a `what`, e.g. 'parameter file'); DtwinError in one line."""
    text = read_text(path, what)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise DtwinError(f'{path}: not valid YAML ({str(exc).splitlines()[0]})') from None


def _read_layer(path: Path) -> dict[str, dict[str, Any]]:
    """One parameter file as {node: values} with its `/**` block merged into every node."""
    raw = read_yaml(path, 'parameter file')
    if not isinstance(raw, dict):
        raise DtwinError(f'{path}: expected node blocks with ros__parameters')

    def block(name: str) -> dict[str, Any]:
        entry = raw.get(name)
        if entry is None:
            return {}
        if not isinstance(entry, dict) or not isinstance(entry.get('ros__parameters'), dict):
            raise DtwinError(f'{path}: {name}: expected a ros__parameters mapping')
        return entry['ros__parameters']

    for name in raw:
        if name not in (*NODES, '/**'):
            raise DtwinError(f'{path}: unknown node block {name!r} (expected /**, '
                             + ', '.join(NODES) + ')')
    shared = block('/**')
    unknown_shared = sorted(set(shared) - set(SHARED))
    if unknown_shared:
        raise DtwinError(f'{path}: /**.{unknown_shared[0]}: unknown parameter')
    layer: dict[str, dict[str, Any]] = {}
    for node in NODES:
        specs = {**SHARED, **SCHEMA[node]}
        unknown = sorted(set(block(node)) - set(specs))
        if unknown:
            raise DtwinError(f'{path}: {node}.{unknown[0]}: unknown parameter')
        values = {k: v for k, v in shared.items() if k in specs}
        values.update(block(node))
        layer[node] = {k: check_value(f'{path}: {node}.{k}', specs[k], v)
                       for k, v in values.items()}
    return layer


def _resolve_map(name: str, named_in: Path, earlier: list[Path]) -> Path:
    """A map file named in `named_in`: next to that file, else next to an earlier layer (so a
    copied or partial parameter file still finds the bundled maps it does not replace)."""
    first = (named_in.parent / name).resolve()
    for folder in (named_in.parent, *(p.parent for p in reversed(earlier))):
        candidate = (folder / name).resolve()
        if candidate.is_file():
            return candidate
    return first  # read_csv_map reports it as not found


def config_layers(extra: Sequence[str | Path] | None = None) -> list[Path]:
    """The parameter files of a `--config` flag: the bundled defaults, then each given file."""
    return [DEFAULT_CONFIG, *(Path(p) for p in extra or ())]


def load_config(path: str | Path = DEFAULT_CONFIG, *more: str | Path) -> TwinConfig:
    """Load one parameter file, or several layered in order: later files override earlier ones
    (as ROS 2 does with several --params-file), key by key, `/**` values included. Each map
    file is resolved relative to the file that names it (`_resolve_map`)."""
    paths = [Path(p) for p in (path, *more)]
    where = str(paths[0]) if len(paths) == 1 else ' + '.join(str(p) for p in paths)
    nodes: dict[str, dict[str, Any]] = {node: {} for node in NODES}
    map_files: dict[tuple[str, str], Path] = {}
    for i, layer_path in enumerate(paths):
        for node, values in _read_layer(layer_path).items():
            nodes[node].update(values)
            for key, value in values.items():
                spec = SCHEMA[node].get(key)
                if spec is not None and spec.check == 'file':
                    map_files[(node, key)] = _resolve_map(value, layer_path, paths[:i])
    for node in NODES:
        for key, spec in {**SHARED, **SCHEMA[node]}.items():
            if spec.default is not None:
                nodes[node].setdefault(key, spec.default)
        missing = [k for k in {**SHARED, **SCHEMA[node]} if k not in nodes[node]]
        if missing:
            raise DtwinError(f'{where}: {node}.{missing[0]}: missing parameter')
    config = TwinConfig(paths[-1], nodes, map_files, tuple(paths))
    build_models(config)  # validates the maps too
    return config


def read_csv_map(path: Path, columns: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """Read a numeric CSV with a header row ('#' lines are comments); check for NaN and columns."""
    csv_table = read_csv_file(path, header=True, what='map', delimiters=',')
    if len(csv_table.rows) < 2:
        raise DtwinError(f'{path}: needs a header and at least two rows')
    header = csv_table.header or []
    data = csv_table.numbers()
    table = {h: data[:, i].copy() for i, h in enumerate(header)}
    for name in columns or ():
        if name not in table:
            raise DtwinError(f'{path}: missing column {name}')
    return table


def _axis(path: Path, name: str, values: np.ndarray) -> np.ndarray:
    if np.any(np.diff(values) <= 0):
        raise DtwinError(f'{path}: column {name}: axis must be strictly increasing')
    return values


def _positive(path: Path, name: str, values: np.ndarray) -> np.ndarray:
    if np.any(values <= 0):
        raise DtwinError(f'{path}: column {name}: values must be > 0')
    return values


ECM_COLUMNS = ('r_s_discharge_ohm', 'r_p_discharge_ohm', 'tau_p_discharge_s',
               'r_s_charge_ohm', 'r_p_charge_ohm', 'tau_p_charge_s')
RESISTANCE_ROWS = (0, 1, 3, 4)  # the R_s and R_p columns of ECM_COLUMNS


def _by_temperature(path: Path, table: dict[str, np.ndarray], columns: tuple[str, ...]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(temperatures, soc axis, values[column, temperature, soc]) of a map; a map without a
    temperature_c column is one temperature (NaN). Every temperature has the same soc axis."""
    temps = table.get('temperature_c', np.full(len(table['soc']), np.nan))
    axis = np.unique(temps) if 'temperature_c' in table else np.array([np.nan])
    rows = [np.flatnonzero(temps == t) if 'temperature_c' in table else
            np.arange(len(temps)) for t in axis]
    soc = _axis(path, 'soc', table['soc'][rows[0]])
    for t, r in zip(axis, rows, strict=True):
        if not np.array_equal(table['soc'][r], soc):
            raise DtwinError(f'{path}: the soc column at temperature_c {t:g} must match the one '
                             f'at {axis[0]:g}')
    return axis, soc, np.array([[table[c][r] for r in rows] for c in columns])


def battery_params(config: TwinConfig) -> BatteryParams:
    b = config.node('battery')
    ocv_path = config.map_path('battery', 'ocv_map_file')
    ecm_path = config.map_path('battery', 'ecm_map_file')
    ocv_table = read_csv_map(ocv_path, ('soc', 'ocv_v'))
    ocv_t, soc, ocv = _by_temperature(ocv_path, ocv_table, ('ocv_v',))
    ecm_t, ecm_soc, ecm = _by_temperature(
        ecm_path, read_csv_map(ecm_path, ('soc', *ECM_COLUMNS)), ECM_COLUMNS)
    if not np.array_equal(soc, ecm_soc):
        raise DtwinError(f'{ecm_path}: column soc must match {ocv_path.name}')
    if not np.array_equal(ocv_t, ecm_t, equal_nan=True):
        raise DtwinError(f'{ecm_path}: temperature_c values must match {ocv_path.name}')
    for row in ocv[0]:
        _axis(ocv_path, 'ocv_v', row)
        _positive(ocv_path, 'ocv_v', row)
    for name, rows in zip(ECM_COLUMNS, ecm, strict=True):
        _positive(ecm_path, name, rows)
    ecm[list(RESISTANCE_ROWS)] *= b['ecm_resistance_scale']  # R_s, R_p of eq. 27-28
    temperature_c = b['temperature_c']
    thermal = _thermal(b, ocv_path, ocv_table)
    if len(ocv_t) == 1:  # one temperature: the 1-D maps are the model (as before)
        return BatteryParams(b['capacity_ah'], soc, ocv[0, 0], *ecm[:, 0], temperature_c,
                             rest_current_a=b['rest_current_a'], **thermal)
    j = int(np.clip(np.searchsorted(ocv_t, temperature_c) - 1, 0, len(ocv_t) - 2))
    w = float(np.clip((temperature_c - ocv_t[j]) / (ocv_t[j + 1] - ocv_t[j]), 0.0, 1.0))
    at_t = [(1.0 - w) * m[j] + w * m[j + 1] for m in (ocv[0], *ecm)]  # for table readers
    return BatteryParams(b['capacity_ah'], soc, *at_t, temperature_c, ocv_t,
                         np.ascontiguousarray(ocv[0]), np.ascontiguousarray(ecm.transpose(1, 0, 2)),
                         b['rest_current_a'], **thermal)


def _thermal(b: dict[str, Any], ocv_path: Path, ocv_table: dict[str, np.ndarray]
             ) -> dict[str, Any]:
    """The thermal fields of BatteryParams; the OCV map's optional dudt_v_per_k column (V/K,
    the entropic coefficient; with several temperatures, the one at the lowest) on its soc axis."""
    out: dict[str, Any] = {
        **{k: b.get(k, 0.0) for k in ('heat_capacity_j_per_k', 'heat_transfer_w_per_k',
                                       'heat_transfer_w_per_k_per_mps')},
        'ambient_c': b.get('ambient_temperature_c', 25.0)}
    if 'dudt_v_per_k' in ocv_table:
        _, _, dudt = _by_temperature(ocv_path, ocv_table, ('dudt_v_per_k',))
        out['dudt_v_per_k'] = np.ascontiguousarray(dudt[0, 0])
    return out


def _envelope(path: Path, sign: float) -> tuple[np.ndarray, np.ndarray]:
    table = read_csv_map(path, ('speed_rpm', 'torque_nm'))
    speed = _axis(path, 'speed_rpm', table['speed_rpm']) * math.pi / 30.0
    torque = table['torque_nm']
    if np.any(sign * torque < 0):
        word = '>= 0' if sign > 0 else '<= 0'
        raise DtwinError(f'{path}: column torque_nm: values must be {word}')
    return speed, torque


def _efficiency_map(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    table = read_csv_map(path, ('torque_nm',))
    torque = _axis(path, 'torque_nm', table.pop('torque_nm'))
    try:
        speed = np.array([float(k) for k in table])
    except ValueError:
        raise DtwinError(f'{path}: header must be torque_nm followed by speeds in rpm') from None
    _axis(path, 'speed header', speed)
    eff = np.column_stack(list(table.values()))
    if np.any(eff <= 0) or np.any(eff > 1):
        raise DtwinError(f'{path}: efficiencies must be within (0, 1]')
    return torque, speed, eff


def controller_params(config: TwinConfig) -> ControllerParams:
    c = config.node('controller')
    prop_speed, prop_torque = _envelope(config.map_path('controller', 'propulsion_envelope_file'),
                                        1.0)
    brake_speed, brake_torque = _envelope(config.map_path('controller', 'regen_envelope_file'),
                                          -1.0)
    eff_torque, eff_speed, eff = _efficiency_map(
        config.map_path('controller', 'inverter_efficiency_file'))
    mtpa = mtpa_tables(c['lambda_pm_wb'], c['l_d_h'], c['l_q_h'], c['pole_pairs'],
                       c['stator_current_max_a'])
    shaft_per_mps = c['sprocket_ratio'] / c['wheel_radius_m']
    for part in ('winding', 'inverter', 'pack'):
        start_c = c.get(f'{part}_derate_start_c', SCHEMA['controller'][f'{part}_derate_start_c']
                        .default)
        limit_c = c.get(f'{part}_limit_c', SCHEMA['controller'][f'{part}_limit_c'].default)
        if not limit_c > start_c:
            raise DtwinError(f'{config.path}: controller.{part}_limit_c ({limit_c:g}) must be '
                             f'above {part}_derate_start_c ({start_c:g})')
    thermal = {k: c.get(k, SCHEMA['controller'][k].default) for k in CONTROLLER_THERMAL}
    return ControllerParams(
        c['r_s_ohm'], c['l_d_h'], c['l_q_h'], c['lambda_pm_wb'], c['pole_pairs'],
        c['current_lag_s'], c['current_feedback_gain'], c['inverter_gain'],
        c['stator_current_max_a'], c['base_speed_rpm'] * math.pi / 30.0 * c['pole_pairs'],
        c['soc_threshold'], c['regen_min_speed_kmh'] / 3.6 * shaft_per_mps,
        prop_speed, prop_torque, brake_speed, brake_torque,
        c['bus_current_upper_a'], c['bus_current_lower_a'], c['bus_voltage_upper_v'],
        c['current_limit_kp_nm_per_a'], c['current_limit_ki_nm_per_as'],
        c['voltage_limit_kp_nm_per_v'], c['voltage_limit_ki_nm_per_vs'],
        *mtpa, eff_torque, eff_speed, eff,
        ambient_c=c.get('ambient_temperature_c', 25.0), **{k: thermal[k] for k in thermal},
        current_loop_steps=current_loop_steps(config),
    )


CONTROLLER_THERMAL = ('winding_heat_capacity_j_per_k', 'winding_heat_transfer_w_per_k',
                      'inverter_heat_capacity_j_per_k', 'inverter_heat_transfer_w_per_k',
                      'winding_derate_start_c', 'winding_limit_c', 'inverter_derate_start_c',
                      'inverter_limit_c', 'pack_derate_start_c', 'pack_limit_c')


def current_loop_steps(config: TwinConfig) -> int:
    """Current-loop sub-steps per fast step: current_loop_hz / fast_rate_hz (1 at 0)."""
    c = config.node('controller')
    loop_hz, fast_hz = c['current_loop_hz'], c['fast_rate_hz']
    if loop_hz == 0.0:
        return 1
    ratio = loop_hz / fast_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise DtwinError(f'{config.path}: controller.current_loop_hz ({loop_hz:g}) must be 0 or '
                         f'a whole multiple of fast_rate_hz ({fast_hz:g})')
    return int(round(ratio))


def vehicle_params(config: TwinConfig) -> VehicleParams:
    v = config.node('vehicle')
    return VehicleParams(
        v['gross_mass_kg'], v['gravity_mps2'], v['rolling_resistance_coefficient'],
        v['drag_coefficient'], v['frontal_area_m2'], v['air_density_kgpm3'],
        v['wheel_radius_m'], v['sprocket_ratio'], v['brake_full_decel_mps2'],
    )


def motor_params(config: TwinConfig) -> MotorParams:
    m = config.node('motor')
    geometry = VehicleParams(m['gross_mass_kg'], 0.0, 0.0, 0.0, 0.0, 0.0,
                             m['wheel_radius_m'], m['sprocket_ratio'], 0.0)
    return MotorParams(
        m['r_s_ohm'], m['l_d_h'], m['l_q_h'], m['lambda_pm_wb'], m['pole_pairs'],
        motor_inertia_kgm2(geometry, m['drivetrain_inertia_kgm2']),
        m['coulomb_friction_nm'], m['viscous_friction_nms'],
    )


class TwinModels(NamedTuple):
    battery: BatteryParams
    controller: ControllerParams
    motor: MotorParams
    vehicle: VehicleParams


def build_models(config: TwinConfig) -> TwinModels:
    return TwinModels(battery_params(config), controller_params(config), motor_params(config),
                      vehicle_params(config))


def rates(config: TwinConfig) -> tuple[float, int]:
    """(fast step dt_s, fast steps per rider step); the rider period must be whole fast steps."""
    return rates_of(config.node('battery'), f'{config.path}: /**')


def rates_of(values: dict[str, Any], where: str) -> tuple[float, int]:
    """rates() of one node's values (which hold the shared `/**` keys); `where` names them."""
    dt_s = 1.0 / values['fast_rate_hz']
    ratio = values['fast_rate_hz'] / values['rider_rate_hz']
    if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
        raise DtwinError(f'{where}.fast_rate_hz must be a whole multiple of rider_rate_hz')
    return dt_s, int(round(ratio))


def yaml_fragment(node: str, params: dict, provenance: str) -> str:
    """`node: ros__parameters: key: value` with flat keys (numbers or plain strings)."""
    lines = [f'# provenance: {provenance}', f'{node}:', '  ros__parameters:']
    for key, value in params.items():
        text = value if isinstance(value, str) else f'{float(value):.7g}'
        lines.append(f'    {key}: {text}')
    return '\n'.join(lines) + '\n'
