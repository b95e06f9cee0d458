"""Fail when an ament_python package ran zero tests (a silent pass, e.g. setuptools >= 80)."""
from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path


def main(build: Path, src: Path) -> int:
    """Check each ament_python package in ``src`` left a pytest.xml with > 0 tests."""
    failed = False
    for setup_py in sorted(src.glob('*/setup.py')):
        pkg = setup_py.parent.name
        report = build / pkg / 'pytest.xml'
        if not report.is_file():
            print(f'error: {pkg}: no {report}: its tests did not run', file=sys.stderr)
            failed = True
            continue
        root = ET.parse(report).getroot()
        suites = [root] if root.tag == 'testsuite' else list(root.iter('testsuite'))
        count = sum(int(s.get('tests', 0)) for s in suites)
        print(f'{pkg}: {count} tests')
        if count == 0:
            print(f'error: {pkg} ran 0 tests', file=sys.stderr)
            failed = True
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2])))
