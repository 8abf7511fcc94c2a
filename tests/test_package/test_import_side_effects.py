# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Importing the plugin registers its components and changes nothing else:
mmdet3d's rotated-IoU module and mmengine's checkpoint loaders are left as
they are (checked in a fresh interpreter)."""
import subprocess
import sys

from model_utils import REPO

PROBE = '''
import sys
from mmengine.runner.checkpoint import CheckpointLoader
rotate_iou = 'mmdet3d.evaluation.functional.kitti_utils.rotate_iou'
before = (sys.modules.get(rotate_iou), dict(CheckpointLoader._schemes))
import projects.MonoDGP.monodgp
from mmdet3d.registry import MODELS
assert MODELS.get('MonoDGP') is not None
after = (sys.modules.get(rotate_iou), dict(CheckpointLoader._schemes))
assert after[0] is before[0], after[0]
assert after[1] == before[1], set(after[1].items()) ^ set(before[1].items())
print('unchanged')
'''


def test_import_changes_no_other_module():
    done = subprocess.run([sys.executable, '-c', PROBE], cwd=REPO,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == 'unchanged'


def test_metric_evaluates_with_the_cpu_iou_only_inside():
    from projects.MonoDGP.monodgp.evaluation import cpu_rotate_iou
    from projects.MonoDGP.monodgp.evaluation.rotate_iou_selection import \
        ROTATE_IOU_MODULE
    before = sys.modules.get(ROTATE_IOU_MODULE)
    with cpu_rotate_iou(force=True) as active:
        assert active
        module = sys.modules[ROTATE_IOU_MODULE]
        assert module.rotate_iou_gpu_eval.__name__ == 'rotate_iou_cpu_eval'
    assert sys.modules.get(ROTATE_IOU_MODULE) is before
