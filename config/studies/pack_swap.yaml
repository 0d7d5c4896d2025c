# Whole-component swaps as presets (layered parameter files) against the base configuration,
# crossed with a fairing (lower C_d): `dtwin sweep config/studies/pack_swap.yaml`.
config: [config/roam_air.yaml]
rides: [cycles/wmtc_part1.csv]
presets:
  pack_60ah: [pack_60ah.yaml]
vary:
  preset: [base, pack_60ah]
  vehicle.drag_coefficient: [0.68, 0.55]
