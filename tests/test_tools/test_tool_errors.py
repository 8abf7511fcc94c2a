# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The tools' bad-input exits: one line on stderr, status 2, a traceback
only with --debug; and the one meaning of --score-thr in tools/test.py."""
import os.path as osp

import pytest
import torch
from mmengine.config import Config

from model_utils import REPO, run_tool_script, stderr_lines
from projects.MonoDGP.monodgp.apis.cli import error_line
from projects.MonoDGP.monodgp.apis.tool_configs import (cfg_for_testing,
                                                        empty_pictures_note)

DEMO_CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_demo.py')
SMOKE_CONFIG = osp.join(REPO, 'configs/smoke_dla34_kitti-mono3d.py')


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


def test_worker_errors_keep_their_own_message():
    wrapped = OSError('Caught ImageLoadError in DataLoader worker process 0.\n'
                      'Original Traceback (most recent call last):\n'
                      '  File "x.py", line 1, in f\n'
                      "ImageLoadError: Cannot load image 'a.png' of sample 3")
    assert error_line(wrapped) == \
        "ImageLoadError: Cannot load image 'a.png' of sample 3"


# ------------------------------------------------------------- --score-thr
def test_score_thr_is_the_models_class_probability_threshold():
    cfg = cfg_for_testing(Config.fromfile(DEMO_CONFIG), 'ckpt.pth',
                          score_thr=0.3, show_dir='pics')
    assert cfg.model.test_cfg.score_thr == 0.3  # evaluation and pictures
    assert cfg.default_hooks.visualization.score_thr == 0.0  # no second cut
    assert osp.isabs(cfg.default_hooks.visualization.test_out_dir)
    # without --score-thr the model keeps its own (official) threshold
    cfg = cfg_for_testing(Config.fromfile(DEMO_CONFIG), 'ckpt.pth')
    assert cfg.model.test_cfg.score_thr == \
        Config.fromfile(DEMO_CONFIG).model.test_cfg.score_thr
    # a model without a threshold of its own: the pictures' threshold
    cfg = cfg_for_testing(Config.fromfile(SMOKE_CONFIG), 'ckpt.pth',
                          score_thr=0.3, show_dir='pics')
    assert cfg.default_hooks.visualization.score_thr == 0.3


def test_empty_picture_folder_is_reported(tmp_path):
    cfg = cfg_for_testing(Config.fromfile(DEMO_CONFIG), 'c.pth')
    (tmp_path / 'pics').mkdir()
    note = empty_pictures_note(str(tmp_path / 'pics'), cfg)
    assert 'No picture was written' in note and '>= 0.2' in note
    (tmp_path / 'pics' / '000001.png').write_bytes(b'x')
    assert empty_pictures_note(str(tmp_path / 'pics'), cfg) is None
