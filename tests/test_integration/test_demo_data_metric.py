# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Demo data end to end: render, convert, load with mmdet3d's KittiDataset,
and score ground truth given as predictions with the real KittiMetric."""
import numpy as np
import pytest
from mmdet3d.datasets import KittiDataset
from mmdet3d.evaluation import KittiMetric
from mmdet3d.structures import CameraInstance3DBoxes
from mmengine.fileio import load
from mmengine.registry import DefaultScope

from model_utils import make_demo_set
from projects.MonoDGP.benchmarks import depth_error
from projects.MonoDGP.monodgp.evaluation import cpu_rotate_iou

CLASSES = ['Pedestrian', 'Cyclist', 'Car']
# enough frames for >= 41 Cars in every KITTI difficulty (AP40 samples 40
# recall points: with fewer objects a perfect detector scores below 100)
NUM_VAL = 60
#: About 1 cm and 1 mrad: mmdet3d's rotated-IoU kernel returns 1/3 for
#: exactly identical yawed boxes (mmdet3d #2839 / #2910).
SHIFT_M, SHIFT_RAD = 0.01, 0.001


@pytest.fixture(autouse=True)
def cpu_iou():
    """mmdet3d's own KittiMetric, used directly here, needs the CPU rotated
    IoU on machines without CUDA (MonoDGPKittiMetric takes it itself)."""
    with cpu_rotate_iou():
        yield


@pytest.fixture(scope='module')
def demo_root(tmp_path_factory):
    root = tmp_path_factory.mktemp('demo_kitti')
    make_demo_set(root, num_train=2, num_val=NUM_VAL, num_test=1,
                  workers=2, seed=0)
    return root


def car_levels(info):
    """KITTI difficulty of each Car of a frame (0 easy .. 2 hard, -1)."""
    car = CLASSES.index('Car')
    return [i['difficulty'] for i in info['instances']
            if i['bbox_label'] == car]


def test_dataset_loads_demo_frames(demo_root):
    DefaultScope.get_instance('demo-data-test', scope_name='mmdet3d')
    dataset = KittiDataset(
        data_root=str(demo_root),
        ann_file='kitti_infos_val.pkl',
        data_prefix=dict(img='training/image_2'),
        pipeline=[
            dict(type='LoadImageFromFileMono3D'),
            dict(type='LoadAnnotations3D', with_bbox=True, with_label=True,
                 with_bbox_3d=True, with_label_3d=True,
                 with_bbox_depth=True),
            dict(type='Pack3DDetInputs',
                 keys=['img', 'gt_bboxes', 'gt_bboxes_labels',
                       'gt_bboxes_3d', 'gt_labels_3d', 'centers_2d',
                       'depths'])
        ],
        modality=dict(use_lidar=False, use_camera=True),
        load_type='fov_image_based',
        box_type_3d='Camera',
        metainfo=dict(classes=CLASSES),
        test_mode=False)
    assert len(dataset) == NUM_VAL
    sample = dataset[0]
    assert tuple(sample['inputs']['img'].shape) == (3, 375, 1242)
    gt3d = sample['data_samples'].gt_instances_3d
    assert isinstance(gt3d.bboxes_3d, CameraInstance3DBoxes)
    assert len(gt3d.bboxes_3d) > 0
    # the projected 3D centre of every box lies where centers_2d says
    cam2img = np.array(sample['data_samples'].metainfo['cam2img'])
    centre = gt3d.bboxes_3d.gravity_center.numpy()
    uvw = (cam2img[:3, :3] @ centre.T).T + cam2img[:3, 3]
    uv = uvw[:, :2] / uvw[:, 2:]
    assert np.allclose(uv, gt3d.centers_2d.numpy(), atol=0.05)


def ground_truth_predictions(infos, perturb):
    """KittiMetric inputs: each frame's label_2 boxes as predictions."""
    as_result = depth_error.instances_as_result
    gen = np.random.default_rng(0)
    results = []
    for idx, info in enumerate(infos):
        inst = [i for i in info['instances'] if i['bbox_label'] >= 0]
        boxes = np.array([i['bbox_3d'] for i in inst], np.float32).reshape(
            -1, 7)
        if perturb:
            boxes[:, :3] += gen.uniform(-SHIFT_M, SHIFT_M, (len(boxes), 3))
            boxes[:, 6] += SHIFT_RAD
        results.append(as_result(inst, boxes, np.ones(len(inst)), idx))
    return results


def evaluate(demo_root, perturb):
    ann_file = str(demo_root / 'kitti_infos_val.pkl')
    metric = KittiMetric(ann_file=ann_file, metric='bbox')
    metric.dataset_meta = dict(classes=CLASSES)
    infos = load(ann_file)['data_list']
    return infos, metric.compute_metrics(
        ground_truth_predictions(infos, perturb))


def test_ground_truth_scores_100_on_cpu(demo_root):
    infos, res = evaluate(demo_root, perturb=True)
    levels = [lvl for info in infos for lvl in car_levels(info)]
    # KITTI difficulties are cumulative: moderate includes easy, etc.
    assert sum(lvl == 0 for lvl in levels) >= 41, 'fixture too small'
    checked = 0
    for label, name in enumerate(CLASSES):
        difficulty = [
            i['difficulty'] for info in infos for i in info['instances']
            if i['bbox_label'] == label
        ]
        for level, diff in enumerate(('easy', 'moderate', 'hard')):
            if sum(0 <= d <= level for d in difficulty) < 41:
                continue  # AP40 cannot reach 100 with < 41 objects
            checked += 1
            assert res[f'pred_instances/KITTI/{name}_2D_AP40_{diff}_strict'] \
                == pytest.approx(100.0)
            for kind in ('2D', 'BEV', '3D'):
                key = (f'pred_instances_3d/KITTI/{name}_{kind}_AP40_{diff}'
                       '_strict')
                assert res[key] == pytest.approx(100.0), key
    assert checked >= 3


