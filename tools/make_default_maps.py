"""Write the placeholder lookup maps under config/ that the paper does not publish as numbers.

- inverter_efficiency.csv: Figure 6's grid (5 N m x 250 rpm) filled from a MOSFET loss model,
  because the measured map is only published as a figure. Conduction I_rms^2 R_ds(on) per phase,
  switching losses proportional to V_dc I f_sw, and a fixed gate-drive/logic load. Replace it with a
  measured map (same layout) when you have one.
- torque_envelope_propulsion.csv: tau_prop(omega) = min(54 N m, P_max / omega), P_max = 8.6 kW
  (Table 3 controller rating, Table 7 maximum torque; docs/DESIGN.md §4).
- torque_envelope_regen.csv: a constant -17 N m from 10 km/h up (Section 4.3, Figure 14).

Run: .venv/bin/python tools/make_default_maps.py
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

CONFIG = Path(__file__).resolve().parents[1] / 'config'

# Assumed inverter: 10N027-class N-channel MOSFETs (Table 3), 4 in parallel per switch.
R_DS_ON_OHM = 2.7e-3 / 4  # per switch position
F_SW_HZ = 16e3  # switching frequency (estimate)
T_SW_S = 120e-9  # effective rise + fall time per transition (estimate)
P_FIXED_W = 12.0  # gate drive and logic (estimate)
V_DC_V = 72.0  # rated DC voltage (Table 3)
TORQUE_CONSTANT_NM_PER_A = 1.5 * 5 * 0.02  # 3/2 P lambda_pm (eq. 37 with i_d ~ 0), N m per A peak


def inverter_efficiency(torque_nm: float, speed_rpm: float) -> float:
    i_peak_a = torque_nm / TORQUE_CONSTANT_NM_PER_A
    i_rms_a = i_peak_a / math.sqrt(2.0)
    p_cond_w = 3.0 * i_rms_a**2 * R_DS_ON_OHM
    p_sw_w = 3.0 * V_DC_V * i_rms_a * F_SW_HZ * T_SW_S * 2.0 / math.pi
    p_out_w = torque_nm * speed_rpm * math.pi / 30.0
    p_loss_w = p_cond_w + p_sw_w + P_FIXED_W
    return p_out_w / (p_out_w + p_loss_w)


def main() -> None:
    torque_axis = np.arange(0.0, 55.0 + 1e-9, 5.0)
    speed_axis = np.arange(0.0, 4000.0 + 1e-9, 250.0)
    # Efficiency is undefined at zero torque or speed: those cells repeat their nearest neighbour
    # so that interpolation near the axes stays at the loss model's value.
    eff = np.array([[inverter_efficiency(max(t, 5.0), max(n, 250.0)) for n in speed_axis]
                    for t in torque_axis])
    lines = [
        '# provenance: placeholder from a MOSFET loss model (tools/make_default_maps.py); the '
        "paper's measured map (Figure 6) is not published as numbers",
        '# rows: torque_nm; columns: speed_rpm; values: inverter efficiency (0-1)',
        'torque_nm,' + ','.join(f'{n:g}' for n in speed_axis),
    ]
    lines += [f'{t:g},' + ','.join(f'{e:.4f}' for e in row)
              for t, row in zip(torque_axis, eff, strict=True)]
    (CONFIG / 'inverter_efficiency.csv').write_text('\n'.join(lines) + '\n')

    speed_rpm = np.arange(0.0, 6000.0 + 1e-9, 100.0)
    omega = speed_rpm * math.pi / 30.0
    torque = np.minimum(54.0, np.divide(8600.0, omega, out=np.full_like(omega, 1e9),
                                        where=omega > 0))
    rows = [
        '# provenance: min(54 N m (Table 7), 8600 W (Table 3) / omega); docs/DESIGN.md §4',
        'speed_rpm,torque_nm',
    ] + [f'{n:g},{t:.4f}' for n, t in zip(speed_rpm, torque, strict=True)]
    (CONFIG / 'torque_envelope_propulsion.csv').write_text('\n'.join(rows) + '\n')

    rows = [
        '# provenance: constant -17 N m regenerative torque from 10 km/h up (Section 4.3, '
        'Figure 14); below omega_th no regeneration (Algorithm 1)',
        'speed_rpm,torque_nm',
        '0,-17.0',
        '6000,-17.0',
    ]
    (CONFIG / 'torque_envelope_regen.csv').write_text('\n'.join(rows) + '\n')


if __name__ == '__main__':
    main()
