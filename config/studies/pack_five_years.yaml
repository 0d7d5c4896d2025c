# Which pack still rides far enough after five years of two rides a day, in a mild and a hot
# climate? The pack is weighed (docs/SWEEP.md) and aged on BLAST-Lite (docs/AGEING.md):
# `dtwin sweep config/studies/pack_five_years.yaml --out dtwin_out/pack_five_years`.
config: [config/roam_air.yaml]
rides: [cycles/wmtc_part1.csv]
vary:
  battery.capacity_ah: [30.0, 45.0, 60.0]
  ageing.years: [0, 5]
  ageing.ambient_c: [20, 32]
  ageing.rides_per_day: [2]
