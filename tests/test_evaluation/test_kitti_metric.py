# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPKittiMetric's scoring protocols on hand-made cases: 'official'
keeps every detection with the network's 2D box and alpha, rounded as the
official result files; 'mmdet3d' is mmdet3d's KittiMetric. (The
comparison with the official evaluation itself is
``tests/parity/test_eval_parity.py``.)"""
import math

import numpy as np
import pytest
import torch
from mmdet3d.evaluation import KittiMetric
from mmdet3d.structures import CameraInstance3DBoxes, points_cam2img
from mmengine.fileio import load
from mmengine.structures import InstanceData

from model_utils import REPO, make_demo_set
from projects.MonoDGP.benchmarks import depth_error
from projects.MonoDGP.monodgp.converters.kitti_mono import \
    create_kitti_mono_infos
from projects.MonoDGP.monodgp.evaluation import (MonoDGPKittiMetric,
                                                 cpu_rotate_iou,
                                                 round_as_written)

CLASSES = ['Pedestrian', 'Cyclist', 'Car']
FRAME_7 = f'{REPO}/tests/data/kitti_000007'
#: KITTI P2 of frame 000007 and its image (h, w).
P2 = torch.tensor([[721.5377, 0.0, 609.5593, 44.85728],
                   [0.0, 721.5377, 172.854, 0.2163791],
                   [0.0, 0.0, 1.0, 0.002745884]])
IMG_SHAPE = (375, 1242)


@pytest.fixture(scope='module')
def frame_7_infos(tmp_path_factory):
    out = tmp_path_factory.mktemp('frame7')
    create_kitti_mono_infos(FRAME_7, str(out))
    return str(out / 'kitti_infos_train.pkl')


def prediction(boxes_3d, bboxes, alphas, scores, labels):
    """One frame's metric input (position 0)."""
    scores = torch.tensor(scores, dtype=torch.float32)
    labels = torch.tensor(labels)
    return dict(
        pred_instances_3d=InstanceData(
            bboxes_3d=CameraInstance3DBoxes(
                torch.tensor(boxes_3d, dtype=torch.float32)),
            scores_3d=scores,
            labels_3d=labels,
            alphas=torch.tensor(alphas, dtype=torch.float32)),
        pred_instances=InstanceData(
            bboxes=torch.tensor(bboxes, dtype=torch.float32),
            scores=scores,
            labels=labels),
        sample_idx=0)


def submission(ann_file, result, protocol, tmp_path):
    """The lines the metric writes for frame 000007."""
    prefix = tmp_path / protocol
    metric = MonoDGPKittiMetric(
        ann_file=ann_file, format_only=True, submission_prefix=str(prefix),
        protocol=protocol)
    metric.dataset_meta = dict(classes=CLASSES)
    metric.compute_metrics([result])
    return (prefix / 'pred_instances_3d' / '000007.txt').read_text(
    ).splitlines()


def projected_bounds(box):
    corners = points_cam2img(
        CameraInstance3DBoxes(torch.tensor([box])).corners.reshape(-1, 3),
        P2)
    return corners.min(0).values, corners.max(0).values


def test_official_keeps_a_box_whose_projection_misses_the_image(
        frame_7_infos, tmp_path):
    # 60 m to the left at 10 m: projected to u < -3000, while the
    # network's own 2D box is in the image
    box = [-60.0, 1.6, 10.0, 3.9, 1.5, 1.6, 0.3]
    assert projected_bounds(box)[1][0] < 0
    result = prediction([box], [[100.0, 150.0, 180.0, 210.0]], [1.234],
                        [0.8], [2])
    official = submission(frame_7_infos, result, 'official', tmp_path)
    assert official == [
        'Car 0.0 0 1.23 100.00 150.00 180.00 210.00 1.50 1.60 3.90 -60.00 '
        '1.60 10.00 0.30 0.80'
    ]
    assert submission(frame_7_infos, result, 'mmdet3d', tmp_path) == []


def test_official_writes_the_predicted_alpha_and_the_unclipped_box(
        frame_7_infos, tmp_path):
    box = [2.0, 1.65, 15.0, 3.9, 1.5, 1.6, 0.3]
    # a 2D box leaving the image on the left, an alpha unrelated to ry
    result = prediction([box], [[-5.126, 140.0, 120.0, 230.0]], [-2.5],
                        [0.9], [2])
    (official, ) = submission(frame_7_infos, result, 'official', tmp_path)
    fields = official.split()
    assert fields[:4] == ['Car', '0.0', '0', '-2.50']
    assert fields[4:8] == ['-5.13', '140.00', '120.00', '230.00']
    (mmdet3d, ) = submission(frame_7_infos, result, 'mmdet3d', tmp_path)
    values = [float(v) for v in mmdet3d.split()[1:]]
    assert values[:2] == [-1, -1]
    # mmdet3d: alpha from ry and the 3D centre, 2D box = projected 3D box
    assert values[2] == pytest.approx(0.3 - math.atan2(2.0, 15.0), abs=1e-4)
    low, high = projected_bounds(box)
    np.testing.assert_allclose(values[3:7], [*low, *high], atol=1e-3)


