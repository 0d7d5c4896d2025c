"""The battery alone on a measured current: the analytic Thevenin response (eq. 1, 30, 47), the
explicit current-hold rules, the incremental BatteryAlone and the initial SoC from rest."""

from __future__ import annotations

import numpy as np
import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import BatteryParams, battery_step, terminal_voltage
from dtwin_ros.models.battery_alone import (
    HOLD_FORWARD,
    BatteryAlone,
    rest_soc,
    run_on_current,
    soc_matching_voltage,
)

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
    out = run_on_current(flat_cell(), time_s, current_a, 0.9, dt_s=0.001,
                         record_steps=np.round(time_s / 0.001).astype(np.int64))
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


def test_the_forward_hold_draws_the_sample_in_force_at_the_step_start() -> None:
    # the same log, the other rule: the 20 A logged at 0 s .. 59 s holds until 60 s
    time_s = np.arange(0.0, 121.0, 1.0)
    current_a = np.where(time_s < 60.0, 20.0, 0.0)
    out = run_on_current(flat_cell(), time_s, current_a, 0.9, dt_s=0.001, hold=HOLD_FORWARD,
                         record_steps=np.round(time_s / 0.001).astype(np.int64))
    assert out.soc_end == pytest.approx(0.9 - 20.0 * 60.0 / (3600.0 * CAP_AH), abs=1e-9)
    on_s = np.minimum(time_s, 60.0)
    v_p = R_P * 20.0 * (1.0 - np.exp(-on_s / TAU_S))
    v_p = np.where(time_s <= 60.0, v_p, v_p * np.exp(-(time_s - on_s) / TAU_S))
    soc = 0.9 - 20.0 * on_s / (3600.0 * CAP_AH)
    expected = 3.0 + 1.2 * soc - np.where((time_s > 0) & (time_s <= 60.0), 20.0 * R_S, 0.0) - v_p
    assert np.max(np.abs(out.voltage_v - expected)) < 1e-9


def test_on_the_stamps_one_step_per_sample_is_exact_for_uneven_steps() -> None:
    p = flat_cell()
    time_s = np.array([0.0, 0.5, 2.0, 2.1, 7.0])
    current_a = np.array([5.0, 10.0, -4.0, 30.0, 0.0])
    out = run_on_current(p, time_s, current_a, 0.5, initial_current_a=5.0)
    soc, v_p = 0.5, 0.0
    expected = [terminal_voltage(p, soc, v_p, 5.0)]
    for i in range(1, time_s.size):  # sample i covers (t[i-1], t[i]]
        v_t, soc, v_p = battery_step(p, soc, v_p, current_a[i], time_s[i] - time_s[i - 1])
        expected.append(v_t)
    assert np.array_equal(out.voltage_v, np.array(expected)) and out.steps == 4


def test_batteryalone_in_batches_is_the_loop_from_the_measured_voltage() -> None:
    p = flat_cell()
    rng = np.random.default_rng(1)
    time_s = np.cumsum(rng.uniform(0.01, 0.5, 40))
    current_a = 30.0 * rng.standard_normal(40)
    v0 = 3.7
    alone = BatteryAlone(p)
    parts = [alone.step(time_s[a:b], current_a[a:b], np.full(b - a, v0))
             for a, b in ((0, 1), (1, 17), (17, 17), (17, 40))]
    v = np.concatenate([q[0] for q in parts])
    soc0 = soc_matching_voltage(p, v0, current_a[0])
    assert v[0] == pytest.approx(v0, abs=1e-12)  # starts at the measured voltage
    whole = run_on_current(p, time_s, current_a, soc0, current_a[0] * R_P,
                           initial_current_a=current_a[0])
    assert np.array_equal(v, whole.voltage_v)


def test_bad_input_is_named() -> None:
    with pytest.raises(DtwinError, match='hold'):
        run_on_current(flat_cell(), np.arange(3.0), np.zeros(3), 0.5, hold='sideways')
    with pytest.raises(DtwinError, match='ascending'):
        run_on_current(flat_cell(), np.array([0.0, 1.0, 1.0]), np.zeros(3), 0.5)
    with pytest.raises(DtwinError, match='finite'):
        run_on_current(flat_cell(), np.arange(3.0), np.array([0.0, np.nan, 1.0]), 0.5)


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
