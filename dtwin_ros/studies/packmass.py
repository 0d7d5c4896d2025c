"""The pack's mass, and what a bigger or smaller pack does to the vehicle's in a study.

`pack_mass_kg(config)`: with battery.specific_energy_wh_per_kg > 0, the pack's energy (C times
the OCV map's integral over SoC 0-1, eq. 26) over it; else series_cells x parallel_cells x
cell_mass_kg x packaging_factor.
`sized_config(base, variant)`: the variant with its pack sized consistently and weighed: a new
capacity_ah sets parallel_cells in proportion (cells of the same capacity), a new parallel_cells
sets capacity_ah; the difference in pack mass from the base is added to gross_mass_kg (every
node that carries it). The ECM resistances are the pack map's, unscaled (docs/SWEEP.md).
"""

from __future__ import annotations

from dtwin_ros.models.breakdown import ocv_energy_wh
from dtwin_ros.params import TwinConfig, battery_params

HOLD_OPTIONS = ('mass',)  # a spec's `hold:` entries


def pack_energy_wh(config: TwinConfig) -> float:
    """C x integral of OCV dSoC over 0-1: the pack's energy at the OCV, Wh."""
    return ocv_energy_wh(battery_params(config), 0.0, 1.0)


def pack_mass_kg(config: TwinConfig) -> float:
    b = config.node('battery')
    if b['specific_energy_wh_per_kg'] > 0.0:
        return pack_energy_wh(config) / b['specific_energy_wh_per_kg']
    return b['series_cells'] * b['parallel_cells'] * b['cell_mass_kg'] * b['packaging_factor']


def sized_config(base: TwinConfig, variant: TwinConfig, hold_mass: bool = False) -> TwinConfig:
    """`variant` with its cell count and capacity consistent and (unless hold_mass) its gross
    mass carrying the pack's mass difference from `base` (module docstring)."""
    b0, b1 = base.node('battery'), variant.node('battery')
    capacity_changed = b1['capacity_ah'] != b0['capacity_ah']
    cells_changed = b1['parallel_cells'] != b0['parallel_cells']
    if capacity_changed and not cells_changed:
        variant = variant.with_overrides({'battery': {
            'parallel_cells': b0['parallel_cells'] * b1['capacity_ah'] / b0['capacity_ah']}})
    elif cells_changed and not capacity_changed:
        variant = variant.with_overrides({'battery': {
            'capacity_ah': b0['capacity_ah'] * b1['parallel_cells'] / b0['parallel_cells']}})
    if hold_mass:
        return variant
    delta_kg = pack_mass_kg(variant) - pack_mass_kg(base)
    if delta_kg == 0.0:
        return variant
    mass_kg = variant.node('vehicle')['gross_mass_kg'] + delta_kg
    return variant.with_overrides({'*': {'gross_mass_kg': mass_kg}})