def test_values_are_rounded_as_printed():
    # '%.2f' rounds the exact binary value: 0.125 is exact (ties to even),
    # 1.005 is slightly below, 2.675 too
    np.testing.assert_array_equal(
        round_as_written([0.125, 0.135, 1.005, 2.675, -0.001]),
        [0.12, 0.14, 1.0, 2.67, -0.0])


def test_official_needs_the_network_alpha(frame_7_infos):
    result = prediction([[2.0, 1.65, 15.0, 3.9, 1.5, 1.6, 0.3]],
                        [[100.0, 150.0, 180.0, 210.0]], [0.1], [0.9], [2])
    del result['pred_instances_3d'].alphas
    metric = MonoDGPKittiMetric(ann_file=frame_7_infos)
    metric.dataset_meta = dict(classes=CLASSES)
    with pytest.raises(ValueError, match="protocol='mmdet3d'"):
        metric.compute_metrics([result])
    with pytest.raises(ValueError, match='protocol must be one of'):
        MonoDGPKittiMetric(ann_file=frame_7_infos, protocol='kitti')


# ------------------------------------------------ AP on a small demo set
@pytest.fixture(scope='module')
def demo_ann_file(tmp_path_factory):
    root = tmp_path_factory.mktemp('protocol_demo')
    make_demo_set(root, num_train=0, num_val=6, seed=3)
    return str(root / 'kitti_infos_val.pkl')


def noisy_predictions(ann_file, depth_factor=1.0, alpha_offset=0.0):
    """Each frame's labelled objects, 3D boxes moved along their rays by
    ``depth_factor`` and a 5 % depth error (seeded), 2D boxes and alphas
    exact (plus ``alpha_offset``)."""
    gen = np.random.default_rng(0)
    results = []
    for idx, info in enumerate(load(ann_file)['data_list']):
        inst = [i for i in info['instances'] if i['bbox_label'] >= 0]
        boxes = np.array([i['bbox_3d'] for i in inst]).reshape(-1, 7)
        boxes = depth_error.move_along_rays(
            boxes,
            depth_factor * np.exp(0.05 * gen.standard_normal(len(boxes))))
        result = depth_error.instances_as_result(
            inst, boxes, gen.uniform(0.1, 1.0, len(inst)), idx)
        result['pred_instances_3d'].alphas += alpha_offset
        results.append(result)
    return results


def evaluate(metric, results):
    metric.dataset_meta = dict(classes=CLASSES)
    return metric.compute_metrics(results)


def test_mmdet3d_protocol_is_mmdet3d_kittimetric(demo_ann_file):
    ours = evaluate(
        MonoDGPKittiMetric(ann_file=demo_ann_file, protocol='mmdet3d'),
        noisy_predictions(demo_ann_file))
    with cpu_rotate_iou():  # mmdet3d's KittiMetric on a CPU needs it
        theirs = evaluate(
            KittiMetric(ann_file=demo_ann_file),
            noisy_predictions(demo_ann_file))
    assert ours == theirs
    assert not any('AOS' in key for key in ours)


def test_official_scores_the_network_boxes_and_alpha(demo_ann_file):
    # 3D boxes 1.5 times too far: their projections have a 2D IoU of about
    # 0.44 with the label boxes, which are the network's 2D boxes here
    official = evaluate(MonoDGPKittiMetric(ann_file=demo_ann_file),
                        noisy_predictions(demo_ann_file, depth_factor=1.5))
    mmdet3d = evaluate(
        MonoDGPKittiMetric(ann_file=demo_ann_file, protocol='mmdet3d'),
        noisy_predictions(demo_ann_file, depth_factor=1.5))
    assert set(official) - set(mmdet3d) == {
        f'pred_instances_3d/KITTI/{name}_AOS_{ap}_{level}_strict'
        for name in CLASSES for ap in ('AP11', 'AP40')
        for level in ('easy', 'moderate', 'hard')
    }
    entry = 'pred_instances_3d/KITTI/Car_'
    # the 3D entry's 2D AP is the 2D entry's, as the official tester's 2D
    # AP; mmdet3d's is that of the projected 3D boxes
    for ap in ('AP11', 'AP40'):
        key = f'2D_{ap}_moderate_strict'
        assert official[entry + key] == pytest.approx(
            official[f'pred_instances/KITTI/Car_{key}'], abs=0.01)
        assert official[entry + key] > 10
        assert mmdet3d[entry + key] == 0
        # exact alphas: every true positive has orientation similarity 1
        assert official[f'{entry}AOS_{ap}_moderate_strict'] == \
            official[entry + key]


def test_official_aos_follows_the_predicted_alpha(demo_ann_file):
    flipped = evaluate(
        MonoDGPKittiMetric(ann_file=demo_ann_file),
        noisy_predictions(demo_ann_file, alpha_offset=math.pi))
    for level in ('easy', 'moderate', 'hard'):
        assert flipped[
            f'pred_instances_3d/KITTI/Car_AOS_AP40_{level}_strict'] < 1
