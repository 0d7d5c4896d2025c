"""A controller whose motor model is off (R_s, L_d, L_q, lambda_pm differ from the motor's):
the engines still agree to the bit, and the copper loss is the motor's own (eq. 39)."""

from __future__ import annotations

import numpy as np
import pytest

from dtwin_ros.engines.composed import run_composed
from dtwin_ros.engines.distributed import run_distributed
from dtwin_ros.engines.fused import run_fused
from dtwin_ros.models.run import CHANNELS, DriveInputs
from dtwin_ros.params import build_models, load_config, rates

pytestmark = pytest.mark.slow  # composed and distributed runs

# The controller keeps Table 8's values; the motor it drives is another one.
MOTOR = {'r_s_ohm': 0.0062, 'l_d_h': 0.0000742, 'l_q_h': 0.0000835, 'lambda_pm_wb': 0.0194}
CONTROLLER = {'r_s_ohm': 0.0039, 'l_d_h': 0.0000787, 'l_q_h': 0.0000790, 'lambda_pm_wb': 0.02}


def mismatch_ride() -> DriveInputs:
    """Launch, part throttle on a grade, electrical braking (regeneration), coast; 12 s."""
    t = np.arange(12)
    throttle = np.select([t < 5, t < 7], [1.0, 0.4], default=0.0)
    brake = ((t >= 7) & (t < 11)).astype(float)
    grade_rad = np.where((t >= 5) & (t < 7), 0.04, 0.0)
    return DriveInputs(throttle, brake, grade_rad, 1.5 - 0.2 * t, initial_soc=0.75,
                       name='mismatch')


@pytest.fixture(scope='module')
def mismatch_runs():
    config = load_config().with_overrides({'motor': MOTOR, 'controller': CONTROLLER})
    dt_s, spr = rates(config)
    drive = mismatch_ride()
    models = build_models(config)
    assert models.motor.r_s_ohm != models.controller.r_s_ohm
    fused = run_fused(models, drive, dt_s, spr)
    composed = run_composed(config, drive, dt_s, spr)
    distributed = run_distributed(config, drive, dt_s, spr)
    return models, dt_s, fused, composed, distributed


def test_the_ride_regenerates(mismatch_runs) -> None:
    _, _, fused, _, _ = mismatch_runs
    assert fused['battery_current_a'].max() > 60.0 and fused['battery_current_a'].min() < -5.0


@pytest.mark.parametrize('which', [3, 4], ids=['composed', 'distributed'])
def test_graph_engines_equal_fused_with_mismatched_parameters(mismatch_runs, which) -> None:
    fused, other = mismatch_runs[2], mismatch_runs[which]
    assert other.channels.shape == fused.channels.shape
    for i, name in enumerate(CHANNELS):
        assert np.array_equal(other.channels[i], fused.channels[i]), name
    assert list(other.energy_j) == list(fused.energy_j)
    assert np.array_equal(list(other.energy_j.values()), list(fused.energy_j.values())), (
        other.energy_j, fused.energy_j)


def test_copper_loss_is_the_motors_own(mismatch_runs) -> None:
    """Eq. 39 with the motor's R_s and its currents at each step's start, summed over the ride;
    the controller's R_s (its estimate) would give another figure."""
    models, dt_s, fused, _, _ = mismatch_runs
    i_sq = fused['i_d_a'][:-1] ** 2 + fused['i_q_a'][:-1] ** 2
    motor_j = float(np.sum(1.5 * models.motor.r_s_ohm * i_sq * dt_s))
    assert fused.energy_j['copper'] == pytest.approx(motor_j, rel=1e-9)
    controller_j = motor_j * models.controller.r_s_ohm / models.motor.r_s_ohm
    assert abs(fused.energy_j['copper'] - controller_j) > 0.3 * motor_j
    # and the books still close: terminal energy = losses + brake heat + road work + kinetic
    e = fused.energy_j
    accounted = ((e['dc_bus'] - e['ac']) + e['copper'] + e['friction'] + e['brake'] + e['road']
                 + e['kinetic'])
    assert accounted == pytest.approx(e['battery'], rel=0.01)
