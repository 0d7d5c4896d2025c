"""`dtwin characterise regen` prints a short summary in words (no NaN walls); `characterise
coastdown` rejects a run given twice."""

from __future__ import annotations

import gzip
import re
import shutil
import sys
from pathlib import Path

import pytest

from dtwin_ros.cli.main import main

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_coastdown import write_runs  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
BAGS = sorted(str(p) for p in (REPO / 'bags').glob('*.mcap'))


@pytest.mark.slow
def test_regen_summary_of_the_bundled_trips_is_short_and_plain(capsys) -> None:
    assert len(BAGS) == 6
    assert main(['characterise', 'regen', *BAGS]) == 0
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert len(lines) <= 16, out  # was 82 lines, one per event
    assert 'nan' not in out.lower()
    # the bundled trips regenerate at every SoC they brake at: said in words, not "% (between"
    assert any(line.startswith('SoC threshold: not observed; every measured braking event '
                               'regenerated, up to SoC') for line in lines), out
    assert 'not observed %' not in out and '(between not observed)' not in out
    # Algorithm 1's 10 km/h lies in the bracket the events give (stopped at / still on at)
    speed = next(line for line in lines if line.startswith('minimum speed of regeneration: '))
    stopped = float(speed.split('stopped at ')[1].split(' km/h')[0])
    still_on = float(speed.split('still on at ')[1].split(' km/h')[0])
    assert stopped <= 10.0 <= still_on, speed
    assert any(line.startswith('not measured: ') for line in lines)
    assert lines[0].startswith('64 braking events in 6 bag(s): 8 slowed 5 km/h')


@pytest.mark.slow
def test_regen_events_flag_prints_one_line_per_event(capsys) -> None:
    assert main(['characterise', 'regen', *BAGS, '--events']) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if '  brake  ' in line or '  coast  ' in line]
    assert len(rows) == 64 + 15 and 'nan' not in out.lower()
    assert rows[0].startswith('trip1_flat_high_speed.mcap  brake  13.0  76.6  88.0  -  -')


def test_regen_summary_with_an_observed_threshold(regen_bags, capsys) -> None:
    bags = [str(regen_bags[soc]) for soc in (0.7, 0.94, 0.96)]
    assert main(['characterise', 'regen', *bags]) == 0
    out = capsys.readouterr().out
    threshold = next(line for line in out.splitlines() if line.startswith('SoC threshold: '))
    found = re.fullmatch(r'SoC threshold: ([\d.]+) % \(regeneration up to ([\d.]+) %, none '
                         r'from ([\d.]+) %\)', threshold)
    assert found, threshold
    value, low, high = map(float, found.groups())
    assert 94.0 < value < 96.0 and low < value < high
    assert 'coasting: no regeneration in' in out and 'nan' not in out.lower()


def test_coastdown_rejects_a_file_given_twice(tmp_path: Path, capsys) -> None:
    first, second = write_runs(tmp_path, unloaded=False, n_runs=2)
    assert main(['characterise', 'coastdown', str(first), str(second)]) == 0
    capsys.readouterr()
    cases = {
        'same path': [str(first), str(first)],
        'same file, another spelling': [str(first), str(tmp_path / '.' / first.name)],
        'a copy': [str(first), str(shutil.copy(first, tmp_path / 'copy.csv'))],
    }
    packed = tmp_path / 'packed.csv.gz'
    packed.write_bytes(gzip.compress(first.read_bytes()))
    cases['a compressed copy'] = [str(second), str(first), str(packed)]
    for name, files in cases.items():
        assert main(['characterise', 'coastdown', *files]) == 2, name
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and err.startswith(f'dtwin: error: {files[-1]}: '), name
        assert ('given twice' in err or 'the same data as' in err), name


def test_bad_values_are_named_by_their_flag(tmp_path: Path, capsys) -> None:
    runs = [str(p) for p in write_runs(tmp_path, unloaded=False, n_runs=2)]
    assert main(['characterise', 'coastdown', *runs, '--air-density', '-1']) == 2
    assert capsys.readouterr().err == 'dtwin: error: --air-density must be > 0, got -1\n'
    assert main(['characterise', 'regen', BAGS[0], '--mass-kg', '0']) == 2
    assert capsys.readouterr().err == \
        'dtwin: error: characterise regen: --mass-kg must be > 0, got 0\n'
