"""Where the fused engine's step time goes: each kernel timed alone on a recorded ride.

A fused run of the synthetic ride is recorded at every step; then each part of the step is run
alone in its own compiled loop over the same 1 kHz inputs (so it takes the branches the ride
takes): the battery step, the controller step and inside it the torque limiting, the current
references (MTPA tables / flux weakening), the inverter-efficiency map and the dq transforms,
the motor step, the recording of the channels and the energy terms. Prints ns per step per part
(process CPU time, min of --repeat), their sum and the whole fused loop; "rest" is the loop
itself (rider-rate work, float32 rounding, state plumbing). CPU time, as the machine is shared.

Run: .venv/bin/python benchmarks/profile_fused.py [--minutes 5] [--repeat 7]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dtwin_ros.engines.fused import _record, run_fused
from dtwin_ros.models import battery, controller, motor
from dtwin_ros.models.controller import ControllerInputs, ControllerState
from dtwin_ros.models.jit import njit
from dtwin_ros.models.motor import MotorInputs, MotorState
from dtwin_ros.models.recording import CH, ENERGY_KEYS, add_step_energy, battery_power_w
from dtwin_ros.models.transforms import abc_to_dq, dq_to_abc
from dtwin_ros.models.vehicle import NO_LOAD
from dtwin_ros.params import build_models, load_config, rates
from dtwin_ros.synthetic.demo_ride import synthetic_ride


@njit
def _phase_currents(mp, i_d, i_q, theta, out):
    for k in range(i_d.size):
        out[0, k], out[1, k], out[2, k] = motor.phase_currents(mp, i_d[k], i_q[k], theta[k])


@njit
def _battery(bp, current, dt_s):
    bs = battery.BatteryState(0.8, 0.0, 25.0)
    acc = 0.0
    for k in range(current.size):
        bs, v_t = battery.step(bp, bs, current[k], dt_s)
        acc += v_t
    return acc


@njit
def _controller(cp, v, i, soc, i_abc, theta, omega, tref, dt_s, v_out):
    cs = ControllerState(0.0, 0.0, 0.0, 0.0, 0.0, 25.0, 25.0)
    acc = 0.0
    for k in range(v.size):
        cs = ControllerState(cs.integ_d_as, cs.integ_q_as, cs.integ_ilim_nm, cs.integ_vlim_nm,
                             tref[k], cs.winding_temperature_c, cs.inverter_temperature_c)
        cs, co = controller.step(cp, cs, ControllerInputs(
            v[k], i[k], soc[k], i_abc[0, k], i_abc[1, k], i_abc[2, k], theta[k], omega[k], 0,
            True, 25.0), dt_s)
        v_out[0, k], v_out[1, k], v_out[2, k] = co.v_a_v, co.v_b_v, co.v_c_v
        acc += co.bus_current_a
    return acc


@njit
def _limit(cp, v, i, soc, tref, dt_s):
    a = b = acc = 0.0
    for k in range(v.size):
        t, a, b = controller.limit_torque(cp, tref[k], i[k], v[k], soc[k], a, b, dt_s)
        acc += t
    return acc


@njit
def _references(cp, tcmd, omega, v):
    acc = 0.0
    for k in range(v.size):
        i_d, i_q = controller.current_references(cp, tcmd[k], cp.pole_pairs * omega[k],
                                                 v[k] / controller.SQRT3)
        acc += i_d + i_q
    return acc


@njit
def _efficiency(cp, torque, omega):
    acc = 0.0
    for k in range(torque.size):
        acc += controller.inverter_efficiency(cp, torque[k], omega[k] * 30.0 / np.pi)
    return acc


@njit
def _transforms(cp, i_abc, theta):
    acc = 0.0
    for k in range(theta.size):
        i_d, i_q = abc_to_dq(i_abc[0, k], i_abc[1, k], i_abc[2, k], cp.pole_pairs * theta[k])
        a, b, c = dq_to_abc(i_d, i_q, cp.pole_pairs * theta[k])
        acc += a + b - c
    return acc


@njit
def _motor(mp, v_abc, load, dt_s):
    ms = MotorState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    acc = 0.0
    for k in range(load.size):
        ms = motor.with_load(ms, load[k], 0.0)
        ms, mo = motor.step(mp, ms, MotorInputs(v_abc[0, k], v_abc[1, k], v_abc[2, k],
                                                ms.theta_m_rad), dt_s)
        acc += mo.i_a_a
    return acc


@njit
def _recording(vp, ch, out):
    cs = ControllerState(0.0, 0.0, 0.0, 0.0, 0.0, 25.0, 25.0)
    for k in range(ch.shape[1]):
        ms = MotorState(ch[7, k], ch[8, k], ch[5, k], ch[10, k], 0.0, 0.0)
        mo = motor.MotorOutput(ch[6, k], 0.0, 0.0, 0.0)
        _record(out, k, ch[0, k], ch[1, k], ch[2, k], ch[4, k], vp, ms, mo, ch[11, k],
                ch[12, k], NO_LOAD, ch[14, k], ch[15, k], 25.0, cs, 1.0)


@njit
def _energy(mp, vp, ch, dt_s, energy):
    for k in range(1, ch.shape[1]):
        add_step_energy(energy, mp, vp, dt_s, battery_power_w(ch[1, k], ch[2, k]), ch[3, k],
                        ch[3, k], ch[7, k - 1], ch[8, k - 1], ch[5, k - 1], ch[5, k], ch[13, k],
                        1.0, 0.0, ch[6, k])


def best_ns(fn, n, repeat) -> float:
    fn()  # compile
    best = min(_timed(fn) for _ in range(repeat))
    return best / n * 1e9


def _timed(fn) -> float:
    """Process CPU time of fn(): other jobs holding the core do not count."""
    start = time.process_time()
    fn()
    return time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=5.0)
    parser.add_argument('--repeat', type=int, default=7)
    args = parser.parse_args()
    config = load_config()
    m = build_models(config)
    dt_s, spr = rates(config)
    drive = synthetic_ride(args.minutes * 60.0)
    run_fused(m, synthetic_ride(2.0), dt_s, spr)
    whole = min(_timed(lambda: run_fused(m, drive, dt_s, spr)) for _ in range(args.repeat))
    ch = np.ascontiguousarray(run_fused(m, drive, dt_s, spr).channels)
    n = ch.shape[1]
    v, i, soc, omega = ch[CH['battery_voltage_v']], ch[CH['battery_current_a']], ch[CH['soc']], \
        ch[CH['motor_speed_rad_s']]
    theta = ch[CH['distance_m']] * m.vehicle.sprocket_ratio / m.vehicle.wheel_radius_m
    tref, tcmd, torque = ch[CH['torque_ref_nm']], ch[CH['torque_cmd_nm']], ch[CH['motor_torque_nm']]
    i_abc = np.empty((3, n))
    _phase_currents(m.motor, ch[CH['i_d_a']], ch[CH['i_q_a']], theta, i_abc)
    v_abc = np.empty((3, n))
    out = np.empty_like(ch)
    energy = np.zeros(len(ENERGY_KEYS))
    cp = m.controller
    parts = {
        'battery.step (ECM maps, exp)': lambda: _battery(m.battery, i, dt_s),
        'controller.step (all)': lambda: _controller(cp, v, i, soc, i_abc, theta, omega, tref,
                                                     dt_s, v_abc),
        '  limit_torque (Alg. 3-4)': lambda: _limit(cp, v, i, soc, tref, dt_s),
        '  current_references (MTPA/FW)': lambda: _references(cp, tcmd, omega, v),
        '  inverter_efficiency (map)': lambda: _efficiency(cp, torque, omega),
        '  abc_to_dq + dq_to_abc': lambda: _transforms(cp, i_abc, theta),
        'motor.step': lambda: _motor(m.motor, v_abc, ch[CH['load_torque_nm']], dt_s),
        'recording (_record)': lambda: _recording(m.vehicle, ch, out),
        'energy (add_step_energy)': lambda: _energy(m.motor, m.vehicle, ch, dt_s, energy),
    }
    whole_ns = whole / (n - 1) * 1e9
    print(f'fused loop, {args.minutes:g}-minute synthetic ride: {whole_ns:.0f} ns/step '
          f'({(n - 1) / whole:,.0f} steps/s, min of {args.repeat})')
    total = 0.0
    for name, fn in parts.items():
        ns = best_ns(fn, n, args.repeat)
        if not name.startswith(' '):
            total += ns
        print(f'  {name:34s} {ns:6.0f} ns  {100 * ns / whole_ns:5.1f} %')
    print(f'  {"sum of the top-level parts":34s} {total:6.0f} ns  {100 * total / whole_ns:5.1f} %')
    print(f'  {"rest (loop, rider rate, f32)":34s} {whole_ns - total:6.0f} ns  '
          f'{100 * (whole_ns - total) / whole_ns:5.1f} %')


if __name__ == '__main__':
    main()
