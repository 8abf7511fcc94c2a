# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Tests of single-image inference: ``tools/infer.py`` and
``projects/MonoDGP/monodgp/apis/inference.py``.

A randomly initialised ResNet-18 MonoDGP with a 320x96 input keeps the CLI
runs at a few seconds on CPU; the image is a small generated street-like
PNG with the KITTI 000007 calibration.
"""
import math
import os.path as osp
import re
import shutil

import cv2
import numpy as np
import pytest
import torch
from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample
from mmdet3d.structures.bbox_3d import points_cam2img
from mmengine.config import Config
from mmengine.structures import InstanceData

from model_utils import KITTI_000007, REPO, run_tool_script, stderr_lines
from projects.MonoDGP.monodgp.apis import (CalibError, cam2img_from_numbers,
                                           draw_image_boxes, init_model,
                                           kitti_result_lines, load_cam2img,
                                           parse_calib_file, result_protocol,
                                           write_kitti_result)

CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_kitti.py')
KITTI_CALIB = osp.join(KITTI_000007, 'training', 'calib', '000007.txt')


def resize_key():
    """Config key of the test pipeline's ``MonoDGPAffineResize`` input."""
    pipeline = Config.fromfile(CONFIG).test_dataloader.dataset.pipeline
    index, = [
        i for i, t in enumerate(pipeline)
        if t['type'] == 'MonoDGPAffineResize'
    ]
    return f'test_dataloader.dataset.pipeline.{index}.input_size'


#: Small and fast: the options are given to the model build and the tool.
SMALL = {'model.backbone.depth': 18, resize_key(): (320, 96)}
SMALL_ARGS = [
    '--cfg-options', 'model.backbone.depth=18', f'{resize_key()}=(320,96)'
]
IMG_SHAPE = (375, 1242)  # (h, w), as KITTI
CLASSES = ('Pedestrian', 'Cyclist', 'Car')


@pytest.fixture(scope='module')
def workdir(tmp_path_factory):
    """Checkpoint of a random model, a street-like image and its calib."""
    root = tmp_path_factory.mktemp('infer')
    torch.manual_seed(0)  # one fixed random model (see the issue 5 note)
    model = init_model(CONFIG, None, cfg_options=SMALL)
    torch.save({'state_dict': model.state_dict()}, root / 'r18.pth')
    img = np.zeros((*IMG_SHAPE, 3), np.uint8)
    img[:180] = (200, 160, 120)  # sky (BGR)
    img[180:] = (90, 90, 90)  # road
    cv2.rectangle(img, (500, 150), (700, 260), (40, 40, 180), -1)  # a car
    cv2.rectangle(img, (900, 170), (940, 250), (30, 160, 30), -1)
    cv2.imwrite(str(root / '000007.png'), img)
    shutil.copy(KITTI_CALIB, root / 'calib.txt')
    return root


def run_tool(workdir, out, *extra, image=None, calib=None,
             checkpoint=None, small=True):
    """Run ``tools/infer.py`` as its command line does.

    Returns:
        subprocess.CompletedProcess: Its exit status and output.
    """
    image = image or str(workdir / '000007.png')
    calib_args = ['--calib', calib or str(workdir / 'calib.txt')]
    if extra and extra[0] == '--calib-matrix':
        calib_args = []
    return run_tool_script(
        'infer.py', image, *calib_args, '--config', CONFIG, '--checkpoint',
        checkpoint or str(workdir / 'r18.pth'), '--out-dir', out, *extra,
        *(SMALL_ARGS if small else []))


def read_result(path):
    """Rows of a KITTI result txt as (name, the 15 numbers after it).

    A result line is the 15 fields of a KITTI label line plus the score:
    ``Class 0.0 0 alpha x1 y1 x2 y2 h w l x y z ry score`` (official) or
    ``Class -1 -1 ...`` (mmdet3d's).
    """
    rows = []
    with open(path) as f:
        for line in f:
            fields = line.split()
            assert len(fields) == 16, line
            rows.append((fields[0], [float(v) for v in fields[1:]]))
    return rows


# ------------------------------------------------------------ calibration
KITTI_P2 = np.array(
    [[7.215377e+02, 0.0, 6.095593e+02, 4.485728e+01],
     [0.0, 7.215377e+02, 1.728540e+02, 2.163791e-01],
     [0.0, 0.0, 1.0, 2.745884e-03], [0.0, 0.0, 0.0, 1.0]])


