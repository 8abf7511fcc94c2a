# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPWaymoMetric (``evaluation/waymo_mono_metric.py``): the Waymo
protocol on hand-made frames, camera boxes to the vehicle frame, the ground
truths it loads, and the metric on the mmdet3d fixture and on synthetic
infos."""
import os.path as osp

import numpy as np
import pytest
from mmdet3d.utils import register_all_modules

from projects.MonoDGP.monodgp.datasets import monodgp_waymo_dataset  # noqa
from projects.MonoDGP.monodgp.evaluation import waymo_mono_metric as wmm

from model_utils import official_waymo_python
from waymo_utils import FIXTURE, waymo_data_root

__all__ = []

register_all_modules()


def _cars(num: int, start: float = 10.0, step: float = 7.0) -> np.ndarray:
    """Waymo vehicle boxes along x."""
    x = start + step * np.arange(num)
    return np.c_[x, np.zeros(num), np.full(num, 1.0), np.full(num, 4.5),
                 np.full(num, 2.0), np.full(num, 1.6), np.full(num, 0.3)]


def _frame(box, level=None, score=None):
    """A frame dict of vehicles."""
    num = len(box)
    return dict(box=box, type=np.ones(num, np.int64),
                level=np.ones(num, np.int64) if level is None else level,
                score=np.linspace(0.9, 0.5, num) if score is None else score)


@pytest.fixture(scope='module')
def data_root(tmp_path_factory):
    """The mmdet3d fixture infos plus random front-camera images."""
    return waymo_data_root(tmp_path_factory)


def test_perfect_and_flipped():
    """Perfect -> AP = APH = 1; heading + pi -> AP 1, APH 0."""
    gt = _frame(_cars(4))
    res = wmm.waymo_detection_metrics([gt], [gt])
    assert res['Vehicle/L1 AP3D'] == pytest.approx(1.0)
    assert res['Vehicle/L1 APH3D'] == pytest.approx(1.0)
    flipped = _frame(_cars(4))
    flipped['box'][:, wmm.HEADING] += np.pi
    res = wmm.waymo_detection_metrics([flipped], [gt])
    assert res['Vehicle/L1 AP3D'] == pytest.approx(1.0)
    assert res['Vehicle/L1 APH3D'] == pytest.approx(0.0, abs=1e-6)


def test_half_missed_and_ranges():
    """Half the GT missed -> AP 0.5; objects land in their range bins."""
    gt = _frame(_cars(6, start=10.0, step=10.0))  # 10..60 m
    pred = _frame(gt['box'][::2].copy())  # 10, 30, 50 m
    res = wmm.waymo_detection_metrics([pred], [gt])
    assert res['Vehicle/L1 AP3D'] == pytest.approx(0.5, abs=0.01)
    # bins: [0,30): 10, 20; [30,50): 30, 40; [50,inf): 50, 60
    for name in ('[0, 30)', '[30, 50)', '[50, +inf)'):
        assert res[f'Vehicle/L1 AP3D {name}'] == pytest.approx(0.5,
                                                               abs=0.01)
    near = _frame(gt['box'][:2].copy())
    res = wmm.waymo_detection_metrics([near], [gt])
    assert res['Vehicle/L1 AP3D [0, 30)'] == pytest.approx(1.0)
    assert res['Vehicle/L1 AP3D [50, +inf)'] == 0.0


def test_level_2_includes_level_1():
    """LEVEL_1 ignores missed LEVEL_2 GT; LEVEL_2 counts both."""
    gt = _frame(_cars(4), level=np.array([1, 1, 2, 2]))
    pred = _frame(gt['box'][:2].copy())
    res = wmm.waymo_detection_metrics([pred], [gt])
    assert res['Vehicle/L1 AP3D'] == pytest.approx(1.0)
    assert res['Vehicle/L2 AP3D'] == pytest.approx(0.5, abs=0.01)


def test_metric_on_fixture(data_root):
    """MonoDGPWaymoMetric on the fixture GT with perturbed predictions."""
    import torch
    ann_file = data_root + 'waymo_infos_train.pkl'
    metric = wmm.MonoDGPWaymoMetric(
        ann_file=ann_file, vehicle_iou_thrs=(0.7, 0.5))
    metric.dataset_meta = dict(classes=['Pedestrian', 'Cyclist', 'Car'])
    from mmengine.fileio import load
    row = load(ann_file)['data_list'][0]['cam_instances']['CAM_FRONT'][0]
    box = torch.tensor([row['bbox_3d']])
    box[0, 0] += 0.05  # 5 cm: IoU > 0.9
    sample = dict(sample_idx=0, pred_instances_3d=dict(
        bboxes_3d=box, scores_3d=torch.tensor([0.8]),
        labels_3d=torch.tensor([2])))
    metric.process({}, [sample])
    res = metric.compute_metrics(metric.results)
    assert res['Vehicle/L1 AP3D@0.7'] == pytest.approx(1.0)
    assert res['Vehicle/L1 APH3D@0.5'] == pytest.approx(1.0)
    assert res['Vehicle/L1 AP3D@0.7 [30, 50)'] == pytest.approx(1.0)


def _fixture_info(split='train'):
    """The fixture's first frame (a raw mmdet3d v1.4 Waymo info)."""
    from mmengine.fileio import load
    return load(osp.join(FIXTURE, f'waymo_infos_{split}.pkl'))


