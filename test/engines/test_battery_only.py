"""Fused battery-only loop: the analytic Thevenin response (eq. 1, 30, 47) and the node graph."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dtwin_ros.engines.battery_only import rest_soc, run_battery_only
from dtwin_ros.engines.component import run_component
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import BatteryParams
from dtwin_ros.params import build_models, load_config

R_S, R_P, TAU_S, CAP_AH = 0.002, 0.003, 12.0, 10.0


def flat_cell() -> BatteryParams:
    """Linear OCV 3.0 V + 1.2 V x SoC, constant R_s, R_p, tau_p both ways."""
    soc = np.array([0.0, 0.5, 1.0])
    const = np.full(3, 1.0)
    return BatteryParams(CAP_AH, soc, 3.0 + 1.2 * soc, R_S * const, R_P * const,
                         TAU_S * const, R_S * const, R_P * const, TAU_S * const)


def test_constant_current_from_rest_follows_the_analytic_response() -> None:
    # uneven log: 0.1 s then 1 s samples; 20 A discharge from t = 0 to 60 s, then rest
    time_s = np.concatenate([np.arange(0.0, 10.0, 0.1), np.arange(10.0, 120.5, 1.0)])
    current_a = np.where(time_s < 60.0, 20.0, 0.0)
    out = run_battery_only(flat_cell(), time_s, current_a, 0.001, 0.9)
    assert out.steps == 120_000 and out.time_s[-1] == pytest.approx(120.0)
    # step k (ending t_k) draws the first sample at or after t_k (sample i is the current over
    # (t[i-1], t[i]], as cyclers log): the 20 A logged at 59 s covers (58, 59], the 0 A logged
    # at 60 s already covers (59, 60]
    on_s = np.minimum(time_s, 59.0)
    soc = 0.9 - 20.0 * on_s / (3600.0 * CAP_AH)
    v_p = R_P * 20.0 * (1.0 - np.exp(-on_s / TAU_S))
    v_p = np.where(time_s < 60.0, v_p, v_p * np.exp(-(time_s - on_s) / TAU_S))
    expected = 3.0 + 1.2 * soc - np.where(time_s < 60.0, 20.0 * R_S, 0.0) - v_p
    expected[0] = 3.0 + 1.2 * 0.9  # step 0: the rested cell
    assert np.max(np.abs(out.voltage_v - expected)) < 1e-9
    assert out.soc_end == pytest.approx(0.9 - 20.0 * 59.0 / (3600.0 * CAP_AH), abs=1e-9)


def test_the_fused_loop_and_the_node_graph_agree() -> None:
    config = load_config()
    rng = np.random.default_rng(3)
    time_s = np.cumsum(rng.uniform(0.005, 0.2, 60))  # uneven, ~6 s
    current_a = 40.0 + 30.0 * rng.standard_normal(time_s.size)
    p = build_models(config).battery
    fused = run_battery_only(p, time_s, current_a, 0.001, 0.6,
                             record_steps=np.arange(0, int((time_s[-1] - time_s[0]) / 0.001)
                                                    + 1))
    graph = run_component('battery', config, {'current_a': current_a}, time_s, initial_soc=0.6)
    assert graph['voltage_v'].size == fused.voltage_v.size == fused.steps + 1
    # the node graph carries V_t and SoC as float32: that is all that separates them
    assert np.array_equal(graph['voltage_v'], fused.voltage_v.astype(np.float32))
    assert np.max(np.abs(graph['soc'] - fused.soc)) < 1e-7
    assert math.isclose(graph['soc'][-1], fused.soc_end, abs_tol=1e-7)


def test_initial_soc_from_the_rest_the_log_starts_with() -> None:
    p = flat_cell()
    time_s = np.arange(0.0, 10.0)
    current_a = np.where(time_s < 5.0, 0.0, 10.0)
    voltage_v = np.where(time_s < 5.0, 3.0 + 1.2 * 0.75, 3.8)
    soc, v_rest, t_rest = rest_soc(p, time_s, current_a, voltage_v, 0.1)
    assert soc == pytest.approx(0.75) and v_rest == pytest.approx(3.9) and t_rest == 4.0
    with pytest.raises(DtwinError, match='--initial-soc is needed: the log does not start'):
        rest_soc(p, time_s, current_a[::-1].copy(), voltage_v, 0.1)
    with pytest.raises(DtwinError, match='outside the OCV map'):
        rest_soc(p, time_s, current_a, voltage_v + 1.0, 0.1)