def test_calib_formats_agree(tmp_path):
    numbers = KITTI_P2[:3].reshape(-1).tolist()
    matrix_file = tmp_path / 'p.txt'
    matrix_file.write_text('[{}, {}, {}, {},\n {}, {}, {}, {},\n'
                           ' {}, {}, {}, {}]\n'.format(*numbers))
    from_kitti = parse_calib_file(KITTI_CALIB)
    np.testing.assert_allclose(from_kitti, KITTI_P2)
    np.testing.assert_allclose(parse_calib_file(str(matrix_file)), from_kitti)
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
    np.testing.assert_allclose(parse_calib_file(str(k_file)), expected)
    np.testing.assert_allclose(parse_calib_file(str(p2_file)), expected)


def test_calib_cli_matrix(workdir, tmp_path):
    """``--calib-matrix`` numbers give the lines of the same ``--calib``
    file."""
    by_matrix, by_file = tmp_path / 'matrix', tmp_path / 'file'
    proc = run_tool(workdir, by_matrix, '--calib-matrix',
                    *map(str, KITTI_P2[:3].reshape(-1)), '--score-thr', '0')
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert run_tool(workdir, by_file, '--score-thr', '0').returncode == 0
    lines = (by_matrix / '000007.txt').read_text()
    assert lines and lines == (by_file / '000007.txt').read_text()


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
        parse_calib_file(str(path))
    assert str(path) in str(err.value)


def test_missing_calib_and_cli_errors(workdir, tmp_path):
    missing = str(tmp_path / 'nope.txt')
    with pytest.raises(CalibError, match='does not exist'):
        parse_calib_file(missing)
    with pytest.raises(CalibError, match='--calib-matrix'):
        cam2img_from_numbers([1, 2, 3], '--calib-matrix')
    proc = run_tool(workdir, tmp_path / 'o', calib=missing)
    assert proc.returncode == 2 and missing in proc.stderr


def test_bad_image_names_file(workdir, tmp_path):
    missing = str(tmp_path / 'missing.png')
    proc = run_tool(workdir, tmp_path / 'o', image=missing)
    assert proc.returncode == 2 and missing in proc.stderr
    corrupt = tmp_path / 'corrupt.png'
    corrupt.write_bytes(b'\x89PNG\r\n\x1a\n not really')
    proc = run_tool(workdir, tmp_path / 'o', image=str(corrupt))
    assert proc.returncode == 2 and str(corrupt) in proc.stderr


def test_image_that_does_not_fit_the_calib(workdir, tmp_path):
    # KITTI's principal point (609.6, 172.9) far outside a 100x30 image
    small = tmp_path / 'small.png'
    cv2.imwrite(str(small), np.zeros((30, 100, 3), np.uint8))
    proc = run_tool(workdir, tmp_path / 'o', image=str(small))
    assert proc.returncode == 2
    assert len(stderr_lines(proc.stderr)) == 1
    err = proc.stderr
    assert 'far outside' in err and '100x30' in err and 'calib.txt' in err
    # an image twice KITTI's size: the principal point 25 % off its centre
    big = tmp_path / 'big.png'
    cv2.imwrite(str(big), np.zeros((750, 2484, 3), np.uint8))
    proc = run_tool(workdir, tmp_path / 'o', '--score-thr', '2',
                    image=str(big))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert re.search(r'CalibWarning: .*\(609\.6, 172\.9\).*2484x750',
                     proc.stderr)


def test_checkpoint_must_fit_the_config(workdir, tmp_path):
    # the small model's checkpoint with the full model's config, and a
    # checkpoint of another model (SMOKE-like keys)
    proc = run_tool(workdir, tmp_path / 'o', small=False)
    assert proc.returncode == 2
    err = proc.stderr
    assert 'is not a checkpoint of this model' in err
    assert 'matched by name and shape' in err
    other = tmp_path / 'smoke.pth'
    torch.save({'state_dict': {'backbone.base_layer.0.weight':
                               torch.zeros(16, 3, 7, 7)}}, str(other))
    proc = run_tool(workdir, tmp_path / 'o', checkpoint=str(other))
    assert proc.returncode == 2 and 'smoke.pth' in proc.stderr
    assert not (tmp_path / 'o').exists()


