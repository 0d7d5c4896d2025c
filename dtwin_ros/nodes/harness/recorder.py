"""Recorder: subscribes to the predicted topics and fills the engines' output channels and energy
totals with the fused engine's own kernels (models/recording.py).

Every `record_every`-th step is kept (the initial state first). Held quantities (tau_l, rider
input) are filled from their latest stamp <= the recorded step at the end; while the run goes,
`out` holds each one over the rider period after its stamp (NaN beyond: not known yet), so a
live reader (the dashboard) serves them as they arrive. Energy (J) is
accumulated in step order from the values the fused engine uses: the pack's V_t I as carried,
the controller's P_dc and P_ac (/controller/power), and the motor's speed and dq currents.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.context import Context
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import BatteryState, JointState, Joy

from dtwin_ros.errors import DtwinError
from dtwin_ros.models.motor import MotorParams
from dtwin_ros.models.recording import (
    CH,
    CHANNELS,
    ENERGY_KEYS,
    HELD,
    STEP_TERMS,
    add_energy_steps,
    battery_power_w,
    record_battery,
    record_battery_temperature,
    record_currents,
    record_motor,
    record_thermal,
    record_torques,
    set_kinetic_energy,
)
from dtwin_ros.models.vehicle import VehicleParams, road_load
from dtwin_ros.nodes.contract import (
    STREAM_QOS,
    Topic,
    parse_battery_state,
    parse_battery_temperature_c,
    parse_joint_state,
    parse_joy,
    parse_load,
    parse_vector,
    raw_stamp_ns,
    stamp_ns,
    step_ns,
)
from dtwin_ros.nodes.twin.base import RunOptions

ENERGY_BATCH = 1024  # steps handed to the energy kernel at once
ARRIVING = ('load_torque_nm', 'throttle', 'brake')  # held from messages at rider steps


class Recorder(Node):
    ROLE = 'recorder'

    def __init__(self, motor: MotorParams, vehicle: VehicleParams, options: RunOptions, *,
                 record_every: int = 1, context: Context | None = None,
                 node_name: str = 'recorder') -> None:
        super().__init__(node_name, context=context)
        if options.n_steps < 1:
            raise DtwinError('recorder: needs the number of steps of the run')
        self.options = options
        self.mp = motor
        self.vp = vehicle
        self.r_over_n_m = vehicle.wheel_radius_m / vehicle.sprocket_ratio
        self.dt_ns = step_ns(options.dt_s)
        self.dt_s = options.dt_s
        self.spr = options.steps_per_rider
        self.n = options.n_steps
        self.every = int(record_every)
        self.out = np.full((len(CHANNELS), self.n // self.every + 1), np.nan)
        for name in HELD:
            if name in CH and name not in ARRIVING:
                self.out[CH[name]] = 0.0
        self.loads: list[tuple[int, float, float, float]] = []  # (step, tau_l, F_slope, demand)
        self.riders: list[tuple[int, float, float]] = []  # (first step it applies, thr, brake)
        self.grades: dict[int, float] = {}
        self.energy = np.zeros(len(ENERGY_KEYS))
        self._steps = np.empty((ENERGY_BATCH, len(STEP_TERMS)))  # drained, not yet added
        self._batched = 0
        self._pending: dict[int, list[Any]] = {}
        self._energy_step = 1
        self._load_idx = 0
        self._omega_prev = math.nan
        self.omega0 = math.nan
        self.last: dict[str, int] = {}
        self.duplicates = 0
        self.out_of_order = 0
        self.done = Future()
        self._t_first_s = math.nan
        self._t_last_s = math.nan
        self.complete = {Topic.BATTERY: False, Topic.JOINT: False, Topic.DQ: False,
                         Topic.TORQUE: False, Topic.POWER: False}
        # /controller/thermal joins once its step 0 arrived (the twin's controller publishes it at
        # the start): a replacement controller without it leaves those channels NaN
        self._subs: dict[str, tuple[Any, Any]] = {}  # topic: (subscription, callback)
        for topic, msg_type, callback, raw in (
                (Topic.BATTERY, BatteryState, self._on_battery, True),
                (Topic.JOINT, JointState, self._on_joint, True),
                (Topic.DQ, Vector3Stamped, self._on_dq, True),
                (Topic.TORQUE, Vector3Stamped, self._on_torque, True),
                (Topic.POWER, Vector3Stamped, self._on_power, True),
                (Topic.THERMAL, Vector3Stamped, self._on_thermal, True),
                (Topic.LOAD, WrenchStamped, self._on_load, False),
                (Topic.RIDER, Joy, self._on_rider, False),
                (Topic.GRADE, Vector3Stamped, self._on_grade, False)):
            sub = self.create_subscription(msg_type, topic, callback, STREAM_QOS, raw=raw)
            self._subs[topic] = (sub, callback)

    def local_callback(self, topic: str) -> Callable[[Any], None]:
        """Real time: `topic` is handed over in-process (nodes/twin/realtime.py); drop its DDS
        subscription and return the callback to hand it to."""
        sub, callback = self._subs[topic]
        if sub is not None:
            self.destroy_subscription(sub)
            self._subs[topic] = (None, callback)
        return callback

    @property
    def finished(self) -> bool:
        if self.options.realtime:  # steps may be missing: energy is best effort there
            return all(self.complete.values())
        return all(self.complete.values()) and self._energy_step > self.n

    def _step_of(self, topic: str, msg: Any) -> int:
        """The message's step, or -1 for a duplicate / stale one (counted, not used)."""
        t_ns = raw_stamp_ns(msg) if isinstance(msg, bytes) else stamp_ns(msg.header.stamp)
        k = t_ns // self.dt_ns
        last = self.last.get(topic, -1)
        if k <= last:
            if k == last:
                self.duplicates += 1
            else:
                self.out_of_order += 1
            return -1
        self.last[topic] = k
        if self._t_first_s != self._t_first_s:
            self._t_first_s = time.monotonic()
        if k >= self.n and topic in self.complete:
            self.complete[topic] = True
            self._check_done()
        return k if k <= self.n else -1

    def _check_done(self) -> None:
        if not self.done.done() and self.finished:
            self._t_last_s = time.monotonic()
            self.done.set_result(True)

    def progress(self) -> int:
        """The last step every fast topic has reached."""
        return min(self.last.get(topic, -1) for topic in self.complete)

    def start_clock_at_s(self, t_s: float) -> None:
        """Real time: count wall_s from step 0's time (time.monotonic seconds)."""
        self._t_first_s = float(t_s)

    def wall_s(self) -> float:
        """Wall time from the first message to the last (or to now)."""
        end = self._t_last_s if self._t_last_s == self._t_last_s else time.monotonic()
        return end - self._t_first_s if self._t_first_s == self._t_first_s else 0.0

    def counters(self) -> dict[str, int]:
        return {'steps': max(self.progress(), 0), 'duplicates': self.duplicates,
                'out_of_order': self.out_of_order}

    def _on_battery(self, msg: bytes) -> None:
        k = self._step_of(Topic.BATTERY, msg)
        if k < 0:
            return
        v, i, soc = parse_battery_state(msg)
        if k % self.every == 0:
            record_battery(self.out, k // self.every, k * self.dt_s, v, i, soc)
            record_battery_temperature(self.out, k // self.every, parse_battery_temperature_c(msg))
        if k:
            self._part(k, 0, battery_power_w(v, i))

    def _on_joint(self, msg: bytes) -> None:
        k = self._step_of(Topic.JOINT, msg)
        if k < 0:
            return
        theta, omega, tau_e = parse_joint_state(msg)
        if k % self.every == 0:
            record_motor(self.out, k // self.every, self.r_over_n_m, theta, omega, tau_e)
        if k == 0:
            self.omega0 = self._omega_prev = omega
            self._drain()
        else:
            self._part(k, 2, (omega, tau_e))

    def _on_dq(self, msg: bytes) -> None:
        k = self._step_of(Topic.DQ, msg)
        if k < 0:
            return
        i_d, i_q, _ = parse_vector(msg)
        if k % self.every == 0:
            record_currents(self.out, k // self.every, i_d, i_q)
        if k < self.n:  # the currents at the start of step k + 1 (its copper loss)
            self._part(k + 1, 3, (i_d, i_q))

    def _on_torque(self, msg: bytes) -> None:
        k = self._step_of(Topic.TORQUE, msg)
        if k >= 0 and k % self.every == 0:
            tau_ref, tau_cmd, _ = parse_vector(msg)
            record_torques(self.out, k // self.every, tau_ref, tau_cmd)

    def _on_thermal(self, msg: bytes) -> None:
        self.complete.setdefault(Topic.THERMAL, False)
        k = self._step_of(Topic.THERMAL, msg)
        if k >= 0 and k % self.every == 0:
            record_thermal(self.out, k // self.every, *parse_vector(msg))

    def _on_power(self, msg: bytes) -> None:
        k = self._step_of(Topic.POWER, msg)
        if k > 0:
            self._part(k, 1, parse_vector(msg))

    def _on_load(self, msg: WrenchStamped) -> None:
        k = self._step_of(Topic.LOAD, msg)
        if k < 0:
            return
        # the grade the vehicle used: stamped k-1 in lockstep, the latest before it in real time
        older = [step for step in self.grades if step <= k - 1]
        if not older and not self.options.realtime:
            raise DtwinError(f'recorder: {Topic.LOAD} for step {k} before any {Topic.GRADE}')
        grade = self.grades[max(older)] if older else 0.0  # real time: the vehicle had none
        for step in older:
            if step < max(older):
                del self.grades[step]
        f_slope = road_load(self.vp, 0.0, grade, 0.0)[3]  # as the vehicle computed it
        load_nm, brake_nm = parse_load(msg)
        self._hold('load_torque_nm', k, load_nm, not self.loads)
        self.loads.append((k, load_nm, f_slope, brake_nm))
        self._drain()

    def _on_rider(self, msg: Joy) -> None:
        k = self._step_of(Topic.RIDER, msg)
        if k >= 0:
            throttle, brake = parse_joy(msg)
            self._hold('throttle', k + 1, throttle, not self.riders)
            self._hold('brake', k + 1, brake, not self.riders)
            self.riders.append((k + 1, throttle, brake))

    def _on_grade(self, msg: Vector3Stamped) -> None:
        k = self._step_of(Topic.GRADE, msg)
        if k >= 0:
            self.grades[k] = msg.vector.x

    def _hold(self, name: str, k: int, value: float, first: bool) -> None:
        """Live view of a held channel: `value` over the records of steps [k, k + one rider
        period), 0 before the first value (as _fill_held); channels() refills the whole row."""
        if name not in CH:
            return
        row = self.out[CH[name]]
        start = -(-k // self.every)
        if first:
            row[:start] = 0.0
        row[start:-(-(k + self.spr) // self.every)] = value

    # ---- energy, in step order --------------------------------------------------------------

    def _part(self, k: int, slot: int, value: Any) -> None:
        entry = self._pending.get(k)
        if entry is None:
            entry = self._pending[k] = [None, None, None, None]
        entry[slot] = value
        if k == self._energy_step:
            self._drain()

    def _drain(self) -> None:
        if self._omega_prev != self._omega_prev:  # NaN: step 0 not seen yet
            return
        while True:
            k = self._energy_step
            entry = self._pending.get(k)
            if entry is None or None in entry:
                return
            if not self.loads or self.loads[-1][0] < k - (k - 1) % self.spr:
                return  # this rider step's load has not arrived yet
            tau_l, f_slope, brake_nm = self._load_at(k)
            del self._pending[k]
            battery_w, (dc_w, ac_w, _), (omega, tau_e), (i_d, i_q) = entry
            self._steps[self._batched] = (battery_w, dc_w, ac_w, i_d, i_q, self._omega_prev,
                                          omega, tau_l, f_slope, brake_nm, tau_e)
            self._batched += 1
            if self._batched == ENERGY_BATCH:
                self._add_energy()
            self._omega_prev = omega
            self._energy_step = k + 1
            if k == self.n:
                self._check_done()

    def _add_energy(self) -> None:
        add_energy_steps(self.energy, self.mp, self.vp, self.dt_s, self._steps, self._batched)
        self._batched = 0

    def _load_at(self, k: int) -> tuple[float, float, float]:
        """(tau_l, F_slope, brake demand) in force at step k (the last load stamped <= k)."""
        loads = self.loads
        i = self._load_idx
        while i + 1 < len(loads) and loads[i + 1][0] <= k:
            i += 1
        self._load_idx = i
        if loads[i][0] > k:
            return 0.0, 0.0, 0.0
        return loads[i][1], loads[i][2], loads[i][3]

    # ---- result -----------------------------------------------------------------------------

    def channels(self, partial: bool = False) -> np.ndarray:
        """The recorded channels; raises DtwinError naming the first channel with a gap."""
        out = self.out.copy()
        steps = np.arange(out.shape[1]) * self.every
        self._fill_held(out, steps, self.loads, 'load_torque_nm', 1)
        if 'throttle' in CH:
            self._fill_held(out, steps, self.riders, 'throttle', 1)
            self._fill_held(out, steps, self.riders, 'brake', 2)
        for name in ARRIVING:  # none arrived: 0, as _fill_held holds before the first value
            if name in CH:
                out[CH[name], np.isnan(out[CH[name]])] = 0.0
        if self.options.realtime:  # zero-order hold over steps a node did not publish
            for row in out:
                valid = ~np.isnan(row)
                idx = np.where(valid, np.arange(row.size), 0)
                np.maximum.accumulate(idx, out=idx)
                row[:] = np.where(valid[idx], row[idx], 0.0)
        gaps = np.isnan(out)
        if 'battery_temperature_c' in CH:  # NaN = not measured (an external pack's BMS); a
            gaps[CH['battery_temperature_c']] = False  # missing message shows in its voltage
        if partial:
            filled = ~gaps.any(axis=0)
            n = int(np.argmin(filled)) if not filled.all() else out.shape[1]
            return out[:, :n]
        if gaps.any():
            row, col = np.argwhere(gaps)[0]
            raise DtwinError(f'recorder: no value of {CHANNELS[row]} for step '
                             f'{col * self.every}')
        return out

    @staticmethod
    def _fill_held(out: np.ndarray, steps: np.ndarray, history: list[tuple], name: str,
                   field: int) -> None:
        if name not in CH or not history:
            return
        first = np.array([h[0] for h in history])
        values = np.array([h[field] for h in history])
        idx = np.searchsorted(first, steps, side='right') - 1
        out[CH[name]] = np.where(idx >= 0, values[np.maximum(idx, 0)], 0.0)

    def energy_j(self) -> dict[str, float]:
        self._add_energy()
        e = self.energy.copy()
        set_kinetic_energy(e, self.mp, self.omega0, self._omega_prev)
        return dict(zip(ENERGY_KEYS, e.tolist(), strict=True))
