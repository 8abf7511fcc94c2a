# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The machine a measurement ran on."""
import platform

__all__ = ['cpu_model']


def cpu_model() -> str:
    """The CPU's model name (Linux), else the platform's machine."""
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()
