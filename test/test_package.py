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
