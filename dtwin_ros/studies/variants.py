"""Variants of a design study: parameter names, value sets (grid, list, sampled designs) and
applying one variant to a TwinConfig.

Parameter names (the spec's `vary:` keys, also the results table's column names):
  `/**.KEY`      every node that has KEY (a shared key: sprocket_ratio, gross_mass_kg, ...), as
                 TwinConfig.with_overrides({'*': ...}) does;
  `NODE.KEY`     one node's parameter (battery.capacity_ah, motor.lambda_pm_wb, ...);
  `preset`       a named set of config layers (`presets:` of the spec) laid over the base layers.
Map-file keys cannot be varied by value (use a preset). An unknown name is a DtwinError that
lists the closest valid names.

Value sets: a list, or a range {from, to, steps} (np.linspace, steps >= 1). A grid is the
product of every parameter's values; a sampled design draws n points over {from, to} ranges
through a design function of DESIGNS (uniform, lhs; more may be registered, e.g. by
studies/sensitivity.py): design(ranges {name: (low, high)}, n, rng, **options) -> array (n, d).
A variant is (name, {parameter: value}); apply_variant turns it into a TwinConfig.
"""

from __future__ import annotations

import difflib
import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dtwin_ros.errors import DtwinError
from dtwin_ros.params import NODES, SCHEMA, SHARED, TwinConfig, load_config

PRESET = 'preset'
BASE_PRESET = 'base'  # the preset name of the spec's own config layers


@dataclass(frozen=True)
class Variant:
    name: str
    values: Mapping[str, Any] = field(default_factory=dict)  # {parameter name: value}


def parameter_names() -> list[str]:
    """Every name `vary:` accepts (numeric parameters only; map files go through presets)."""
    names = [f'/**.{key}' for key in SHARED]
    for node in NODES:
        names += [f'{node}.{key}' for key, spec in SCHEMA[node].items() if spec.check != 'file']
        names += [f'{node}.{key}' for key in SHARED]  # every node carries the shared keys
    return [PRESET, *dict.fromkeys(names)]


def parse_parameter(name: str, where: str = 'vary') -> tuple[str, str]:
    """'/**.sprocket_ratio' -> ('*', 'sprocket_ratio'); 'battery.capacity_ah' -> ('battery',
    'capacity_ah'); 'preset' -> ('preset', ''). DtwinError with the closest valid names."""
    if name == PRESET:
        return PRESET, ''
    node, _, key = str(name).rpartition('.')
    valid = False
    if node == '/**':
        node, valid = '*', key in SHARED
    elif node in NODES:
        spec = {**SHARED, **SCHEMA[node]}.get(key)
        valid = spec is not None and spec.check != 'file'
    if not valid:
        close = difflib.get_close_matches(str(name), parameter_names(), n=3, cutoff=0.5)
        if not close:  # match on the key alone ('capacity' -> battery.capacity_ah)
            close = [n for n in parameter_names() if key and key in n][:3]
        hint = f' (closest: {", ".join(close)})' if close else ' (expected NODE.KEY or /**.KEY)'
        raise DtwinError(f'{where}: {name}: unknown parameter{hint}')
    return node, key


def value_list(name: str, entry: Any, where: str = 'vary') -> list[Any]:
    """The values of one `vary:` entry: a list, a scalar, or {from, to, steps}."""
    if isinstance(entry, Mapping):
        unknown = sorted(set(entry) - {'from', 'to', 'steps'})
        if unknown:
            raise DtwinError(f'{where}: {name}: unknown range key {unknown[0]!r} '
                             '(expected from, to, steps)')
        low, high = range_bounds(name, entry, where)
        steps = entry.get('steps')
        if isinstance(steps, bool) or not isinstance(steps, int):
            raise DtwinError(f'{where}: {name}: steps must be a whole number, got {steps!r}')
        if steps < 1:
            raise DtwinError(f'{where}: {name}: empty range (steps {steps})')
        if steps == 1:
            return [low]
        return [float(v) for v in np.linspace(low, high, steps)]
    values = list(entry) if isinstance(entry, (list, tuple)) else [entry]
    if not values:
        raise DtwinError(f'{where}: {name}: empty list of values')
    return values


def range_bounds(name: str, entry: Mapping[str, Any], where: str = 'vary') -> tuple[float, float]:
    try:
        low, high = entry['from'], entry['to']
    except KeyError as exc:
        raise DtwinError(f'{where}: {name}: range needs from and to (missing {exc})') from None
    for bound in (low, high):
        if isinstance(bound, bool) or not isinstance(bound, (int, float)):
            raise DtwinError(f'{where}: {name}: range bounds must be numbers, got {bound!r}')
    return float(low), float(high)


