from __future__ import annotations

import pytest
from apf_common.params import ParamError
from apf_view.params import ViewParams, is_loopback
from apf_view.topics import DEFAULT_TOPICS, TopicListError, TopicSpec, normalize_type, parse_topics


def test_default_topics_are_the_stacks_with_types() -> None:
    specs = parse_topics(DEFAULT_TOPICS)
    names = [s.name for s in specs]
    assert names == ['camera/image_raw', 'apf/debug_image', 'apf/detections', 'apf/markers',
                     'apf/status', 'odom', 'base/state', '/diagnostics']
    assert all(s.msg_type.count('/msg/') == 1 for s in specs)
    assert [s.name for s in specs if s.is_image] == ['camera/image_raw', 'apf/debug_image']


def test_entries_with_and_without_type() -> None:
    assert parse_topics(' a/b=pkg/Type,c  /d=pkg/msg/T2 ') == (
        TopicSpec('a/b', 'pkg/msg/Type'), TopicSpec('c'), TopicSpec('/d', 'pkg/msg/T2'))
    assert normalize_type('sensor_msgs/Image') == 'sensor_msgs/msg/Image'


@pytest.mark.parametrize(('text', 'match'), [
    ('', 'empty'),
    ('a b a', "'a' is listed twice"),
    ('1abc', 'not a ROS topic name'),
    ('a//b', 'not a ROS topic name'),
    ('a=notatype', 'not a message type'),
    ('a=pkg/msg/lowercase', 'not a message type'),
])
def test_bad_topic_lists_name_the_entry(text: str, match: str) -> None:
    with pytest.raises(TopicListError, match=match):
        parse_topics(text)


def test_default_params_are_valid_and_loopback() -> None:
    p = ViewParams()
    assert p.loopback_only and p.address == '127.0.0.1'
    assert 'robot' in p.hidden_marker_namespaces and 'target' not in p.hidden_marker_namespaces
    assert not p.keep_path_without_viewers


@pytest.mark.parametrize(('values', 'match'), [
    ({'topics': 'a b a'}, 'topics: .*listed twice'),
    ({'page_image_topic': 'camera/none'}, 'page_image_topic: .*not in topics'),
    ({'foxglove_port': 9000, 'page_port': 9000}, 'different ports'),
    ({'token': 'a b'}, 'white space'),
    ({'image_rate_hz': 0.0}, r'image_rate_hz: 0.0 outside'),
    ({'adress': '0.0.0.0'}, 'did you mean address'),
])
def test_bad_params_are_refused_with_the_reason(values: dict[str, object], match: str) -> None:
    with pytest.raises(ParamError, match=match):
        ViewParams.from_mapping(values)


def test_page_off_does_not_need_its_image_topic() -> None:
    ViewParams.from_mapping({'page_port': 0, 'page_image_topic': 'nowhere'})


@pytest.mark.parametrize(('addr', 'loop'), [
    ('127.0.0.1', True), ('127.0.1.1', True), ('::1', True), ('localhost', True),
    ('0.0.0.0', False), ('192.168.1.5', False), ('robot.local', False), ('::', False)])
def test_loopback_addresses(addr: str, loop: bool) -> None:
    assert is_loopback(addr) is loop
