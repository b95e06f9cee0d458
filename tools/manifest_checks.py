"""Checks that an ament_python package's package.xml, setup.py and code agree.

Used by each package's ``test/test_package_manifest.py``. A robot installs dependencies with
rosdep from package.xml, so an import that package.xml does not declare works here (the venv has
everything) and breaks on the robot: this catches it.
"""
from __future__ import annotations

import ast
import importlib
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

# Python top-level module -> rosdep key that provides it on Ubuntu 24.04 / ROS 2 Jazzy.
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'cv2': 'python3-opencv',
    'serial': 'python3-serial',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'rosbags': 'python3-rosbags-pip',
    'mcap': 'python3-mcap-pip',
    'mcap_ros2': 'python3-mcap-ros2-support-pip',
    'zstandard': 'python3-zstandard',
    'lz4': 'python3-lz4',
    'websockets': 'python3-websockets',
    'foxglove': 'python3-foxglove-sdk-pip',
    'playwright': 'python3-playwright-pip',
    'hypothesis': 'python3-hypothesis',
    'pytest': 'python3-pytest',
    'rclpy': 'rclpy',
    'ament_index_python': 'ament_index_python',
    'builtin_interfaces': 'builtin_interfaces',
}


def _deps(root: ET.Element, *tags: str) -> set[str]:
    return {e.text.strip() for t in tags for e in root.findall(t) if e.text}


def _console_scripts(setup_py: Path) -> list[str]:
    tree = ast.parse(setup_py.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    assert isinstance(value, ast.List)
                    return [ast.literal_eval(e) for e in value.elts]
    return []


def _imports(path: Path) -> set[str]:
    mods: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            mods.update(a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            mods.add(node.module.split('.')[0])
    return mods


def _repo_tools() -> set[str]:
    """Modules of the repository's tools/ folder, which tests import from the checkout."""
    return {p.stem for p in Path(__file__).resolve().parent.glob('*.py')}


def check_package(pkg_dir: Path) -> None:
    """Assert the manifest of the ament_python package in ``pkg_dir`` is consistent."""
    name = pkg_dir.name
    root = ET.parse(pkg_dir / 'package.xml').getroot()
    assert root.get('format') == '3', 'package.xml must be format 3'
    assert root.findtext('name') == name
    assert root.findtext('export/build_type') == 'ament_python'
    setup_text = (pkg_dir / 'setup.py').read_text()
    assert f"version='{root.findtext('version')}'" in setup_text, 'setup.py version != package.xml'
    assert (pkg_dir / 'resource' / name).is_file(), 'missing ament index marker resource/<pkg>'
    assert 'script_dir=$base/lib/' + name in (pkg_dir / 'setup.cfg').read_text()

    runtime = _deps(root, 'depend', 'exec_depend')
    testing = runtime | _deps(root, 'test_depend')
    stdlib = set(sys.stdlib_module_names)
    helpers = {p.stem for p in (pkg_dir / 'test').glob('*.py')}  # the tests' own modules
    for files, declared, what in (
        (list((pkg_dir / name).rglob('*.py')), runtime, 'exec_depend'),
        (list((pkg_dir / 'test').rglob('*.py')), testing, 'test_depend'),
    ):
        for f in files:
            for mod in (_imports(f) - stdlib - {name, 'setuptools', 'conftest'} - _repo_tools()
                        - helpers):
                key = ROSDEP_KEYS.get(mod, mod)
                assert key in declared, f'{f.name} imports {mod!r}: add <{what}>{key}</{what}>'

    for entry in _console_scripts(pkg_dir / 'setup.py'):
        exe, target = (s.strip() for s in entry.split('='))
        module, func = target.split(':')
        assert module.startswith(name + '.'), f'{exe}: {module} is not in {name}'
        assert callable(getattr(importlib.import_module(module), func)), f'{exe}: {target}'
