"""Every `dtwin ... --help` speaks of user-level things: no internal module paths, no Python
names. Walks the real parser, so a new sub-command is checked too."""

from __future__ import annotations

import argparse
import re

import pytest

from dtwin_ros.cli.main import build_parser, main

INTERNAL = re.compile(r'dtwin_ros\.\w|\b\w+\.py\b|\b(?:trips|nodes|engines|models|'
                      r'characterisation|cli|harness|twin)/\w|`[A-Za-z_]+\.[A-Za-z_.]+`')


def commands(parser: argparse.ArgumentParser, words: tuple[str, ...] = ()):
    yield words, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from commands(sub, (*words, name))


ALL = list(commands(build_parser()))


def test_the_walk_finds_every_sub_command() -> None:
    names = {' '.join(words) for words, _ in ALL}
    assert {'replay', 'validate', 'cycle', 'import', 'characterise', 'dashboard',
            'characterise hppc', 'characterise coastdown', 'characterise motor',
            'characterise regen'} <= names


@pytest.mark.parametrize('words', [words for words, _ in ALL], ids=lambda w: ' '.join(w) or
                         'dtwin')
def test_help_names_no_internal_module(words, capsys) -> None:
    with pytest.raises(SystemExit) as caught:
        main([*words, '--help'])
    assert caught.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith('usage: dtwin')
    found = [text[max(0, m.start() - 40):m.end() + 20] for m in INTERNAL.finditer(text)]
    assert not found, f'dtwin {" ".join(words)} --help names internals: {found}'


def test_the_pattern_catches_what_it_should() -> None:
    for bad in ('see replay/pipeline.py', 'dtwin_ros.nodes.dashboard', '`dtwin_ros.progress`',
                '(see characterisation/motor_tests)', 'nodes/live'):
        assert INTERNAL.search(bad), bad
    for fine in ('config/roam_air.yaml', 'docs/DASHBOARD.md', 'report.json', 'OUT/report.md',
                 'ws://127.0.0.1:PORT', 'share/dtwin_ros/bags'):
        assert not INTERNAL.search(fine), fine
