# Signal map for a HIL bench (docs/HARDWARE.md "HIL"): the twin's battery emulated on the bus for
# a real motor controller, the twin's torque command sent to it, and what it measures read back.
# Keys as in generic_signals.yaml; currents in the paper's sign (+ = discharge).
frames:
  BMS_Pack:                       # the simulated pack, as a BMS would send it
    direction: write
    period_s: 0.01
    signals:
      BMS_PackVoltage: {topic: /battery/state, field: voltage_v}
      BMS_PackCurrent: {topic: /battery/state, field: current_a}
      BMS_SoC: {topic: /battery/state, field: soc, scale: 0.01}
  BMS_Limits:                     # constants a controller expects from its BMS
    direction: write
    period_s: 0.1
    signals:
      BMS_MaxDischargeCurrent: {value: 200.0}
      BMS_MaxChargeCurrent: {value: 60.0}
      BMS_MinCellVoltage: {value: 2.8}
      BMS_MaxCellVoltage: {value: 4.2}
  VCU_TorqueCommand:              # the twin's controller torque command to the inverter
    direction: write
    period_s: 0.01
    signals:
      VCU_TorqueRequest: {topic: /controller/torque, field: torque_cmd_nm}
      VCU_Enable: {value: 1}
  MCU_Status:                     # what the real controller measures -> the validator
    direction: read
    period_s: 0.01
    signals:
      MCU_MotorSpeed: {topic: /telemetry/motor, field: speed_rpm}
      MCU_MotorTorque: {topic: /telemetry/motor, field: torque_nm}
      MCU_DcCurrent: {topic: /controller/dc_bus, field: current_a}   # drives the twin's battery
      MCU_DcVoltage: {topic: /controller/dc_bus, field: voltage_v}
