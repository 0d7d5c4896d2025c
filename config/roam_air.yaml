# Roam Air powertrain defaults, in ROS 2 parameter-file form: one block per node under
# ros__parameters; `/**` holds what several nodes share. Units are in the names.
# Provenance: "Table N" = the paper (Adams, Botha, Booysen, Roam Air digital twin); "estimate" =
# docs/DESIGN.md §4 with the reasoning given. Map files are relative to this file.
/**:
  ros__parameters:
    fast_rate_hz: 1000.0          # Sections 3.1-3.3: battery, controller and motor at 1 kHz
    rider_rate_hz: 1.0            # Sections 3.2, 3.4: throttle/brake, grade, wind, vehicle at 1 Hz
    wheel_radius_m: 0.2953        # Table 5 (measured)
    sprocket_ratio: 4.0           # Table 5 (measured)
    gross_mass_kg: 229.2          # Table 5: bike with one rider (229.2-313.2 kg); trips override

battery:
  ros__parameters:
    capacity_ah: 45.0             # Table 6 nominal capacity; aged capacity C_aged unknown (estimate: nominal)
    ocv_map_file: battery_ocv.csv # fitted from data/hppc_pybamm_20s9p by tools/fit_hppc.py (Section 4.1 method)
    ecm_map_file: battery_ecm.csv # R_s, R_p, tau_p per SoC and direction, same fit (eq. 26-29)
    initial_soc: 0.8              # estimate; trips give their own (eq. 30 initial condition)
    temperature_c: 25.0           # pack temperature; used only by maps with a temperature_c column
    rest_current_a: 0.0           # 0: eq. 27-29 as printed (maps by the sign of I); a fit sets it
    ecm_resistance_scale: 1.0     # multiplies the ECM map's R_s and R_p (design studies); 1 = the map
    cutoff_voltage_v: 63.0        # Table 6: voltage operating range 63-84 V (the lower limit)
    cutoff_soc: 0.1               # Section 4.1: the maps cover 10-100 % SoC; below 10 % the pack meets 63 V
    chemistry: nmc                # Table 6: NMC cells (picks the BLAST-Lite ageing model, docs/AGEING.md)
    series_cells: 20.0            # estimate: 84 V upper limit (Table 6) / 4.2 V per NMC cell
    parallel_cells: 9.0           # estimate: 45 Ah (Table 6) / 5 Ah per 21700 NMC cell (e.g. LG M50, 5.0 Ah)
    cell_mass_kg: 0.069           # estimate: a 21700 NMC cell, LG M50 datasheet 69 g (Table 6: 21700 format)
    packaging_factor: 1.5         # estimate: cells ~2/3 of a small pack's mass (case, BMS, busbars, wiring)
    specific_energy_wh_per_kg: 0.0  # 0: pack mass from its cells above; > 0: pack Wh / this

controller:
  ros__parameters:
    r_s_ohm: 0.0039               # Table 8
    l_d_h: 0.0000787              # Table 8
    l_q_h: 0.0000790              # Table 8
    lambda_pm_wb: 0.02            # Table 8
    pole_pairs: 5.0               # estimate: 54 N m = 1.5 P lambda i_q within 300 A_rms needs P = 5
    current_lag_s: 0.5            # Table 4 desired lag T_i
    current_feedback_gain: 1.0    # Table 4 feedback current gain K_i
    current_loop_hz: 0.0          # 0: at fast_rate_hz, the paper's 1 kHz (Section 3.2); real inverters 10-20 kHz
    inverter_gain: 1.0            # K_r of eq. 20-24 (estimate: ideal modulator)
    stator_current_max_a: 424.26  # estimate: 300 A_rms (Table 7) x sqrt(2), peak
    base_speed_rpm: 3800.0        # Table 7
    soc_threshold: 0.95           # Section 4.3: no regeneration above 95 % SoC
    regen_min_speed_kmh: 10.0     # Section 4.3: minimum speed of regeneration
    propulsion_envelope_file: torque_envelope_propulsion.csv  # min(54 N m, 8.6 kW / omega)
    regen_envelope_file: torque_envelope_regen.csv            # -17 N m (Section 4.3, Figure 14)
    inverter_efficiency_file: inverter_efficiency.csv         # placeholder loss model (Figure 6 grid)
    bus_current_upper_a: 80.0     # Section 3.2 / Table 6: maximum discharge current
    bus_current_lower_a: 50.0     # Table 6: maximum charge current
    bus_voltage_upper_v: 84.0     # Table 6: upper operating voltage
    current_limit_kp_nm_per_a: 1.0   # estimate: tuned on a full-throttle launch (4 % overshoot, settles < 2 s)
    current_limit_ki_nm_per_as: 10.0 # estimate: same tuning
    voltage_limit_kp_nm_per_v: 5.0   # estimate: dV/dtau ~ R_pack dI/dtau ~ 0.4 V per N m
    voltage_limit_ki_nm_per_vs: 10.0 # estimate: kp / T_i

motor:
  ros__parameters:
    r_s_ohm: 0.0039               # Table 8
    l_d_h: 0.0000787              # Table 8
    l_q_h: 0.0000790              # Table 8
    lambda_pm_wb: 0.02            # Table 8
    pole_pairs: 5.0               # estimate (see controller)
    coulomb_friction_nm: 2.17     # Table 9 (unloaded coast-down, eq. 51)
    viscous_friction_nms: 0.0     # Section 4.4: negligible (linear coast-down profile)
    drivetrain_inertia_kgm2: 0.03 # estimate: wheel, chain, sprockets, rotor; J = m (r/N)^2 + this
    initial_speed_rpm: 0.0        # trips give their own

vehicle:
  ros__parameters:
    gravity_mps2: 9.81                    # Table 5
    rolling_resistance_coefficient: 0.01  # Table 9 (asphalt, 1 person)
    drag_coefficient: 0.68                # Table 9 (upright, 1 person)
    frontal_area_m2: 0.85                 # estimate: middle of Table 5's 0.78-0.93 m^2
    air_density_kgpm3: 1.186              # Table 5 (1.182-1.191 kg/m^3)
    brake_full_decel_mps2: 2.0            # estimate: full brake demand (a logical press) = 0.2 g service braking; regen gives ~1 m/s^2 of it at speed (docs/BRAKES.md)
