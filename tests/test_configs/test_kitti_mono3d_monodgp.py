# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The pipelines of ``configs/_base_/datasets/kitti-mono3d-monodgp.py``:
every step builds, and the train pipeline packs an empty frame.

The frame is an in-memory fixture of ``transform_utils``.
"""
import os.path as osp

import numpy as np
from mmcv.transforms import Compose
from mmdet3d.registry import TRANSFORMS
from mmengine.config import Config
from mmengine.registry import init_default_scope

from model_utils import REPO
from transform_utils import (INPUT_H, INPUT_W, FakeDataset, empty_info,
                             random_image, write_png)

DATA_CFG = osp.join(REPO, 'projects', 'MonoDGP', 'configs', '_base_',
                    'datasets', 'kitti-mono3d-monodgp.py')


def train_pipeline_from_config():
    init_default_scope('mmdet3d')
    return Config.fromfile(DATA_CFG).train_pipeline


def test_config_train_pipeline_on_an_empty_frame(tmp_path):
    path = write_png(tmp_path / '000000.png', random_image(0))
    pipeline = Compose(train_pipeline_from_config())
    dataset = FakeDataset([empty_info(path)])
    for seed in range(4):  # covers flip / mixup / crop on and off
        np.random.seed(seed)
        info = empty_info(path)
        info['dataset'] = dataset
        packed = pipeline(info)
        sample = packed['data_samples']
        assert packed['inputs']['img'].shape == (3, INPUT_H, INPUT_W)
        gt3d = sample.gt_instances_3d
        assert gt3d.bboxes_3d.tensor.shape == (0, 7)
        assert gt3d.labels_3d.shape == (0, )
        assert gt3d.centers_2d.shape == (0, 2)
        assert gt3d.depths.shape == (0, ) and gt3d.alphas.shape == (0, )
        assert sample.gt_instances.bboxes.shape == (0, 4)
        assert sample.gt_instances.labels.shape == (0, )
        assert sample.gt_region_mask.shape == (INPUT_H, INPUT_W)
        assert not sample.gt_region_mask.any()


def test_config_pipelines_build():
    cfg = Config.fromfile(DATA_CFG)
    init_default_scope('mmdet3d')
    for pipeline in (cfg.train_pipeline, cfg.test_pipeline):
        for step in pipeline:
            TRANSFORMS.build(step)
    assert cfg.train_dataloader.dataset.type == 'MonoDGPKittiDataset'
    assert cfg.val_evaluator.ann_file == 'data/kitti/kitti_infos_val.pkl'
