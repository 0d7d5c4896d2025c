"""The Foxglove layout for the live dashboard: config/foxglove_layout.json is written from here.

    python -m dtwin_ros.nodes.dashboard.layout          # rewrite config/foxglove_layout.json

In Foxglove: Layouts -> Import from file. The file uses the layout format the app exports
(`configById` + a `layout` split tree), which the Foxglove app and Lichtblick both import.
Every Plot path names a channel and a field of `feed.FEEDS`, checked by the tests, so the layout
cannot drift from what the dashboard serves; /validation/metrics paths name the signals and keys
of the one scorer (nodes/validation/scorer.py), which the validator node publishes too.
Measured series are drawn in grey, predicted in colour, as in the report's plots.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from dtwin_ros.nodes.dashboard.feed import GPS_TOPIC

LAYOUT_PATH = Path(__file__).resolve().parents[3] / 'config' / 'foxglove_layout.json'
FOLLOW_WIDTH_S = 120.0  # sim seconds a plot shows while it follows the clock
MEASURED = '#7f7f7f'
COLOURS = ('#1f77b4', '#d62728', '#2ca02c', '#9467bd')

# Plot panels: id -> (title, [(message path, label)]); a label starting 'measured' is grey.
PLOTS: dict[str, tuple[str, list[tuple[str, str]]]] = {
    'Plot!voltage': ('Terminal voltage, V', [
        ('/telemetry/battery.voltage_v', 'measured'), ('/battery/state.voltage_v', 'predicted')]),
    'Plot!power': ('Battery power, W (+ discharging)', [
        ('/telemetry/battery.power_w', 'measured'), ('/battery/state.power_w', 'predicted')]),
    'Plot!speed': ('Motor speed, rpm', [
        ('/telemetry/motor.speed_rpm', 'measured'), ('/motor/joint_state.speed_rpm', 'predicted')]),
    'Plot!current': ('Battery current, A (+ discharging)', [
        ('/telemetry/battery.current_a', 'measured'), ('/battery/state.current_a', 'predicted')]),
    'Plot!soc': ('State of charge, %', [
        ('/telemetry/battery.soc_pct', 'measured'), ('/battery/state.soc_pct', 'predicted')]),
    'Plot!torque': ('Motor torque, N m', [
        ('/motor/joint_state.torque_nm', 'electromagnetic'),
        ('/controller/torque.torque_ref_nm', 'reference'),
        ('/controller/torque.torque_cmd_nm', 'command'),
        ('/vehicle/load.load_torque_nm', 'load')]),
    'Plot!dq': ('dq currents, A', [
        ('/motor/dq_currents.i_d_a', 'i_d'), ('/motor/dq_currents.i_q_a', 'i_q')]),
    'Plot!vehicle': ('Vehicle speed, km/h', [('/vehicle/odom.speed_kmh', 'predicted')]),
    'Plot!scores': ("Running Pearson's r, predicted vs measured", [
        ('/validation/metrics.metrics.battery_power.r', 'battery power'),
        ('/validation/metrics.metrics.motor_speed.r', 'motor speed'),
        ('/validation/metrics.metrics.terminal_voltage_twin.r', 'terminal voltage (twin)')]),
    'Plot!road': ('Road grade, % and rider input', [
        ('/road/grade.grade_pct', 'grade %'), ('/rider/input.throttle', 'throttle 0-1'),
        ('/rider/input.brake', 'brake')]),
    'Plot!thermal': ('Temperatures, deg C', [
        ('/telemetry/battery.temperature_c', 'measured pack'),
        ('/battery/state.temperature_c', 'pack'),
        ('/controller/thermal.winding_temperature_c', 'winding'),
        ('/controller/thermal.inverter_temperature_c', 'inverter')]),
}
MAP_ID = 'map!gps'
METRICS_ID = 'RawMessages!metrics'
ROWS = (('Plot!voltage', 'Plot!power', 'Plot!speed'),
        ('Plot!current', 'Plot!soc', 'Plot!torque'),
        ('Plot!dq', 'Plot!vehicle', 'Plot!road', 'Plot!thermal'),
        (MAP_ID, 'Plot!scores', METRICS_ID))


def _plot(title: str, series: list[tuple[str, str]]) -> dict[str, Any]:
    colours = iter(COLOURS)
    paths = [{'value': path, 'enabled': True, 'timestampMethod': 'receiveTime', 'label': label,
              'color': MEASURED if label.startswith('measured') else next(colours)}
             for path, label in series]
    return {'title': title, 'paths': paths, 'showXAxisLabels': True, 'showYAxisLabels': True,
            'showLegend': True, 'legendDisplay': 'floating', 'showPlotValuesInLegend': True,
            'isSynced': True, 'xAxisVal': 'timestamp', 'followingViewWidth': FOLLOW_WIDTH_S,
            'sidebarDimension': 240}


def _split(items: list[Any], direction: str) -> Any:
    """A mosaic split tree giving each item an equal share."""
    if len(items) == 1:
        return items[0]
    return {'first': items[0], 'second': _split(items[1:], direction), 'direction': direction,
            'splitPercentage': 100.0 / len(items)}


def layout() -> dict[str, Any]:
    config: dict[str, Any] = {pid: _plot(title, series) for pid, (title, series) in PLOTS.items()}
    config[MAP_ID] = {'layer': 'map', 'topicColors': {GPS_TOPIC: COLOURS[1]}, 'zoomLevel': 15,
                      'disabledTopics': [], 'followTopic': GPS_TOPIC, 'customTileUrl': ''}
    config[METRICS_ID] = {'topicPath': '/validation/metrics.metrics', 'diffEnabled': False,
                          'diffMethod': 'custom', 'diffTopicPath': '',
                          'showFullMessageForDiff': False, 'expansion': 'all'}
    rows = [_split(list(row), 'row') for row in ROWS]
    return {'configById': config, 'globalVariables': {}, 'userNodes': {},
            'playbackConfig': {'speed': 1.0}, 'layout': _split(rows, 'column')}


def layout_json() -> str:
    return json.dumps(layout(), indent=2) + '\n'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m dtwin_ros.nodes.dashboard.layout',
                                     description='Write the Foxglove layout of the dashboard.')
    parser.add_argument('target', nargs='?', type=Path, default=LAYOUT_PATH,
                        help=f'where to write it (default {LAYOUT_PATH.name} in config/)')
    target = parser.parse_args(argv).target
    target.write_text(layout_json())
    print(f'wrote {target}')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
