"""Keep large freed buffers in the process instead of returning them to the kernel (glibc).

Every 640×480 image crossing rclpy is copied through fresh ~0.9 MB buffers (the C message, the
serialised form, Python's ``bytes`` and ``array('B')``). glibc serves allocations above its mmap
threshold (128 KB at start, adapting up to 32 MB) with a new ``mmap`` each time and unmaps them
on free, so every frame pays the page faults of zeroing ~225 pages per buffer again; freed heap
memory above the trim threshold is likewise returned and faulted back. Measured here (15 fps,
640×480, SHM transport): a bare subscriber of the images took 4.6 % of a core, 2.0–2.2 % with
the buffers kept; detector_node 7.4–7.9 % → 4.7–5.2 %. The fake camera (a publisher) gained
nothing measurable (6.9–7.5 % both ways), so only the detector uses it
(src/apf_vision/README.md, CPU).

:func:`keep_large_buffers` sets both thresholds above an image's size (``mallopt``), so the
buffers are reused from the heap. It is a process-wide setting: the process keeps up to
``trim_bytes`` of freed memory. Without glibc it does nothing.
"""
from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024  # glibc's maximum for the mmap threshold on 64 bit
TRIM_THRESHOLD_BYTES = 128 * 1024 * 1024


def keep_large_buffers(mmap_bytes: int = MMAP_THRESHOLD_BYTES,
                       trim_bytes: int = TRIM_THRESHOLD_BYTES) -> bool:
    """Serve allocations below ``mmap_bytes`` from the heap and keep ``trim_bytes`` of free memory.

    Returns:
        True when glibc accepted both settings.
    """
    name = ctypes.util.find_library('c')
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, mmap_bytes)) and bool(
        mallopt(_M_TRIM_THRESHOLD, trim_bytes))
