# Single Nissan Leaf cell (2013, 33.1 Ah LMO/LNO pouch) as a battery fragment layered over
# config/roam_air.yaml: dtwin component battery ... --config test/data/nissan_leaf_cell/cell.yaml
# provenance: tools/leaf_cell_fragment.py on Nissan Leaf cell data, Wiggins, Allu, Wang, ORNL, doi:10.5281/zenodo.2580327, MIT (see LICENSE here)
battery:
  ros__parameters:
    capacity_ah: 33.1             # rated capacity, SOURCE_README.md
    ocv_map_file: cell_ocv.csv    # C/15 cycling mean (tools/leaf_cell_fragment.py)
    ecm_map_file: cell_ecm.csv    # first 25 C HPPC pulse, constant over SoC
