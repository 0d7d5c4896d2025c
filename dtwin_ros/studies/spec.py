"""A design study's spec file (YAML; docs/SWEEP.md): what to ride, on which configurations.

    config: [config/roam_air.yaml]        # layers over the bundled defaults, later override
    rides: [bags/trip6_flat_rider_and_passenger.mcap, {path: cycles/wmtc_part1.csv}]
    presets: {pack_60ah: [pack60.yaml]}   # named layer sets for whole-component swaps
    vary:                                 # a grid: the product of the value lists
      /**.sprocket_ratio: [3.5, 4.0, 4.5]
      battery.capacity_ah: {from: 30, to: 60, steps: 4}
      preset: [base, pack_60ah]
    # or  variants: [{name: light, vehicle.drag_coefficient: 0.6}, ...]
    # or  sample: {n: 16, seed: 1, method: lhs}   with {from, to} ranges under vary:
    to_cutoff: true                       # range by riding down to the cut-off (rides.py)
    hold: [mass]                          # keep gross_mass_kg when the pack changes (packmass.py)
    engine: fused                         # or quasistatic (one closed-form step a second)

A variant's pack is weighed (studies/packmass.py): a capacity or cell count other than the
base's changes its gross mass by the pack's mass difference, unless `hold: [mass]`.
`ageing.years`, `ageing.ambient_c`, `ageing.rides_per_day`, `ageing.model` under vary: age the
pack on BLAST-Lite before the ride (studies/ageing.py, docs/AGEING.md).

Paths resolve from the spec's folder, then as given (the working directory), then from the
repository root (bags/, cycles/, config/ of the checkout). `load_spec(path)` returns a StudySpec
with every variant checked against the base configuration; any problem is one DtwinError line
naming the spec and the key.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import DEFAULT_CONFIG, TwinConfig, load_config, read_yaml
from dtwin_ros.studies.packmass import HOLD_OPTIONS, sized_config
from dtwin_ros.studies.variants import (
    BASE_PRESET,
    PRESET,
    Variant,
    apply_variant,
    grid,
    parameter_value,
    parse_parameter,
    range_bounds,
    sampled,
    value_list,
    variant_name,
)

REPO_ROOT = Path(__file__).resolve().parents[2]
SPEC_KEYS = ('name', 'description', 'config', 'rides', 'presets', 'vary', 'variants', 'sample',
             'to_cutoff', 'hold', 'engine')


@dataclass(frozen=True)
class StudySpec:
    path: Path | None
    layers: tuple[Path, ...]  # the base configuration's parameter files, first to last
    rides: tuple[Any, ...]  # rides.RideSpec
    variants: tuple[Variant, ...]
    parameters: tuple[str, ...] = ()  # the varied parameters (table columns), spec order
    presets: Mapping[str, tuple[Path, ...]] = field(default_factory=dict)
    to_cutoff: bool = True
    hold: tuple[str, ...] = ()  # 'mass': the pack's size leaves gross_mass_kg as configured
    engine: str = 'fused'  # studies/loading.py STUDY_ENGINES

    def base_config(self) -> TwinConfig:
        return load_config(*self.layers)

    def configs(self) -> list[tuple[Variant, TwinConfig]]:
        """Each variant with its configuration (a preset's configuration is loaded once), its
        pack weighed (studies/packmass.py sized_config) unless the spec holds the mass."""
        base = self.base_config()
        by_preset: dict[Any, TwinConfig] = {}
        out = []
        for variant in self.variants:
            preset = variant.values.get(PRESET, BASE_PRESET)
            if preset not in by_preset:
                by_preset[preset] = apply_variant(base, {PRESET: preset}, self.presets)
            rest = {k: v for k, v in variant.values.items() if k != PRESET}
            config = sized_config(base, apply_variant(by_preset[preset], rest),
                                  hold_mass='mass' in self.hold)
            out.append((variant, config))
        return out


def ignored_on_trips(spec: StudySpec) -> list[str]:
    """Notes for presets (or compared files) that change what a trip bag sets itself (mass,
    road load; replay/prepare.py METADATA_OVERRIDES): on such a ride they change nothing."""
    from dtwin_ros.replay.prepare import METADATA_OVERRIDES
    trips = [r for r in spec.rides if getattr(r, 'kind', None) == 'trip'
             and getattr(r, 'trip_metadata', False)]
    if not trips:
        return []
    configs = [c for _, c in spec.configs()]
    changed = sorted({key for key, node in METADATA_OVERRIDES.items()
                      for c in configs[1:]
                      if c.node('vehicle' if node == '*' else node)[key]
                      != configs[0].node('vehicle' if node == '*' else node)[key]})
    return [f'{r.name} takes {", ".join(changed)} from the bag: the variants differ there only '
            'in the rest (ride it with trip_metadata: false to use the configs\' values)'
            for r in trips] if changed else []


def resolve_path(entry: Any, base_dir: Path, where: str) -> Path:
    """A spec path: from the spec's folder, as given, then from the repository root."""
    if not isinstance(entry, (str, Path)) or not str(entry):
        raise DtwinError(f'{where}: expected a file path, got {entry!r}')
    path = Path(entry).expanduser()
    if path.is_absolute():
        return path
    for candidate in (base_dir / path, path, REPO_ROOT / path):
        if candidate.exists():
            return candidate.resolve()
    return (base_dir / path).resolve()  # the reader names it as not found


def _as_list(value: Any, where: str) -> list[Any]:
    if value is None:
        return []
    if isinstance(value, (str, Path, Mapping)):
        return [value]
    if not isinstance(value, list):
        raise DtwinError(f'{where}: expected a list, got {value!r}')
    return value


def _layers(raw: Any, base_dir: Path, where: str) -> tuple[Path, ...]:
    paths = [resolve_path(p, base_dir, f'{where}: config') for p in _as_list(raw, where)]
    for p in paths:
        if not p.is_file():
            raise DtwinError(f'{where}: config: {p}: parameter file not found')
    default = DEFAULT_CONFIG.resolve()
    return tuple([default, *(p for p in paths if p.resolve() != default)])


def _presets(raw: Any, base_dir: Path, layers: tuple[Path, ...],
             where: str) -> dict[str, tuple[Path, ...]]:
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise DtwinError(f'{where}: presets: expected {{name: [parameter files]}}')
    presets = {}
    for name, files in raw.items():
        here = f'{where}: presets: {name}'
        if name == BASE_PRESET:
            raise DtwinError(f'{here}: the name {BASE_PRESET!r} is the spec\'s own config')
        paths = tuple(resolve_path(p, base_dir, here) for p in _as_list(files, here))
        if not paths:
            raise DtwinError(f'{here}: no parameter files')
        try:
            load_config(*layers, *paths)
        except DtwinError as exc:
            raise DtwinError(f'{here}: {exc}') from None
        presets[str(name)] = paths
    return presets


def _check_names(names: Sequence[str], where: str) -> None:
    for name in names:
        parse_parameter(name, where)


def _variants(raw: dict[str, Any], where: str) -> tuple[list[Variant], list[str]]:
    vary, listed, sample = raw.get('vary'), raw.get('variants'), raw.get('sample')
    if listed is not None and (vary is not None or sample is not None):
        raise DtwinError(f'{where}: give either variants: or vary: (with sample:), not both')
    if listed is not None:
        return _listed(listed, f'{where}: variants')
    if vary is None:
        if sample is not None:
            raise DtwinError(f'{where}: sample: needs {{from, to}} ranges under vary:')
        return [Variant('base', {})], []
    if not isinstance(vary, Mapping) or not vary:
        raise DtwinError(f'{where}: vary: expected {{parameter: values}}')
    names = [str(n) for n in vary]
    _check_names(names, f'{where}: vary')
    if sample is None:
        return grid({n: value_list(n, vary[n], f'{where}: vary') for n in names}), names
    if not isinstance(sample, Mapping):
        raise DtwinError(f'{where}: sample: expected {{n, seed, method}}')
    ranges = {}
    for name in names:
        if not isinstance(vary[name], Mapping) or 'steps' in vary[name]:
            raise DtwinError(f'{where}: vary: {name}: a sampled design needs {{from, to}}')
        ranges[name] = range_bounds(name, vary[name], f'{where}: vary')
    options = {k: v for k, v in sample.items() if k not in ('n', 'seed', 'method')}
    return sampled(ranges, sample.get('n'), int(sample.get('seed', 0)),
                   str(sample.get('method', 'lhs')), options, f'{where}: sample'), names


def _listed(listed: Any, where: str) -> tuple[list[Variant], list[str]]:
    if not isinstance(listed, list) or not listed:
        raise DtwinError(f'{where}: expected a non-empty list of {{name: ..., parameter: value}}')
    variants, names = [], []
    for i, entry in enumerate(listed):
        if not isinstance(entry, Mapping):
            raise DtwinError(f'{where}[{i}]: expected a mapping, got {entry!r}')
        values = {str(k): v for k, v in entry.items() if k != 'name'}
        _check_names(list(values), f'{where}[{i}]')
        names += [n for n in values if n not in names]
        variants.append(Variant(str(entry.get('name') or variant_name(values)), values))
    return variants, names


def _check_trip_parameters(rides: Sequence[Any], names: Sequence[str], where: str) -> None:
    """A trip bag sets mass and road load from its metadata (replay/prepare.py, unless
    trip_metadata: false) and the initial SoC from its log: varying them would change nothing on
    that ride, silently."""
    from dtwin_ros.replay.prepare import METADATA_OVERRIDES
    for i, ride in enumerate(rides):
        if getattr(ride, 'kind', None) != 'trip':
            continue
        for name in names:
            key = name.rpartition('.')[2]
            if key == 'initial_soc':
                raise DtwinError(f'{where}: rides[{i}]: {ride.name} starts at the SoC of its '
                                 f'log, so varying {name} changes nothing on it')
            if key in METADATA_OVERRIDES and getattr(ride, 'trip_metadata', False):
                raise DtwinError(f'{where}: rides[{i}]: {ride.name} takes {key} from the bag, '
                                 f'so varying {name} changes nothing on it; give the ride as '
                                 '{path: ..., trip_metadata: false}')


def parse_spec(raw: Any, base_dir: Path, where: str,
               ride_parser: Callable[[Any, Path], Any] | None = None) -> StudySpec:
    """A StudySpec from the spec's mapping (`where` names it in errors)."""
    if not isinstance(raw, dict):
        raise DtwinError(f'{where}: expected a mapping with config, rides and vary')
    unknown = sorted(set(raw) - set(SPEC_KEYS))
    if unknown:
        raise DtwinError(f'{where}: unknown key {unknown[0]!r} (expected one of '
                         f'{", ".join(SPEC_KEYS)})')
    layers = _layers(raw.get('config'), base_dir, where)
    presets = _presets(raw.get('presets'), base_dir, layers, where)
    variants, names = _variants(raw, where)
    if raw.get('variants') is not None:  # a listed variant leaves the others at the base's
        base = load_config(*layers)
        variants = [Variant(v.name, {n: v.values[n] if n in v.values else
                                     parameter_value(base, n) for n in names})
                    for v in variants]
    seen: set[str] = set()
    for variant in variants:
        if variant.name in seen:
            raise DtwinError(f'{where}: variant name {variant.name!r} used twice')
        seen.add(variant.name)
    if ride_parser is None:
        from dtwin_ros.studies.rides import ride_spec as ride_parser
    entries = _as_list(raw.get('rides'), f'{where}: rides')
    if not entries:
        raise DtwinError(f'{where}: rides: name at least one ride')
    rides = []
    for i, entry in enumerate(entries):
        if isinstance(entry, Mapping) and 'path' in entry:
            entry = {**entry, 'path': resolve_path(entry['path'], base_dir, f'{where}: rides')}
        elif isinstance(entry, (str, Path)):
            entry = resolve_path(entry, base_dir, f'{where}: rides')
        try:
            rides.append(ride_parser(entry, base_dir))
        except DtwinError as exc:
            raise DtwinError(f'{where}: rides[{i}]: {exc}') from None
    _check_trip_parameters(rides, names, where)
    to_cutoff = raw.get('to_cutoff', True)
    if not isinstance(to_cutoff, bool):
        raise DtwinError(f'{where}: to_cutoff: expected true or false')
    engine = raw.get('engine', 'fused')
    if engine not in ('fused', 'quasistatic'):
        raise DtwinError(f'{where}: engine: {engine!r}; expected fused or quasistatic')
    hold = tuple(str(h) for h in _as_list(raw.get('hold'), f'{where}: hold'))
    for h in hold:
        if h not in HOLD_OPTIONS:
            raise DtwinError(f'{where}: hold: {h!r} unknown (expected {", ".join(HOLD_OPTIONS)})')
    spec = StudySpec(None, layers, tuple(rides), tuple(variants), tuple(names), presets,
                     to_cutoff, hold, engine)
    try:
        spec.configs()  # every variant applies (values within the schema, presets defined)
    except DtwinError as exc:
        raise DtwinError(f'{where}: {exc}') from None
    return spec


def load_spec(path: str | Path,
              ride_parser: Callable[[Any, Path], Any] | None = None) -> StudySpec:
    path = Path(path)
    raw = read_yaml(path, 'spec file')
    spec = parse_spec(raw, path.resolve().parent, str(path), ride_parser)
    return replace(spec, path=path)
