"""The package as ROS and pip see it: licence, manifest dependencies, launch file."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TEST_ONLY = {'pytest', 'ruff', 'wheel', 'import-linter'}
# PyPI name -> rosdep key where the key is not python3-<name> (rosdep/python.yaml, base.yaml).
ROSDEP_ALIASES = {'pyyaml': 'python3-yaml', 'pyserial': 'python3-serial',
                  'python-can': 'python3-can'}


def manifest() -> ET.Element:
    return ET.parse(REPO / 'package.xml').getroot()


def pinned_requirements() -> list[str]:
    names = []
    for line in (REPO / 'requirements.txt').read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            names.append(re.split(r'[=<>!~\[ ]', line, maxsplit=1)[0].lower())
    return names


def candidate_keys(name: str) -> set[str]:
    """The keys a PyPI requirement may appear under in package.xml."""
    if name.startswith('ros-kilted-'):
        return {name.removeprefix('ros-kilted-').replace('-', '_')}
    keys = {name, f'python3-{name}', f'python3-{name}-pip'}
    if name in ROSDEP_ALIASES:
        keys.add(ROSDEP_ALIASES[name])
    return keys


def test_package_xml_names_every_runtime_pin_of_requirements() -> None:
    depends = {e.text.strip().lower() for e in manifest().iter('exec_depend')}
    missing = [name for name in pinned_requirements()
               if name not in TEST_ONLY and not candidate_keys(name) & depends]
    assert not missing, f'package.xml has no <exec_depend> for {missing}'


def test_licence_file_matches_setup_and_manifest() -> None:
    assert manifest().findtext('license') == 'Apache-2.0'
    assert "license='Apache-2.0'" in (REPO / 'setup.py').read_text()
    text = (REPO / 'LICENSE').read_text()
    assert 'Apache License' in text and 'Version 2.0, January 2004' in text


def setup_kwargs(monkeypatch) -> dict:  # noqa: ANN001
    """What setup.py hands setuptools.setup (run from the repo root, as pip does)."""
    import runpy

    import setuptools

    seen: dict = {}
    monkeypatch.setattr(setuptools, 'setup', lambda **kw: seen.update(kw))
    monkeypatch.chdir(REPO)
    runpy.run_path(str(REPO / 'setup.py'), run_name='__main__')
    return seen


def console_scripts(kwargs: dict) -> dict[str, str]:
    return dict(line.replace(' ', '').split('=', 1)
                for line in kwargs['entry_points']['console_scripts'])


def known_parameters(executable: str) -> set[str]:
    from dtwin_ros.nodes.dashboard.node import PARAMETERS as DASHBOARD
    from dtwin_ros.nodes.twin.run_params import run_parameters
    from dtwin_ros.params import SCHEMA, SHARED
    from dtwin_ros.replay.player_main import PARAMETERS as PLAYER
    from dtwin_ros.replay.validator_main import PARAMETERS as VALIDATOR

    harness = {'trip_player': PLAYER, 'validator': VALIDATOR, 'dashboard': DASHBOARD}
    if executable in harness:
        return set(harness[executable])
    return {*SCHEMA[executable], *SHARED, *run_parameters(executable)}


def substitute(text: str, args: dict[str, str]) -> str:
    """launch's $(find-pkg-share dtwin_ros) -> the repository (what setup.py installs there),
    $(var NAME) -> the argument's default."""
    for _ in range(5):
        text = text.replace('$(find-pkg-share dtwin_ros)', str(REPO))
        text = re.sub(r'\$\(var (\w+)\)', lambda m: args[m.group(1)], text)
    assert '$(' not in text, f'unresolved substitution in {text!r}'
    return text


def test_twin_launch_file_runs_installed_executables_with_existing_files(monkeypatch) -> None:
    launch = REPO / 'launch' / 'twin.launch.xml'
    root = ET.parse(launch).getroot()
    assert root.tag == 'launch'
    args = {a.get('name'): a.get('default') for a in root.iter('arg')}
    kwargs = setup_kwargs(monkeypatch)
    scripts = console_scripts(kwargs)
    installed = {dest: files for dest, files in kwargs['data_files']}
    assert 'launch/twin.launch.xml' in installed['share/dtwin_ros/launch']
    nodes = root.findall('node')
    assert {n.get('exec') for n in nodes} == {'battery', 'controller', 'motor', 'vehicle',
                                               'trip_player', 'validator', 'dashboard'}
    for node in nodes:
        exe = node.get('exec')
        assert node.get('pkg') == 'dtwin_ros'
        assert exe in scripts, f'{exe}: not a console script of setup.py'
        known = known_parameters(exe)
        for param in node.findall('param'):
            if param.get('from') is not None:
                path = Path(substitute(param.get('from'), args))
                assert path.is_file(), f'{exe}: parameter file {path} does not exist'
                installed_as = str(path.relative_to(REPO))
                assert any(installed_as in files for files in installed.values()), \
                    f'{installed_as}: not installed by setup.py'
            else:
                assert param.get('name') in known, f'{exe}: unknown parameter {param.get("name")}'
                substitute(param.get('value'), args)
    assert Path(substitute(args['bag'], args)).is_file()
