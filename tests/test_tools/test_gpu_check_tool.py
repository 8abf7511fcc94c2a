# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""tools/misc/gpu_check.py: its steps on CPU, and a clear exit without
CUDA."""
import json

import pytest
import torch

from model_utils import run_tool_script

TOOL = 'misc/gpu_check.py'
DEMO = 'projects/MonoDGP/configs/monodgp_demo.py'


@pytest.mark.skipif(torch.cuda.is_available(), reason='a GPU is present')
def test_exits_clearly_without_cuda():
    proc = run_tool_script(TOOL, '--config', DEMO)
    assert proc.returncode == 2
    assert 'no CUDA device' in proc.stderr


def test_steps_run_on_cpu(tmp_path):
    proc = run_tool_script(TOOL, '--config', DEMO, '--device', 'cpu',
                           '--shape', '64', '192', '--train-iters', '2',
                           '--runs', '2', '--warmup', '0', '--json',
                           tmp_path / 'r.json')
    assert proc.returncode == 0, proc.stderr
    assert 'latency bs1 64x192' in proc.stdout and '| output |' in proc.stdout
    result = json.loads((tmp_path / 'r.json').read_text())
    # same device, same weights: the comparison must find no difference
    assert result['outputs'] and all(
        row['max_abs'] == 0 and row['finite'] for row in result['outputs'])
    assert result['kernel_calls'] == 0  # CPU never calls mmcv's kernel
    assert len(result['train_losses']) == 2
    assert all(torch.isfinite(torch.tensor(result['train_losses'])))