def _label(value: Any) -> str:
    return f'{value:g}' if isinstance(value, float) else str(value)


def variant_name(values: Mapping[str, Any]) -> str:
    """'sprocket_ratio=3.5,capacity_ah=30' (the keys without their node), 'base' for none."""
    if not values:
        return 'base'
    return ','.join(f'{name.rpartition(".")[2]}={_label(v)}' for name, v in values.items())


def display_name(parameter: str) -> str:
    """A parameter as figures and tables show it: '/**.gross_mass_kg' -> 'gross_mass_kg' (a
    shared key), 'battery.capacity_ah' as it is."""
    return str(parameter).removeprefix('/**.')


def grid(axes: Mapping[str, Sequence[Any]]) -> list[Variant]:
    """The product of the axes' values, the last axis varying fastest."""
    names = list(axes)
    combos = itertools.product(*(axes[n] for n in names)) if names else [()]
    variants = [dict(zip(names, combo, strict=True)) for combo in combos]
    return [Variant(variant_name(v), v) for v in variants]


Design = Callable[..., np.ndarray]  # (ranges, n, rng, **options) -> (n, d) values
DESIGNS: dict[str, Design] = {}


def register_design(name: str) -> Callable[[Design], Design]:
    """Decorator: a sampled design under `sample: {method: NAME}`."""
    def add(fn: Design) -> Design:
        DESIGNS[name] = fn
        return fn
    return add


@register_design('uniform')
def uniform_design(ranges: Mapping[str, tuple[float, float]], n: int,
                   rng: np.random.Generator, **_: Any) -> np.ndarray:
    low, high = (np.array([r[i] for r in ranges.values()]) for i in (0, 1))
    return low + (high - low) * rng.random((n, len(ranges)))


@register_design('lhs')
def latin_hypercube(ranges: Mapping[str, tuple[float, float]], n: int,
                    rng: np.random.Generator, **_: Any) -> np.ndarray:
    """One point in each of n equal strata per parameter, strata paired at random."""
    d = len(ranges)
    unit = (np.argsort(rng.random((n, d)), axis=0) + rng.random((n, d))) / n
    low, high = (np.array([r[i] for r in ranges.values()]) for i in (0, 1))
    return low + (high - low) * unit


def sampled(ranges: Mapping[str, tuple[float, float]], n: int, seed: int, method: str = 'lhs',
            options: Mapping[str, Any] | None = None, where: str = 'sample') -> list[Variant]:
    """n variants of a registered design, named s000, s001, ..."""
    if method not in DESIGNS:
        raise DtwinError(f'{where}: method {method!r}: unknown (expected one of '
                         f'{", ".join(sorted(DESIGNS))})')
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise DtwinError(f'{where}: n must be a whole number >= 1, got {n!r}')
    points = np.asarray(DESIGNS[method](ranges, n, np.random.default_rng(seed),
                                        **dict(options or {})))
    width = max(3, len(str(len(points) - 1)))
    return [Variant(f's{i:0{width}d}', {name: float(v) for name, v in zip(ranges, row,
                                                                          strict=True)})
            for i, row in enumerate(points)]


def parameter_value(config: TwinConfig, name: str) -> Any:
    """The value of a parameter name in `config` ('preset': 'base'; '/**.KEY': the battery's)."""
    node, key = parse_parameter(name)
    if node == PRESET:
        return BASE_PRESET
    return config.node('battery' if node == '*' else node)[key]


def apply_variant(config: TwinConfig, variant: Mapping[str, Any],
                  presets: Mapping[str, Sequence[Path]] | None = None) -> TwinConfig:
    """`config` with {parameter name: value} applied: the preset's layers first (laid over the
    config's own layers), then each parameter. DtwinError names an unknown parameter, preset or
    a value the schema refuses."""
    presets = presets or {}
    values = dict(variant)
    preset = values.pop(PRESET, None)
    if preset is not None and preset != BASE_PRESET:
        if preset not in presets:
            known = ', '.join([BASE_PRESET, *presets])
            raise DtwinError(f'preset {preset!r}: not defined in presets (defined: {known})')
        config = load_config(*config.layers, *presets[preset])
    overrides: dict[str, dict[str, Any]] = {}
    for name, value in values.items():
        node, key = parse_parameter(name)
        overrides.setdefault(node, {})[key] = value
    try:
        return config.with_overrides(overrides) if overrides else config
    except DtwinError as exc:
        raise DtwinError(f'vary: {exc}') from None
