# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Keep freed memory in the process (glibc only).

glibc maps every block above its mmap threshold (at most 32 MiB) on its
own and unmaps it when it is freed, and gives the top of the heap back to
the kernel, so the next tensor of that size is faulted in and zeroed by
the kernel again. CPU training allocates such tensors at every step (the
depth encoder's attention probabilities: 236 MB at batch 2). With mmap
off and no trimming, freed blocks stay in malloc's heap for the next
allocation. The values computed are the same (torch aligns its own
allocations); what it saves is measured in docs/cpu_performance.md.

This is what ``GLIBC_TUNABLES=glibc.malloc.mmap_max=0:\
glibc.malloc.trim_threshold=...`` does for a whole process, set from
inside it for the allocations that follow. It is process-wide and stays
until the process ends, so only a tool's ``main`` calls it, never an
import.
"""
import ctypes
import platform

__all__ = ['keep_freed_memory', 'on_glibc']

#: glibc's ``mallopt`` parameters (``malloc.h``)
M_TRIM_THRESHOLD = -1
M_MMAP_MAX = -4
#: the largest trim threshold ``mallopt`` takes (an ``int``)
NO_TRIM = 2**31 - 1


def on_glibc() -> bool:
    """Whether this process runs on Linux with glibc's malloc."""
    return platform.system() == 'Linux' and platform.libc_ver()[0] == 'glibc'


def keep_freed_memory() -> bool:
    """Make glibc keep freed memory for reuse by this process.

    Returns:
        bool: Whether it was set: False where the C library is not glibc
        or ``mallopt`` refuses.
    """
    if not on_glibc():
        return False
    mallopt = ctypes.CDLL(None).mallopt
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(M_MMAP_MAX, 0)) and bool(
        mallopt(M_TRIM_THRESHOLD, NO_TRIM))