def test_truncated_checkpoint_one_line(workdir, tmp_path):
    data = (workdir / 'r18.pth').read_bytes()
    cut = tmp_path / 'cut.pth'
    cut.write_bytes(data[:len(data) // 3])
    proc = run_tool(workdir, tmp_path / 'o', checkpoint=str(cut))
    assert proc.returncode == 2
    err = stderr_lines(proc.stderr)
    assert len(err) == 1 and 'cut.pth' in err[0] and 'Traceback' not in err[0]
    proc = run_tool(workdir, tmp_path / 'o', '--debug', checkpoint=str(cut))
    assert proc.returncode == 1  # --debug: the traceback, not one line
    assert 'Traceback' in proc.stderr and 'cut.pth' in proc.stderr


# --------------------------------------------------------------- the tool
def check_pictures(out):
    """Both pictures exist and are the expected size."""
    picture = cv2.imread(str(out / '000007_3d.png'))
    assert picture.shape[:2] == IMG_SHAPE
    assert cv2.imread(str(out / '000007_bev.png')).shape[:2] == (900, 900)


def test_tool_writes_official_result_lines(workdir, tmp_path):
    """monodgp_kitti.py scores with the official protocol: the lines are
    the official result files' (the network's alpha and 2D box)."""
    out = tmp_path / 'out'
    assert run_tool(workdir, out, '--score-thr', '0').returncode == 0
    rows = read_result(out / '000007.txt')
    assert 0 < len(rows) <= 50
    fu, cu = KITTI_P2[0, 0], KITTI_P2[0, 2]
    for name, values in rows:
        assert name in CLASSES
        assert values[:2] == [0.0, 0]
        alpha, x1, y1, x2, y2 = values[2:7]
        assert x1 <= x2 and y1 <= y2
        # the decoding's ry from the alpha and the 2D box centre
        delta = values[13] - (alpha + math.atan2((x1 + x2) / 2 - cu, fu))
        assert abs(math.remainder(delta, 2 * math.pi)) < 0.011
    check_pictures(out)


def test_tool_writes_mmdet3d_result_lines(workdir, tmp_path):
    out = tmp_path / 'out'
    assert run_tool(workdir, out, '--score-thr', '0', '--cfg-options',
                    'test_evaluator.protocol=mmdet3d').returncode == 0
    rows = read_result(out / '000007.txt')
    assert 0 < len(rows) <= 50
    for name, values in rows:
        assert name in CLASSES
        assert values[:2] == [-1, -1]
        alpha, x1, y1, x2, y2 = values[2:7]
        x, z, ry = values[10], values[12], values[13]
        assert 0 <= x1 <= x2 <= IMG_SHAPE[1] and 0 <= y1 <= y2 <= IMG_SHAPE[0]
        delta = alpha - (ry - math.atan2(x, z))
        # 2-decimal rounding of x and z moves atan2 by up to 0.01 / range
        tol = 0.011 + 0.01 / max(math.hypot(x, z), 1e-3)
        assert abs(math.remainder(delta, 2 * math.pi)) < tol


def test_tool_no_detection(workdir, tmp_path):
    out = tmp_path / 'out'
    assert run_tool(workdir, out, '--score-thr', '2.0').returncode == 0
    assert (out / '000007.txt').read_text() == ''
    check_pictures(out)


# ---------------------------------------------- txt round trip, drawing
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
    path = write_kitti_result(
        kitti_result_lines(sample, CLASSES), str(tmp_path / 'r.txt'))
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
    alpha = f'{0.3 - math.atan2(2.0, 15.0):.2f}'
    assert mmdet3d == (f'Car -1 -1 {alpha} 0.00 140.00 120.00 375.00 1.50 '
                       '1.60 3.90 2.00 1.65 15.00 0.30 0.90')


def test_result_protocol_of_the_configs():
    assert result_protocol(Config.fromfile(CONFIG)) == 'official'
    smoke = Config.fromfile(
        osp.join(REPO, 'configs/smoke_dla34_kitti-mono3d.py'))
    assert result_protocol(smoke) == 'mmdet3d'
