"""Errors of the launch-file runner."""
from __future__ import annotations


class LaunchFileError(ValueError):
    """A launch file (or its arguments) the runner cannot start exactly as written."""
