"""The one way the stack reads a user's YAML file (worlds, scenarios, launch files): strictly.

- Numbers as users write them: ``1e3``, ``.5``, ``-2E-3`` are floats (YAML 1.2 core schema;
  PyYAML's YAML 1.1 resolver leaves ``1e3`` a string).
- Bounded: a file larger than ``max_bytes``, binary content, an alias (``*name``: aliases make
  "billion laughs" bombs possible and no file of ours needs them), a duplicate key, or nesting
  deeper than ``MAX_DEPTH`` is a :class:`YamlError` with one line saying what and where.
- Unknown keys: :func:`check_keys` names the key and the nearest valid one.

Pure: no ROS imports.
"""
from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

MAX_BYTES = 1_000_000  # default bound on a file's size [bytes]
MAX_DEPTH = 32  # nesting of mappings and lists

_FLOAT_12 = re.compile(r'''^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$''', re.X)


class YamlError(ValueError):
    """A YAML file that cannot be read as the stack's strict YAML (the message says why)."""


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats, no aliases, no duplicate keys, bounded depth."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise YamlError(f'line {event.start_mark.line + 1}: YAML aliases (*{event.anchor}) '
                            'are not supported; write the value out')
        depth = getattr(self, '_apf_depth', 0)
        if depth > MAX_DEPTH:
            raise YamlError(f'line {self.peek_event().start_mark.line + 1}: nested deeper than '
                            f'{MAX_DEPTH} levels')
        self._apf_depth = depth + 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._apf_depth = depth

    def construct_mapping(self, node: Any, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                hash(key)
            except TypeError:
                raise YamlError(f'line {key_node.start_mark.line + 1}: a mapping key must be a '
                                f'plain value, got {key!r}') from None
            if key in seen:
                raise YamlError(f'line {key_node.start_mark.line + 1}: duplicate key {key!r}')
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


# YAML 1.2 floats: replace the implicit float resolver for every first character a float can have.
_StrictLoader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != 'tag:yaml.org,2002:float']
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.copy().items()}
_StrictLoader.add_implicit_resolver('tag:yaml.org,2002:float', _FLOAT_12,
                                    list('-+.0123456789'))


def _int_or_float(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> Any:
    value = loader.construct_yaml_int(node)
    if abs(value) > 2**63:
        raise YamlError(f'line {node.start_mark.line + 1}: integer {str(value)[:20]}... is too '
                        'large (beyond 64 bits)')
    return value


_StrictLoader.add_constructor('tag:yaml.org,2002:int', _int_or_float)


def loads(text: str, what: str = '<text>') -> Any:
    """Parse YAML text strictly.

    Raises:
        YamlError: invalid YAML, aliases, duplicate keys, too deep, too large numbers.
    """
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except YamlError as err:
        raise YamlError(f'{what}: {err}') from None
    except yaml.YAMLError as err:
        first = ' '.join(str(err).split())[:300]
        raise YamlError(f'{what}: not valid YAML: {first}') from None
    except RecursionError:
        raise YamlError(f'{what}: nested too deeply') from None


def read_text(path: str | Path, max_bytes: int = MAX_BYTES, what: str = 'file') -> str:
    """A text file's content, bounded in size and refused when it is not UTF-8 text.

    Raises:
        YamlError: missing, unreadable, too large, or binary.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise YamlError(f'{what} {path}: {size} bytes, larger than the limit of {max_bytes}')
        data = p.read_bytes()
    except OSError as err:
        raise YamlError(f'cannot read {what} {path}: {err.strerror}') from None
    if b'\x00' in data:
        raise YamlError(f'{what} {path}: binary content (NUL bytes), not a YAML text file')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as err:
        raise YamlError(f'{what} {path}: not UTF-8 text (byte {err.start}: '
                        f'{data[err.start:err.start + 1]!r})') from None


def load(path: str | Path, max_bytes: int = MAX_BYTES, what: str = 'file') -> Any:
    """Read and parse a YAML file strictly (see the module docstring).

    Raises:
        YamlError: naming the file and the problem.
    """
    return loads(read_text(path, max_bytes, what), f'{what} {path}')


def nearest(key: str, valid: Iterable[str]) -> str:
    """`` (did you mean X?)`` for the closest valid key, or an empty string."""
    near = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.6)
    return f' (did you mean {near[0]}?)' if near else ''


def check_keys(mapping: Mapping[Any, Any], valid: Iterable[str], where: str) -> None:
    """Refuse keys of ``mapping`` that are not in ``valid``.

    Raises:
        YamlError: ``where.key: unknown key (did you mean ...?); valid: a, b, c``.
    """
    allowed = list(valid)
    for key in mapping:
        if key not in allowed:
            prefix = f'{where}.' if where else ''
            raise YamlError(f'{prefix}{key}: unknown key{nearest(str(key), allowed)}; valid: '
                            f'{", ".join(allowed)}')
