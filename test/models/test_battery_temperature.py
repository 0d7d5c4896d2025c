"""Battery maps with a temperature axis: the lookups interpolate linearly in temperature at the
pack temperature and reduce exactly to the one-temperature maps at the axis points."""

from __future__ import annotations

import numpy as np
import pytest

from dtwin_ros.models.battery import (
    BatteryParams,
    battery_step,
    ecm_parameters,
    open_circuit_voltage,
)

SOC = np.array([0.0, 0.5, 1.0])
OCV = {10.0: np.array([3.0, 3.7, 4.1]), 40.0: np.array([3.1, 3.8, 4.2])}
# per temperature: R_s, R_p, tau_p discharge, then charge (rows), over SOC (columns)
ECM = {10.0: np.array([[3e-3] * 3, [2e-3] * 3, [40.0] * 3, [2.5e-3] * 3, [1e-3] * 3, [8.0] * 3]),
       40.0: np.array([[1e-3] * 3, [1e-3] * 3, [30.0] * 3, [1.5e-3] * 3, [5e-4] * 3, [6.0] * 3])}


def one(temp: float) -> BatteryParams:
    return BatteryParams(30.0, SOC, OCV[temp], *ECM[temp])


def table(temp_c: float) -> BatteryParams:
    axis = np.array(sorted(OCV))
    return BatteryParams(30.0, SOC, OCV[10.0], *ECM[10.0], temp_c, axis,
                         np.array([OCV[t] for t in axis]), np.array([ECM[t] for t in axis]))


@pytest.mark.parametrize('temp', [10.0, 40.0])
def test_axis_points_equal_the_single_temperature_maps(temp: float) -> None:
    p, q = table(temp), one(temp)
    for soc in (0.0, 0.3, 0.77, 1.0):
        assert open_circuit_voltage(p, soc) == open_circuit_voltage(q, soc)
        for i_a in (20.0, -20.0, 0.0):
            assert ecm_parameters(p, soc, i_a) == ecm_parameters(q, soc, i_a)
    assert battery_step(p, 0.6, 0.01, 25.0, 0.1) == battery_step(q, 0.6, 0.01, 25.0, 0.1)


def test_linear_in_temperature_and_clamped() -> None:
    mid = table(25.0)
    assert open_circuit_voltage(mid, 0.5) == pytest.approx(3.75)
    assert ecm_parameters(mid, 0.5, 10.0) == pytest.approx((2e-3, 1.5e-3, 35.0))
    assert ecm_parameters(mid, 0.5, -10.0) == pytest.approx((2e-3, 7.5e-4, 7.0))
    r_s = [ecm_parameters(table(t), 0.5, 10.0)[0] for t in (0.0, 10.0, 20.0, 30.0, 40.0, 50.0)]
    assert r_s[0] == r_s[1] == 3e-3 and r_s[-1] == r_s[-2] == 1e-3  # held beyond the axis
    assert np.all(np.diff(r_s[1:-1]) < 0)


def test_default_is_one_temperature() -> None:
    p = one(10.0)
    assert p.temperature_axis_c.shape == (0,) and p.temperature_c == 25.0
