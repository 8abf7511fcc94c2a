# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Shared helpers of the transform tests
(``tests/test_datasets/test_transforms``).

The fixtures are in memory: a KITTI P2, hand-placed objects (label boxes
chosen at the rule boundaries), small synthetic images and a stand-in
dataset for Mixup3D (``get_data_info`` / ``__len__`` / box types, which is
all Mixup3D reads). The expected values of the tests are written from the
official MonoDGP rules (its ``lib/datasets/kitti/kitti_dataset.py``), not
taken from the code under test.
"""
import copy

import cv2
import numpy as np
from mmdet3d.structures import Box3DMode, CameraInstance3DBoxes, points_cam2img

# KITTI P2 of sequence 2011_09_26 (frame 000000 of the training set).
P2 = np.array([[721.5377, 0.0, 609.5593, 44.85728],
               [0.0, 721.5377, 172.854, 0.2163791],
               [0.0, 0.0, 1.0, 0.002745884], [0.0, 0.0, 0.0, 1.0]])
FU, CU = P2[0, 0], P2[0, 2]
IMG_W, IMG_H = 1242, 375
INPUT_W, INPUT_H = 1280, 384
ATOL_PX = 1e-3
ATOL_RAD = 1e-5


def wrap(angle):
    """Wrap once into [-pi, pi] (official rule)."""
    angle = np.asarray(angle, np.float64)
    angle = np.where(angle > np.pi, angle - 2 * np.pi, angle)
    return np.where(angle < -np.pi, angle + 2 * np.pi, angle)


def make_object(box,
                loc=(1.0, 1.6, 20.0),
                dims=(4.0, 1.5, 1.6),
                ry=0.3,
                label=2,
                truncated=0.0,
                occluded=0):
    """One object: label box (xyxy), bottom-centre loc, (l, h, w), ry."""
    return dict(
        box=tuple(box),
        loc=tuple(loc),
        dims=tuple(dims),
        ry=ry,
        label=label,
        truncated=truncated,
        occluded=occluded)


def make_results(objects, img=None, cam2img=P2, size=(IMG_H, IMG_W)):
    """Pipeline results as the loading transforms leave them."""
    height, width = size
    if img is None:
        img = np.zeros((height, width, 3), np.uint8)
    rows = [o['loc'] + o['dims'] + (o['ry'], ) for o in objects]
    boxes_3d = CameraInstance3DBoxes(np.array(rows, np.float32).reshape(-1, 7))
    uvd = points_cam2img(
        boxes_3d.gravity_center.numpy(), cam2img,
        with_depth=True).reshape(-1, 3)
    labels = np.array([o['label'] for o in objects], np.int64)
    return dict(
        img=img,
        img_shape=img.shape[:2],
        ori_shape=img.shape[:2],
        cam2img=np.asarray(cam2img).tolist(),
        images=dict(
            CAM2=dict(
                cam2img=np.asarray(cam2img).tolist(),
                height=height,
                width=width,
                img_path='fake.png')),
        instances=[dict() for _ in objects],
        sample_idx=0,
        lidar2cam=np.eye(4),
        img_path='fake.png',
        box_type_3d=CameraInstance3DBoxes,
        box_mode_3d=Box3DMode.CAM,
        gt_bboxes=np.array([o['box'] for o in objects],
                           np.float32).reshape(-1, 4),
        gt_bboxes_labels=labels.copy(),
        gt_bboxes_3d=boxes_3d,
        gt_labels_3d=labels,
        centers_2d=uvd[:, :2].astype(np.float32),
        depths=uvd[:, 2].astype(np.float32),
        truncated=np.array([o['truncated'] for o in objects], np.float32),
        occluded=np.array([o['occluded'] for o in objects], np.int64))


class FakeDataset:
    """What Mixup3D reads from a dataset: len, get_data_info, box types."""

    box_type_3d = CameraInstance3DBoxes
    box_mode_3d = Box3DMode.CAM

    def __init__(self, infos):
        self.infos = infos

    def __len__(self):
        return len(self.infos)

    def get_data_info(self, index):
        info = copy.deepcopy(self.infos[index])
        info['sample_idx'] = index
        return info


def random_image(seed, size=(IMG_H, IMG_W)):
    """A uint8 noise image."""
    return np.random.default_rng(seed).integers(
        0, 256, size + (3, ), dtype=np.uint8)


def input_space_results(boxes, centres):
    """Results after the affine (input pixels) for the centre filter."""
    results = make_results([make_object(b) for b in boxes])
    results['img_shape'] = (INPUT_H, INPUT_W)
    results['gt_bboxes'] = np.array(boxes, np.float32).reshape(-1, 4)
    results['centers_2d'] = np.array(centres, np.float32).reshape(-1, 2)
    return results


def write_png(path, img):
    assert cv2.imwrite(str(path), img)
    return str(path)


def empty_info(img_path):
    """A training info (after the dataset parsed it) without objects."""
    ann_info = dict(
        gt_bboxes=np.zeros((0, 4), np.float32),
        gt_bboxes_labels=np.zeros(0, np.int64),
        gt_bboxes_3d=CameraInstance3DBoxes(np.zeros((0, 7), np.float32)),
        gt_labels_3d=np.zeros(0, np.int64),
        centers_2d=np.zeros((0, 2), np.float32),
        depths=np.zeros(0, np.float32),
        truncated=np.zeros(0, np.float32),
        occluded=np.zeros(0, np.int64),
        instances=[])
    return dict(
        images=dict(
            CAM2=dict(
                img_path=img_path,
                cam2img=P2.tolist(),
                height=IMG_H,
                width=IMG_W)),
        img_path=img_path,
        cam2img=P2,
        lidar2cam=np.eye(4),
        sample_idx=0,
        instances=[],
        ann_info=ann_info,
        box_type_3d=CameraInstance3DBoxes,
        box_mode_3d=Box3DMode.CAM)
