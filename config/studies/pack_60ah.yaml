# A 60 A h pack of the same cells (the maps' per-pack resistances scale as 45/60).
battery:
  ros__parameters:
    capacity_ah: 60.0             # estimate: 4 parallel strings of the same cells instead of 3
    ecm_resistance_scale: 0.75    # estimate: 45/60 of the 45 A h pack's R_s, R_p
