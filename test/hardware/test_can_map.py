"""The CAN signal map, codec, hold and watchdog (hardware/), without ROS."""

from __future__ import annotations

from pathlib import Path

import pytest

from dtwin_ros.errors import DtwinError
from dtwin_ros.hardware.can_codec import FrameError, Watchdog, decode, encode
from dtwin_ros.hardware.can_hold import FrameHold
from dtwin_ros.hardware.can_map import load_dbc, load_map

CAN = Path(__file__).resolve().parents[2] / 'config' / 'can'
DBC = CAN / 'generic.dbc'
READ = CAN / 'generic_signals.yaml'
HIL = CAN / 'generic_hil.yaml'


def frame(can_map, name):
    return next(f for f in can_map.frames if f.name == name)


def test_shipped_maps_match_the_shipped_dbc() -> None:
    read = load_map(READ, DBC)
    assert [f.name for f in read.reads()] == ['BMS_Pack', 'MCU_Status', 'MCU_PhaseCurrents']
    assert read.topics('read') == ('/battery/state', '/telemetry/motor', '/telemetry/battery',
                                   '/telemetry/motor_currents')
    hil = load_map(HIL, DBC)
    assert {f.name for f in hil.writes()} == {'BMS_Pack', 'BMS_Limits', 'VCU_TorqueCommand'}


def test_a_pack_state_round_trips_within_the_dbc_resolution() -> None:
    hil, read = load_map(HIL, DBC), load_map(READ, DBC)
    data, flags = encode(frame(hil, 'BMS_Pack'), {'voltage_v': 72.3456, 'current_a': -31.27,
                                                  'soc': 0.61234})
    assert flags == [] and len(data) == 8
    values = decode(frame(read, 'BMS_Pack'), data).values
    assert values[('/battery/state', 'voltage_v')] == pytest.approx(72.3456, abs=0.005 + 1e-9)
    assert values[('/battery/state', 'current_a')] == pytest.approx(-31.27, abs=0.05 + 1e-9)
    assert values[('/battery/state', 'soc')] == pytest.approx(0.61234, abs=0.00005 + 1e-9)
    rule = frame(read, 'BMS_Pack')
    assert [s.resolution for s in rule.signals][:3] == pytest.approx([0.01, 0.1, 0.0001])


def test_sign_and_scale_apply_once_each_way(tmp_path: Path) -> None:
    text = READ.read_text().replace('field: current_a, sign: 1}', 'field: current_a, sign: -1}')
    flipped = tmp_path / 'flipped.yaml'
    flipped.write_text(text)
    data, _ = encode(frame(load_map(HIL, DBC), 'BMS_Pack'),
                     {'voltage_v': 70.0, 'current_a': 12.5, 'soc': 0.5})
    assert decode(frame(load_map(flipped, DBC), 'BMS_Pack'), data).values[
        ('/battery/state', 'current_a')] == pytest.approx(-12.5)


def test_out_of_range_values_are_flagged_and_not_passed_on() -> None:
    hil, read = load_map(HIL, DBC), load_map(READ, DBC)
    data, flags = encode(frame(hil, 'BMS_Pack'), {'voltage_v': 90.0, 'current_a': 0.0,
                                                  'soc': 0.5})
    assert flags == []  # the HIL map has no pack limits; the DBC range holds 90 V
    decoded = decode(frame(read, 'BMS_Pack'), data)
    assert ('/battery/state', 'voltage_v') not in decoded.values
    assert decoded.flags == ['BMS_Pack.BMS_PackVoltage -> voltage_v = 90 outside the limits '
                             '[50|84]']
    raw = bytearray(data)
    raw[4:6] = (20000).to_bytes(2, 'little')  # SoC 200 %: outside the DBC's [0|100]
    decoded = decode(frame(read, 'BMS_Pack'), bytes(raw))
    assert any('BMS_SoC = 200 outside the DBC range [0|100]' in f for f in decoded.flags)
    torque, flags = encode(frame(hil, 'VCU_TorqueCommand'), {'torque_cmd_nm': 900.0,
                                                             'torque_ref_nm': 0.0})
    assert flags and 'outside the DBC range [-500|500]' in flags[0]
    assert int.from_bytes(torque[0:2], 'little', signed=True) == 5000  # clamped to 500 N m


def test_a_frame_of_the_wrong_length_is_refused() -> None:
    rule = frame(load_map(READ, DBC), 'BMS_Pack')
    with pytest.raises(FrameError, match=r'frame BMS_Pack \(0x100\): 4 bytes, the DBC says 8'):
        decode(rule, bytes(4))


