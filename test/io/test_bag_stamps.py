"""A trip bag whose telemetry repeats stamps or has them out of order: counted, reported in
report.json and on the terminal, and handled (repeats dropped, order restored)."""

import json

import numpy as np
from mcap.reader import make_reader
from mcap.writer import Writer
from support.from_run import synthetic_trip_record

from dtwin_ros.cli.main import main
from dtwin_ros.io.bag import in_stamp_order, read_trip_bag, write_trip_bag

SWAPPED = (10, 20, 30)  # /telemetry/motor messages written after the one that follows them


def rewrite(source, target):
    """Copy an MCAP trip bag, every /telemetry/battery message twice and three pairs of
    /telemetry/motor messages in swapped order (log times swapped with them)."""
    with open(source, 'rb') as stream:
        reader = make_reader(stream)
        profile = reader.get_header().profile
        records = list(reader.iter_messages())
    with open(target, 'wb') as out:
        writer = Writer(out)
        writer.start(profile=profile, library='test')
        schemas, channels = {}, {}
        motor = [i for i, (_, c, _) in enumerate(records) if c.topic == '/telemetry/motor']
        order = list(range(len(records)))
        for n in SWAPPED:
            a, b = motor[n], motor[n + 1]
            order[a], order[b] = order[b], order[a]
        for slot, index in enumerate(order):
            schema, channel, message = records[index]
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id],
                    dict(channel.metadata))
            log_time = records[slot][2].log_time  # the slot's time: file order = log order
            copies = 2 if channel.topic == '/telemetry/battery' else 1
            for _ in range(copies):
                writer.add_message(channels[channel.id], log_time, message.data, log_time)
        writer.finish()
    return target


def test_in_stamp_order_counts_repeats_and_reordering():
    ns = np.array([0, 10, 10, 30, 20, 40, 40, 40])
    values = np.arange(8.0).reshape(8, 1)
    kept_ns, kept, counts = in_stamp_order(ns, values)
    assert counts == {'repeated': 3, 'out_of_order': 1}
    assert kept_ns.tolist() == [0, 10, 20, 30, 40]
    assert kept[:, 0].tolist() == [0.0, 1.0, 4.0, 3.0, 5.0]  # the first message of each stamp


def test_a_bag_with_repeated_and_swapped_stamps_replays_and_reports_them(tmp_path, capsys):
    good = write_trip_bag(tmp_path / 'good.mcap', synthetic_trip_record(20.0, noise=0.5))
    bad = rewrite(good, tmp_path / 'repeats.mcap')
    trip, clean = read_trip_bag(bad), read_trip_bag(good)
    n_battery = clean.battery.t_s.size
    assert trip.stamp_issues['/telemetry/battery'] == {'repeated': n_battery, 'out_of_order': 0}
    assert trip.stamp_issues['/telemetry/motor'] == {'repeated': 0,
                                                     'out_of_order': len(SWAPPED)}
    assert trip.stamp_issues['/gps/fix'] == {'repeated': 0, 'out_of_order': 0}
    np.testing.assert_array_equal(trip.battery.t_s, clean.battery.t_s)  # handled: as if clean
    np.testing.assert_array_equal(trip.motor.speed_rad_s, clean.motor.speed_rad_s)

    out_bad, out_good = tmp_path / 'out_bad', tmp_path / 'out_good'
    assert main(['replay', str(bad), '--engine', 'fused', '--out', str(out_bad)]) == 0
    err = capsys.readouterr().err
    assert f'/telemetry/battery: {n_battery} repeated stamps' in err
    assert f'/telemetry/motor: 0 repeated stamps (first message kept), {len(SWAPPED)} out of ' \
           'order' in err
    assert main(['replay', str(good), '--engine', 'fused', '--out', str(out_good)]) == 0
    report = json.loads((out_bad / 'report.json').read_text())
    clean_report = json.loads((out_good / 'report.json').read_text())
    assert report['bag_stamps'] == {
        '/telemetry/battery': {'repeated': n_battery, 'out_of_order': 0},
        '/telemetry/motor': {'repeated': 0, 'out_of_order': len(SWAPPED)}}
    assert clean_report['bag_stamps'] == {}
    for signal in ('battery_power', 'motor_speed', 'terminal_voltage', 'energy'):
        assert report[signal] == clean_report[signal]  # the same scores as the clean bag
