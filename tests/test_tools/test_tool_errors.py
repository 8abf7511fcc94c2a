# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The tools' bad-input exits (``tools/train.py``,
``tools/create_data.py``): one line on stderr, status 2, a traceback only
with --debug."""
import pytest
import torch

from model_utils import DEMO_CONFIG, run_tool_script, stderr_lines


def one_error_line(proc):
    """The single ``error: ...`` line of a tool that exited with 2."""
    assert proc.returncode == 2, proc.stderr[-3000:]
    err = stderr_lines(proc.stderr)
    assert len(err) == 1, err
    assert err[0].startswith('error: ')
    return err[0]


@pytest.mark.skipif(torch.cuda.is_available(), reason='a GPU is present')
def test_amp_on_cpu_refuses_in_one_line(tmp_path):
    proc = run_tool_script('train.py', DEMO_CONFIG, '--amp', '--work-dir',
                           tmp_path)
    assert '--amp needs a CUDA device' in one_error_line(proc)


def test_missing_config(tmp_path):
    missing = str(tmp_path / 'nope.py')
    assert missing in one_error_line(run_tool_script('train.py', missing))
    proc = run_tool_script('train.py', missing, '--debug')
    assert proc.returncode == 1
    assert 'Traceback' in proc.stderr and 'FileNotFoundError' in proc.stderr


def test_unknown_component_type(tmp_path):
    proc = run_tool_script('train.py', DEMO_CONFIG, '--work-dir', tmp_path,
                           '--cfg-options', 'model.type=MonoDGPTypo')
    assert 'MonoDGPTypo is not in the' in one_error_line(proc)


def test_converter_refuses_a_root_without_split_files(tmp_path):
    root = tmp_path / 'kitti'
    (root / 'training').mkdir(parents=True)
    line = one_error_line(
        run_tool_script('create_data.py', 'kitti', '--root-path', root))
    assert str(root) in line and 'ImageSets/train.txt' in line
    assert not list(root.glob('*.pkl'))
