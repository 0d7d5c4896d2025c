"""Controller thermal observer and derating (models/controller.py): the linear derating bands cap
the torque command, the winding and inverter heat with their own losses (first-order response,
heat in = stored + out), and with the models off nothing changes."""

import math

import numpy as np
import pytest

from dtwin_ros.models.controller import (
    ControllerInputs,
    derate_band,
    derate_factor,
    initial_state,
    lumped_temperature,
    step,
)
from dtwin_ros.models.transforms import dq_to_abc


def inputs(pack_c: float = 25.0, i_dq=(0.0, 0.0), omega: float = 0.0) -> ControllerInputs:
    i_a, i_b, i_c = dq_to_abc(i_dq[0], i_dq[1], 0.0)
    return ControllerInputs(80.0, 0.0, 0.5, i_a, i_b, i_c, 0.0, omega, 0, True, pack_c)


@pytest.mark.parametrize('t_c, expected', [(100.0, 1.0), (140.0, 1.0), (145.0, 0.75),
                                           (150.0, 0.5), (160.0, 0.0), (200.0, 0.0)])
def test_derate_band_is_linear_between_start_and_limit(t_c, expected):
    assert derate_band(t_c, 140.0, 160.0) == pytest.approx(expected)


def test_the_hottest_part_sets_the_factor(roam_air):
    cp = roam_air.controller
    assert derate_factor(cp, 25.0, 25.0, 25.0) == 1.0
    assert derate_factor(cp, 150.0, 25.0, 25.0) == pytest.approx(0.5)  # winding 140-160
    assert derate_factor(cp, 150.0, 95.0, 25.0) == pytest.approx(1.0 / 3.0)  # inverter 85-100
    assert derate_factor(cp, 25.0, 25.0, 62.5) == pytest.approx(0.25)  # pack 55-65
    assert derate_factor(cp, 25.0, 25.0, math.nan) == 1.0  # no pack temperature carried


@pytest.mark.parametrize('part, value, factor', [('winding', 150.0, 0.5),
                                                 ('inverter', 92.5, 0.5),
                                                 ('pack', 60.0, 0.5),
                                                 ('pack', 70.0, 0.0)])
def test_derating_caps_the_torque_command(roam_air, part, value, factor):
    cp = roam_air.controller
    s = initial_state(cp)._replace(torque_ref_nm=40.0)
    pack_c = 25.0
    if part == 'winding':
        s = s._replace(winding_temperature_c=value)
    elif part == 'inverter':
        s = s._replace(inverter_temperature_c=value)
    else:
        pack_c = value
    _, cool = step(cp, initial_state(cp)._replace(torque_ref_nm=40.0), inputs(), 1e-3)
    _, hot = step(cp, s, inputs(pack_c), 1e-3)
    assert cool.torque_cmd_nm == 40.0 and cool.derate == 1.0
    assert hot.derate == pytest.approx(factor)
    assert hot.torque_cmd_nm == pytest.approx(40.0 * factor)
    _, regen = step(cp, s._replace(torque_ref_nm=-20.0), inputs(pack_c), 1e-3)
    assert regen.torque_cmd_nm == pytest.approx(-20.0 * factor)  # regen derates too


def test_off_means_temperatures_hold_and_no_derating(roam_air):
    cp = roam_air.controller
    assert cp.winding_heat_capacity_j_per_k == 0.0
    s = initial_state(cp)._replace(torque_ref_nm=30.0)
    for _ in range(200):
        s, out = step(cp, s, inputs(i_dq=(0.0, 300.0), omega=200.0), 1e-3)
        assert out.derate == 1.0
    assert (s.winding_temperature_c, s.inverter_temperature_c) == (cp.ambient_c, cp.ambient_c)


def test_winding_heats_by_copper_loss_first_order(roam_air):
    c_j, ha_w = 400.0, 2.0
    cp = roam_air.controller._replace(winding_heat_capacity_j_per_k=c_j,
                                      winding_heat_transfer_w_per_k=ha_w,
                                      inverter_heat_capacity_j_per_k=300.0,
                                      inverter_heat_transfer_w_per_k=1.5, ambient_c=30.0)
    s = initial_state(cp)._replace(torque_ref_nm=20.0)
    dt_s, n = 0.01, 30000
    heat_w = 1.5 * cp.r_s_ohm * 300.0 ** 2  # eq. 39 at i_q = 300 A
    inverter_in_j = 0.0
    for _ in range(n):
        before = s.inverter_temperature_c
        s, out = step(cp, s, inputs(i_dq=(0.0, 300.0), omega=200.0), dt_s)
        assert out.copper_loss_w == pytest.approx(heat_w, rel=1e-9)
        inverter_in_j += (out.dc_power_w - out.ac_power_w) * dt_s
        inverter_out = 1.5 * 0.5 * (before + s.inverter_temperature_c - 60.0) * dt_s
        inverter_in_j -= inverter_out
    t_inf = 30.0 + heat_w / ha_w
    expected = t_inf + (30.0 - t_inf) * math.exp(-n * dt_s * ha_w / c_j)
    assert s.winding_temperature_c == pytest.approx(expected, rel=1e-9)
    assert s.winding_temperature_c > 60.0
    # inverter: heat in - out (trapezoid) = stored
    assert inverter_in_j == pytest.approx(300.0 * (s.inverter_temperature_c - 30.0), rel=1e-4)
    assert s.inverter_temperature_c > 30.5


def test_lumped_temperature_adiabatic_and_off():
    assert lumped_temperature(20.0, 10.0, 0.0, 1.0, 20.0, 5.0) == 20.0  # off
    assert lumped_temperature(20.0, 10.0, 100.0, 0.0, 20.0, 5.0) == pytest.approx(20.5)
    grid = np.array([lumped_temperature(20.0, 10.0, 100.0, 1.0, 20.0, t) for t in (1e9,)])
    assert grid[0] == pytest.approx(30.0)  # steady state T_amb + P / hA
