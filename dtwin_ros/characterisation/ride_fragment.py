"""The --config fragment of a ride fit: `write_fragment(result, config, rides, out_dir,
provenance)` writes out_dir/vehicle.yaml and its maps (vehicle_ecm.csv: the fitted R_s, R_p,
tau_p on the prior's SoC axis, both directions; vehicle_ocv.csv: the prior's OCV + the fitted
offset, when fitted; vehicle_inverter.csv: a constant efficiency giving the twin the fitted
motoring efficiency, ride_fit.inverter_efficiency). Only what was fitted is in it; an ill-posed
group leaves a comment saying why. Returns the files written.
"""

from __future__ import annotations

from pathlib import Path

from dtwin_ros.characterisation.ride_battery import BatteryFit
from dtwin_ros.characterisation.ride_common import Ride
from dtwin_ros.characterisation.ride_fit import (
    RideFitResult,
    inverter_efficiency,
    twin_rolling_resistance,
)
from dtwin_ros.characterisation.ride_road import RoadFit
from dtwin_ros.params import TwinConfig


def _pm(fit: BatteryFit | RoadFit, name: str) -> str:
    e = fit.estimates[name]
    return f'{e.value:.4g} +- {e.stderr:.2g}'


def write_fragment(result: RideFitResult, config: TwinConfig, rides: list[Ride], out_dir: Path,
                   provenance: str) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    blocks: dict[str, list[str]] = {'battery': [], 'controller': [], 'vehicle': []}
    notes: list[str] = []
    b = result.battery
    if isinstance(b, BatteryFit):
        soc = b.params.soc_axis
        r_s, r_p, tau = (float(b.params.r_s_discharge_ohm[0]), float(b.params.r_p_discharge_ohm[0]),
                         float(b.params.tau_p_discharge_s[0]))
        ecm = out_dir / 'vehicle_ecm.csv'
        rows = '\n'.join(f'{s:.4f},{r_s:.6g},{r_p:.6g},{tau:.6g},{r_s:.6g},{r_p:.6g},{tau:.6g}'
                         for s in soc)
        ecm.write_text(f'# provenance: {provenance}; R_s {_pm(b, "r_s_ohm")} ohm, R_p '
                       f'{_pm(b, "r_p_ohm")} ohm, tau_p {_pm(b, "tau_p_s")} s, constant over '
                       'SoC and both directions\nsoc,r_s_discharge_ohm,r_p_discharge_ohm,'
                       'tau_p_discharge_s,r_s_charge_ohm,r_p_charge_ohm,tau_p_charge_s\n'
                       f'{rows}\n')
        written.append(ecm)
        blocks['battery'].append(f'ecm_map_file: {ecm.name}  # fitted R_s, R_p, tau_p')
        if 'ocv_offset_v' in b.estimates:
            ocv = out_dir / 'vehicle_ocv.csv'
            body = '\n'.join(f'{s:.4f},{v:.6g}' for s, v in zip(soc, b.params.ocv_v, strict=True))
            ocv.write_text(f'# provenance: {provenance}; the prior OCV map '
                           f'({config.map_path("battery", "ocv_map_file").name}) + offset '
                           f'{_pm(b, "ocv_offset_v")} V\nsoc,ocv_v\n{body}\n')
            written.append(ocv)
            blocks['battery'].append(f'ocv_map_file: {ocv.name}  # prior OCV + fitted offset')
        if 'capacity_ah' in b.estimates:
            blocks['battery'].append(f'capacity_ah: {b.estimates["capacity_ah"].value:.5g}  '
                                     f'# fitted ({_pm(b, "capacity_ah")} A h)')
        notes += [f'battery {k} not fitted: {why}' for k, why in b.not_fitted.items()]
    else:
        notes.append(f'battery not fitted: {b}')
    r = result.road
    if isinstance(r, RoadFit):
        area = config.node('vehicle')['frontal_area_m2']
        cd = r.values['cda_m2'] / area
        blocks['vehicle'].append(f'rolling_resistance_coefficient: '
                                 f'{twin_rolling_resistance(r, config):.5g}  # fitted '
                                 f'{_pm(r, "rolling_resistance_coefficient")} less the motor\'s '
                                 'Coulomb friction')
        blocks['vehicle'].append(f'drag_coefficient: {cd:.5g}  # fitted C_d A '
                                 f'{_pm(r, "cda_m2")} m^2 over frontal_area_m2 {area:g}')
        eta = inverter_efficiency(r, config, rides)
        inv = out_dir / 'vehicle_inverter.csv'
        inv.write_text(f'# provenance: {provenance}; constant {eta:.4f}: fitted motoring '
                       f'efficiency {_pm(r, "eta_motoring")} with the motor\'s own copper loss '
                       'taken out over the rides\' motoring\n'
                       'torque_nm,0,100000\n' + '\n'.join(f'{t},{eta:.5f},{eta:.5f}'
                                                          for t in (0, 100000)) + '\n')
        written.append(inv)
        blocks['controller'].append(f'inverter_efficiency_file: {inv.name}  # fitted')
        if 'eta_regen' in r.estimates:
            notes.append(f'regen efficiency {_pm(r, "eta_regen")} (battery / wheel power) is '
                         'in fit.json; the twin\'s efficiency map serves both directions')
        notes += [f'road {k} not fitted: {why}' for k, why in r.not_fitted.items()]
    else:
        notes.append(f'road load not fitted: {r}')
    lines = [f'# provenance: {provenance}', *(f'# {n}' for n in notes)]
    for node, entries in blocks.items():
        if entries:
            lines += [f'{node}:', '  ros__parameters:', *(f'    {e}' for e in entries)]
    path = out_dir / 'vehicle.yaml'
    path.write_text('\n'.join(lines) + '\n')
    return [path, *written]