def test_camera_boxes_give_the_lidar_heading():
    """Camera -> vehicle frame recovers the LiDAR label's heading.

    The fixture car's LiDAR heading is -0.213547; mmdet3d's simple rule
    gives -0.210371 (3.2 mrad off), its ``correct_yaw`` -0.213581.
    """
    info = _fixture_info()['data_list'][0]
    cam = info['cam_instances']['CAM_FRONT'][0]['bbox_3d']
    lidar = np.asarray(info['instances'][0]['bbox_3d'], np.float64)
    box = wmm.camera_to_waymo_boxes([cam],
                                    info['images']['CAM_FRONT']['lidar2cam'])
    assert box[0, wmm.HEADING] == pytest.approx(lidar[6], abs=1e-7)
    np.testing.assert_allclose(box[0, :3], lidar[:3] + [0, 0, lidar[5] / 2],
                               atol=1e-5)


def test_camera_boxes_invert_mmdet3d_correct_yaw():
    """Round trip through mmdet3d's LiDAR -> camera conversion (float32)."""
    from projects.MonoDGP.benchmarks.waymo_synthetic import (
        FRONT_LIDAR2CAM, waymo_to_camera_boxes)
    rng = np.random.default_rng(0)
    boxes = np.c_[rng.uniform(5, 60, (50, 1)), rng.uniform(-20, 20, (50, 1)),
                  rng.uniform(0.5, 2, (50, 1)), rng.uniform(0.5, 5, (50, 3)),
                  rng.uniform(-np.pi, np.pi, (50, 1))]
    cam = waymo_to_camera_boxes(boxes, FRONT_LIDAR2CAM)
    back = wmm.camera_to_waymo_boxes(cam, FRONT_LIDAR2CAM)
    np.testing.assert_allclose(back[:, :6], boxes[:, :6], atol=1e-5)
    diff = np.mod(back[:, 6] - boxes[:, 6] + np.pi, 2 * np.pi) - np.pi
    assert np.abs(diff).max() < 1e-6


def _metric_on(tmp_path, infos, **kwargs):
    """A MonoDGPWaymoMetric reading ``infos`` written to ``tmp_path``."""
    import pickle
    ann_file = str(tmp_path / 'infos.pkl')
    with open(ann_file, 'wb') as f:
        pickle.dump(infos, f)
    metric = wmm.MonoDGPWaymoMetric(ann_file=ann_file, **kwargs)
    metric.dataset_meta = dict(classes=['Car', 'Pedestrian', 'Cyclist'])
    return metric


def test_cam_sync_misses_are_counted_and_recovered(tmp_path):
    """A camera-synced box 1 m off: counted, point count from instances."""
    infos = _fixture_info()
    info = infos['data_list'][0]
    for key in ('instances', 'cam_sync_instances'):
        info[key][0]['num_lidar_pts'] = 4  # LEVEL_2
    info['cam_sync_instances'][0]['bbox_3d'][0] += 1.0
    metric = _metric_on(tmp_path, infos, cam_sync_instances=True)
    gts = metric.load_ground_truths()
    assert metric.match_counts == dict(total=1, unmatched=0, fallback=1,
                                       no_points=0)
    assert gts[0]['level'].tolist() == [2]
    info['instances'][0]['bbox_3d'][0] += 1.0  # no LiDAR box matches
    metric = _metric_on(tmp_path, infos, cam_sync_instances=True)
    gts = metric.load_ground_truths()
    assert metric.match_counts['unmatched'] == 1
    assert gts[0]['level'].tolist() == [1]


def test_ground_truths_without_points_are_dropped(tmp_path):
    """As the official tool, a ground truth with 0 LiDAR points is out."""
    infos = _fixture_info()
    infos['data_list'][0]['instances'][0]['num_lidar_pts'] = 0
    metric = _metric_on(tmp_path, infos)
    gts = metric.load_ground_truths()
    assert len(gts[0]['box']) == 0 and metric.match_counts['no_points'] == 1


def test_metric_on_synthetic_infos_matches_direct_metrics(tmp_path):
    """compute_metrics on written infos = the protocol on its own boxes."""
    from projects.MonoDGP.benchmarks.waymo_synthetic import (
        synthetic_waymo_frames, synthetic_waymo_infos)
    preds, gts = synthetic_waymo_frames(30, seed=3)
    infos, results = synthetic_waymo_infos(preds, gts)
    metric = _metric_on(tmp_path, infos, vehicle_iou_thrs=(0.7, 0.5))
    res = metric.compute_metrics(results)
    direct = wmm.waymo_detection_metrics(preds, gts, {1: 0.5, 2: 0.5, 4: 0.5})
    for key, value in direct.items():
        got = res[wmm.metric_key(key, 0.5, 0.5)]
        assert got == pytest.approx(value, abs=1e-3)
    assert metric.match_counts == dict(
        total=sum(len(g['type']) for g in gts), unmatched=0, fallback=0,
        no_points=0)


@pytest.mark.skipif(official_waymo_python() is None,
                    reason='no venv with waymo-open-dataset')
def test_metric_with_official_op_gives_the_same(tmp_path):
    """``waymo_venv_python``: the official op, same keys and values."""
    from projects.MonoDGP.benchmarks.waymo_synthetic import (
        synthetic_waymo_frames, synthetic_waymo_infos)
    infos, results = synthetic_waymo_infos(*synthetic_waymo_frames(20))
    ours = _metric_on(tmp_path, infos, vehicle_iou_thrs=(0.7, 0.5))
    official = _metric_on(tmp_path, infos, vehicle_iou_thrs=(0.7, 0.5),
                          waymo_venv_python=official_waymo_python())
    expected = ours.compute_metrics(results)
    assert official.compute_metrics(results) == expected
