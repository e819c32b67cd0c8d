"""The learner's memory allocator: freed tensors' memory kept for the next ones.

A PPO minibatch makes and frees dozens of 1 MB tensors (a ``(1024, 256)`` float32
activation, its gradient). glibc's ``malloc`` serves blocks that large from fresh ``mmap``
pages, or trims the heap once 2 MB lie free at its top (its dynamic thresholds), so the next
minibatch's tensors are new pages again: each 4 KiB page is a fault and a zeroing in the
kernel. On this project's 2-core machine a ``(1024, 256)`` ReLU took 150-240 µs inside an
update and 14-25 µs alone, and the update as a whole ran 1.4x faster once the memory
stayed (docs/performance.md). PyTorch's CPU tuning guide gives the same advice with
another allocator (jemalloc, tcmalloc); :func:`keep_freed_memory` does it with glibc's own
``mallopt``, in the process that calls it, at run time.

The cost is memory: up to :data:`TRIM_THRESHOLD` of freed heap stays with the process.
Results do not change (the same arithmetic on other addresses). A user's own
``MALLOC_TRIM_THRESHOLD_`` / ``MALLOC_MMAP_THRESHOLD_`` environment setting is left as it is,
and so is any C library other than glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
import sys

MMAP_THRESHOLD = 32 << 20  # bytes; blocks below it come from the heap (glibc's own maximum)
TRIM_THRESHOLD = 256 << 20  # bytes of free heap kept before any is given back
USER_SETTINGS = ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_")  # glibc's variables
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)


@functools.cache  # once a process
def keep_freed_memory() -> bool:
    """Keep freed memory in this process's heap for reuse (glibc on Linux); returns whether
    the setting is in force (False: another C library, or the user's own setting stands)."""
    return _apply()


def _apply() -> bool:
    if not sys.platform.startswith("linux") or any(name in os.environ
                                                   for name in USER_SETTINGS):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # no glibc (musl has no mallopt to speak of)
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
                and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))


__all__ = ["MMAP_THRESHOLD", "TRIM_THRESHOLD", "USER_SETTINGS", "keep_freed_memory"]
