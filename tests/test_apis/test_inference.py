# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Single-image inference (``apis/inference.py``): the calibration formats
and their errors, the KITTI result lines of each protocol and the picture
drawn from them."""
import math
import os.path as osp

import cv2
import numpy as np
import pytest
import torch
from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample
from mmdet3d.structures.bbox_3d import points_cam2img
from mmengine.config import Config
from mmengine.structures import InstanceData

from infer_utils import (CLASSES, CONFIG, IMG_SHAPE, KITTI_CALIB, KITTI_P2,
                         read_result)
from model_utils import REPO
from projects.MonoDGP.monodgp.apis import (CalibError, draw_image_boxes,
                                           init_model, kitti_result_lines,
                                           load_cam2img, read_cam2img_file,
                                           result_protocol)
from projects.MonoDGP.monodgp.evaluation import write_kitti_lines


def test_calib_formats_agree(tmp_path):
    numbers = KITTI_P2[:3].reshape(-1).tolist()
    matrix_file = tmp_path / 'p.txt'
    matrix_file.write_text('[{}, {}, {}, {},\n {}, {}, {}, {},\n'
                           ' {}, {}, {}, {}]\n'.format(*numbers))
    from_kitti = read_cam2img_file(KITTI_CALIB)
    np.testing.assert_allclose(from_kitti, KITTI_P2)
    np.testing.assert_allclose(read_cam2img_file(str(matrix_file)), from_kitti)
    np.testing.assert_allclose(load_cam2img(matrix=numbers), from_kitti)
    # 3x3 K and P2 without translation give the same 4x4
    k_file = tmp_path / 'k.txt'
    k = KITTI_P2[:3, :3]
    k_file.write_text('\n'.join(' '.join(map(str, row)) for row in k))
    p2_file = tmp_path / 'p2.txt'
    p2_file.write_text('P2: ' + ' '.join(
        map(str, np.concatenate([k, np.zeros((3, 1))], 1).reshape(-1))))
    expected = np.eye(4)
    expected[:3, :3] = k
    np.testing.assert_allclose(read_cam2img_file(str(k_file)), expected)
    np.testing.assert_allclose(read_cam2img_file(str(p2_file)), expected)


@pytest.mark.parametrize('text, reason', [
    ('', 'empty'),
    ('P0: 1 0 0 0 0 1 0 0 0 0 1 0\n', 'no P2'),
    ('P2: 1 0 0 0 0 1 0 0 0 0 1\n', 'got 11'),
    ('1 2 3 4 5 6 7 8\n', 'got 8'),
    ('700 0 600 0 700 abc 0 0 1\n', "'abc'"),
    ('-700 0 600 0 700 170 0 0 1\n', 'positive'),
    # numbers that are no camera: boxes came out at x = -817 m before
    ('P2: 1 2 3 4 5 6 7 8 9 10 11 12\n', 'last row .* not 0 0 1'),
    ('700 0 600 0 700 170 0 0 0\n', 'last row .* not 0 0 1'),
    ('700 0 600 5 700 170 0 0 1\n', r'K\[1, 0\]'),
])
def test_malformed_calib_names_file(tmp_path, text, reason):
    path = tmp_path / 'bad_calib.txt'
    path.write_text(text)
    with pytest.raises(CalibError, match=reason) as err:
        read_cam2img_file(str(path))
    assert str(path) in str(err.value)


def one_car_sample():
    """A Car 15 m ahead, 2D box = its projected bounds."""
    box = CameraInstance3DBoxes(
        torch.tensor([[2.0, 1.65, 15.0, 3.9, 1.5, 1.6, 0.3]]))
    corners = points_cam2img(box.corners.reshape(-1, 3),
                             torch.tensor(KITTI_P2, dtype=torch.float32))
    bbox = torch.cat([corners.min(0).values, corners.max(0).values])[None]
    sample = Det3DDataSample(metainfo=dict(ori_shape=IMG_SHAPE))
    sample.pred_instances_3d = InstanceData(
        bboxes_3d=box, scores_3d=torch.tensor([0.9]),
        labels_3d=torch.tensor([2]),
        alphas=torch.tensor([0.3 - math.atan2(2.0, 15.0)]))
    sample.pred_instances = InstanceData(
        bboxes=bbox, scores=torch.tensor([0.9]), labels=torch.tensor([2]))
    return sample, bbox[0].numpy()


def test_txt_round_trip_lands_where_drawn(tmp_path):
    sample, bbox = one_car_sample()
    path = write_kitti_lines(
        str(tmp_path / 'r.txt'), kitti_result_lines(sample, CLASSES))
    (name, values), = read_result(path)
    assert name == 'Car'
    np.testing.assert_allclose(values[2], 0.3 - math.atan2(2, 15), atol=6e-3)
    np.testing.assert_allclose(values[7:10], [1.5, 1.6, 3.9])  # h w l
    np.testing.assert_allclose(values[10:14], [2.0, 1.65, 15.0, 0.3])
    # the box re-read from the txt, projected with the calib
    h, w, length, x, y, z, ry = values[7:14]
    box = CameraInstance3DBoxes(torch.tensor([[x, y, z, length, h, w, ry]]))
    corners = points_cam2img(box.corners.reshape(-1, 3),
                             torch.tensor(KITTI_P2, dtype=torch.float32))
    lo, hi = corners.min(0).values.numpy(), corners.max(0).values.numpy()
    assert (lo >= 0).all() and (hi <= IMG_SHAPE[::-1]).all()
    np.testing.assert_allclose(np.r_[lo, hi], bbox, atol=2.0)
    np.testing.assert_allclose(values[3:7], bbox, atol=0.01)
    # the drawing: changed pixels only around the projected box and caption
    blank = np.zeros((*IMG_SHAPE, 3), np.uint8)
    draw_image_boxes(blank, sample, KITTI_P2, str(tmp_path / 'p.png'),
                     CLASSES)
    changed = cv2.imread(str(tmp_path / 'p.png')).any(-1)
    ys, xs = np.nonzero(changed)
    assert len(xs) > 0
    margin = 30
    assert xs.min() >= lo[0] - margin and xs.max() <= hi[0] + margin
    assert ys.min() >= lo[1] - margin and ys.max() <= hi[1] + margin
    for u, v in corners.numpy().round().astype(int):
        assert changed[v - 3:v + 4, u - 3:u + 4].any()


def test_result_lines_follow_the_protocol():
    sample, _ = one_car_sample()
    sample.pred_instances_3d.alphas = torch.tensor([-2.5])
    sample.pred_instances.bboxes = torch.tensor([[-5.126, 140, 120, 400]])
    (official, ) = kitti_result_lines(sample, CLASSES)
    assert official == ('Car 0.0 0 -2.50 -5.13 140.00 120.00 400.00 1.50 '
                        '1.60 3.90 2.00 1.65 15.00 0.30 0.90')
    (mmdet3d, ) = kitti_result_lines(sample, CLASSES, protocol='mmdet3d')
    alpha = f'{0.3 - math.atan2(2.0, 15.0):.4f}'
    assert mmdet3d == (f'Car -1 -1 {alpha} 0.0000 140.0000 120.0000 375.0000 '
                       '1.5000 1.6000 3.9000 2.0000 1.6500 15.0000 0.3000 '
                       '0.9000')


def test_result_protocol_of_the_configs():
    assert result_protocol(Config.fromfile(CONFIG)) == 'official'
    smoke = Config.fromfile(
        osp.join(REPO, 'configs/smoke_dla34_kitti-mono3d.py'))
    assert result_protocol(smoke) == 'mmdet3d'


def test_init_model_without_checkpoint_initialises_as_training_does():
    model = init_model(CONFIG, None)
    # init_weights ran: the level embeddings are drawn from N(0, 1)
    assert 0.5 < float(model.level_embed.std()) < 1.5
