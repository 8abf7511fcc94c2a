# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Slow: tools/overfit.py trains and evaluates on repeated demo frames."""
import importlib.util
import os.path as osp

import pytest
from mmengine.fileio import load

from projects.MonoDGP.monodgp.converters.kitti_mono import \
    create_kitti_mono_infos
from projects.MonoDGP.monodgp.converters.synthetic_kitti import \
    create_synthetic_kitti

REPO = osp.dirname(osp.dirname(osp.abspath(__file__)))


def load_tool(name):
    spec = importlib.util.spec_from_file_location(
        name, osp.join(REPO, 'tools', f'{name}.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_overfit_tool_on_demo_frames(tmp_path):
    root = tmp_path / 'demo'
    create_synthetic_kitti(str(root), num_train=3, num_val=1, num_test=1,
                           workers=1)
    create_kitti_mono_infos(str(root), str(root), workers=1)
    work = tmp_path / 'work'
    metrics = load_tool('overfit').main([
        '--data-root', str(root), '--frames', '0', '1', '--iters', '4',
        '--repeat', '3', '--input-size', '256', '64', '--work-dir',
        str(work), '--cfg-options', 'model.backbone.depth=18'
    ])
    infos = load(str(work / 'overfit_infos.pkl'))['data_list']
    assert [int(i['sample_idx']) for i in infos] == [0, 0, 0, 1, 1, 1]
    key = 'Kitti metric/pred_instances_3d/KITTI/Car_3D_AP40_easy_strict'
    assert 0 <= metrics[key] <= 100
