# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Slow: tools/overfit.py trains and evaluates on repeated demo frames
(and, with MONODGP_KITTI_ROOT set, reaches 100 AP on KITTI frame 000007)."""
import os

import pytest
from mmengine.fileio import load

from model_utils import load_tool, make_demo_set


@pytest.mark.slow
def test_overfit_tool_on_demo_frames(tmp_path):
    root = tmp_path / 'demo'
    make_demo_set(root, num_train=3, num_val=1, num_test=1)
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


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get('MONODGP_KITTI_ROOT'),
                    reason='MONODGP_KITTI_ROOT (a converted KITTI folder '
                    'with training frame 000007) not set')
def test_overfit_reaches_100_on_kitti_frame_7(tmp_path):
    """The README's overfit check (about 13 minutes on 2 CPU cores)."""
    metrics = load_tool('overfit').main([
        '--data-root', os.environ['MONODGP_KITTI_ROOT'], '--frames', '7',
        '--work-dir', str(tmp_path)
    ])
    for difficulty in ('easy', 'moderate', 'hard'):
        key = ('Kitti metric/pred_instances_3d/KITTI/Car_3D_AP40_'
               f'{difficulty}_strict')
        assert metrics[key] == pytest.approx(100.0), key
