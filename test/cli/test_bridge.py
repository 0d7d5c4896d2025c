"""`dtwin bridge can`: bad input is one line and exit 2, before any frame is read."""

from __future__ import annotations

from pathlib import Path

from dtwin_ros.cli.bridge import ros_argv
from dtwin_ros.cli.main import build_parser, main

CAN = Path(__file__).resolve().parents[2] / 'config' / 'can'
DBC, MAP = CAN / 'generic.dbc', CAN / 'generic_signals.yaml'


def bridge_args(*extra: str, dbc: Path = DBC, signals: Path = MAP) -> list[str]:
    return ['bridge', 'can', '--dbc', str(dbc), '--signals', str(signals), '--interface',
            'virtual', '--channel', 'dtwin_cli_test', *extra]


def one_error_line(capfd) -> str:
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith('dtwin: error: ')
    return err[0]


def test_a_corrupt_dbc_is_one_line_and_exit_2(tmp_path: Path, capfd) -> None:
    bad = tmp_path / 'corrupt.dbc'
    bad.write_text(DBC.read_text()[:400] + '\nBO_ 999 Broken 8\n SG_ x : garbage\n')
    assert main(bridge_args(dbc=bad)) == 2
    assert f'{bad}: not a valid DBC file' in one_error_line(capfd)


def test_a_map_naming_a_missing_signal_is_one_line_and_exit_2(tmp_path: Path, capfd) -> None:
    bad = tmp_path / 'map.yaml'
    bad.write_text(MAP.read_text().replace('BMS_SoC:', 'BMS_StateOfCharge:'))
    assert main(bridge_args(signals=bad)) == 2
    assert one_error_line(capfd) == (
        f'dtwin: error: {bad}: frames.BMS_Pack.signals.BMS_StateOfCharge: signal '
        f'BMS_StateOfCharge is not in message BMS_Pack of {DBC}')


def test_an_adapter_that_is_not_there_is_one_line_and_exit_2(tmp_path: Path, capfd) -> None:
    args = bridge_args()
    args[args.index('virtual')] = 'slcan'
    args[args.index('dtwin_cli_test')] = str(tmp_path / 'ttyACM9')
    assert main(args) == 2
    assert 'cannot open CAN bus slcan:' in one_error_line(capfd)


def test_the_options_become_standard_ros_arguments() -> None:
    args = build_parser().parse_args(bridge_args('--bitrate', '250000', '--on-timeout', 'hold',
                                                 '--ros-args', '-r', '__node:=bms_bridge'))
    argv = ros_argv(args)
    assert argv[0] == '--ros-args'
    assert "channel:='dtwin_cli_test'" in argv and 'bitrate:=250000' in argv
    assert "on_timeout:='hold'" in argv and 'autostart:=true' in argv
    assert argv[-2:] == ['-r', '__node:=bms_bridge']


def test_the_bridge_node_takes_standard_ros_arguments(tmp_path: Path) -> None:
    from dtwin_ros.nodes.bridge.runner import BridgeExecutable
    from dtwin_ros.nodes.run import run_node

    params = tmp_path / 'bridge.yaml'
    params.write_text('bms_bridge:\n  ros__parameters:\n    watchdog_factor: 5.0\n'
                      '    on_timeout: hold\n')
    seen: dict[str, object] = {}

    def look(node) -> None:
        seen.update(name=node.get_name(), state=node.state_label,
                    factor=node.get_parameter('watchdog_factor').value,
                    on_timeout=node.p['on_timeout'], channel=node.p['channel'])
        node.finished = True  # end the run at once

    argv = ['--ros-args', '-r', '__node:=bms_bridge', '--params-file', str(params),
            '-p', f'dbc:={DBC}', '-p', f'signals:={MAP}', '-p', "channel:='7'",
            '-p', 'autostart:=true']
    assert run_node(BridgeExecutable, argv, on_ready=look) == 0
    assert seen == {'name': 'bms_bridge', 'state': 'active', 'factor': 5.0, 'on_timeout': 'hold',
                    'channel': '7'}
