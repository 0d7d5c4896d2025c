# Morris screening of the Roam Air (docs/SENSITIVITY.md): which design parameters move Wh/km,
# range and 0-50 km/h most, on WMTC part 1 (a cycle: the rider model follows it, so a heavier or
# draggier bike rides the same trace). `dtwin sensitivity` runs and ranks it (30 variants);
# `dtwin sweep` runs the same variants into its table and report.
# Range here is usable_range_km (usable pack Wh over the ride's OCV-side Wh: one ride per
# variant). For the range ridden down to the cut-off, set to_cutoff: true and add range_km to
# the outputs (about 50 s more per variant on an idle core); oat_range_roam_air.yaml does that
# one parameter at a time.
name: morris_roam_air
config: [config/roam_air.yaml]
rides: [cycles/wmtc_part1.csv]
vary:
  /**.sprocket_ratio: {from: 3.5, to: 4.5}         # Table 5: 4.0
  battery.capacity_ah: {from: 35, to: 55}          # Table 6: 45 Ah
  vehicle.drag_coefficient: {from: 0.54, to: 0.82} # Table 9: 0.68 +- 0.14 (upright, 1 person)
  /**.gross_mass_kg: {from: 229.2, to: 313.2}      # Table 5: one rider to rider and passenger
sample: {method: morris, n: 6, levels: 4, seed: 1,
         outputs: [wh_per_km, usable_range_km, t_0_50_s, top_speed_kmh]}
to_cutoff: false
