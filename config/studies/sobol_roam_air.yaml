# Sobol indices of the Roam Air (docs/SENSITIVITY.md): the parameters of morris_roam_air.yaml,
# Saltelli sampling with n = 32: 32 x (4 + 2) = 192 variants on WMTC part 1, one ride each.
# S1: the share of an output's variance a parameter explains alone; ST: with its interactions.
name: sobol_roam_air
config: [config/roam_air.yaml]
rides: [cycles/wmtc_part1.csv]
vary:
  /**.sprocket_ratio: {from: 3.5, to: 4.5}
  battery.capacity_ah: {from: 35, to: 55}
  vehicle.drag_coefficient: {from: 0.54, to: 0.82}
  /**.gross_mass_kg: {from: 229.2, to: 313.2}
sample: {method: sobol, n: 32, seed: 1, outputs: [wh_per_km, usable_range_km, t_0_50_s]}
to_cutoff: false