def test_constants_fill_write_frames() -> None:
    data, flags = encode(frame(load_map(HIL, DBC), 'BMS_Limits'), {})
    assert flags == []
    assert int.from_bytes(data[0:2], 'little') == 2000  # 200.0 A at 0.1 A
    assert int.from_bytes(data[6:8], 'little') == 4200  # 4.2 V at 1 mV


@pytest.mark.parametrize(('edit', 'message'), [
    (('BMS_PackVoltage:', 'BMS_PackVolts:'),
     'frames.BMS_Pack.signals.BMS_PackVolts: signal BMS_PackVolts is not in message BMS_Pack'),
    (('  BMS_Pack:', '  BMS_Pak:'), 'frames.BMS_Pak: message BMS_Pak is not in'),
    (('field: speed_rpm', 'field: speed'), "/telemetry/motor has no field 'speed'"),
    (('period_s: 0.01\n    signals:\n      BMS', 'period_s: -1\n    signals:\n      BMS'),
     'frames.BMS_Pack.period_s: must be > 0'),
    (('direction: read\n', 'direction: sideways\n'), "expected read or write, got 'sideways'"),
])
def test_map_mistakes_are_one_line_naming_them(tmp_path: Path, edit, message) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text(READ.read_text().replace(*edit, 1))
    with pytest.raises(DtwinError) as info:
        load_map(bad, DBC)
    assert message in str(info.value) and '\n' not in str(info.value)


def test_a_read_topic_needs_its_required_fields(tmp_path: Path) -> None:
    bad = tmp_path / 'no_current.yaml'
    bad.write_text(READ.read_text().replace(
        '      BMS_PackCurrent: {topic: /battery/state, field: current_a, sign: 1}\n', ''))
    with pytest.raises(DtwinError, match='/battery/state is read but no signal gives its '
                                         'current_a'):
        load_map(bad, DBC)


def test_a_corrupt_or_missing_dbc_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / 'bad.dbc'
    bad.write_text(DBC.read_text().replace('BO_ 256 BMS_Pack: 8 BMS', 'BO_ 256 BMS_Pack 8'))
    with pytest.raises(DtwinError, match='bad.dbc: not a valid DBC file') as info:
        load_dbc(bad)
    assert '\n' not in str(info.value)
    with pytest.raises(DtwinError, match='DBC file not found'):
        load_dbc(tmp_path / 'none.dbc')


def test_watchdog_names_the_late_frame_and_its_signals() -> None:
    rules = load_map(READ, DBC).reads()
    dog = Watchdog(rules, factor=3.0, start_grace_s=1.0)
    dog.start(100.0)
    assert dog.stale(100.9) == []  # within the start grace
    assert {s.frame for s in dog.stale(101.1)} == {'BMS_Pack', 'MCU_Status', 'MCU_PhaseCurrents'}
    for name in ('BMS_Pack', 'MCU_Status', 'MCU_PhaseCurrents'):
        dog.seen(name, 101.0)
    assert dog.stale(101.029) == []  # 3 x 10 ms
    late = dog.stale(101.031)
    assert [s.frame for s in late] == ['BMS_Pack', 'MCU_Status', 'MCU_PhaseCurrents']
    assert late[0].text() == ('watchdog: frame BMS_Pack (BMS_PackVoltage, BMS_PackCurrent, '
                              'BMS_SoC, BMS_PackTemperature) not received for 0.031 s, '
                              'limit 0.03 s')


def test_hold_latest_holds_between_frames_and_each_takes_them_in_order() -> None:
    hold = FrameHold(('BMS_Pack',), 'latest')
    assert hold.take() is None  # nothing to hold yet
    hold.put('BMS_Pack', {'voltage_v': 70.0})
    assert hold.take() == {'voltage_v': 70.0}
    assert hold.take() == {'voltage_v': 70.0} and hold.held_steps == 1
    hold.put('BMS_Pack', {'voltage_v': 71.0})
    hold.put('BMS_Pack', {'voltage_v': 72.0})
    assert hold.take() == {'voltage_v': 72.0}  # the newest wins
    each = FrameHold(('BMS_Pack',), 'each')
    each.put('BMS_Pack', {'voltage_v': 71.0})
    each.put('BMS_Pack', {'voltage_v': 72.0})
    assert [each.take(), each.take(), each.take()] == [{'voltage_v': 71.0},
                                                       {'voltage_v': 72.0}, None]
