from __future__ import annotations

import pytest
from apf_view.cdr_image import parse_image
from apf_view.jpeg import ImageFormatError
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image


@settings(max_examples=60, deadline=None)
@given(frame=st.text(max_size=9), enc=st.sampled_from(['bgr8', 'rgb8', 'mono8', '8UC3', 'x']),
       w=st.integers(1, 9), h=st.integers(1, 7), pad=st.integers(0, 5))
def test_fields_and_pixels_match_rclpys_serializer(frame: str, enc: str, w: int, h: int,
                                                   pad: int) -> None:
    m = Image(width=w, height=h, encoding=enc, step=w * 3 + pad)
    m.header.frame_id = frame
    m.header.stamp.sec = 12
    m.data = bytes((i * 7) % 256 for i in range(h * (w * 3 + pad)))
    img = parse_image(serialize_message(m))
    assert (img.width, img.height, img.encoding, img.step) == (w, h, enc, w * 3 + pad)
    assert bytes(img.data) == bytes(m.data)
    assert isinstance(img.data, memoryview)                  # a view: no copy of the pixels


def test_truncated_or_foreign_bytes_are_refused() -> None:
    raw = serialize_message(Image(width=4, height=4, encoding='bgr8', step=12, data=bytes(48)))
    with pytest.raises(ImageFormatError, match='ends early'):
        parse_image(raw[:-10])
    with pytest.raises(ImageFormatError, match='not a CDR message'):
        parse_image(b'\x07\x07' + raw[2:])
