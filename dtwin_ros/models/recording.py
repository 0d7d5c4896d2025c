"""What every engine records, computed one way: the output channels, the float32 values messages
carry, and the energy terms.

Channels (CHANNELS, units in the names) are kept for steps 0, every, 2 every, ...; battery
voltage, current and SoC are the float32 values sensor_msgs/BatteryState carries.
Energy (ENERGY_KEYS, J), summed over steps k = 1..n, step k covering (t_{k-1}, t_k]:
  battery   V_t I of the pack, from the float32 values carried
  dc_bus    P_dc the controller draws;  ac: P_ac into the motor
  copper    3/2 R_s (i_d^2 + i_q^2) (eq. 39) with the motor's own R_s and currents at the step's
            start (the loss happens in the motor; rectangle rule over the step)
  friction  eq. 40 at the step's mean speed; road: tau_l times the mean speed
  slope     F_slope r_wheel / N_sprocket times the mean speed, while the load acts (eq. 42, 46)
  kinetic   1/2 J (omega_n^2 - omega_0^2)
  rolling   F_roll = C_rr m g cos(theta) (eq. 41) r_wheel / N_sprocket times the mean speed, while
            the load acts; cos(theta) from F_slope = m g sin(theta), so both engines need only the
            slope force they already pass (the aerodynamic work is road - slope - rolling, eq. 44)
  charged   -V_t I while the pack charges (I < 0): the terminal energy regeneration returns, >= 0
  brake     the friction brake's torque (motor.friction_brake_nm of the held demand, the speed
            at the step's start and the step's tau_e, as the motor step used it) times |mean
            speed|: heat in the brakes, >= 0 (ac - copper = friction + brake + road + kinetic)
Mean speed: (omega[k-1] + omega[k]) / 2, as the semi-implicit speed update implies.
With a current loop faster than the fast rate, the drive terms (all but battery and charged) are
summed over its sub-steps (models/current_loop.py).
"""

from __future__ import annotations

import numpy as np

from dtwin_ros.models.jit import njit
from dtwin_ros.models.motor import MotorParams, copper_loss_w, friction_brake_nm
from dtwin_ros.models.vehicle import VehicleParams

# Output channels recorded by every engine, in this order (units in the names).
CHANNELS = (
    'time_s',
    'battery_voltage_v',
    'battery_current_a',  # paper sign: + = discharge
    'battery_power_w',  # V_t * I, + = discharge
    'soc',
    'motor_speed_rad_s',
    'motor_torque_nm',  # electromagnetic torque tau_e
    'i_d_a',
    'i_q_a',
    'vehicle_speed_mps',
    'distance_m',
    'torque_ref_nm',  # Algorithm 1 output
    'torque_cmd_nm',  # after battery limiting (Algorithms 3-4)
    'load_torque_nm',
    'throttle',  # rider input in force (0-1)
    'brake',  # rider's brake demand 0-1 (> 0: the lever is pressed; a bag: 0 or 1)
    'battery_temperature_c',  # pack temperature as BatteryState.temperature carries it (float32)
    'winding_temperature_c',  # the controller's winding temperature (thermal observer)
    'inverter_temperature_c',
    'torque_derate',  # thermal derating factor on |tau*|, 0-1 (1 = none)
)
CH = {name: i for i, name in enumerate(CHANNELS)}
# Channels held between their updates (rider rate); the others change every fast step.
HELD = ('torque_ref_nm', 'torque_cmd_nm', 'load_torque_nm', 'throttle', 'brake')

# Row of each channel, as the kernels below write them.
_TIME_S = CH['time_s']
_BATTERY_VOLTAGE_V = CH['battery_voltage_v']
_BATTERY_CURRENT_A = CH['battery_current_a']
_BATTERY_POWER_W = CH['battery_power_w']
_SOC = CH['soc']
_MOTOR_SPEED_RAD_S = CH['motor_speed_rad_s']
_MOTOR_TORQUE_NM = CH['motor_torque_nm']
_I_D_A = CH['i_d_a']
_I_Q_A = CH['i_q_a']
_VEHICLE_SPEED_MPS = CH['vehicle_speed_mps']
_DISTANCE_M = CH['distance_m']
_TORQUE_REF_NM = CH['torque_ref_nm']
_TORQUE_CMD_NM = CH['torque_cmd_nm']
_LOAD_TORQUE_NM = CH['load_torque_nm']
_THROTTLE = CH['throttle']
_BRAKE = CH['brake']
_BATTERY_TEMPERATURE_C = CH['battery_temperature_c']
_WINDING_TEMPERATURE_C = CH['winding_temperature_c']
_INVERTER_TEMPERATURE_C = CH['inverter_temperature_c']
_TORQUE_DERATE = CH['torque_derate']

