from __future__ import annotations

import math
from pathlib import Path

import pytest
from apf_view.msgdef import DELIMITER, MessageDefinitions, MsgDefError, dependency, fields
from mcap_ros2._dynamic import generate_dynamic


def _share(tmp_path: Path, files: dict[str, str]) -> MessageDefinitions:
    for name, text in files.items():
        pkg, typ = name.split('/')
        d = tmp_path / pkg / 'msg'
        d.mkdir(parents=True, exist_ok=True)
        (d / f'{typ}.msg').write_text(text)

    def share_dir(pkg: str) -> Path:
        if not (tmp_path / pkg).is_dir():
            raise MsgDefError(f'package {pkg} is not installed')
        return tmp_path / pkg
    return MessageDefinitions(share_dir)


FILES = {
    'a/Top': '# top comment\nb/Mid mid\nLocal[] locals\nuint8 ONE=1\nstring<=5 s\n',
    'a/Local': 'b/Leaf leaf\nfloat64[4] xs\n',
    'b/Mid': 'Leaf leaf  # same package\nint32 n 7\n',
    'b/Leaf': 'bool ok\n',
}


def test_full_text_is_rosbag2s_concatenation(tmp_path: Path) -> None:
    defs = _share(tmp_path, FILES)
    text = defs.full_text('a/msg/Top')
    assert text == (FILES['a/Top']
                    + f'\n{DELIMITER}\nMSG: a/msg/Local\n' + FILES['a/Local']
                    + f'\n{DELIMITER}\nMSG: b/msg/Leaf\n' + FILES['b/Leaf']
                    + f'\n{DELIMITER}\nMSG: b/msg/Mid\n' + FILES['b/Mid'])
    assert text.count('MSG: b/msg/Leaf') == 1              # used twice, written once
    assert defs.full_text('a/Top') == text                  # pkg/Type accepted too


def test_missing_definition_names_the_file(tmp_path: Path) -> None:
    defs = _share(tmp_path, {'a/Top': 'c/Gone g\n'})
    with pytest.raises(MsgDefError, match='package c is not installed'):
        defs.full_text('a/msg/Top')
    defs = _share(tmp_path, {'a/Top': 'a/Gone g\n'})
    with pytest.raises(MsgDefError, match=r'a/msg/Gone.msg does not exist'):
        defs.full_text('a/msg/Top')


def test_fields_and_dependencies() -> None:
    fs = fields('# c\nuint8 IDLE=0 # idle\nstring<=8 name "x"\ngeometry_msgs/Point[<=3] p\n'
                'string S="a#b"\n')
    assert [(f.type, f.name, f.array, f.constant) for f in fs] == [
        ('uint8', 'IDLE', '', '0'), ('string', 'name', '', None),
        ('geometry_msgs/Point', 'p', '[<=3]', None), ('string', 'S', '', '"a')]
    assert dependency('uint8', 'p') is None
    assert dependency('Leaf', 'b') == 'b/msg/Leaf'
    assert dependency('geometry_msgs/msg/Point', 'p') == 'geometry_msgs/msg/Point'


def test_constant_names_follow_the_message(tmp_path: Path) -> None:
    defs = _share(tmp_path, {'a/S': 'uint8 IDLE=0\nuint8 MOVING=1\nuint8 ALIAS=1\n'
                                     'int32 OTHER=5\nuint8 SEARCHING=7\nuint8 state\n'})
    assert defs.constant_names('a/msg/S', 'state') == {0: 'IDLE', 1: 'MOVING', 7: 'SEARCHING'}
    with pytest.raises(MsgDefError, match='no field'):
        defs.constant_names('a/msg/S', 'mode')


def test_installed_planner_states_come_from_the_message() -> None:
    from apf_msgs.msg import PlannerStatus
    names = MessageDefinitions().constant_names('apf_msgs/msg/PlannerStatus', 'state')
    for value, name in names.items():   # (a constant newer than the last build is skipped)
        assert getattr(PlannerStatus, name, value) == value
    assert {'IDLE', 'MOVING', 'REACHED', 'STOPPED'} <= set(names.values())


@pytest.mark.parametrize('msg_type', ['apf_msgs/msg/Detections', 'apf_msgs/msg/PlannerStatus',
                                      'visualization_msgs/msg/MarkerArray',
                                      'sensor_msgs/msg/Image', 'nav_msgs/msg/Odometry',
                                      'apf_msgs/msg/StepperState',
                                      'diagnostic_msgs/msg/DiagnosticArray'])
def test_a_client_decodes_real_cdr_with_the_schema_alone(msg_type: str) -> None:
    from apf_view.view_node import message_class
    from rclpy.serialization import serialize_message
    msg = message_class(msg_type)()
    if msg_type.endswith('Detections'):
        from apf_msgs.msg import DetectedObject
        o = DetectedObject(kind=DetectedObject.OBSTACLE, radius=0.1)
        o.position.x = 1.25
        msg.objects = [o, o]
        msg.header.frame_id = 'base_link'
    schema = MessageDefinitions().full_text(msg_type)
    decoded = generate_dynamic(msg_type, schema)[msg_type](serialize_message(msg))
    if msg_type.endswith('Detections'):
        assert decoded.header.frame_id == 'base_link'
        assert [o.position.x for o in decoded.objects] == [1.25, 1.25]
        assert math.isclose(decoded.objects[1].radius, 0.1, rel_tol=1e-6)
