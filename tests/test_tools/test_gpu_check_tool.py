# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""tools/misc/gpu_check.py: every check runs on CPU stand-ins and passes,
a planted error (a kernel output off by 1e-3, a NaN loss) fails its check
and the exit status, and without CUDA the tool says so."""
import json

import pytest
import torch

from model_utils import run_tool_script

TOOL = 'misc/gpu_check.py'
DEMO = 'projects/MonoDGP/configs/monodgp_demo.py'
SMALL = ('--config', DEMO, '--device', 'cpu', '--shape', '64', '192',
         '--bench-shape', '64', '192', '--bench-batch', '2', '--steps', '2',
         '--overfit-iters', '30', '--runs', '2')


def _report(tmp_path, *args):
    proc = run_tool_script(TOOL, *SMALL, *args, '--json', tmp_path / 'r.json')
    return proc, json.loads((tmp_path / 'r.json').read_text())


@pytest.mark.skipif(torch.cuda.is_available(), reason='a GPU is present')
def test_exits_clearly_without_cuda():
    proc = run_tool_script(TOOL, '--config', DEMO)
    assert proc.returncode == 2
    assert 'no CUDA device' in proc.stderr


def test_every_check_runs_on_cpu(tmp_path):
    proc, report = _report(tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert report['passed'] and report['failed'] == []
    checks = {c['name']: c for c in report['checks']}
    for check in checks.values():
        assert set(check) == {'name', 'passed', 'figure', 'bound', 'note'}
    groups = {name.split('.')[0] for name in checks}
    assert groups == {'environment', 'kernel', 'model', 'amp', 'overfit',
                      'speed', 'ddp', 'rotate_iou', 'checkpoint'}
    # CPU against CPU: the comparisons find no difference at all
    assert checks['model.outputs']['figure'] == 0
    assert checks['model.losses']['figure']['max_rel'] == 0
    assert checks['model.kernel_calls']['figure'] == 0  # no CUDA kernel
    assert checks['kernel.forward_vs_grid_sample']['figure'] == 0
    assert 0 < checks['kernel.forward_vs_sparse']['figure'] < 1e-5
    assert checks['overfit']['figure']['ratio'] <= 0.5
    assert checks['ddp.gloo']['passed']
    # what needs a GPU says so instead of passing
    assert checks['rotate_iou']['passed'] is None
    assert checks['amp.fp16_loss_scale']['passed'] is None
    assert '| kernel.forward_vs_sparse | yes |' in proc.stdout


@pytest.mark.parametrize('plant,group,failing', [
    ('kernel', 'kernel', {'kernel.forward_vs_grid_sample',
                          'kernel.grad_value_vs_sparse'}),
    ('nan-loss', 'amp', {'amp.bf16'}),
])
def test_a_planted_error_fails(tmp_path, plant, group, failing):
    proc, report = _report(tmp_path, '--checks', group, '--plant', plant)
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert not report['passed']
    assert failing <= set(report['failed']), report['failed']
    assert 'FAILED' in proc.stdout
    if group == 'amp':
        assert 'amp.fp32' not in report['failed']  # the plant is in AMP
