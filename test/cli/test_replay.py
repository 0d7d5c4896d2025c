"""`dtwin replay` and `dtwin validate`: files, tables, engine choice, Ctrl-C, bad input."""

import json
import os
import socket
import subprocess
import sys

import pytest
from mcap.reader import make_reader
from mcap_ros2.writer import Writer as McapRos2Writer
from support.from_run import synthetic_trip_record

from dtwin_ros.cli import replay as replay_cli
from dtwin_ros.cli.main import main
from dtwin_ros.engines import request
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.errors import DtwinError
from dtwin_ros.io.bag import write_trip_bag
from dtwin_ros.io.outputs import OutputsWriter, iter_outputs
from dtwin_ros.nodes.dashboard import live as dashboard_live
from dtwin_ros.nodes.dashboard import server as dashboard_server
from dtwin_ros.progress import Progress
from dtwin_ros.replay import pipeline
from dtwin_ros.replay.scoring import REPORT_KEYS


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
    monkeypatch.setitem(request.ENGINES, 'composed', ('dtwin_ros.engines.no_such', 'run'))
    assert main(['replay', str(bag), '--out', str(tmp_path), '--duration', '5']) == 0
    captured = capsys.readouterr()
    assert 'note: engine composed is not available' in captured.err
    assert json.loads((tmp_path / 'report.json').read_text())['engine'] == 'fused'


def test_missing_engine_asked_for_is_an_error(tmp_path, bag, capsys, monkeypatch):
    monkeypatch.setitem(request.ENGINES, 'distributed', ('dtwin_ros.engines.no_such', 'run'))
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
    assert '/telemetry/battery' in err and str(path) in err and err.count('\n') == 1


def test_validate_summarises_several_trips(tmp_path, bag, capsys):
    out = tmp_path / 'validation'
    argv = ['validate', str(bag), str(bag), '--engine', 'fused', '--out', str(out),
            '--no-outputs', '--duration', '10']
    assert main(argv) == 0
    stdout = capsys.readouterr().out
    rows = [line for line in stdout.splitlines() if line.startswith('synthetic twin trip')]
    assert len(rows) == 2 and 'r power' in stdout
    assert stdout.count('note: synthetic twin trip: only 10 s compared') == 2  # short spans
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['engine'] == 'fused' and len(summary['trips']) == 2
    assert summary['summary']['trips'] == 2 and summary['summary']['complete'] is True
    assert summary['summary']['min_r_battery_power'] > 0.9
    assert (out / 'trip_a' / 'report.json').exists() and (out / 'trip_a_2' / 'report.md').exists()
    assert not (out / 'trip_a' / 'outputs.mcap').exists()
    summary_md = (out / 'summary.md').read_text()  # where each trip's energy went
    assert '## Energy breakdown' in summary_md and '| aero (Wh) |' in summary_md
    assert all(t['breakdown']['terminal_wh'] > 0 for t in summary['trips'])


def test_replay_writes_report_html(tmp_path, bag, capsys):
    assert main(['replay', str(bag), '--engine', 'fused', '--out', str(tmp_path),
                 '--duration', '10']) == 0
    captured = capsys.readouterr()
    assert captured.err == ''  # stderr is not a terminal: no progress, no messages
    html = (tmp_path / 'report.html').read_text()
    for selector in ('id="plot-voltage"', 'id="plot-power"', 'id="plot-speed"',
                     'id="table-12"', 'id="map"', 'id="table-breakdown"'):
        assert selector in html
    assert '<svg' in html and 'id="incomplete"' not in html
    assert str(tmp_path / 'report.html') in captured.out.splitlines()[-1]  # the "wrote" list


def test_interrupted_before_any_sample_still_writes_report_html(tmp_path, bag, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, 'run_engine', interrupted)
    assert main(['replay', str(bag), '--engine', 'fused', '--out', str(tmp_path)]) == 130
    html = (tmp_path / 'report.html').read_text()
    assert 'id="incomplete"' in html and 'id="plot-voltage"' in html  # the measured series
    assert 'id="table-13"' in html


def test_progress_printer_is_the_shared_progress():
    progress = replay_cli.progress_printer(replay_cli.load(None), overall_steps=5)
    assert isinstance(progress, Progress) and progress.overall_steps == 5
    assert progress.sim_s_per_unit['outputs'] == pytest.approx(10 * progress.dt_s)


class RecordingDashboard:
    """start_dashboard's LiveDashboard on a real server, recording the calls made to it."""

    instances: list = []

    def __init__(self, port):
        self.live = dashboard_server.LiveDashboard(port)
        self.url, self.calls = self.live.url, []
        RecordingDashboard.instances.append(self)

    def new_run(self, prepared=None):
        self.calls.append('new_run')
        self.live.new_run(prepared)

    def update(self, channels, complete_columns):
        self.calls.append('update')
        self.live.update(channels, complete_columns)

    def publish_result(self, result):
        self.calls.append(('publish_result', result.channels.shape[1]))
        self.live.publish_result(result)

    def stop(self):
        self.calls.append('stop')
        self.live.stop()


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def port_is_free(port):
    with socket.socket() as s:
        try:
            s.bind(('127.0.0.1', port))
        except OSError:
            return False
        return True


def test_replay_dashboard_serves_the_fused_run_then_stops(tmp_path, bag, capsys, monkeypatch):
    RecordingDashboard.instances.clear()
    monkeypatch.setattr(dashboard_live, 'start_dashboard', RecordingDashboard)
    port = free_port()
    assert main(['replay', str(bag), '--engine', 'fused', '--out', str(tmp_path),
                 '--duration', '5', '--dashboard', str(port)]) == 0
    assert f'ws://127.0.0.1:{port}' in capsys.readouterr().err
    (dash,) = RecordingDashboard.instances
    # the fused engine takes no `live` hook: the whole run is published after it, then stop
    assert dash.calls == ['new_run', ('publish_result', 501), 'stop']
    assert port_is_free(port)


