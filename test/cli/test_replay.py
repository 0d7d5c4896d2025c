"""`dtwin replay` and `dtwin validate`: files, tables, engine choice, Ctrl-C, bad input."""

import io
import json
import time

import pytest
from mcap.reader import make_reader
from mcap_ros2.writer import Writer as McapRos2Writer

from dtwin_ros.cli import replay as replay_cli
from dtwin_ros.cli.main import main
from dtwin_ros.cli.progress import ProgressPrinter
from dtwin_ros.errors import DtwinError
from dtwin_ros.trips import pipeline
from dtwin_ros.trips.bagfile import write_trip_bag
from dtwin_ros.trips.from_run import synthetic_trip_record
from dtwin_ros.trips.outputs import OutputsWriter, iter_outputs
from dtwin_ros.trips.validation import REPORT_KEYS


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'trip_a.mcap'
    return write_trip_bag(path, synthetic_trip_record(30.0, noise=0.5))


def message_counts(path):
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    return {c.topic: summary.statistics.channel_message_counts.get(c.id, 0)
            for c in summary.channels.values()}


def test_replay_writes_reports_and_prints_the_tables(tmp_path, bag, capsys):
    out = tmp_path / 'out'
    assert main(['replay', str(bag), '--engine', 'fused', '--out', str(out)]) == 0
    stdout = capsys.readouterr().out
    for title in ('Table 11', 'Table 12', 'Table 13', 'Table 14'):
        assert title in stdout
    assert 'synthetic twin trip' in stdout and 'real time' in stdout
    report = json.loads((out / 'report.json').read_text())
    for key, inner in REPORT_KEYS.items():
        assert key in report and all(sub in report[key] for sub in inner or ())
    assert report['complete'] is True and report['engine'] == 'fused'
    assert report['battery_power']['r'] > 0.9 and report['motor_speed']['r'] > 0.9
    assert (out / 'report.md').exists() and (out / 'predicted_vs_measured.png').exists()
    counts = message_counts(out / 'outputs.mcap')
    assert counts['/battery/state'] == 3001 and counts['/vehicle/odom'] == 31


def test_default_engine_falls_back_to_fused_with_a_note(tmp_path, bag, capsys, monkeypatch):
    monkeypatch.setitem(pipeline.ENGINES, 'composed', ('dtwin_ros.engines.no_such', 'run'))
    assert main(['replay', str(bag), '--out', str(tmp_path), '--duration', '5']) == 0
    captured = capsys.readouterr()
    assert 'note: engine composed is not available' in captured.err
    assert json.loads((tmp_path / 'report.json').read_text())['engine'] == 'fused'


