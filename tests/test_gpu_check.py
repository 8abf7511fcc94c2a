# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""tools/gpu_check.py: its steps on CPU, and a clear exit without CUDA."""
import pytest
import torch

from model_utils import load_tool

DEMO = 'projects/MonoDGP/configs/monodgp_demo.py'


@pytest.mark.skipif(torch.cuda.is_available(), reason='a GPU is present')
def test_exits_clearly_without_cuda(capsys):
    with pytest.raises(SystemExit) as exc:
        load_tool('gpu_check').main(['--config', DEMO])
    assert exc.value.code == 2
    assert 'no CUDA device' in capsys.readouterr().err


def test_steps_run_on_cpu(tmp_path, capsys):
    result = load_tool('gpu_check').main([
        '--config', DEMO, '--device', 'cpu', '--shape', '64', '192',
        '--train-iters', '2', '--runs', '2', '--warmup', '0', '--json',
        str(tmp_path / 'r.json')
    ])
    out = capsys.readouterr().out
    assert 'latency bs1 64x192' in out and '| output |' in out
    # same device, same weights: the comparison must find no difference
    assert result['outputs'] and all(
        row['max_abs'] == 0 and row['finite'] for row in result['outputs'])
    assert result['kernel_calls'] == 0  # CPU never calls mmcv's kernel
    assert len(result['train_losses']) == 2
    assert all(torch.isfinite(torch.tensor(result['train_losses'])))
    assert (tmp_path / 'r.json').is_file()
