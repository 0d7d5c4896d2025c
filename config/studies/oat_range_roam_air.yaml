# One-at-a-time tornado of the Roam Air's range ridden down to the pack's cut-off on WMTC part 1
# (docs/SENSITIVITY.md): the four parameters of morris_roam_air.yaml mid-range, then each at its
# low and high end (9 variants, each ridden lap after lap until 63 V or 10 % SoC).
name: oat_range_roam_air
config: [config/roam_air.yaml]
rides: [cycles/wmtc_part1.csv]
vary:
  /**.sprocket_ratio: {from: 3.5, to: 4.5}
  battery.capacity_ah: {from: 35, to: 55}
  vehicle.drag_coefficient: {from: 0.54, to: 0.82}
  /**.gross_mass_kg: {from: 229.2, to: 313.2}
sample: {method: oat, n: 1, outputs: [range_km, wh_per_km, t_0_50_s]}
to_cutoff: true