def test_missing_engine_asked_for_is_an_error(tmp_path, bag, capsys, monkeypatch):
    monkeypatch.setitem(pipeline.ENGINES, 'distributed', ('dtwin_ros.engines.no_such', 'run'))
    assert main(['replay', str(bag), '--engine', 'distributed', '--out', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error: engine distributed is not available')
    assert err.count('\n') == 1


def test_default_bag_is_the_first_sorted_mcap(tmp_path, monkeypatch):
    empty, bundled = tmp_path / 'empty', tmp_path / 'bags'
    empty.mkdir()
    bundled.mkdir()
    for name in ('trip2_b.mcap', 'trip1_a.mcap', 'notes.txt'):
        (bundled / name).write_bytes(b'')
    monkeypatch.setattr(replay_cli, 'bundled_bag_dirs', lambda: [empty, bundled])
    assert replay_cli.default_bag() == bundled / 'trip1_a.mcap'


def test_without_a_bundled_trip_the_synthetic_ride_runs(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(replay_cli, 'default_bag', lambda: None)
    assert main(['replay', '--engine', 'fused', '--duration', '20', '--out', str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert 'synthetic ride' in captured.err
    for word in ('Wh/km', 'km/h', 'min voltage', 'SoC change'):
        assert word in captured.out
    assert message_counts(tmp_path / 'outputs.mcap')['/battery/state'] == 2001


def test_ctrl_c_during_the_engine_leaves_readable_outputs(tmp_path, bag, capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, 'run_engine', interrupted)
    assert main(['replay', str(bag), '--engine', 'fused', '--out', str(tmp_path)]) == 130
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['complete'] is False and report['interrupted'] is True
    assert report['battery_power']['r'] is None
    assert all(count == 0 for count in message_counts(tmp_path / 'outputs.mcap').values())
    assert 'interrupted' in capsys.readouterr().err


def test_ctrl_c_while_writing_outputs_keeps_scores(tmp_path, bag, monkeypatch):
    original = OutputsWriter.write_step

    def write_step(self, *args, **kwargs):
        if self.messages >= 3000:
            raise KeyboardInterrupt
        original(self, *args, **kwargs)

    monkeypatch.setattr(OutputsWriter, 'write_step', write_step)
    assert main(['replay', str(bag), '--engine', 'fused', '--out', str(tmp_path)]) == 130
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['complete'] is False and report['battery_power']['r'] > 0.9
    written = sum(message_counts(tmp_path / 'outputs.mcap').values())
    assert 3000 <= written < 3004  # the step under way when Ctrl-C came is finished
    assert len(list(iter_outputs(tmp_path / 'outputs.mcap'))) == written


def test_corrupt_bag_is_one_line_naming_the_file(tmp_path, capsys):
    corrupt = tmp_path / 'corrupt.mcap'
    corrupt.write_bytes(b'\x89MCAP0\r\n' + b'garbage' * 100)
    assert main(['replay', str(corrupt), '--engine', 'fused', '--out', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error: ') and str(corrupt) in err and err.count('\n') == 1


def test_missing_topic_is_named(tmp_path, capsys):
    path = tmp_path / 'metadata_only.mcap'
    with open(path, 'wb') as stream:
        writer = McapRos2Writer(stream)
        schema = writer.register_msgdef('std_msgs/msg/String', 'string data')
        writer.write_message('/trip/metadata', schema, {'data': '{}'}, log_time=1)
        writer.finish()
    assert main(['validate', str(path), '--engine', 'fused', '--out', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert '/gps/fix' in err and str(path) in err and err.count('\n') == 1


def test_validate_summarises_several_trips(tmp_path, bag, capsys):
    out = tmp_path / 'validation'
    argv = ['validate', str(bag), str(bag), '--engine', 'fused', '--out', str(out),
            '--no-outputs', '--duration', '10']
    assert main(argv) == 0
    stdout = capsys.readouterr().out
    assert stdout.count('synthetic twin trip') == 2 and 'r power' in stdout
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['engine'] == 'fused' and len(summary['trips']) == 2
    assert summary['summary']['trips'] == 2 and summary['summary']['complete'] is True
    assert summary['summary']['min_r_battery_power'] > 0.9
    assert (out / 'trip_a' / 'report.json').exists() and (out / 'trip_a_2' / 'report.md').exists()
    assert not (out / 'trip_a' / 'outputs.mcap').exists()


def test_progress_only_on_a_terminal():
    quiet = io.StringIO()  # not a TTY
    printer = ProgressPrinter({'engine': 0.001}, stream=quiet)
    printer('engine', 500, 1000)
    printer.message('hello')
    assert quiet.getvalue() == ''
    loud = io.StringIO()
    printer = ProgressPrinter({'engine': 0.001}, stream=loud, enabled=True)
    printer('engine', 0, 1000)
    time.sleep(0.3)
    printer('engine', 500, 1000)
    printer('engine', 1000, 1000)
    printer.finish()
    text = loud.getvalue()
    assert '500/1,000 ( 50 %)' in text and 'sim 0.5 s' in text and 'real time' in text
    assert 'ETA' in text and text.endswith('\n')


def test_engine_failure_with_a_partial_result_is_scored_then_reported(tmp_path, bag, capsys,
                                                                    monkeypatch):
    real_run_engine = pipeline.run_engine

    class AbortedError(DtwinError):
        def __init__(self, message, partial):
            super().__init__(message)
            self.partial = partial

    def aborting(run, config, drive, duration_s, record_every=10, progress=None):
        partial = real_run_engine(run, config, drive, 12.0, record_every)
        raise AbortedError('vehicle: no /motor/joint_state message for step 12001', partial)

    monkeypatch.setattr(pipeline, 'run_engine', aborting)
    assert main(['replay', str(bag), '--engine', 'fused', '--out', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert 'error: vehicle: no /motor/joint_state' in err and 'report.json' in err
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['complete'] is False and report['aborted'].startswith('vehicle:')
    assert report['compared_s'] == pytest.approx(12.0) and report['battery_power']['r'] > 0.9
    assert message_counts(tmp_path / 'outputs.mcap')['/battery/state'] == 1201
