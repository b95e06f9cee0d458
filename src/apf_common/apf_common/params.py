"""One parameter table per node: a frozen dataclass whose fields carry description and range.

The table is the single source of truth for a node's parameters. Each field is made with
:func:`param` (default, description, range, choices, read-only); :class:`ParamTable` gives every
table the same checks (type, finiteness, range, choices, array length) plus the table's own
cross-field rules (:meth:`ParamTable.cross_errors`), and :meth:`ParamTable.from_mapping` builds a
validated instance from name → value pairs — what a parameter set call, a YAML file or a test
delivers. :mod:`apf_common.node` turns the same table into ROS parameter declarations and
set-parameter callbacks. Pure: no ROS imports.

Example::

    @dataclass(frozen=True)
    class DetectorParams(ParamTable):
        min_area_px: int = param(40, 'Smallest blob kept [px].', 1, 100_000)

        def cross_errors(self) -> list[str]:
            return []
"""
from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar

T = TypeVar('T', bound='ParamTable')


class ParamError(ValueError):
    """A parameter value, or a combination of values, a node cannot run with."""


def param(default: Any, description: str, lo: float | None = None, hi: float | None = None, *,
          choices: tuple[str, ...] = (), read_only: bool = False, length: int | None = None
          ) -> Any:
    """A table field with what the node needs to declare and check the parameter.

    Args:
        default: the default value; its Python type is the parameter's type (float, int, bool,
            str, or a tuple of floats, bools or strings for a double, bool or string array).
        description: one line with the unit in brackets, e.g. ``'Control rate [Hz].'``.
        lo: smallest accepted value (numbers, and every element of an array), or None.
        hi: largest accepted value, or None.
        choices: for strings (and each element of a string array), the accepted values.
        read_only: ports, frame ids and other values that cannot change while running.
        length: for arrays, the required number of elements.
    """
    if isinstance(default, list):
        default = tuple(default)
    return field(default=default, metadata={
        'description': description, 'min': lo, 'max': hi, 'choices': choices,
        'read_only': read_only, 'length': length})


@dataclass(frozen=True)
class ParamSpec:
    """What a node needs to declare one parameter."""

    name: str
    default: Any
    description: str
    min_value: float | None
    max_value: float | None
    choices: tuple[str, ...]
    read_only: bool
    length: int | None = None

    @property
    def kind(self) -> str:
        """``'bool'``, ``'int'``, ``'float'``, ``'str'`` or ``'float|bool|str_array'``."""
        return _kind(self.default)


def _kind(default: Any) -> str:
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'int'
    if isinstance(default, float):
        return 'float'
    if isinstance(default, tuple):
        if default and all(isinstance(v, bool) for v in default):
            return 'bool_array'
        if default and all(isinstance(v, str) for v in default):
            return 'str_array'
        return 'float_array'
    return 'str'


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _field_errors(name: str, spec: ParamSpec, value: Any) -> list[str]:
    kind = spec.kind
    lo, hi = spec.min_value, spec.max_value
    if kind == 'bool':
        return [] if isinstance(value, bool) else [f'{name}: expected true/false, got {value!r}']
    if kind == 'str':
        if not isinstance(value, str):
            return [f'{name}: expected a string, got {value!r}']
        if spec.choices and value not in spec.choices:
            return [f'{name}: {value!r} is not one of {", ".join(spec.choices)}']
        return []
    if kind in ('bool_array', 'str_array'):
        want = bool if kind == 'bool_array' else str
        if not isinstance(value, tuple) or not all(isinstance(v, want) for v in value):
            what = 'true/false values' if want is bool else 'strings'
            return [f'{name}: expected a list of {what}, got {value!r}']
        if spec.length is not None and len(value) != spec.length:
            return [f'{name}: expected {spec.length} values, got {len(value)}']
        bad = [v for v in value if spec.choices and v not in spec.choices]
        if bad:
            return [f'{name}: {bad[0]!r} is not one of {", ".join(spec.choices)}']
        return []
    if kind == 'float_array':
        if not isinstance(value, tuple) or not all(_is_number(v) for v in value):
            return [f'{name}: expected a list of numbers, got {value!r}']
        if spec.length is not None and len(value) != spec.length:
            return [f'{name}: expected {spec.length} numbers, got {len(value)}']
        values = list(value)
    else:
        if kind == 'int' and not (isinstance(value, int) and not isinstance(value, bool)):
            return [f'{name}: expected an integer, got {value!r}']
        if kind == 'float' and not _is_number(value):
            return [f'{name}: expected a number, got {value!r}']
        values = [value]
    for v in values:
        if not math.isfinite(v):
            return [f'{name}: must be finite, got {v}']
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            return [f'{name}: {v} outside [{lo}, {hi}]']
    return []


