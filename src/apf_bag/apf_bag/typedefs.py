"""Message definitions for the bag: Jazzy's built-in types plus installed ones (e.g. ``apf_msgs``).

rosbags needs each type's definition text to write the bag's schema (MCAP) and type hash
(metadata.yaml). Standard Jazzy types come with rosbags; any other type is read from the installed
``share/<pkg>/msg/<Name>.msg`` (or ``.idl``) found through the ament index (AMENT_PREFIX_PATH),
the same files ``ros2 bag record`` relies on, and its RIHS01 hash is checked against the
``<Name>.json`` type description colcon installed next to it.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rosbags.typesys import (
    Stores,
    TypesysError,
    get_types_from_idl,
    get_types_from_msg,
    get_typestore,
)
from rosbags.typesys.store import Typestore

from .errors import UnknownTypeError

# A field's type in a .msg line: "pkg/Name", "pkg/msg/Name" or "Name" with an optional array suffix.
_FIELD_TYPE = re.compile(r'^\s*([A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z0-9_]+){0,2})(?:\[[^\]]*\])?\s+\w')


def _split(msgtype: str) -> tuple[str, str]:
    parts = msgtype.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise UnknownTypeError(f'malformed message type name {msgtype!r}: expected pkg/msg/Name')


class TypeRegistry:
    """A rosbags typestore that learns installed message packages on demand."""

    def __init__(self) -> None:
        self.typestore: Typestore = get_typestore(Stores.ROS2_JAZZY)
        self._loaded: set[str] = set()
        self.warnings: list[str] = []

    def has(self, msgtype: str) -> bool:
        """True if ``msgtype`` (``pkg/msg/Name``) is known (built in or already loaded)."""
        return msgtype in self.typestore.fielddefs

    def ensure(self, msgtype: str) -> str:
        """Make ``msgtype`` known; return its canonical name ``pkg/msg/Name``.

        Raises:
            UnknownTypeError: Neither built in nor installed in any AMENT_PREFIX_PATH prefix.
        """
        pkg, name = _split(msgtype)
        canonical = f'{pkg}/msg/{name}'
        if not self.has(canonical):
            try:
                self._load_package(pkg, wanted=canonical)
            except TypesysError as exc:
                raise UnknownTypeError(f'cannot parse the installed definitions of package '
                                       f'{pkg} (needed for {canonical}): {exc}') from None
        if not self.has(canonical):
            raise UnknownTypeError(
                f'message type {canonical} is unknown: package {pkg} is installed but has no '
                f'msg/{name}.msg (rebuild it or source the right workspace)')
        return canonical

    def _load_package(self, pkg: str, wanted: str) -> None:
        if pkg in self._loaded:
            return
        try:
            share = Path(get_package_share_directory(pkg))
        except PackageNotFoundError:
            raise UnknownTypeError(
                f'message type {wanted} is unknown: package {pkg} is not installed here '
                '(source the workspace that builds it, e.g. `source install/setup.bash`)') from None
        self._loaded.add(pkg)
        types: dict[str, object] = {}
        deps: set[str] = set()
        msgdir = share / 'msg'
        for path in sorted(msgdir.glob('*.msg')):
            text = path.read_text()
            types.update(get_types_from_msg(text, f'{pkg}/msg/{path.stem}'))
            deps |= {m.group(1).split('/')[0] for line in text.splitlines()
                     if (m := _FIELD_TYPE.match(line.split('#', 1)[0])) and '/' in m.group(1)}
        for path in sorted(msgdir.glob('*.idl')):
            if not (msgdir / f'{path.stem}.msg').exists():
                types.update(get_types_from_idl(path.read_text()))
        for dep in sorted(deps - {pkg}):
            if not any(k.startswith(dep + '/') for k in self.typestore.fielddefs):
                self._load_package(dep, wanted)
        self.typestore.register(types)  # type: ignore[arg-type]
        self._check_hashes(msgdir, [t for t in types if t.startswith(pkg + '/msg/')])

    def _check_hashes(self, msgdir: Path, names: list[str]) -> None:
        for typename in names:
            desc = msgdir / f'{typename.rsplit("/", 1)[1]}.json'
            if not desc.exists():
                continue
            hashes = {h['type_name']: h['hash_string']
                      for h in json.loads(desc.read_text()).get('type_hashes', [])}
            want = hashes.get(typename)
            got = self.typestore.hash_rihs01(typename)
            if want and want != got:
                self.warnings.append(f'{typename}: type hash {got} differs from the installed '
                                     f'{want}; the bag may not match the running nodes')

    def msgdef(self, msgtype: str) -> tuple[str, str]:
        """``(definition text, RIHS01 hash)`` of ``msgtype`` for the bag's connection record."""
        canonical = self.ensure(msgtype)
        text, _ = self.typestore.generate_msgdef(canonical, ros_version=2)
        return text, self.typestore.hash_rihs01(canonical)
