"""What the ride commands (`cycle`, `route`) share: the layered --config with --mass-kg and
--initial-soc laid over it, checked; the pack energy between two SoCs and the range it gives."""

from __future__ import annotations

import argparse
from typing import NamedTuple

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.models.breakdown import ocv_energy_wh as usable_energy_wh
from dtwin_ros.models.breakdown import ocv_side_wh
from dtwin_ros.params import TwinConfig, config_layers, load_config


def ride_config(args: argparse.Namespace) -> tuple[TwinConfig, float]:
    """(config, initial SoC 0-1) from --config layers, --mass-kg (gross, kg) and --initial-soc."""
    config = load_config(*config_layers(args.config))
    if args.mass_kg is not None:
        config = config.with_overrides({'*': {'gross_mass_kg': args.mass_kg}})
    soc0 = config.node('battery')['initial_soc'] if args.initial_soc is None else args.initial_soc
    if not 0.0 <= soc0 <= 1.0:
        raise DtwinError(f'--initial-soc {soc0:g}: must be within 0-1')
    return config, float(soc0)


USABLE_SOC = (0.1, 1.0)  # the SoC window a range is computed over


class RideEnergy(NamedTuple):
    ocv_side_wh: float  # pack energy the ride used at the OCV (C * the OCV integral), Wh
    usable_pack_wh: float  # the same over USABLE_SOC, Wh
    range_km: float | None  # distance * usable / used (None when the ride used none)


def ride_energy(bp: BatteryParams, soc_start: float, soc_end: float,
                distance_km: float) -> RideEnergy:
    """The OCV-side energy between the ride's SoCs (negative when the ride charged the pack)
    and the range the usable pack gives at that consumption."""
    used_wh = ocv_side_wh(bp, soc_start, soc_end)
    usable_wh = usable_energy_wh(bp, *USABLE_SOC)
    range_km = distance_km * usable_wh / used_wh if used_wh > 0 and distance_km > 0 else None
    return RideEnergy(used_wh, usable_wh, range_km)
