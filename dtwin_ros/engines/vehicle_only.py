"""The vehicle's road load alone on a measured speed, without the node graph (paper eq. 41-46):
the fast path of `dtwin component vehicle` (the node graph: run_component('vehicle', ...)).

    run_vehicle_only(params, signals, time_s, dt_s, steps_per_rider) -> dict of arrays

`signals` as run_component takes them (motor_speed_rad_s; optional grade_rad, headwind_mps),
held onto the rider steps exactly as engines/component.py holds them; returns, per rider step j,
'time_s' (t_0 + (j spr + 1) dt, the node's stamp), 'load_torque_nm', 'load_force_n' and the held
'speed_mps', 'grade_rad', 'headwind_mps' (inputs) - the same numbers the vehicle node publishes.
"""

from __future__ import annotations

import numpy as np

from dtwin_ros.engines.component import component_inputs
from dtwin_ros.models.vehicle import VehicleParams, bike_speed_mps, road_load


def run_vehicle_only(params: VehicleParams, signals: dict[str, np.ndarray], time_s: np.ndarray,
                     dt_s: float, steps_per_rider: int) -> dict[str, np.ndarray]:
    inputs, _ = component_inputs('vehicle', signals, time_s, dt_s, steps_per_rider)
    omega = inputs['motor_speed_rad_s']
    loads = np.array([road_load(params, float(w), float(g), float(h))[:2] for w, g, h in
                      zip(omega, inputs['grade_rad'], inputs['headwind_mps'], strict=True)])
    j = np.arange(omega.size)
    return {'time_s': float(time_s[0]) + dt_s * (j * steps_per_rider + 1),
            'load_torque_nm': loads[:, 0], 'load_force_n': loads[:, 1],
            'speed_mps': np.array([bike_speed_mps(params, float(w)) for w in omega]),
            'grade_rad': inputs['grade_rad'], 'headwind_mps': inputs['headwind_mps']}
