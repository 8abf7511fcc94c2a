# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Tests of ``MonoDGPKittiDataset`` and of the full MonoDGP train pipeline.

The hand-written fixture is a tiny v2 KITTI info file (written as mmdet3d's
converter lays it out, ``update_infos_to_v2.py`` of mmdet3d 1.4) with three
frames: objects whose label_2 boxes differ from their ``cam_instances``
boxes plus a Van and a DontCare row, a frame without rows and a frame with
only DontCare. The end-to-end test renders the synthetic demo data with
``projects/MonoDGP/demo/synthetic_kitti.py`` and converts it with
``converters/kitti_mono.py``.
"""
import os
import os.path as osp
import pickle

import cv2
import numpy as np
import pytest
from mmdet3d.registry import DATASETS
from mmdet3d.structures import CameraInstance3DBoxes, points_cam2img
from mmengine.config import Config
from mmengine.registry import init_default_scope

from model_utils import REPO
from projects.MonoDGP.demo.synthetic_kitti import create_synthetic_kitti
from projects.MonoDGP.monodgp.converters.kitti_mono import \
    create_kitti_mono_infos
from projects.MonoDGP.monodgp.datasets import (MonoDGPKittiDataset,
                                               MonoDGPLoadLabelFields)
from projects.MonoDGP.monodgp.datasets.transforms.center_projection import \
    project_centers

DATA_CFG = osp.join(REPO, 'projects', 'MonoDGP', 'configs', '_base_',
                    'datasets', 'kitti-mono3d-monodgp.py')
P2 = np.array([[721.5377, 0.0, 609.5593, 44.85728],
               [0.0, 721.5377, 172.854, 0.2163791],
               [0.0, 0.0, 1.0, 0.002745884], [0.0, 0.0, 0.0, 1.0]])
IMG_W, IMG_H = 1242, 375
INPUT_W, INPUT_H = 1280, 384
CLASSES = ['Pedestrian', 'Cyclist', 'Car']
# mmdet3d's KittiDataset.METAINFO order
KITTI_LABELS = dict(Pedestrian=0, Cyclist=1, Car=2, Van=3, DontCare=-1)
# KITTI frame ids of the fixture (sample_idx must become the position)
FRAME_IDS = (7, 12, 30)


def label_row(name, box, loc, dims, ry, truncated=0.0, occluded=0):
    """A v2 ``instances`` entry (label_2 row) with its projected centre."""
    label = KITTI_LABELS[name]
    centre = np.array(loc) + [0, -dims[1] / 2, 0]
    uvd = points_cam2img(centre[None], P2, with_depth=True)[0]
    return dict(
        bbox=list(box),
        bbox_label=label,
        bbox_3d=list(loc) + list(dims) + [ry],
        bbox_label_3d=label,
        depth=float(uvd[2]),
        center_2d=uvd[:2].tolist(),
        num_lidar_pts=-1,
        difficulty=0,
        truncated=truncated,
        occluded=occluded,
        alpha=0.0,
        score=0.0,
        index=0,
        group_id=0)


def official_centre_depth(row):
    """The official targets of a row: ``P2[:2] . [X, 1] / z`` and ``z``."""
    x, y, z, _, h, _, _ = row['bbox_3d']
    centre = np.array([x, y - h / 2, z, 1.0])
    return (P2[:2] @ centre) / z, z


def cam_instance(row, shrink=3.0):
    """A ``cam_instances`` entry: a different (reprojected) 2D box."""
    x1, y1, x2, y2 = row['bbox']
    return dict(
        bbox_label=row['bbox_label'],
        bbox_label_3d=row['bbox_label_3d'],
        bbox=[x1 + shrink, y1 + shrink, x2 - shrink, y2 - shrink],
        bbox_3d_isvalid=True,
        bbox_3d=row['bbox_3d'],
        velocity=-1,
        center_2d=row['center_2d'],
        depth=row['depth'])


def frame_rows():
    """label_2 rows of the three fixture frames."""
    car = label_row(
        'Car', (500, 160, 640, 230), (-0.5, 1.6, 18.0), (3.9, 1.5, 1.6),
        -1.5,
        truncated=0.2,
        occluded=1)
    ped = label_row('Pedestrian', (760, 150, 790, 230), (3.6, 1.7, 15.0),
                    (0.8, 1.8, 0.6), 0.5)
    van = label_row('Van', (300, 160, 420, 240), (-6.0, 1.6, 17.0),
                    (4.5, 2.0, 1.9), 1.5)
    dont_care = label_row('DontCare', (0, 0, 20, 20), (-1000, -1000, -1000),
                          (-1, -1, -1), -10)
    return [[car, van, dont_care, ped], [], [dont_care]]


def write_fixture(root):
    """Write images and ``kitti_infos_train.pkl`` under ``root``."""
    image_dir = osp.join(root, 'training', 'image_2')
    os.makedirs(image_dir)
    rng = np.random.default_rng(0)
    data_list = []
    for frame_id, rows in zip(FRAME_IDS, frame_rows()):
        name = '%06d.png' % frame_id
        img = rng.integers(0, 256, (IMG_H, IMG_W, 3), dtype=np.uint8)
        assert cv2.imwrite(osp.join(image_dir, name), img)
        cam2 = dict(
            img_path=name,
            height=IMG_H,
            width=IMG_W,
            cam2img=P2.tolist(),
            lidar2cam=np.eye(4).tolist(),
            lidar2img=P2.tolist())
        data_list.append(
            dict(
                sample_idx=frame_id,
                images=dict(CAM2=cam2),
                lidar_points=dict(num_pts_feats=4, lidar_path=''),
                instances=rows,
                cam_instances=dict(CAM2=[
                    cam_instance(r) for r in rows if r['bbox_label'] >= 0
                ])))
    metainfo = dict(categories=KITTI_LABELS, dataset='kitti')
    with open(osp.join(root, 'kitti_infos_train.pkl'), 'wb') as f:
        pickle.dump(dict(metainfo=metainfo, data_list=data_list), f)
    return root


def build_dataset(root, pipeline=(), **kwargs):
    init_default_scope('mmdet3d')
    args = dict(
        data_root=root,
        ann_file='kitti_infos_train.pkl',
        data_prefix=dict(img='training/image_2'),
        pipeline=list(pipeline),
        modality=dict(use_lidar=False, use_camera=True),
        load_type='fov_image_based',
        metainfo=dict(classes=CLASSES),
        box_type_3d='Camera',
        test_mode=False)
    args.update(kwargs)
    return MonoDGPKittiDataset(**args)


@pytest.fixture
def fixture_root(tmp_path):
    return write_fixture(str(tmp_path))


def test_training_reads_label_2_rows(fixture_root):
    dataset = build_dataset(fixture_root)
    ann = dataset.get_data_info(0)['ann_info']
    car, _, _, ped = frame_rows()[0]
    # Van (not a config class) and DontCare are dropped; label_2 boxes
    np.testing.assert_allclose(ann['gt_bboxes'], [car['bbox'], ped['bbox']])
    np.testing.assert_array_equal(ann['gt_labels_3d'], [2, 0])
    np.testing.assert_array_equal(ann['gt_bboxes_labels'], [2, 0])
    assert ann['gt_bboxes'].dtype == np.float32
    assert ann['truncated'].dtype == np.float32
    np.testing.assert_allclose(ann['truncated'], [0.2, 0.0])
    assert ann['occluded'].dtype == np.int64
    np.testing.assert_array_equal(ann['occluded'], [1, 0])
    assert ann['difficulty'].shape == (2, )
    assert isinstance(ann['gt_bboxes_3d'], CameraInstance3DBoxes)
    np.testing.assert_allclose(
        ann['gt_bboxes_3d'].tensor, [car['bbox_3d'], ped['bbox_3d']],
        rtol=1e-6)
    # official targets: P2 . X / z and z (the infos hold mmdet3d's)
    expected = [official_centre_depth(row) for row in (car, ped)]
    np.testing.assert_allclose(
        ann['centers_2d'], [uv for uv, _ in expected], atol=1e-4)
    np.testing.assert_allclose(
        ann['depths'], [z for _, z in expected], rtol=1e-7)
    # one config line away: mmdet3d's points_cam2img, as the infos store
    ann = build_dataset(
        fixture_root,
        center_projection='homogeneous').get_data_info(0)['ann_info']
    np.testing.assert_allclose(ann['centers_2d'],
                               [car['center_2d'], ped['center_2d']])
    np.testing.assert_allclose(ann['depths'], [car['depth'], ped['depth']])


def test_only_the_first_50_label_rows_are_read(tmp_path):
    """As the official code (50 target slots): rows past the 50th, even
    trained classes, are not read; ``max_label_rows=None`` reads all."""
    root = write_fixture(str(tmp_path))
    path = osp.join(root, 'kitti_infos_train.pkl')
    with open(path, 'rb') as f:
        infos = pickle.load(f)
    dont_care, = frame_rows()[2]
    car = frame_rows()[0][0]
    infos['data_list'][2]['instances'] = [dont_care] * 50 + [car, car]
    with open(path, 'wb') as f:
        pickle.dump(infos, f)
    ann = build_dataset(root).get_data_info(2)['ann_info']
    assert len(ann['gt_labels_3d']) == 0
    ann = build_dataset(root,
                        max_label_rows=None).get_data_info(2)['ann_info']
    assert len(ann['gt_labels_3d']) == 2


def test_cam_instances_switch_and_test_mode(fixture_root):
    car, _, _, ped = frame_rows()[0]
    expected = [cam_instance(car)['bbox'], cam_instance(ped)['bbox']]
    dataset = build_dataset(fixture_root, use_label_2d_boxes=False)
    ann = dataset.get_data_info(0)['ann_info']
    np.testing.assert_allclose(ann['gt_bboxes'], expected)
    np.testing.assert_allclose(
        ann['depths'], [official_centre_depth(r)[1] for r in (car, ped)])
    loaded = MonoDGPLoadLabelFields()(dict(ann_info=ann))
    np.testing.assert_array_equal(loaded['truncated'], [0, 0])
    # test mode: mmdet3d's behaviour (cam_instances), empty frames parse
    dataset = build_dataset(fixture_root, test_mode=True)
    eval_ann = dataset.get_data_info(0)['eval_ann_info']
    np.testing.assert_allclose(eval_ann['gt_bboxes'], expected)
    assert dataset.get_data_info(1)['eval_ann_info']['gt_bboxes'].shape == (0,
                                                                            4)


def test_sample_idx_is_the_dataset_position(fixture_root):
    dataset = build_dataset(fixture_root)
    assert [dataset.get_data_info(i)['sample_idx']
            for i in range(3)] == [0, 1, 2]
    assert dataset.get_data_info(1)['img_path'].endswith('000012.png')


def test_empty_frames_give_empty_arrays(fixture_root):
    dataset = build_dataset(fixture_root, filter_empty_gt=False)
    for index in (1, 2):
        ann = dataset.get_data_info(index)['ann_info']
        assert ann['gt_bboxes'].shape == (0, 4)
        assert ann['gt_bboxes_labels'].shape == (0, )
        assert ann['gt_labels_3d'].shape == (0, )
        assert ann['gt_bboxes_3d'].tensor.shape == (0, 7)
        assert ann['centers_2d'].shape == (0, 2)
        assert ann['depths'].shape == (0, )
        assert ann['truncated'].shape == ann['occluded'].shape == (0, )


def test_config_train_pipeline_on_empty_frames(fixture_root):
    cfg = Config.fromfile(DATA_CFG)
    no_mix = [
        dict(step, prob=0.0) if step['type'] == 'Mixup3D' else step
        for step in cfg.train_pipeline
    ]
    dataset = build_dataset(
        fixture_root, pipeline=no_mix, filter_empty_gt=False)
    for seed in range(3):
        np.random.seed(seed)
        for index in (1, 2):
            sample = dataset[index]['data_samples']
            assert sample.gt_instances_3d.bboxes_3d.tensor.shape == (0, 7)
            assert sample.gt_instances_3d.alphas.shape == (0, )
            assert sample.gt_instances.bboxes.shape == (0, 4)
            assert sample.gt_region_mask.shape == (INPUT_H, INPUT_W)
    # with filter_empty_gt (default) an empty frame is replaced
    dataset = build_dataset(fixture_root, pipeline=cfg.train_pipeline)
    np.random.seed(0)
    assert len(dataset[1]['data_samples'].gt_instances_3d.labels_3d) > 0


def test_config_trains_on_frames_without_targets(fixture_root):
    """As the official code: no other frame is drawn for an empty one."""
    cfg = Config.fromfile(DATA_CFG)
    ds_cfg = dict(cfg.train_dataloader.dataset, data_root=fixture_root)
    ds_cfg['pipeline'] = [
        dict(step, prob=0.0) if step['type'] == 'Mixup3D' else step
        for step in ds_cfg['pipeline']
    ]
    init_default_scope('mmdet3d')
    dataset = DATASETS.build(ds_cfg)
    np.random.seed(0)
    sample = dataset[1]['data_samples']
    assert sample.metainfo['sample_idx'] == 1
    assert len(sample.gt_instances_3d.labels_3d) == 0


def test_dataset_is_passed_to_mixup(fixture_root):
    seen = []
    load = [
        dict(type='MonoDGPLoadImageFromFile'),
        dict(
            type='LoadAnnotations3D',
            with_bbox=True,
            with_label=True,
            with_bbox_depth=True),
        dict(type='MonoDGPLoadLabelFields')
    ]
    pipeline = load + [
        dict(type='MonoDGPRandomFlip3D'),
        dict(type='Mixup3D', prob=1.0, pre_transform=load), seen.append
    ]
    dataset = build_dataset(
        fixture_root, pipeline=pipeline, filter_empty_gt=False)
    np.random.seed(0)
    dataset.prepare_data(0)
    assert seen[0]['dataset'] is dataset
    assert 'mix_partner' in seen[0]  # all frames share the camera


def test_missing_image_in_dataset_names_the_file(fixture_root):
    os.remove(osp.join(fixture_root, 'training', 'image_2', '000012.png'))
    dataset = build_dataset(
        fixture_root,
        pipeline=[dict(type='MonoDGPLoadImageFromFile')],
        filter_empty_gt=False)
    with pytest.raises(OSError, match=r'000012\.png.*sample 1'):
        dataset.prepare_data(1)


def _to_original(points, trans_mat):
    """Input pixels -> original pixels."""
    inv = np.linalg.inv(np.asarray(trans_mat, np.float64))
    return points @ inv[:2, :2].T + inv[:2, 2]


def test_demo_data_train_samples_are_consistent(tmp_path):
    """Flip, Mixup3D and the affine keep every target consistent."""
    render, convert = create_synthetic_kitti, create_kitti_mono_infos
    root = str(tmp_path / 'demo')
    render(root, num_train=4, num_val=1, num_test=0, seed=0, workers=1)
    if convert.__name__ == 'create_kitti_infos':
        convert(root, root, extra_tag='kitti', workers=1)
    else:
        convert(root, root, workers=0, splits=('train', ))
    cfg = Config.fromfile(DATA_CFG)
    dataset = build_dataset(
        root + '/', pipeline=cfg.train_pipeline, filter_empty_gt=False)
    flips = set()
    for seed in range(4):
        np.random.seed(seed)
        for index in range(len(dataset)):
            sample = dataset[index]['data_samples']
            meta, gt3d = sample.metainfo, sample.gt_instances_3d
            np.testing.assert_allclose(meta['ori_cam2img'], P2, rtol=1e-6)
            flips.add(meta['flip'])
            centres = gt3d.centers_2d.numpy().astype(np.float64)
            # 3D boxes (original camera) project onto the original-pixel
            # centres with the original intrinsics (official convention:
            # divided by z), flipped or not ...
            gravity = gt3d.bboxes_3d.gravity_center.numpy()
            proj, _ = project_centers(gravity, meta['ori_cam2img'],
                                      'camera_z')
            np.testing.assert_allclose(
                _to_original(centres, meta['trans_mat']), proj, atol=1e-3)
            # ... and close to the input centres with cam2img, the
            # projection of the packed image (what mmdet3d's visualiser
            # draws with: divided by z + P2[2, 3])
            np.testing.assert_allclose(
                points_cam2img(gravity, np.asarray(meta['cam2img'])),
                centres, atol=0.5)
            np.testing.assert_allclose(
                gt3d.depths.numpy() / meta['crop_scale'],
                gt3d.bboxes_3d.tensor[:, 2].numpy(),
                rtol=1e-6)
            boxes = _to_original(
                sample.gt_instances.bboxes.numpy().reshape(-1, 2, 2),
                meta['trans_mat']).reshape(-1, 4)
            u_c = (boxes[:, 0] + boxes[:, 2]) / 2
            cam = np.asarray(meta['ori_cam2img'])
            alpha = (
                gt3d.bboxes_3d.tensor[:, 6].numpy() -
                np.arctan2(u_c - cam[0, 2], cam[0, 0]))
            alpha = (alpha + np.pi) % (2 * np.pi) - np.pi
            np.testing.assert_allclose(
                np.cos(gt3d.alphas.numpy() - alpha), 1.0, atol=1e-5)
            # every kept object lies inside the input and its box
            assert np.all((centres >= 0) & (centres < [INPUT_W, INPUT_H]))
            mask = sample.gt_region_mask.numpy()
            cols, rows = centres.astype(int).T
            assert mask[rows, cols].all()
    assert flips == {True, False}
    dataset_test = build_dataset(
        root + '/', pipeline=cfg.test_pipeline, test_mode=True)
    meta = dataset_test[0]['data_samples'].metainfo
    assert meta['trans_mat'][0, 0] == pytest.approx(INPUT_W / IMG_W)
    assert meta['crop_scale'] == 1.0
