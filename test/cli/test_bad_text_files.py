"""A parameter file or study spec that is not UTF-8 text: one line naming the file, exit 2, in
every command that reads one (replay, route, component, compare, sweep, sensitivity, cycle)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dtwin_ros.cli.main import main
from dtwin_ros.errors import DtwinError
from dtwin_ros.hardware.can_map import load_map
from dtwin_ros.textfile import read_text

REPO = Path(__file__).resolve().parents[2]
RIDE = REPO / 'data' / 'real' / 'dualemobility' / 'e-bike' / 'trip_3.csv'
CYCLE = REPO / 'test' / 'data' / 'wmtc_part1.csv'
CELL = REPO / 'test' / 'data' / 'nissan_leaf_cell' / \
    'NissanLeaf-cell-Low-Current-HPPC-25C-2_21000-29500s.csv.gz'
LATIN1 = 'battery:\n  ros__parameters:\n    capacity_ah: 45.0  # 45 Ah, Table 6 (mesur\u00e9)\n'


@pytest.fixture
def bad(tmp_path: Path) -> Path:
    path = tmp_path / 'latin1.yaml'
    path.write_bytes(LATIN1.encode('latin-1'))  # 0xe9 alone is not UTF-8
    return path


COMMANDS = {
    'replay': lambda f: ['replay', '--config', f, '--engine', 'fused'],
    'route': lambda f: ['route', str(RIDE), '--config', f],
    'component': lambda f: ['component', 'battery', str(CELL), '--config', f],
    'cycle': lambda f: ['cycle', str(CYCLE), '--config', f],
    'compare': lambda f: ['compare', f, str(REPO / 'config' / 'roam_air.yaml'), str(CYCLE),
                          '--workers', '0'],
    'sweep': lambda f: ['sweep', f, '--workers', '0'],
    'sensitivity': lambda f: ['sensitivity', f, '--workers', '0'],
}


@pytest.mark.parametrize('command', sorted(COMMANDS))
def test_a_non_utf8_file_is_one_line_and_exit_2(command: str, bad: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    argv = COMMANDS[command](str(bad))
    assert main([*argv, '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    what = 'spec file' if command in ('sweep', 'sensitivity') else 'parameter file'
    offset = LATIN1.index('\u00e9')
    assert err == (f'dtwin: error: {bad}: not UTF-8 text (byte 0xe9 at offset {offset}), '
                   f'expected a {what}\n')
    assert not (tmp_path / 'out').exists() or not any((tmp_path / 'out').iterdir())


def test_read_text_names_each_failure(tmp_path: Path) -> None:
    with pytest.raises(DtwinError, match=r'^\S+nothing\.yaml: parameter file not found$'):
        read_text(tmp_path / 'nothing.yaml', 'parameter file')
    with pytest.raises(DtwinError, match=r': is a directory, expected a spec file$'):
        read_text(tmp_path, 'spec file')
    (tmp_path / 'ok.yaml').write_text('a: \u00e9\n', encoding='utf-8')
    assert read_text(tmp_path / 'ok.yaml', 'spec file') == 'a: \u00e9\n'


def test_a_non_utf8_signal_map_is_one_line(bad: Path) -> None:
    with pytest.raises(DtwinError, match=r'not UTF-8 text \(byte 0xe9 at offset \d+\), '
                                         r'expected a signal map$'):
        load_map(bad, REPO / 'config' / 'can' / 'generic.dbc')


@pytest.mark.parametrize('command', [['component', 'battery'], ['import'], ['route'],
                                     ['characterise', 'hppc'], ['cycle']])
def test_a_non_utf8_csv_is_one_line_without_python_names(command: list[str], tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    path = tmp_path / 'latin1.csv'
    path.write_bytes('time_s,current_a,voltage_v,\u00e9t\u00e9\n0,1,3.7,0\n1,1,3.7,0\n'
                     .encode('latin-1'))
    assert main([*command, str(path), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'not UTF-8 text (byte 0xe9' in err and str(path) in err
    assert 'UnicodeDecodeError' not in err and 'codec' not in err
