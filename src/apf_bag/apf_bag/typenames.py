"""Message type names as bags spell them, and the installed Python classes they name.

rosbag2 writes ``pkg/msg/Name`` since Eloquent; Dashing wrote ``pkg/Name``. Service introspection
topics (``/svc/_service_event``, Iron+) carry ``pkg/srv/Name_Event``; action topics carry
``pkg/action/Name_FeedbackMessage``, ``pkg/action/Name_SendGoal_Event``, ... All are messages with
a Python class once the package is built; this module finds it or says which type is missing.
"""
from __future__ import annotations

import importlib
import re

from .errors import UnknownTypeError

_PKG = re.compile(r'^[a-z][a-z0-9_]*$')
_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
_KINDS = ('msg', 'srv', 'action')
# Suffix of an action's internal type -> attribute path under the action class.
_ACTION_PARTS = {
    '_Goal': ('Goal',), '_Result': ('Result',), '_Feedback': ('Feedback',),
    '_FeedbackMessage': ('Impl', 'FeedbackMessage'),
    '_SendGoal_Event': ('Impl', 'SendGoalService', 'Event'),
    '_GetResult_Event': ('Impl', 'GetResultService', 'Event'),
    '_SendGoal_Request': ('Impl', 'SendGoalService', 'Request'),
    '_SendGoal_Response': ('Impl', 'SendGoalService', 'Response'),
    '_GetResult_Request': ('Impl', 'GetResultService', 'Request'),
    '_GetResult_Response': ('Impl', 'GetResultService', 'Response'),
}
_SRV_PARTS = {'_Event': 'Event', '_Request': 'Request', '_Response': 'Response'}


def normalize_type(name: str, where: str = 'type') -> str:
    """The canonical form of a type name: Dashing's ``pkg/Name`` becomes ``pkg/msg/Name``.

    ``pkg/msg/Name``, ``pkg/srv/Name_Event`` and ``pkg/action/Name_...`` stay as they are.

    Raises:
        UnknownTypeError: ``name`` is not a ROS 2 interface type name (``where`` says whose).
    """
    parts = name.strip().split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if (len(parts) != 3 or not _PKG.match(parts[0]) or parts[1] not in _KINDS
            or not _NAME.match(parts[2])):
        shown = name if len(name) <= 80 else name[:77] + '...'
        raise UnknownTypeError(f'{where}: {shown!r} is not a ROS 2 type name (pkg/msg/Name)')
    return '/'.join(parts)


def message_class(msgtype: str) -> type:
    """The installed Python message class of ``msgtype`` (any form :func:`normalize_type` takes).

    Raises:
        UnknownTypeError: naming the type and what to build or source.
    """
    canonical = normalize_type(msgtype)
    pkg, kind, name = canonical.split('/')
    try:
        module = importlib.import_module(f'{pkg}.{kind}')
    except ImportError:
        raise UnknownTypeError(
            f'message type {canonical} is not installed here (no Python module {pkg}.{kind}): '
            'build and source the package that defines it') from None
    cls = getattr(module, name, None)
    if cls is None:
        cls = _nested(module, kind, name)
    if cls is None and kind in ('srv', 'action'):  # the generated module itself: pkg.srv._name
        cls = _private(pkg, kind, name)
    if not isinstance(cls, type) or not hasattr(cls, 'get_fields_and_field_types'):
        raise UnknownTypeError(
            f'message type {canonical} is not installed here ({pkg}.{kind} has no message '
            f'{name}): rebuild {pkg} or source the workspace that has this version of it')
    return cls


def _snake(name: str) -> str:
    """The module name rosidl gives an interface: ``AddTwoInts`` -> ``add_two_ints``."""
    s = re.sub(r'([a-z0-9])([A-Z])', r'\1_\2', name)
    return re.sub(r'([A-Z])([A-Z][a-z])', r'\1_\2', s).lower()


def _private(pkg: str, kind: str, name: str) -> object:
    base = name.split('_', 1)[0]
    try:
        module = importlib.import_module(f'{pkg}.{kind}._{_snake(base)}')
    except ImportError:
        return None
    return getattr(module, name, None)


def _nested(module: object, kind: str, name: str) -> object:
    table: dict[str, tuple[str, ...]] = (
        _ACTION_PARTS if kind == 'action'
        else {k: (v,) for k, v in _SRV_PARTS.items()} if kind == 'srv' else {})
    for suffix in sorted(table, key=len, reverse=True):
        if name.endswith(suffix) and len(name) > len(suffix):
            obj: object = getattr(module, name[:-len(suffix)], None)
            for attr in table[suffix]:
                obj = getattr(obj, attr, None)
            return obj
    return None
