"""Several `dtwin replay` runs at once on one machine never hear each other: each holds its own
ROS domain (engines/domains.py), prints how to join it, and gives the same outputs as alone."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from support.from_run import synthetic_trip_record

from dtwin_ros.engines.domains import ISOLATED_DOMAINS, acquire_domain, isolated_domain
from dtwin_ros.io.bag import write_trip_bag

pytestmark = pytest.mark.slow  # several replay processes at once

TOGETHER = 3
SCORES = ('battery_power', 'motor_speed', 'terminal_voltage', 'energy')


def replay(bag: Path, out: Path) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}  # the user's default
    return subprocess.Popen([sys.executable, '-m', 'dtwin_ros.cli.main', 'replay', str(bag),
                             '--engine', 'composed', '--duration', '6', '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def finished(process: subprocess.Popen) -> str:
    out, err = process.communicate(timeout=600)
    assert process.returncode == 0, err
    return err


def test_replays_started_together_each_give_the_outputs_of_a_replay_alone(tmp_path):
    bag = write_trip_bag(tmp_path / 'trip.mcap', synthetic_trip_record(10.0, noise=0.5))
    finished(replay(bag, tmp_path / 'alone'))
    alone = json.loads((tmp_path / 'alone' / 'report.json').read_text())
    runs = [replay(bag, tmp_path / f'run{i}') for i in range(TOGETHER)]
    errs = [finished(p) for p in runs]
    domains = [int(re.search(r'join it with: ROS_DOMAIN_ID=(\d+) dtwin dashboard', e)[1])
               for e in errs]
    assert len(set(domains)) == TOGETHER and all(d in ISOLATED_DOMAINS for d in domains)
    for i in range(TOGETHER):
        report = json.loads((tmp_path / f'run{i}' / 'report.json').read_text())
        assert report['complete'] is True
        assert report['sim']['steps'] == alone['sim']['steps'] == 6000
        for key in SCORES:
            assert report[key] == alone[key], key


def test_domain_ids_are_exclusive_while_held_and_free_after(tmp_path, monkeypatch):
    monkeypatch.setenv('DTWIN_DOMAIN_LOCK_DIR', str(tmp_path))
    ids = (40, 41)
    with isolated_domain(ids) as first:
        second, handle = acquire_domain(ids)
        assert {first, second} == set(ids)
        with pytest.raises(Exception, match='no free ROS domain id in 40-41'):
            acquire_domain(ids)
        handle.close()
        with isolated_domain(ids) as again:
            assert again == second
    # a lock held by another process counts too, and dies with it
    holder = subprocess.Popen(
        [sys.executable, '-c', 'import sys, time\n'
         'from dtwin_ros.engines.domains import acquire_domain\n'
         'domain_id, _ = acquire_domain((40,))\nprint(domain_id, flush=True)\ntime.sleep(60)'],
        stdout=subprocess.PIPE, text=True, env={**os.environ, 'DTWIN_DOMAIN_LOCK_DIR':
                                                 str(tmp_path)})
    try:
        assert holder.stdout.readline().strip() == '40'
        with isolated_domain(ids) as taken:
            assert taken == 41
    finally:
        holder.kill()
        holder.wait(timeout=10)
    with isolated_domain((40,)) as freed:
        assert freed == 40


def test_the_users_own_domain_is_never_chosen(tmp_path, monkeypatch):
    monkeypatch.setenv('DTWIN_DOMAIN_LOCK_DIR', str(tmp_path))
    monkeypatch.setenv('ROS_DOMAIN_ID', '40')
    with isolated_domain((40, 41)) as domain_id:
        assert domain_id == 41
