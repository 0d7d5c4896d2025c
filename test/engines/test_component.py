"""Component runs (paper Table 11): one node alone against recorded neighbour signals."""

from __future__ import annotations

import numpy as np
import pytest

from dtwin_ros.engines.component import COMPONENTS, run_component
from dtwin_ros.errors import DtwinError
from dtwin_ros.models.battery import battery_step, terminal_voltage
from dtwin_ros.models.vehicle import road_load
from dtwin_ros.nodes.contract import f32
from dtwin_ros.params import build_models, load_config


def test_battery_alone_predicts_what_the_kernel_gives_from_the_measured_current() -> None:
    config = load_config()
    time_s = np.arange(0.0, 2.0005, 0.02)  # a 50 Hz log, as in the trip bags
    current_a = np.where(time_s < 1.0, 60.0, -20.0) + 5.0 * np.sin(7.0 * time_s)
    out = run_component('battery', config, {'current_a': current_a}, time_s, initial_soc=0.7)
    assert out['time_s'].size == 2001 and out['time_s'][-1] == pytest.approx(2.0)
    p = build_models(config).battery
    soc, v_p = 0.7, 0.0
    expected = [f32(terminal_voltage(p, soc, v_p, 0.0))]
    for k in range(1, 2001):  # the 50 Hz sample covering (t_k - dt, t_k], float32 on the wire
        held_a = f32(current_a[np.searchsorted(time_s, k * 0.001 - 1e-12, side='left')])
        v_t, soc, v_p = battery_step(p, soc, v_p, held_a, 0.001)
        expected.append(f32(v_t))
    assert np.array_equal(out['voltage_v'], np.array(expected))
    assert out['voltage_v'][900] < out['voltage_v'][0] < out['voltage_v'][1500]  # sag, regen
    assert out['soc'][-1] < 0.7


def test_vehicle_alone_predicts_load_torque_from_the_measured_speed() -> None:
    config = load_config()
    time_s = np.arange(0.0, 10.01, 0.5)
    speed_rad_s = np.linspace(0.0, 200.0, time_s.size)
    grade_rad = np.where(time_s >= 5.0, 0.05, 0.0)
    out = run_component('vehicle', config, {'motor_speed_rad_s': speed_rad_s,
                                            'grade_rad': grade_rad}, time_s)
    vp = build_models(config).vehicle
    assert out['load_torque_nm'].size == 11  # rider steps at 0, 1, ... 10 s
    for j, torque_nm in enumerate(out['load_torque_nm']):
        held = np.searchsorted(time_s, float(j) + 1e-12, side='right') - 1
        expected_nm = road_load(vp, speed_rad_s[held], grade_rad[held], 0.0)[0]
        assert torque_nm == expected_nm, j
    assert out['time_s'][1] == pytest.approx(1.001)  # stamped one step after its input
    assert out['load_torque_nm'][0] == 0.0 and out['load_torque_nm'][6] > out['load_torque_nm'][4]


def test_component_rejects_a_missing_signal() -> None:
    with pytest.raises(DtwinError, match="missing signal 'current_a'"):
        run_component('battery', None, {'voltage_v': np.ones(3)}, np.arange(3.0))
    with pytest.raises(DtwinError, match='unknown role'):
        run_component('motor', None, {}, np.arange(3.0))


def test_the_fused_loop_and_the_node_graph_agree() -> None:
    config = load_config()
    rng = np.random.default_rng(3)
    time_s = np.cumsum(rng.uniform(0.005, 0.2, 60))  # uneven, ~6 s
    current_a = 40.0 + 30.0 * rng.standard_normal(time_s.size)
    signals = {'current_a': current_a}
    fused = run_component('battery', config, signals, time_s, engine='fused', initial_soc=0.6)
    graph = run_component('battery', config, signals, time_s, initial_soc=0.6)
    assert graph['voltage_v'].size == fused['voltage_v'].size == int((time_s[-1] - time_s[0])
                                                                    / 0.001) + 1
    # the node graph carries V_t and SoC as float32: that is all that separates them
    assert np.array_equal(graph['voltage_v'], fused['voltage_v'].astype(np.float32))
    assert np.max(np.abs(graph['soc'] - fused['soc'])) < 1e-7
    assert np.allclose(graph['time_s'], fused['time_s'], rtol=0.0, atol=1e-9)
    speed = {'motor_speed_rad_s': np.linspace(0.0, 300.0, 60), 'grade_rad': 0.03 * np.ones(60)}
    fused = run_component('vehicle', config, speed, time_s, engine='fused')
    graph = run_component('vehicle', config, speed, time_s)
    for key in ('load_torque_nm', 'load_force_n'):
        assert np.array_equal(graph[key], fused[key].astype(np.float64)), key
    assert np.allclose(graph['time_s'], fused['time_s'], rtol=0.0, atol=1e-9)


def test_every_registered_component_names_its_signals() -> None:
    for role in COMPONENTS:
        with pytest.raises(DtwinError, match=f'component {role}: missing signal'):
            run_component(role, None, {}, np.arange(3.0), engine='fused')
