"""Complete ``ros2msg`` message definitions, as ``ros2 bag`` (MCAP) and foxglove_bridge write them.

A Foxglove client decodes CDR with the schema the server advertises: the type's ``.msg`` text,
then each type it uses (recursively, each once) after a two-line delimiter — 80 ``=`` and
``MSG: pkg/msg/Type`` (rosbag2 ``docs/message_definition_encoding.md``). The texts are the installed
``share/<pkg>/msg/<Type>.msg`` files, comments included. Also: the constants a definition declares
(so the page can name planner states from the message, not from a list of our own).

Pure: files are read through an injectable ``share_dir(package) -> Path``.
"""
from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

DELIMITER = '=' * 80

PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring'})

# TYPE NAME [default] | TYPE NAME=constant; TYPE may carry a string bound and an array suffix.
_LINE = re.compile(r'^\s*(?P<type>[A-Za-z][\w/]*)(?:<=\d+)?(?P<array>\[[^\]]*\])?\s+'
                   r'(?P<name>[A-Za-z_]\w*)\s*(?P<const>=)?\s*(?P<value>.*)$')


class MsgDefError(LookupError):
    """A message definition cannot be found or read."""


@dataclass(frozen=True)
class Field:
    """One field or constant of a ``.msg`` definition."""

    type: str          # as written: uint8, geometry_msgs/Vector3, DetectedObject, ...
    name: str
    array: str         # '' or the suffix: [], [4], [<=3]
    constant: str | None  # the constant's value text, None for a field


def default_share_dir(package: str) -> Path:
    """``share/<package>`` from the ament index (AMENT_PREFIX_PATH)."""
    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise MsgDefError(f'message package {package!r} is not installed here: source the '
                          'workspace that builds it (install/setup.bash)') from None


def split_type(msg_type: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` → ``(pkg, Type)``."""
    parts = msg_type.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise MsgDefError(f'{msg_type!r} is not a message type name: expected pkg/msg/Type')


def fields(text: str) -> list[Field]:
    """The fields and constants of a ``.msg`` text, in order (comments and blank lines skipped)."""
    out = []
    for raw in text.splitlines():
        line = raw.split('#', 1)[0] if '"' not in raw and "'" not in raw else raw
        m = _LINE.match(line)
        if m is None:
            continue
        value = m.group('value').split('#', 1)[0].strip() if m.group('const') else None
        out.append(Field(m.group('type'), m.group('name'), m.group('array') or '', value))
    return out


def dependency(field_type: str, package: str) -> str | None:
    """The ``pkg/msg/Type`` a field type refers to, or None for a primitive."""
    if field_type in PRIMITIVES:
        return None
    parts = field_type.split('/')
    if len(parts) == 1:
        return f'{package}/msg/{parts[0]}'   # same package: 'DetectedObject'
    pkg, name = split_type(field_type)
    return f'{pkg}/msg/{name}'


class MessageDefinitions:
    """Reads and caches ``.msg`` texts; builds complete definitions from them.

    Args:
        share_dir: package name → its ``share`` directory (the ament index by default).
    """

    def __init__(self, share_dir: Callable[[str], Path] = default_share_dir) -> None:
        self._share_dir = share_dir
        self._texts: dict[str, str] = {}

    def text(self, msg_type: str) -> str:
        """The installed ``.msg`` text of ``msg_type``.

        Raises:
            MsgDefError: the package or its ``msg/<Type>.msg`` is not installed.
        """
        pkg, name = split_type(msg_type)
        key = f'{pkg}/msg/{name}'
        if key not in self._texts:
            path = self._share_dir(pkg) / 'msg' / f'{name}.msg'
            try:
                self._texts[key] = path.read_text()
            except OSError:
                raise MsgDefError(f'no definition of {key}: {path} does not exist (types '
                                  'defined only in .idl are not supported; rebuild the '
                                  'package or fix the topic type)') from None
        return self._texts[key]

    def dependencies(self, msg_type: str) -> list[str]:
        """The types ``msg_type``'s fields use directly, sorted, each once."""
        pkg, _ = split_type(msg_type)
        deps = {dependency(f.type, pkg) for f in fields(self.text(msg_type))
                if f.constant is None}
        return sorted(d for d in deps if d is not None)

    def full_text(self, msg_type: str) -> str:
        """The complete ``ros2msg`` definition: the type's text, then every nested type's."""
        pkg, name = split_type(msg_type)
        root = f'{pkg}/msg/{name}'
        parts = [self.text(root)]
        seen = {root}

        def visit(t: str) -> None:
            for dep in self.dependencies(t):
                if dep in seen:
                    continue
                seen.add(dep)
                body = self.text(dep)
                parts.append(f'\n{DELIMITER}\nMSG: {dep}\n{body}')
                visit(dep)

        visit(root)
        return ''.join(parts)

    def constant_names(self, msg_type: str, field_name: str) -> dict[int, str]:
        """Value → name of the integer constants of ``field_name``'s type (e.g. planner states).

        A message declares its enumerations as constants of the field's type (``uint8 IDLE=0``
        for ``uint8 state``); a constant added to the message appears here with no code change.
        The first name of a value wins.

        Raises:
            MsgDefError: the message has no such field.
        """
        fs = fields(self.text(msg_type))
        target = next((f for f in fs if f.constant is None and f.name == field_name), None)
        if target is None:
            raise MsgDefError(f'{msg_type} has no field {field_name!r}')
        out: dict[int, str] = {}
        for f in fs:
            if f.constant is not None and f.type == target.type and not f.array:
                try:
                    out.setdefault(int(f.constant, 0), f.name)
                except ValueError:
                    continue
        return out
