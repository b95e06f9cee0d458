"""Command-line argument checking shared by the package's tools: typed, ranged, one-line errors.

``argparse`` types that refuse NaN, infinities, values outside a range and empty strings, and a
parser whose error is one line (``prog: error: argument --baud: ...; see --help``) with exit 2.
"""
from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import NoReturn


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr, exit status 2."""

    def error(self, message: str) -> NoReturn:
        """Print ``prog: error: message; see --help`` and exit 2."""
        sys.stderr.write(f'{self.prog}: error: {message}; see {self.prog} --help\n')
        raise SystemExit(2)


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: an integer within ``lo..hi``."""
    def parse(text: str) -> int:
        try:
            v = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected an integer in {lo}..{hi}, got {text!r}') from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f'{v} outside {lo}..{hi}')
        return v
    parse.__name__ = 'integer'
    return parse


def float_in(lo: float, hi: float) -> Callable[[str], float]:
    """An argparse type: a finite number within ``lo..hi`` (NaN and infinities refused)."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected a number in {lo:g}..{hi:g}, got {text!r}') from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f'must be a finite number, got {text!r}')
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f'{v:g} outside {lo:g}..{hi:g}')
        return v
    parse.__name__ = 'number'
    return parse


def nonempty(text: str) -> str:
    """An argparse type: a non-empty string (a path, a name)."""
    if not text.strip():
        raise argparse.ArgumentTypeError('must not be empty')
    return text
