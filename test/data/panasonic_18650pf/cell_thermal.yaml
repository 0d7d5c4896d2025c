# Lumped thermal model of the 18650PF cell, layered after cell.yaml:
#   --config test/data/panasonic_18650pf/cell.yaml --config test/data/panasonic_18650pf/cell_thermal.yaml
# provenance: dtwin characterise thermal data/real/panasonic_18650pf_10C/drive_LA92_10C.csv.gz
#   --config test/data/panasonic_18650pf/cell.yaml --ambient-c 10 --initial-soc 1 (fitted on the
#   LA92 log's surface temperature, ECM heat; C = 45.7 J/K is c_p 1.01 J/(g K) for the cell's
#   ~45 g, literature 0.8-1.3); P. Kollmeyer, doi:10.17632/wykht8y7tg.1, CC BY 4.0
battery:
  ros__parameters:
    heat_capacity_j_per_k: 45.66286
    heat_transfer_w_per_k: 0.09484832
    ambient_temperature_c: 10
