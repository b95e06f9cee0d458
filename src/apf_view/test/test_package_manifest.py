"""The package's manifest, setup.py and console scripts agree with each other."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / 'tools'))

from manifest_checks import check_package


def test_manifest_consistent() -> None:
    check_package(Path(__file__).resolve().parents[1])
