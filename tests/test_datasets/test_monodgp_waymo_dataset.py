# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPWaymoDataset (``datasets/monodgp_waymo_dataset.py``): the Waymo
config's train and test pipelines on mmdet3d's Waymo fixture."""
import numpy as np
import pytest
from mmdet3d.utils import register_all_modules
from mmengine.config import Config

from projects.MonoDGP.monodgp.datasets import monodgp_waymo_dataset  # noqa

from waymo_utils import CONFIG, waymo_data_root

__all__ = []

register_all_modules()


@pytest.fixture(scope='module')
def data_root(tmp_path_factory):
    """The mmdet3d fixture infos plus random front-camera images."""
    return waymo_data_root(tmp_path_factory)


@pytest.mark.parametrize('split', ['train', 'val'])
def test_pipeline_on_fixture(data_root, split):
    """Both pipelines run on the fixture (3x4 cam2img, no truncation)."""
    from mmdet3d.registry import DATASETS
    import projects.MonoDGP.monodgp  # noqa: F401
    cfg = Config.fromfile(CONFIG)
    loader = cfg.train_dataloader if split == 'train' else cfg.val_dataloader
    ds_cfg = dict(loader.dataset, data_root=data_root, load_interval=1)
    if split == 'train':  # the 1 fixture frame: no Mixup3D partner draw
        ds_cfg['pipeline'] = [
            t for t in ds_cfg['pipeline'] if t['type'] != 'Mixup3D'
        ]
    dataset = DATASETS.build(ds_cfg)
    info = dataset.get_data_info(0)
    assert np.asarray(info['images']['CAM_FRONT']['cam2img']).shape == (3, 4)
    sample = dataset.prepare_data(0)
    assert tuple(sample['inputs']['img'].shape[-2:]) == (512, 768)
    if split == 'train':
        ann = info['ann_info']
        assert ann['num_lidar_pts'].tolist() == [309]  # matched LiDAR box
        assert ann['truncated'].tolist() == [0.0]
