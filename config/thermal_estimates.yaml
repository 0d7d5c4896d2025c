# Thermal models of the Roam Air, layered over roam_air.yaml: --config config/thermal_estimates.yaml
# Estimates, not measurements (no thermal data of the bike is published): each from a mass, a
# specific heat and a surface, as given. Fit the pack's with `dtwin characterise thermal` on a
# logged ride with its pack temperature; the motor's and inverter's from their sensors' logs.
# docs/THERMAL.md.
/**:
  ros__parameters:
    ambient_temperature_c: 25.0               # the air around the bike; set your climate

battery:
  ros__parameters:
    heat_capacity_j_per_k: 22000.0            # 72 V x 45 Ah = 3.2 kWh at ~150 Wh/kg -> ~22 kg, c_p ~1.0 J/(g K) (Li-ion cells, 18650PF fit: 1.01)
    heat_transfer_w_per_k: 4.0                # ~0.6 m2 enclosure x ~7 W/(m2 K) natural convection
    heat_transfer_w_per_k_per_mps: 0.6        # forced convection h ~ 3.9 sqrt(v/L) on L ~0.5 m: ~13 W/K at 15 m/s, linearised
    temperature_c: 25.0                       # the pack starts at the ambient

controller:
  ros__parameters:
    winding_heat_capacity_j_per_k: 2000.0     # ~4 kg stator copper and teeth x ~0.5 J/(g K) (Cu 0.39, steel 0.46)
    winding_heat_transfer_w_per_k: 10.0       # winding to the air through the motor case (time constant ~200 s)
    inverter_heat_capacity_j_per_k: 900.0     # ~1 kg aluminium heatsink x 0.9 J/(g K)
    inverter_heat_transfer_w_per_k: 5.0       # finned heatsink in still air
