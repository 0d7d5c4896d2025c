"""What the ride commands (`cycle`, `route`) share: the layered --config with --mass-kg and
--initial-soc laid over it, checked."""

from __future__ import annotations

import argparse

from dtwin_ros.errors import DtwinError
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
