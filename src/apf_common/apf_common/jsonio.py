"""Strict JSON out: what the stack writes for people and tools (summaries, tracks, tables).

Python's ``json`` writes ``NaN`` and ``Infinity``, which strict readers (browsers' ``JSON.parse``,
``jq``, most languages) refuse. Every file or line of JSON the stack writes goes through
:func:`dumps`: a non-finite float becomes ``null``, and anything else that is not JSON is an
error where it is written, not in the reader.
"""
from __future__ import annotations

import json
import math
from typing import Any


def json_safe(value: object) -> object:
    """``value`` with every non-finite float replaced by None (strict JSON has no NaN/inf)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def dumps(value: object, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`json_safe` (``value``), with ``allow_nan=False``."""
    return json.dumps(json_safe(value), allow_nan=False, **kwargs)
