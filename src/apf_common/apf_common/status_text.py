"""What a planner status detail *says*, without its numbers. Pure.

A detail such as ``turned 40° of 360°`` or ``distance 0.53 m`` changes its numbers at every tick;
its words change only when the planner does something else. The planner publishes
``/apf/status`` at once when the state or the words change (else at ``status_rate_hz``), and the
mission monitor keeps a status entry in ``track.json`` per change of the words: one rule.
"""
from __future__ import annotations

import re

_NUMBER = re.compile(r'[-+]?\d+(\.\d+)?')


def detail_words(detail: str) -> str:
    """``detail`` with every number replaced by ``#``."""
    return _NUMBER.sub('#', detail)