def test_empty_predictions_give_zero_ap(demo_root):
    from projects.MonoDGP.monodgp.evaluation import MonoDGPKittiMetric
    ann_file = str(demo_root / 'kitti_infos_val.pkl')
    infos = load(ann_file)['data_list']
    results = ground_truth_predictions(infos, perturb=False)
    for res in results:
        res['pred_instances_3d'] = res['pred_instances_3d'][:0]
        res['pred_instances'] = res['pred_instances'][:0]
    metric = MonoDGPKittiMetric(ann_file=ann_file, metric='bbox')
    metric.dataset_meta = dict(classes=CLASSES)
    out = metric.compute_metrics(results)
    assert out['pred_instances_3d/KITTI/Car_3D_AP40_moderate_strict'] == 0


def test_a_shifted_detector_loses_3d_ap(demo_root):
    """Guard: the metric really looks at the 3D boxes (a 1.5 m depth error
    keeps 2D AP and drops 3D AP at IoU 0.7)."""
    ann_file = str(demo_root / 'kitti_infos_val.pkl')
    metric = KittiMetric(ann_file=ann_file, metric='bbox')
    metric.dataset_meta = dict(classes=CLASSES)
    infos = load(ann_file)['data_list']
    results = ground_truth_predictions(infos, perturb=True)
    for res in results:
        res['pred_instances_3d'].bboxes_3d.tensor[:, 2] += 1.5
    out = metric.compute_metrics(results)
    assert out['pred_instances/KITTI/Car_2D_AP40_moderate_strict'] == \
        pytest.approx(100.0)
    assert out['pred_instances_3d/KITTI/Car_3D_AP40_moderate_strict'] < 50


def test_format_only_names_files_by_frame_id(demo_root, tmp_path):
    """The val frames are 000002.. (positions 0..): files carry the ids."""
    from projects.MonoDGP.monodgp.evaluation import MonoDGPKittiMetric
    ann_file = str(demo_root / 'kitti_infos_val.pkl')
    prefix = str(tmp_path / 'submission')
    metric = MonoDGPKittiMetric(
        ann_file=ann_file, metric='bbox', format_only=True,
        submission_prefix=prefix)
    metric.dataset_meta = dict(classes=CLASSES)
    infos = load(ann_file)['data_list']
    results = ground_truth_predictions(infos, perturb=False)
    results[0]['pred_instances_3d'] = results[0]['pred_instances_3d'][:0]
    metric.compute_metrics(results)
    out_dir = tmp_path / 'submission' / 'pred_instances_3d'
    names = sorted(p.name for p in out_dir.iterdir())
    assert names == [f"{int(info['sample_idx']):06d}.txt" for info in infos]
    assert names[0] == '000002.txt'
    first = (out_dir / names[0]).read_text()
    assert first == ''  # a frame without detections still gets its file
    lines = (out_dir / names[1]).read_text().splitlines()
    assert lines and all(len(line.split()) == 16 for line in lines)


def test_first_frame_without_detections_is_still_evaluated(demo_root):
    """mmdet3d's KittiMetric drops the 3D entry when frame 0 is empty.

    (Compared under the same protocol: the official one rounds to the
    labels' 2 decimals, which undoes the 1 mrad yaw shift, and identical
    yawed boxes meet mmdet3d #2839 / #2910.)
    """
    from functools import partial

    from projects.MonoDGP.monodgp.evaluation import MonoDGPKittiMetric
    ann_file = str(demo_root / 'kitti_infos_val.pkl')
    infos = load(ann_file)['data_list']
    outputs = {}
    ours = partial(MonoDGPKittiMetric, protocol='mmdet3d')
    for metric_type in (KittiMetric, ours):
        results = ground_truth_predictions(infos, perturb=True)
        results[0]['pred_instances_3d'] = results[0]['pred_instances_3d'][:0]
        metric = metric_type(ann_file=ann_file, metric='bbox')
        metric.dataset_meta = dict(classes=CLASSES)
        outputs[metric_type] = metric.compute_metrics(results)
    key = 'pred_instances_3d/KITTI/Car_3D_AP40_moderate_strict'
    assert key not in outputs[KittiMetric]  # the mmdet3d 1.4 behaviour
    assert outputs[ours][key] > 90


def test_depth_error_ap_falls_with_the_error(demo_root):
    """Exact depth scores 100, a 10 % depth error far less (the demo
    README's depth-precision figures come from this tool)."""
    table = depth_error.depth_error_ap(
        str(demo_root / 'kitti_infos_val.pkl'), [1e-3, 0.1], seeds=1)
    for key in ('BEV_AP40_moderate_loose', '3D_AP40_moderate_strict'):
        assert table[1e-3][key] == pytest.approx(100.0)
    assert table[0.1]['BEV_AP40_moderate_loose'] < 50
    assert table[0.1]['3D_AP40_moderate_strict'] < \
        table[0.1]['BEV_AP40_moderate_loose']
    assert '| 0.1 |' in depth_error.format_table(table)