def unknown_name_error(what: str, unknown: list[str], known: list[str]) -> str:
    """``unknown X parameter(s): a (did you mean b?)``: the message for misspelt names."""
    parts = []
    for name in unknown:
        near = difflib.get_close_matches(name, known, n=1)
        parts.append(f'{name} (did you mean {near[0]}?)' if near else name)
    return f'unknown {what} parameter(s): {", ".join(parts)}'


@dataclass(frozen=True)
class ParamTable:
    """Base of every node's parameter table (subclass it as a frozen dataclass).

    Constructing an instance validates it: :class:`ParamError` lists every problem, each naming
    the parameter and what is wrong.
    """

    #: Used in error messages: ``unknown <TABLE_NAME> parameter(s)``.
    TABLE_NAME: ClassVar[str] = 'node'

    def __post_init__(self) -> None:
        # ROS delivers double arrays as lists; the table stores tuples (hashable, frozen).
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, list):
                object.__setattr__(self, f.name, tuple(value))
        errors = self.errors()
        if errors:
            raise ParamError('; '.join(errors))

    def errors(self) -> list[str]:
        """Every problem with the values: per-field checks first, then the cross-field rules."""
        errs: list[str] = []
        for spec in self.specs():
            errs += _field_errors(spec.name, spec, getattr(self, spec.name))
        return errs if errs else self.cross_errors()

    def cross_errors(self) -> list[str]:
        """The table's rules between fields (override); each message says what to change."""
        return []

    @classmethod
    def specs(cls) -> list[ParamSpec]:
        """One spec per field, in declaration order."""
        out = []
        for f in dataclasses.fields(cls):
            default = f.default
            md = f.metadata
            out.append(ParamSpec(f.name, default, md['description'], md['min'], md['max'],
                                 md['choices'], md['read_only'], md.get('length')))
        return out

    @classmethod
    def from_mapping(cls: type[T], values: Mapping[str, Any], base: T | None = None) -> T:
        """A validated table from name → value pairs on top of ``base`` (defaults if None).

        Integers are accepted for float parameters (``rate_hz: 20``, ``rate_hz:=20``), lists for
        arrays.

        Raises:
            ParamError: unknown names (with the nearest valid one), wrong types, out-of-range or
                inconsistent values.
        """
        specs = {s.name: s for s in cls.specs()}
        unknown = sorted(set(values) - set(specs))
        if unknown:
            raise ParamError(unknown_name_error(cls.TABLE_NAME, unknown, list(specs)))
        merged = {name: getattr(base, name) for name in specs} if base is not None else {}
        for name, raw in values.items():
            kind, value = specs[name].kind, raw
            if kind == 'float' and isinstance(raw, int) and not isinstance(raw, bool):
                value = float(raw)
            elif kind == 'float_array' and isinstance(raw, list | tuple):
                value = tuple(float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                              for v in raw)
            elif kind in ('bool_array', 'str_array') and isinstance(raw, list):
                value = tuple(raw)
            merged[name] = value
        return cls(**merged)

    def changed(self, other: ParamTable) -> dict[str, Any]:
        """The fields whose value differs in ``other``: name → new value."""
        return {f.name: getattr(other, f.name) for f in dataclasses.fields(self)
                if getattr(self, f.name) != getattr(other, f.name)}
