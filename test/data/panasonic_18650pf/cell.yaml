# Single Panasonic 18650PF cell (2.9 Ah NCA) as a battery fragment layered over
# config/roam_air.yaml: dtwin component battery ... --config test/data/panasonic_18650pf/cell.yaml
# provenance: dtwin characterise hppc data/real/panasonic_18650pf_10C/hppc --temperature-c 10
#   --capacity-ah 2.9 --min-pulse-s 1 (the 6 C pulse at 25 % SoC reaches the 2.5 V cut-off after
#   1.7 s) on Panasonic 18650PF Li-ion Battery Data, P. Kollmeyer, doi:10.17632/wykht8y7tg.1,
#   CC BY 4.0 (data/real/panasonic_18650pf_10C/CITATION.cff); discharge pulses only, so the
#   charge maps are copies of the discharge fit. The thermal fragment: cell_thermal.yaml.
battery:
  ros__parameters:
    capacity_ah: 2.9                # nominal, data/real/panasonic_18650pf_10C/SOURCE_README.md
    ocv_map_file: cell_ocv_10C.csv  # rest voltage before each SoC step's pulses, 10 C chamber
    ecm_map_file: cell_ecm_10C.csv  # per-SoC mean of the five discharge pulses
    temperature_c: 10.0             # the chamber; with the thermal model the initial temperature
    cutoff_voltage_v: 2.5           # the cycles' discharge cut-off