def test_replay_dashboard_port_0_picks_a_free_port(tmp_path, bag, capsys):
    assert main(['replay', str(bag), '--engine', 'fused', '--out', str(tmp_path),
                 '--duration', '2', '--dashboard', '0']) == 0
    err = capsys.readouterr().err
    assert 'dashboard on ws://127.0.0.1:' in err and 'ws://127.0.0.1:0 ' not in err


def test_live_hook_reaches_an_engine_that_takes_it(tmp_path, bag, monkeypatch):
    """A graph engine (`live=` keyword) gets dash.update; the tail is published after it."""
    fused = pipeline.get_engine('fused')

    class LiveEngine:
        name, graph = 'live', False  # calls `live`, but has no trip player

        def run(self, req: RunRequest):
            result = fused.run(req.with_(live=None))
            req.live(result.channels, result.channels.shape[1] - 1)  # all but the last column
            return result

    monkeypatch.setattr(pipeline, 'get_engine', lambda name: LiveEngine())
    RecordingDashboard.instances.clear()
    monkeypatch.setattr(dashboard_live, 'start_dashboard', RecordingDashboard)
    assert main(['replay', str(bag), '--engine', 'fused', '--out', str(tmp_path),
                 '--duration', '3', '--dashboard', str(free_port())]) == 0
    (dash,) = RecordingDashboard.instances
    assert dash.calls == ['new_run', 'update', ('publish_result', 301), 'stop']


def test_replay_dashboard_on_a_busy_port_is_exit_2_naming_it(tmp_path, bag, capsys):
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(['replay', str(bag), '--engine', 'fused', '--out', str(tmp_path),
                     '--dashboard', str(port)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('dtwin: error: ') and str(port) in err and err.count('\n') == 1
    assert not (tmp_path / 'report.json').exists()  # nothing ran


def test_validate_dashboard_serves_each_trip(tmp_path, bag, monkeypatch):
    RecordingDashboard.instances.clear()
    monkeypatch.setattr(dashboard_live, 'start_dashboard', RecordingDashboard)
    assert main(['validate', str(bag), str(bag), '--engine', 'fused', '--out', str(tmp_path),
                 '--no-outputs', '--duration', '2', '--dashboard', str(free_port())]) == 0
    (dash,) = RecordingDashboard.instances
    assert dash.calls == ['new_run', ('publish_result', 201)] * 2 + ['stop']


def test_engine_failure_with_a_partial_result_is_scored_then_reported(tmp_path, bag, capsys,
                                                                    monkeypatch):
    real_run_engine = pipeline.run_engine

    class AbortedError(DtwinError):
        def __init__(self, message, partial):
            super().__init__(message)
            self.partial = partial

    def aborting(name, req):
        partial = real_run_engine(name, req.with_(duration_s=12.0))
        raise AbortedError('vehicle: no /motor/joint_state message for step 12001', partial)

    monkeypatch.setattr(pipeline, 'run_engine', aborting)
    assert main(['replay', str(bag), '--engine', 'fused', '--out', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert 'error: vehicle: no /motor/joint_state' in err and 'report.json' in err
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['complete'] is False and report['aborted'].startswith('vehicle:')
    assert report['compared_s'] == pytest.approx(12.0) and report['battery_power']['r'] > 0.9
    assert message_counts(tmp_path / 'outputs.mcap')['/battery/state'] == 1201


def test_realtime_and_external_need_a_graph_engine(tmp_path, bag, capsys):
    code = main(['replay', str(bag), '--engine', 'fused', '--realtime', '--out', str(tmp_path)])
    assert code == 2
    assert '--realtime and --external need a graph engine' in capsys.readouterr().err


def test_external_is_passed_to_a_graph_engine(tmp_path, bag, capsys, monkeypatch):
    seen = {}

    class StandIn:
        name, graph = 'composed', False  # no trip player: a bare stand-in

        def run(self, req: RunRequest):
            seen.update(realtime=req.realtime, external=req.external, domain=req.domain_id)
            raise DtwinError('stand-in engine stops here')

    monkeypatch.setattr(pipeline, 'get_engine', lambda name: StandIn())
    code = main(['replay', str(bag), '--engine', 'composed', '--realtime', '--external',
                 'battery', '--out', str(tmp_path)])
    assert code == 2 and 'stand-in engine stops here' in capsys.readouterr().err
    # a run meant to meet hardware stays on the user's domain (ROS_DOMAIN_ID: None here)
    assert seen == {'realtime': True, 'external': ('battery',), 'domain': None}


def test_compile_time_is_reported_apart_from_the_run(tmp_path, bag):
    """A fresh numba cache (a new clone): the fused loop compiles before the run; report.json
    and the summary line give that time as compile_s, outside wall_s and the real-time factor."""
    env = {**os.environ, 'XDG_CACHE_HOME': str(tmp_path / 'fresh_cache')}
    out = tmp_path / 'out'
    done = subprocess.run([sys.executable, '-m', 'dtwin_ros.cli.main', 'replay', str(bag),
                           '--engine', 'fused', '--duration', '5', '--out', str(out)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    sim = json.loads((out / 'report.json').read_text())['sim']
    assert sim['compile_s'] > sim['wall_s'] > 0  # compiling takes seconds; 5 s of ride, ms
    assert sim['realtime_factor'] == pytest.approx(5.0 / sim['wall_s'], rel=1e-6)
    assert f'compile/cache load {sim["compile_s"]:.2f} s before the run' in done.stdout
    assert any((tmp_path / 'fresh_cache' / 'dtwin_ros').iterdir())  # it did compile afresh
