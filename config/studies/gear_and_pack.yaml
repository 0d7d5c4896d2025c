# Which gear and which pack? `dtwin sweep config/studies/gear_and_pack.yaml` (docs/SWEEP.md).
# 3 sprocket ratios x 4 capacities = 12 variants on 2 rides (24 rows, 36 tasks with the 12
# full-throttle runs); ranges by riding each ride down to the pack's cut-off.
config: [config/roam_air.yaml]          # layers, later ones override
rides: [bags/trip6_flat_rider_and_passenger.mcap, cycles/wmtc_part1.csv]
vary:
  /**.sprocket_ratio: [3.5, 4.0, 4.5]
  battery.capacity_ah: {from: 30, to: 60, steps: 4}
