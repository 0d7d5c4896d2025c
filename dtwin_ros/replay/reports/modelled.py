"""What a prediction modelled, for its reports: the parameter files, the gross mass, the pack.

`modelled_vehicle(config, battery)` -> {'parameter_files': [names], 'gross_mass_kg',
'pack_capacity_ah', 'pack_ocv_v': [lowest, highest OCV of the map], 'pack_cutoff_v'};
`modelled_text(vehicle)` -> one line for a page ("modelled: roam_air.yaml; gross mass ...").
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from dtwin_ros.params import TwinConfig


def modelled_vehicle(config: TwinConfig, battery: Any) -> dict[str, Any]:
    return {'parameter_files': [p.name for p in config.layers or (config.path,)],
            'gross_mass_kg': float(config.node('vehicle')['gross_mass_kg']),
            'pack_capacity_ah': float(battery.capacity_ah),
            'pack_ocv_v': [float(np.min(battery.ocv_v)), float(np.max(battery.ocv_v))],
            'pack_cutoff_v': float(config.node('battery')['cutoff_voltage_v'])}


def modelled_text(vehicle: Mapping[str, Any]) -> str:
    ocv = vehicle['pack_ocv_v']
    return (f'modelled: {" + ".join(vehicle["parameter_files"])}; gross mass '
            f'{vehicle["gross_mass_kg"]:.1f} kg; pack {vehicle["pack_capacity_ah"]:g} Ah, OCV '
            f'{ocv[0]:.1f}\u2013{ocv[1]:.1f} V, cut-off {vehicle["pack_cutoff_v"]:g} V')
