# Signal map: a generic BMS and motor controller on the bus -> the twin (docs/HARDWARE.md).
# Use: dtwin bridge can --dbc config/can/generic.dbc --signals config/can/generic_signals.yaml ...
#
# frames.<DBC message>:
#   direction: read (bus -> twin topic) | write (twin topic -> bus)
#   period_s:  the period the sender keeps; the watchdog fires after period_s x watchdog_factor
#   signals.<DBC signal>:
#     topic, field: the twin quantity it gives (hardware/can_map.py TOPIC_FIELDS; units in names)
#     scale, sign:  field = sign * scale * (the DBC's physical value); defaults 1, 1
#     min, max:     limits in field units on top of the DBC's own [min|max]; a value outside
#                   either is flagged on /diagnostics and not passed on
#
# Sign convention (said once): every current field is in the paper's sign, + = discharging the
# pack (motoring); the bridge turns it into the ROS sign of sensor_msgs/BatteryState (- =
# discharging) at the topic, in nodes/contract.py, as every twin node does. This generic BMS
# already reports + = discharge (sign 1); a BMS reporting + = charge needs sign: -1.
frames:
  BMS_Pack:                       # 0x100, 8 bytes, 100 Hz
    direction: read
    period_s: 0.01
    signals:
      BMS_PackVoltage: {topic: /battery/state, field: voltage_v, min: 50.0, max: 84.0}
      BMS_PackCurrent: {topic: /battery/state, field: current_a, sign: 1}
      BMS_SoC: {topic: /battery/state, field: soc, scale: 0.01}     # % -> fraction 0-1
      BMS_PackTemperature: {topic: /battery/state, field: temperature_c}
  MCU_Status:                     # 0x200, 8 bytes, 100 Hz: measured, for the validator
    direction: read
    period_s: 0.01
    signals:
      MCU_MotorSpeed: {topic: /telemetry/motor, field: speed_rpm}
      MCU_MotorTorque: {topic: /telemetry/motor, field: torque_nm}
      MCU_DcVoltage: {topic: /telemetry/battery, field: voltage_v}
      MCU_DcCurrent: {topic: /telemetry/battery, field: current_a}
  MCU_PhaseCurrents:              # 0x201, 6 bytes, 100 Hz
    direction: read
    period_s: 0.01
    signals:
      MCU_PhaseCurrentA: {topic: /telemetry/motor_currents, field: i_a_a}
      MCU_PhaseCurrentB: {topic: /telemetry/motor_currents, field: i_b_a}
      MCU_PhaseCurrentC: {topic: /telemetry/motor_currents, field: i_c_a}
