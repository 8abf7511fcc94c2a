# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The tools' bad-input exits: one line on stderr, status 2, a traceback
only with --debug; and the one meaning of --score-thr in tools/test.py."""
import os.path as osp

import pytest
import torch
from mmengine.config import Config

from model_utils import load_tool
from projects.MonoDGP.monodgp.apis.cli import error_line, run_tool

REPO = osp.dirname(osp.dirname(osp.abspath(__file__)))
DEMO_CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_demo.py')
SMOKE_CONFIG = osp.join(REPO, 'configs/smoke_dla34_kitti-mono3d.py')


def one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith('error: ')
    return err[0]


@pytest.mark.skipif(torch.cuda.is_available(), reason='a GPU is present')
def test_amp_on_cpu_refuses_in_one_line(tmp_path, capsys):
    status = run_tool(load_tool('train').main,
                      [DEMO_CONFIG, '--amp', '--work-dir', str(tmp_path)])
    assert status == 2
    assert '--amp needs a CUDA device' in one_error_line(capsys)


def test_missing_config(tmp_path, capsys):
    missing = str(tmp_path / 'nope.py')
    assert run_tool(load_tool('train').main, [missing]) == 2
    assert missing in one_error_line(capsys)
    with pytest.raises(FileNotFoundError):
        run_tool(load_tool('train').main, [missing, '--debug'])


def test_unknown_component_type(tmp_path, capsys):
    status = run_tool(load_tool('train').main, [
        DEMO_CONFIG, '--work-dir', str(tmp_path), '--cfg-options',
        'model.type=MonoDGPTypo'
    ])
    assert status == 2
    assert 'MonoDGPTypo is not in the' in one_error_line(capsys)


def test_converter_refuses_a_root_without_split_files(tmp_path, capsys):
    root = tmp_path / 'kitti'
    (root / 'training').mkdir(parents=True)
    status = run_tool(load_tool('create_data').main,
                      ['kitti', '--root-path', str(root)])
    assert status == 2
    line = one_error_line(capsys)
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
    test = load_tool('test')
    args = test.parse_args(
        [DEMO_CONFIG, 'ckpt.pth', '--show-dir', 'pics', '--score-thr', '0.3'])
    cfg = test.build_cfg(args)
    assert cfg.model.test_cfg.score_thr == 0.3  # evaluation and pictures
    assert cfg.default_hooks.visualization.score_thr == 0.0  # no second cut
    assert osp.isabs(cfg.default_hooks.visualization.test_out_dir)
    # without --score-thr the model keeps its own (official) threshold
    cfg = test.build_cfg(test.parse_args([DEMO_CONFIG, 'ckpt.pth']))
    assert cfg.model.test_cfg.score_thr == \
        Config.fromfile(DEMO_CONFIG).model.test_cfg.score_thr
    # a model without a threshold of its own: the pictures' threshold
    args = test.parse_args(
        [SMOKE_CONFIG, 'ckpt.pth', '--show-dir', 'pics', '--score-thr', '0.3'])
    assert test.build_cfg(args).default_hooks.visualization.score_thr == 0.3


def test_empty_picture_folder_is_reported(tmp_path, capsys):
    test = load_tool('test')
    cfg = test.build_cfg(test.parse_args([DEMO_CONFIG, 'c.pth']))
    (tmp_path / 'pics').mkdir()
    test.report_empty_pictures(str(tmp_path / 'pics'), cfg)
    err = capsys.readouterr().err
    assert 'No picture was written' in err and '>= 0.2' in err
    (tmp_path / 'pics' / '000001.png').write_bytes(b'x')
    test.report_empty_pictures(str(tmp_path / 'pics'), cfg)
    assert capsys.readouterr().err == ''
