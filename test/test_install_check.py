"""The plain-install checks themselves: a package directory without __init__.py is reported.

(The full check, a plain build on a stand-in /opt/ros/jazzy, is tools/check_robot_path.sh, which
``make test`` runs; these tests prove its static part can fail.)
"""
from __future__ import annotations

from pathlib import Path

import install_check
import robot_prefix


def make_package(root: Path, name: str = 'pkg_a') -> Path:
    pkg = root / name
    (pkg / name / 'core').mkdir(parents=True)
    (pkg / 'setup.py').write_text("from setuptools import setup\nsetup(name='x', entry_points="
                                  "{'console_scripts': ['tool = pkg_a.cli:main']})\n")
    (pkg / name / '__init__.py').write_text('')
    (pkg / name / 'cli.py').write_text('def main():\n    pass\n')
    (pkg / name / 'core' / '__init__.py').write_text('')
    (pkg / name / 'core' / 'forces.py').write_text('X = 1\n')
    (pkg / 'test').mkdir()
    (pkg / 'test' / 'test_x.py').write_text('')  # tests are not installed, and not required to be
    return pkg


def test_layout_ok(tmp_path: Path) -> None:
    make_package(tmp_path)
    assert install_check.layout_errors(tmp_path) == []


def test_missing_init_is_reported_with_the_fix(tmp_path: Path) -> None:
    pkg = make_package(tmp_path)
    (pkg / 'pkg_a' / 'core' / '__init__.py').unlink()
    errors = install_check.layout_errors(tmp_path)
    assert len(errors) == 1
    assert 'pkg_a.core' in errors[0] and 'add ' in errors[0] and '__init__.py' in errors[0]


def test_nested_directory_without_init_is_reported(tmp_path: Path) -> None:
    pkg = make_package(tmp_path)
    (pkg / 'pkg_a' / 'core' / 'deep').mkdir()
    (pkg / 'pkg_a' / 'core' / 'deep' / 'm.py').write_text('')
    assert any('pkg_a.core.deep' in e for e in install_check.layout_errors(tmp_path))


def test_package_without_python_package(tmp_path: Path) -> None:
    pkg = make_package(tmp_path)
    (pkg / 'pkg_a' / '__init__.py').unlink()
    assert any('no Python package pkg_a/' in e for e in install_check.layout_errors(tmp_path))


def test_modules_and_console_scripts(tmp_path: Path) -> None:
    pkg = make_package(tmp_path)
    assert install_check.modules(pkg) == ['pkg_a', 'pkg_a.cli', 'pkg_a.core', 'pkg_a.core.forces']
    assert install_check.console_scripts(pkg / 'setup.py') == ['tool']


def test_the_workspace_layout_is_installable() -> None:
    src = Path(__file__).resolve().parents[1] / 'src'
    assert install_check.layout_errors(src) == []


def test_robot_prefix_requirement_names(tmp_path: Path) -> None:
    req = tmp_path / 'r.txt'
    req.write_text('# c\nrosbags==0.11.9\ntypes-PyYAML\nmcap_ros2.support>=1 ; python_version>"3"\n'
                   'ros-jazzy-rclpy[fastrtps]==7.1.6\n-r other.txt\n')
    assert robot_prefix.requirement_names(req) == {
        'rosbags', 'types-pyyaml', 'mcap-ros2-support', 'ros-jazzy-rclpy'}