ENERGY_KEYS = ('battery', 'dc_bus', 'ac', 'copper', 'friction', 'road', 'slope', 'kinetic',
               'rolling', 'charged', 'brake')


@njit
def f32(x: float) -> float:
    """Round to float32 (a message field) and back to float64 for the arithmetic after it."""
    return np.float64(np.float32(x))


@njit
def battery_power_w(voltage_v: float, current_a: float) -> float:
    """V_t * I of the float32 values a BatteryState carries."""
    return f32(voltage_v) * f32(current_a)


@njit
def record_battery(out: np.ndarray, col: int, t_s: float, voltage_v: float, current_a: float,
                   soc: float) -> None:
    """Time and the pack's channels (voltage, current, SoC as carried) of one kept step."""
    out[_TIME_S, col] = t_s
    out[_BATTERY_VOLTAGE_V, col] = voltage_v
    out[_BATTERY_CURRENT_A, col] = current_a
    out[_BATTERY_POWER_W, col] = battery_power_w(voltage_v, current_a)
    out[_SOC, col] = soc


@njit
def record_battery_temperature(out: np.ndarray, col: int, temperature_c: float) -> None:
    """The pack temperature of one kept step, as carried (float32)."""
    out[_BATTERY_TEMPERATURE_C, col] = f32(temperature_c)


@njit
def record_thermal(out: np.ndarray, col: int, winding_c: float, inverter_c: float,
                   derate: float) -> None:
    """The controller's winding and inverter temperatures and its derating of one kept step."""
    out[_WINDING_TEMPERATURE_C, col] = winding_c
    out[_INVERTER_TEMPERATURE_C, col] = inverter_c
    out[_TORQUE_DERATE, col] = derate


@njit
def record_motor(out: np.ndarray, col: int, r_over_n_m: float, theta_m_rad: float,
                 omega_m_rad_s: float, torque_e_nm: float) -> None:
    """The shaft's channels and the bike speed and distance they imply (eq. 45);
    r_over_n_m = r_wheel / N_sprocket."""
    out[_MOTOR_SPEED_RAD_S, col] = omega_m_rad_s
    out[_MOTOR_TORQUE_NM, col] = torque_e_nm
    out[_VEHICLE_SPEED_MPS, col] = r_over_n_m * omega_m_rad_s
    out[_DISTANCE_M, col] = r_over_n_m * theta_m_rad


@njit
def record_currents(out: np.ndarray, col: int, i_d_a: float, i_q_a: float) -> None:
    out[_I_D_A, col] = i_d_a
    out[_I_Q_A, col] = i_q_a


@njit
def record_torques(out: np.ndarray, col: int, torque_ref_nm: float,
                   torque_cmd_nm: float) -> None:
    out[_TORQUE_REF_NM, col] = torque_ref_nm
    out[_TORQUE_CMD_NM, col] = torque_cmd_nm


@njit
def record_held(out: np.ndarray, col: int, load_torque_nm: float, throttle: float,
                brake: float) -> None:
    out[_LOAD_TORQUE_NM, col] = load_torque_nm
    out[_THROTTLE, col] = throttle
    out[_BRAKE, col] = brake


@njit
def add_step_energy(e: np.ndarray, mp: MotorParams, vp: VehicleParams, dt_s: float,
                    battery_w: float, dc_w: float, ac_w: float, i_d_a: float, i_q_a: float,
                    omega_prev: float, omega: float, load_torque_nm: float,
                    slope_force_n: float, brake_demand_nm: float, torque_e_nm: float) -> None:
    """Add step k's energy terms to `e` (ENERGY_KEYS order). i_d_a, i_q_a: the motor's currents
    at the step's start; omega_prev, omega: its speed at the start and the end; torque_e_nm:
    its torque of step k."""
    add_battery_energy(e, dt_s, battery_w)
    add_drive_energy(e, mp, vp, dt_s, dc_w, ac_w, i_d_a, i_q_a, omega_prev, omega,
                     load_torque_nm, slope_force_n, brake_demand_nm, torque_e_nm)


