# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""mmdet3d's own inference and browsing tools work with the plugin's
configs, on a real KITTI frame (training 000007, as mmdet3d's tests ship it).

- ``mmdet3d.apis.init_model`` (``train_cfg=None``) and
  ``inference_mono_3d_detector`` give the detections of the plugin's own
  inference path;
- ``MonoDet3DInferencer`` (what ``demo/mono_det_demo.py`` runs) writes its
  picture and json;
- ``tools/misc/browse_dataset.py --task mono_det``, with and without
  ``--aug``, writes pictures, and the boxes it draws land on the objects:
  the pipeline hands on the intrinsics of the image it hands on.
"""
import json
import os.path as osp
import sys
from pathlib import Path

import mmdet3d
import numpy as np
import pytest
import torch
from mmdet3d.apis import (MonoDet3DInferencer, inference_mono_3d_detector,
                          init_model)
from mmdet3d.registry import DATASETS
from mmdet3d.structures import points_cam2img
from mmengine.config import Config
from mmengine.registry import init_default_scope

from model_utils import REPO, converted_kitti_000007
from script_runs import run_script
from projects.MonoDGP.monodgp.apis import inference as plugin_inference
from projects.MonoDGP.monodgp.intrinsics import read_cam2img_file

CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_demo.py')
BROWSE = osp.join(
    osp.dirname(mmdet3d.__file__), '.mim', 'tools', 'misc',
    'browse_dataset.py')
#: A random model keeps every query (its class probabilities are ~0.01).
KEEP_ALL = {'model.test_cfg.score_thr': 0.0}


@pytest.fixture(scope='module')
def frame(tmp_path_factory):
    """Converted KITTI root with frame 000007, a random demo checkpoint."""
    root = Path(converted_kitti_000007(tmp_path_factory))
    torch.manual_seed(0)
    model = plugin_inference.init_model(CONFIG, None)
    ckpt = str(root.parent / 'random.pth')
    torch.save(
        dict(state_dict=model.state_dict(),
             meta=dict(dataset_meta=dict(classes=list(
                 model.dataset_meta['classes'])))), ckpt)
    return dict(
        root=str(root),
        ckpt=ckpt,
        infos=str(root / 'kitti_infos_train.pkl'),
        img=str(root / 'training' / 'image_2' / '000007.png'),
        calib=str(root / 'training' / 'calib' / '000007.txt'))


def keep_all_config():
    cfg = Config.fromfile(CONFIG)
    cfg.merge_from_dict(KEEP_ALL)
    return cfg


def plugin_boxes(frame):
    """Detections of the plugin's own inference path (tools/infer.py)."""
    model = plugin_inference.init_model(
        CONFIG, frame['ckpt'], cfg_options=KEEP_ALL)
    cam2img = read_cam2img_file(frame['calib'])
    sample = plugin_inference.inference_mono_image(model, frame['img'],
                                                   cam2img)
    return sample.pred_instances_3d.bboxes_3d.tensor


def test_init_model_and_inference_mono_3d_detector(frame):
    model = init_model(keep_all_config(), frame['ckpt'], device='cpu')
    assert model.bbox_head.assigner is None  # init_model drops train_cfg
    result = inference_mono_3d_detector(
        model, frame['img'], frame['infos'], cam_type='CAM2')
    boxes = result.pred_instances_3d.bboxes_3d.tensor
    assert boxes.shape == (50, 7)
    torch.testing.assert_close(boxes, plugin_boxes(frame), atol=1e-4,
                               rtol=1e-5)


def test_mono_det3d_inferencer_writes_picture_and_json(frame, tmp_path):
    inferencer = MonoDet3DInferencer(
        model=keep_all_config(), weights=frame['ckpt'], device='cpu')
    inferencer(
        dict(img=frame['img'], infos=frame['infos']),
        out_dir=str(tmp_path),
        pred_score_thr=0.0)
    pictures = sorted(p.name for p in tmp_path.rglob('*.png'))
    assert pictures == ['000007.png', '000007_2d.png'], pictures
    preds = json.loads((tmp_path / 'preds' / '000007.json').read_text())
    np.testing.assert_allclose(
        np.array(preds['bboxes_3d']), plugin_boxes(frame).numpy(),
        atol=1e-3)


def _browse_samples(frame, aug):
    """The data samples browse_dataset.py draws, built as it builds them."""
    sys.path.insert(0, osp.dirname(BROWSE))
    try:
        import browse_dataset
    finally:
        sys.path.pop(0)
    cfg = browse_dataset.build_data_cfg(CONFIG, aug, _browse_options(frame))
    init_default_scope('mmdet3d')
    dataset = DATASETS.build(
        cfg.train_dataloader.dataset, default_args=dict(filter_empty_gt=False))
    return [dataset[i] for i in range(len(dataset))]


def _browse_options(frame):
    return {
        'train_dataloader.dataset.data_root': frame['root'] + '/',
        'train_dataloader.dataset.ann_file': 'kitti_infos_train.pkl',
    }


@pytest.mark.parametrize('aug', [False, True])
def test_browse_dataset_draws_boxes_on_the_objects(frame, tmp_path, aug):
    options = [f'{k}={v}' for k, v in _browse_options(frame).items()]
    out = tmp_path / 'browse'
    run = run_script(BROWSE, CONFIG, '--task', 'mono_det', '--not-show',
                     '--output-dir', out, '--cfg-options', *options,
                     *(['--aug'] if aug else []), cwd=REPO)
    assert run.returncode == 0, run.stderr[-2000:]
    assert (out / '0.jpg').is_file()
    np.random.seed(0)
    for item in _browse_samples(frame, aug):
        sample = item['data_samples']
        gt = sample.gt_instances_3d
        assert len(gt) > 0
        assert tuple(item['inputs']['img'].shape[1:]) == \
            tuple(sample.metainfo['img_shape'])
        # what the visualiser draws: the 3D boxes projected with the
        # sample's cam2img, and centers_2d, on the network input image
        drawn = points_cam2img(gt.bboxes_3d.gravity_center.numpy(),
                               np.asarray(sample.metainfo['cam2img']))
        np.testing.assert_allclose(drawn, gt.centers_2d.numpy(), atol=0.05)
