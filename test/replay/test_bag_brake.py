"""A bag's brake channel drives the friction brake: replayed open loop, its presses brake the
twin (regeneration first, friction for the rest); without them there is no brake heat."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from dtwin_ros.params import build_models, load_config
from dtwin_ros.studies.loading import fused_run, load_ride
from dtwin_ros.studies.rides import ride_spec

BAG = Path(__file__).resolve().parents[2] / 'bags' / 'trip2_flat_low_speed.mcap'


def test_the_bag_brake_channel_drives_the_friction_brake():
    loaded = load_ride(load_config(), ride_spec({'path': BAG, 'mode': 'replay'}, BAG.parent))
    drive = loaded.drive
    assert drive.brake.max() == 1.0  # the bag presses the brake
    models = build_models(loaded.config)
    pressed = fused_run(models, loaded.config, drive, 100)
    released = fused_run(models, loaded.config,
                         replace(drive, brake=np.zeros_like(drive.brake)), 100)
    assert pressed.energy_j['brake'] > 0.0 and released.energy_j['brake'] == 0.0
    assert pressed.energy_j['charged'] > released.energy_j['charged']  # regeneration too
    assert pressed['distance_m'][-1] < released['distance_m'][-1]
    assert np.all(pressed['vehicle_speed_mps'] >= 0.0)