@njit
def add_battery_energy(e: np.ndarray, dt_s: float, battery_w: float) -> None:
    """The pack's terms (battery, charged) of a step."""
    e[0] += battery_w * dt_s
    if battery_w < 0.0:
        e[9] -= battery_w * dt_s


@njit
def add_drive_energy(e: np.ndarray, mp: MotorParams, vp: VehicleParams, dt_s: float,
                     dc_w: float, ac_w: float, i_d_a: float, i_q_a: float, omega_prev: float,
                     omega: float, load_torque_nm: float, slope_force_n: float,
                     brake_demand_nm: float, torque_e_nm: float) -> None:
    """The controller's, motor's, brake's and road's terms of a step (or of a current-loop
    sub-step)."""
    omega_avg = 0.5 * (omega_prev + omega)
    e[1] += dc_w * dt_s
    e[2] += ac_w * dt_s
    e[3] += copper_loss_w(mp, i_d_a, i_q_a) * dt_s
    if omega_prev != 0.0 or omega != 0.0:
        e[4] += (mp.coulomb_friction_nm * abs(omega_avg)
                 + mp.viscous_friction_nms * omega_avg * omega_avg) * dt_s
        e[10] += (friction_brake_nm(brake_demand_nm, omega_prev, torque_e_nm) * abs(omega_avg)
                  * dt_s)
    e[5] += load_torque_nm * omega_avg * dt_s
    if load_torque_nm != 0.0:
        e[6] += slope_force_n * vp.wheel_radius_m / vp.sprocket_ratio * omega_avg * dt_s
        e[8] += rolling_force_n(vp, slope_force_n) * vp.wheel_radius_m / vp.sprocket_ratio \
            * omega_avg * dt_s


@njit
def rolling_force_n(vp: VehicleParams, slope_force_n: float) -> float:
    """F_roll = C_rr m g cos(theta) (eq. 41), cos(theta) from F_slope = m g sin(theta)."""
    weight_n = vp.mass_kg * vp.gravity_mps2
    sin_grade = slope_force_n / weight_n
    return vp.rolling_resistance_coefficient * weight_n * np.sqrt(1.0 - sin_grade ** 2)


@njit
def add_interval_energy(e: np.ndarray, vp: VehicleParams, battery_j: float, charged_j: float,
                        dc_j: float, ac_j: float, copper_j: float, friction_j: float,
                        turned_rad: float, load_torque_nm: float, slope_force_n: float,
                        brake_j: float) -> None:
    """Add an interval's energy terms to `e` (ENERGY_KEYS order) from their integrals over it
    (an engine that integrates a step in closed form): battery_j = integral of V_t I,
    charged_j of -V_t I while I < 0, turned_rad the shaft's angle over the interval, with the
    load torque and slope force held over it (road = tau_l * angle, slope and rolling the same
    way while the load acts, as add_step_energy; brake_j the friction brake's heat)."""
    e[0] += battery_j
    e[9] += charged_j
    e[1] += dc_j
    e[2] += ac_j
    e[3] += copper_j
    e[4] += friction_j
    e[10] += brake_j
    e[5] += load_torque_nm * turned_rad
    if load_torque_nm != 0.0:
        r_over_n_m = vp.wheel_radius_m / vp.sprocket_ratio
        e[6] += slope_force_n * r_over_n_m * turned_rad
        e[8] += rolling_force_n(vp, slope_force_n) * r_over_n_m * turned_rad


# Columns of a batch of steps for add_energy_steps (one row a step, in step order).
STEP_TERMS = ('battery_w', 'dc_w', 'ac_w', 'i_d_a', 'i_q_a', 'omega_prev', 'omega',
              'load_torque_nm', 'slope_force_n', 'brake_demand_nm', 'torque_e_nm')


@njit
def add_energy_steps(e: np.ndarray, mp: MotorParams, vp: VehicleParams, dt_s: float,
                     steps: np.ndarray, n: int) -> None:
    """add_step_energy over the first n rows of `steps` (columns STEP_TERMS), in order: one call
    for a batch, so a caller outside numba pays the call once, not once a step."""
    for r in range(n):
        s = steps[r]
        add_step_energy(e, mp, vp, dt_s, s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8],
                        s[9], s[10])


@njit
def set_kinetic_energy(e: np.ndarray, mp: MotorParams, omega0: float, omega: float) -> None:
    """The kinetic term: the change from the initial speed to the present one."""
    e[7] = 0.5 * mp.inertia_kgm2 * (omega * omega - omega0 * omega0)
