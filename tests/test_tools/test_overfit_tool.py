# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Slow: tools/analysis_tools/overfit.py trains and evaluates on repeated
demo frames (and, with MONODGP_KITTI_ROOT set, reaches 100 AP on KITTI
frame 000007)."""
import os
import re

import pytest
from mmengine.fileio import load

from model_utils import make_demo_set, run_tool_script

TOOL = 'analysis_tools/overfit.py'
KEY = 'Kitti metric/pred_instances_3d/KITTI/Car_3D_AP40_{}_strict'


def printed_metric(stdout, key):
    """The value the tool printed for ``key`` (``key: value``)."""
    found = re.search(rf'^{re.escape(key)}: (\d+\.\d\d)$', stdout, re.M)
    assert found, (key, stdout[-2000:])
    return float(found.group(1))


@pytest.mark.slow
def test_overfit_tool_on_demo_frames(tmp_path):
    root = tmp_path / 'demo'
    make_demo_set(root, num_train=3, num_val=1, num_test=1)
    work = tmp_path / 'work'
    proc = run_tool_script(
        TOOL, '--data-root', root, '--frames', '0', '1', '--iters', '4',
        '--repeat', '3', '--input-size', '256', '64', '--work-dir', work,
        '--cfg-options', 'model.backbone.depth=18')
    assert proc.returncode == 0, proc.stderr[-3000:]
    infos = load(str(work / 'overfit_infos.pkl'))['data_list']
    assert [int(i['sample_idx']) for i in infos] == [0, 0, 0, 1, 1, 1]
    assert 0 <= printed_metric(proc.stdout, KEY.format('easy')) <= 100


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get('MONODGP_KITTI_ROOT'),
                    reason='MONODGP_KITTI_ROOT (a converted KITTI folder '
                    'with training frame 000007) not set')
def test_overfit_reaches_100_on_kitti_frame_7(tmp_path):
    """The overfit check of docs/tools.md (minutes on 2 CPU cores)."""
    proc = run_tool_script(TOOL, '--data-root',
                           os.environ['MONODGP_KITTI_ROOT'], '--frames', '7',
                           '--work-dir', tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for difficulty in ('easy', 'moderate', 'hard'):
        key = KEY.format(difficulty)
        assert printed_metric(proc.stdout, key) == pytest.approx(100.0), key
