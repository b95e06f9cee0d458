"""sensor_msgs/Image straight from its CDR bytes: sizes, encoding and a view of the pixels.

The page needs only the pixel buffer of a 0.9 MB frame; deserializing the whole message would copy
it (about 2 ms per 640×480 frame here). The reader is :func:`apf_common.cdr.image_fields` (one
home for serialized messages); this wraps it in the view's :class:`RawImage`. Pure; checked
against rclpy's serializer in the tests.
"""
from __future__ import annotations

from apf_common.cdr import CdrError, image_fields

from apf_view.jpeg import ImageFormatError, RawImage


def parse_image(cdr: bytes | memoryview) -> RawImage:
    """The size, encoding and pixel buffer (a view, not a copy) of a serialized Image.

    Raises:
        ImageFormatError: not CDR, or shorter than its fields say.
    """
    try:
        f = image_fields(cdr)
    except CdrError as exc:
        raise ImageFormatError(f'image CDR: {exc}') from None
    return RawImage(f.width, f.height, f.encoding, f.step, f.data)
