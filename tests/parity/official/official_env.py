# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Imported first by every script here, inside the official venv: applies
the CPU patches of the harness (``OFFICIAL_HARNESS``) and puts the official
repository (``MONODGP_ROOT``) on ``sys.path``. No mmdet / plugin import.

The official KITTI evaluation compiles numba CUDA kernels when it is
imported (by the dataset module too); without a GPU they run in numba's
CUDA simulator, which executes the same kernel code on the CPU.
"""
import importlib.util
import os
import sys

os.environ.setdefault('NUMBA_ENABLE_CUDASIM', '1')

_spec = importlib.util.spec_from_file_location('official_cpu_harness',
                                               os.environ['OFFICIAL_HARNESS'])
harness = importlib.util.module_from_spec(_spec)
sys.modules['official_cpu_harness'] = harness
_spec.loader.exec_module(harness)
REPO = os.environ['MONODGP_ROOT']
if REPO not in sys.path:
    sys.path.insert(0, REPO)
