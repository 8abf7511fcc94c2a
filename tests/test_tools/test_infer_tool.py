# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``tools/infer.py``, run as its command line does: the result lines and
pictures it writes, its calibration options and its bad-input exits.

A randomly initialised ResNet-18 MonoDGP with a 320x96 input keeps the CLI
runs at a few seconds on CPU; the image is a small generated street-like PNG
with the KITTI 000007 calibration.
"""
import math
import re
import shutil

import cv2
import numpy as np
import pytest
import torch
from mmengine.config import Config

from infer_utils import (CLASSES, CONFIG, IMG_SHAPE, KITTI_CALIB, KITTI_P2,
                         read_result)
from model_utils import run_tool_script, stderr_lines
from projects.MonoDGP.monodgp.apis import (CalibError, cam2img_from_numbers,
                                           init_model, read_cam2img_file)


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


def test_missing_calib_and_cli_errors(workdir, tmp_path):
    missing = str(tmp_path / 'nope.txt')
    with pytest.raises(CalibError, match='does not exist'):
        read_cam2img_file(missing)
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
    # --fuse-conv-bn: the same detections, up to the files' rounding
    fused = tmp_path / 'fused'
    assert run_tool(workdir, fused, '--score-thr', '0',
                    '--fuse-conv-bn').returncode == 0
    fused_rows = read_result(fused / '000007.txt')
    assert [name for name, _ in fused_rows] == [name for name, _ in rows]
    np.testing.assert_allclose([v for _, v in fused_rows],
                               [v for _, v in rows], atol=0.011)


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
