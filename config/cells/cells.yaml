# Cells `dtwin vehicle new --cell NAME` knows: OCV curve file (soc,ocv_v per cell) and one-RC
# Thevenin defaults per cell (R_s, R_p in ohm, tau_p in s; constant over SoC), with sources.
# A pack of S series, P parallel cells: OCV x S, R x S / P, capacity x P.
lg_m50:
  description: LG INR21700-M50, NMC811/graphite-SiOx, 21700
  chemistry: NMC
  ocv_file: lg_m50.csv
  capacity_ah: 5.0          # LG M50 data sheet (4.85 Ah min, 5.0 Ah typ)
  r_s_ohm: 0.0241           # config/battery_ecm.csv at 50 % SoC (20S9P pack fit) x 9 / 20
  r_p_ohm: 0.0120           # same fit, mean over 20-80 % SoC x 9 / 20
  tau_p_s: 16.0             # same fit, 20-80 % SoC
  max_discharge_a: 7.3      # LG M50 data sheet: max continuous discharge 7.28 A
  v_min_v: 2.5              # data sheet discharge cut-off
  v_max_v: 4.2              # data sheet charge voltage
panasonic_18650pf:
  description: Panasonic NCR18650PF, NCA/graphite, 18650
  chemistry: NCA
  ocv_file: panasonic_18650pf.csv
  capacity_ah: 2.9          # data/real/panasonic_18650pf_10C (2.9 Ah nominal)
  r_s_ohm: 0.038            # instant step of the 50 % SoC HPPC pulses, 10 deg C (same data)
  r_p_ohm: 0.013            # further drop over the 10 s pulses (same data)
  tau_p_s: 10.0             # estimate: of the order of the 10 s pulse
  max_discharge_a: 10.0     # NCR18650PF data sheet: 10 A max continuous
  v_min_v: 2.5
  v_max_v: 4.2
nissan_leaf_lmo:
  description: Nissan Leaf 2013 pouch cell, LMO/LNO-graphite, 33.1 Ah
  chemistry: LMO
  ocv_file: nissan_leaf_lmo.csv
  capacity_ah: 33.1         # data/real/nissan_leaf_cell SOURCE_README.md
  r_s_ohm: 0.001767         # first -30 A pulse of the 25 deg C HPPC (test/data/nissan_leaf_cell)
  r_p_ohm: 0.001858         # same pulse
  tau_p_s: 15.9             # same pulse
  max_discharge_a: 100.0    # estimate: about 3 C, the Leaf pack's 80 kW over 192 cells
  v_min_v: 2.5
  v_max_v: 4.15
lfp_26650:
  description: A123 ANR26650M1-class LFP/graphite, 26650
  chemistry: LFP
  ocv_file: lfp_26650.csv
  capacity_ah: 2.5          # A123 ANR26650M1B data sheet
  r_s_ohm: 0.010            # estimate: data sheet 6 mOhm (1 kHz AC); DC pulse resistance higher
  r_p_ohm: 0.006            # estimate: LFP pulse fits of the order of R_s / 2
  tau_p_s: 20.0             # estimate
  max_discharge_a: 50.0     # A123 data sheet: 50 A continuous
  v_min_v: 2.0
  v_max_v: 3.6
