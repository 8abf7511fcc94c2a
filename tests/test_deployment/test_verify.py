# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The export check of ``tools/deployment/export_onnx.py --verify``
(``deployment/verify.py``): the runtime's outputs against torch's.

A randomly initialised ResNet-18 MonoDGP at 384x128 (a multiple of the
preprocessor's 64), exported once (``exported`` of this folder's
``conftest.py``). The runtime tests need the optional packages of
``requirements/deploy.txt`` and skip without them.
"""
import re

import pytest

from deployment_utils import CONFIG, INPUT_SHAPE, OPTIONS
from model_utils import run_tool_script


def test_export_tool_verify(exported, tmp_path):
    pytest.importorskip('onnxruntime')
    proc = run_tool_script('deployment/export_onnx.py', CONFIG,
                           exported['ckpt'], tmp_path / 'm.onnx', '--verify',
                           '--cfg-options', *OPTIONS)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f'(input {INPUT_SHAPE[0]}x{INPUT_SHAPE[1]},' in proc.stdout
    diffs = re.findall(r'max \|onnxruntime - torch\| = (\S+)$', proc.stdout,
                       re.M)
    assert diffs and max(map(float, diffs)) < 1e-3
