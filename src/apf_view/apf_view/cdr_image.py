"""sensor_msgs/Image straight from its CDR bytes: sizes, encoding and a view of the pixels.

The page needs only the pixel buffer of a 0.9 MB frame; deserializing the whole message would copy
it (about 2 ms per 640×480 frame here). This reads the few fields in place and returns a
``memoryview`` of the pixels (no copy). Pure; checked against rclpy's serializer in the tests.
"""
from __future__ import annotations

import struct

from apf_view.jpeg import ImageFormatError, RawImage

_ENCAPSULATION = {b'\x00\x01': '<', b'\x00\x00': '>'}   # CDR_LE, CDR_BE


class _Reader:
    def __init__(self, buf: memoryview, order: str) -> None:
        self.buf, self.order, self.pos = buf, order, 0   # pos: from the end of the 4-byte header

    def _align(self, n: int) -> None:
        self.pos += (-self.pos) % n

    def u32(self) -> int:
        self._align(4)
        if 4 + self.pos + 4 > len(self.buf):
            raise ImageFormatError('image CDR ends early')
        (v,) = struct.unpack_from(self.order + 'I', self.buf, 4 + self.pos)
        self.pos += 4
        return int(v)

    def u8(self) -> int:
        if 4 + self.pos >= len(self.buf):
            raise ImageFormatError('image CDR ends early')
        v = self.buf[4 + self.pos]
        self.pos += 1
        return int(v)

    def raw(self, n: int) -> memoryview:
        start = 4 + self.pos
        if n < 0 or start + n > len(self.buf):
            raise ImageFormatError(f'image CDR ends early: {n} bytes wanted at {start}, '
                                   f'{len(self.buf)} in the message')
        self.pos += n
        return self.buf[start:start + n]

    def string(self) -> str:
        n = self.u32()                                   # length including the NUL
        return bytes(self.raw(n)).rstrip(b'\x00').decode('utf-8', 'replace')


def parse_image(cdr: bytes | memoryview) -> RawImage:
    """The size, encoding and pixel buffer (a view, not a copy) of a serialized Image.

    Raises:
        ImageFormatError: not CDR, or shorter than its fields say.
    """
    buf = memoryview(cdr)
    order = _ENCAPSULATION.get(bytes(buf[:2]))
    if order is None:
        raise ImageFormatError(f'not a CDR message (encapsulation {bytes(buf[:4])!r})')
    r = _Reader(buf, order)
    r.u32()                      # header.stamp.sec
    r.u32()                      # header.stamp.nanosec
    r.string()                   # header.frame_id
    height, width = r.u32(), r.u32()
    encoding = r.string()
    r.u8()                       # is_bigendian
    step = r.u32()
    data = r.raw(r.u32())
    return RawImage(width, height, encoding, step, data)
