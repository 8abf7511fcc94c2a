# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Tests for the synthetic KITTI demo generator and its CLI.

Geometry is re-derived here independently (KITTI devkit corner formula,
P2 parsed from the written calib file) instead of calling the generator's
own helpers.
"""
import hashlib
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from model_utils import REPO, run_tool_script
from projects.MonoDGP.demo import synthetic_kitti as sk

REPO_ROOT = Path(REPO)
TOOL = 'dataset_converters/create_demo_data.py'

WIDTH, HEIGHT = 1242, 375
KITTI_P2 = np.array([[721.5377, 0, 609.5593, 44.85728],
                     [0, 721.5377, 172.854, 0.2163791],
                     [0, 0, 1, 0.002745884]])
CALIB_LAYOUT = (('P0', 12), ('P1', 12), ('P2', 12), ('P3', 12),
                ('R0_rect', 9), ('Tr_velo_to_cam', 12), ('Tr_imu_to_velo', 12))
NUM_TRAIN, NUM_VAL, NUM_TEST = 3, 2, 2
# Labels are computed from the geometry rounded to 2 decimals, so the only
# difference to an independent recomputation is the 2-decimal formatting of
# the bbox itself (the task allows 1 px; we check much tighter).
BBOX_TOLERANCE_PX = 0.02
ALPHA_TOLERANCE = 0.0051


def _generate(out_dir, seed=0, workers=1, num_train=NUM_TRAIN,
              num_val=NUM_VAL, num_test=NUM_TEST):
    """Runs the CLI without conversion and returns the output path."""
    proc = run_tool_script(TOOL, '--out-dir', out_dir, '--num-train',
                           num_train, '--num-val', num_val, '--num-test',
                           num_test, '--seed', seed, '--workers', workers,
                           '--no-convert')
    assert proc.returncode == 0, proc.stderr
    return Path(out_dir)


def _digest(root):
    """Maps relative path -> sha256 for every file under ``root``."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob('*')) if p.is_file()
    }


def _read_p2(calib_file):
    """Parses P2 from a KITTI calib file (independent parser)."""
    for line in Path(calib_file).read_text().splitlines():
        if line.startswith('P2:'):
            return np.array([float(v) for v in line.split()[1:]]).reshape(3, 4)
    raise AssertionError('no P2 in %s' % calib_file)


def _kitti_corners(h, w, l, x, y, z, ry):  # noqa: E741
    """KITTI devkit corners: bottom centre origin, y down, yaw around y."""
    xs = np.array([1, 1, -1, -1, 1, 1, -1, -1]) * l / 2
    ys = np.array([0, 0, 0, 0, -1, -1, -1, -1]) * h
    zs = np.array([1, -1, -1, 1, 1, -1, -1, 1]) * w / 2
    rot = np.array([[math.cos(ry), 0, math.sin(ry)], [0, 1, 0],
                    [-math.sin(ry), 0, math.cos(ry)]])
    return (rot @ np.stack([xs, ys, zs])).T + np.array([x, y, z])


def _projected_clipped_box(corners, p2):
    """Tight box of corners projected with the full 3x4 P2, clipped."""
    hom = np.hstack([corners, np.ones((8, 1))]) @ p2.T
    assert (hom[:, 2] > 0).all()
    uv = hom[:, :2] / hom[:, 2:3]
    box = np.array([uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(),
                    uv[:, 1].max()])
    return np.clip(box, 0, [WIDTH - 1, HEIGHT - 1, WIDTH - 1, HEIGHT - 1])


def _labels(root):
    """Yields (label file, fields) for every label line under training/."""
    for label_file in sorted((root / 'training' / 'label_2').glob('*.txt')):
        for line in label_file.read_text().splitlines():
            yield label_file, line.split(' ')


def _wrapped_diff(a, b):
    """Absolute angle difference modulo 2 pi."""
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


@pytest.fixture(scope='module')
def dataset(tmp_path_factory):
    """A tiny generated dataset shared by the read-only tests."""
    return _generate(tmp_path_factory.mktemp('demo') / 'kitti')


def _car(x, z, **kwargs):
    """An explicit car on the ground plane."""
    values = dict(name='Car', h=1.53, w=1.63, l=3.88, x=x, y=1.65, z=z,
                  ry=0.0, color=(40.0, 40.0, 200.0))
    values.update(kwargs)
    return sk.SyntheticObject(**values)


def test_layout_and_counts(dataset):
    total = NUM_TRAIN + NUM_VAL
    for sub, ext, count in (('training/image_2', 'png', total),
                            ('training/calib', 'txt', total),
                            ('training/label_2', 'txt', total),
                            ('testing/image_2', 'png', NUM_TEST),
                            ('testing/calib', 'txt', NUM_TEST)):
        names = sorted(p.name for p in (dataset / sub).iterdir())
        assert names == ['%06d.%s' % (i, ext) for i in range(count)], sub
    assert not (dataset / 'testing' / 'label_2').exists() or not any(
        (dataset / 'testing' / 'label_2').iterdir())
    sets = {
        name: (dataset / 'ImageSets' / (name + '.txt')).read_text().split()
        for name in ('train', 'val', 'trainval', 'test')
    }
    assert sets['train'] == ['%06d' % i for i in range(NUM_TRAIN)]
    assert sets['val'] == ['%06d' % i for i in range(NUM_TRAIN, total)]
    assert sets['trainval'] == sets['train'] + sets['val']
    assert sets['test'] == ['%06d' % i for i in range(NUM_TEST)]


def test_calib_format(dataset):
    for calib_file in (dataset / 'training' / 'calib').glob('*.txt'):
        lines = calib_file.read_text().splitlines()
        assert len(lines) == len(CALIB_LAYOUT)
        for line, (key, count) in zip(lines, CALIB_LAYOUT):
            head, *values = line.split(' ')
            assert head == key + ':'
            assert len(values) == count
            [float(v) for v in values]
        np.testing.assert_allclose(_read_p2(calib_file), KITTI_P2, rtol=1e-9)


def test_image_shape_and_content(dataset):
    for image_file in (dataset / 'training' / 'image_2').glob('*.png'):
        image = cv2.imread(str(image_file), cv2.IMREAD_UNCHANGED)
        assert image.shape == (HEIGHT, WIDTH, 3)
        assert image.dtype == np.uint8
        assert image.std() > 10  # textured, not a constant frame
        sky, road = image[:100].mean(axis=(0, 1)), image[-50:].mean(
            axis=(0, 1))
        assert sky[0] > sky[2]  # BGR: sky is bluish
        assert abs(road - sky).sum() > 30


def test_label_fields_valid(dataset):
    count = 0
    for _, fields in _labels(dataset):
        count += 1
        assert len(fields) == 15
        assert fields[0] in ('Car', 'Pedestrian', 'Cyclist')
        truncated, occluded, alpha = float(fields[1]), int(fields[2]), float(
            fields[3])
        x1, y1, x2, y2, h, w, l, x, y, z, ry = map(float, fields[4:])
        assert 0.0 <= truncated <= 1.0
        assert occluded in (0, 1, 2, 3)
        assert -math.pi <= alpha <= math.pi + 0.005
        assert 0 <= x1 <= x2 <= WIDTH - 1 and 0 <= y1 <= y2 <= HEIGHT - 1
        assert min(h, w, l) > 0 and h < 3 and l < 7
        assert abs(y - 1.65) < 0.2
        assert 5.0 <= z <= 60.0
        assert -math.pi - 0.005 <= ry <= math.pi + 0.005
    assert count >= 3 * (NUM_TRAIN + NUM_VAL) * 0.8


def test_bbox_is_clipped_projection_of_3d_box(dataset):
    checked = 0
    for label_file, fields in _labels(dataset):
        p2 = _read_p2(str(label_file).replace('label_2', 'calib'))
        h, w, l, x, y, z, ry = map(float, fields[8:15])
        expected = _projected_clipped_box(
            _kitti_corners(h, w, l, x, y, z, ry), p2)
        np.testing.assert_allclose(
            np.array(fields[4:8], dtype=float), expected,
            atol=BBOX_TOLERANCE_PX)
        checked += 1
    assert checked > 0


def test_alpha_matches_ry_and_ray(dataset):
    for _, fields in _labels(dataset):
        alpha, x, z, ry = (float(fields[3]), float(fields[11]),
                           float(fields[13]), float(fields[14]))
        assert _wrapped_diff(alpha, ry - math.atan2(x, z)) <= ALPHA_TOLERANCE


def test_truncation_zero_when_fully_inside(dataset):
    inside = 0
    for _, fields in _labels(dataset):
        x1, y1, x2, y2 = map(float, fields[4:8])
        if x1 > 0 and y1 > 0 and x2 < WIDTH - 1 and y2 < HEIGHT - 1:
            assert float(fields[1]) == 0.0
            inside += 1
        else:
            assert float(fields[1]) > 0.0
    assert inside > 0


def test_truncation_at_image_border():
    calib = sk.default_calib()
    # Centre column projects to u = 0, so about half the car is outside.
    x = -(KITTI_P2[0, 2] * 15.0 + KITTI_P2[0, 3]) / KITTI_P2[0, 0]
    _, labels = sk.render_frame([_car(x, 15.0, ry=0.0)], calib,
                                np.random.default_rng(0))
    assert len(labels) == 1
    assert 0.3 < labels[0].truncated < 0.7
    assert labels[0].bbox[0] == 0.0


def test_fully_hidden_object_is_occluded_3():
    calib = sk.default_calib()
    near = _car(0.0, 8.0, ry=0.0)
    hidden = sk.SyntheticObject('Pedestrian', 1.0, 0.5, 0.5, 0.0, 1.65, 30.0,
                                0.3)
    lone = sk.SyntheticObject('Pedestrian', 1.7, 0.6, 0.8, -14.0, 1.65, 31.0,
                              0.0)
    _, labels = sk.render_frame([hidden, near, lone], calib,
                                np.random.default_rng(0))
    # Emitted (KITTI keeps fully occluded objects as level 3), input order.
    assert [label.location[2] for label in labels] == [30.0, 8.0, 31.0]
    assert labels[0].visible_fraction == 0.0 and labels[0].occluded == 3
    assert labels[1].occluded == 0 and labels[1].visible_fraction > 0.99
    assert labels[2].occluded == 0 and labels[2].truncated == 0.0


def test_partial_occlusion_level():
    calib = sk.default_calib()
    # Far car shifted by ~half its width behind a near car of equal size.
    near = _car(0.0, 10.0, ry=math.pi / 2)
    far = _car(1.6, 20.0, ry=math.pi / 2)
    _, labels = sk.render_frame([near, far], calib, np.random.default_rng(0))
    assert labels[0].occluded == 0
    assert 0.2 < labels[1].visible_fraction < 0.8
    assert labels[1].occluded in (1, 2)


def test_culled_objects_not_emitted():
    calib = sk.default_calib()
    too_close = _car(0.0, 1.0)
    outside = _car(60.0, 10.0)  # far to the right of the frustum
    behind = _car(0.0, -10.0)
    kept = _car(2.0, 20.0)
    _, labels = sk.render_frame([too_close, outside, behind, kept], calib,
                                np.random.default_rng(0))
    assert [label.location for label in labels] == [(2.0, 1.65, 20.0)]


def test_border_sliver_not_emitted():
    """A car of which only about 1 px column is inside the right border
    is culled (its 2D box would depend on the clip convention); one 10 px
    inside is kept."""
    calib = sk.default_calib()
    fu, cu = KITTI_P2[0, 0], KITTI_P2[0, 2]

    def car_with_left_edge_at(u_left):
        # ry = pi / 2: the width spans x; right of the camera the far
        # face (z + l / 2) projects leftmost
        z_far = 20.0 + 3.88 / 2
        x_left = (u_left - cu) * z_far / fu - KITTI_P2[0, 3] / fu
        return _car(x_left + 1.63 / 2, 20.0, ry=math.pi / 2)

    _, labels = sk.render_frame(
        [car_with_left_edge_at(sk.IMAGE_WIDTH - 2.0)], calib,
        np.random.default_rng(0))
    assert labels == []
    _, labels = sk.render_frame(
        [car_with_left_edge_at(sk.IMAGE_WIDTH - 11.0)], calib,
        np.random.default_rng(0))
    assert len(labels) == 1


def test_vehicle_yaws_mostly_along_the_road():
    rng = np.random.default_rng(0)

    def along(name):
        yaws = np.array([sk._sample_yaw(rng, name) for _ in range(2000)])
        return np.mean(np.abs(np.abs(yaws) - math.pi / 2) < 0.45)

    # 75 % along the road plus the uniform draws that land there (~7 %)
    assert 0.78 < along('Car') < 0.86
    assert 0.24 < along('Pedestrian') < 0.34  # uniform: 0.9 / pi


def test_pixels_drawn_inside_label_box():
    calib = sk.default_calib()
    grey = np.full((HEIGHT, WIDTH, 3), 128, dtype=np.float32)
    obj = _car(-3.0, 12.0, ry=0.7, color=(30.0, 30.0, 220.0))
    image, labels = sk.render_frame([obj], calib, np.random.default_rng(0),
                                    background=grey)
    changed = np.abs(image.astype(int) - 128).max(axis=2) > 20
    ys, xs = np.nonzero(changed)
    x1, y1, x2, y2 = labels[0].bbox
    assert xs.min() >= x1 - 2 and xs.max() <= x2 + 2
    assert ys.min() >= y1 - 2 and ys.max() <= y2 + 2
    assert xs.max() - xs.min() > 0.9 * (x2 - x1)
    assert ys.max() - ys.min() > 0.9 * (y2 - y1)


def test_sampled_scenes_are_plausible():
    calib = sk.default_calib()
    names = []
    for index in range(20):
        objects = sk.sample_objects(sk.frame_rng(0, index), calib)
        assert 3 <= len(objects) <= 10
        for i, a in enumerate(objects):
            names.append(a.name)
            assert abs(a.y - 1.65) < 0.2 and 5.0 <= a.z <= 60.0
            for b in objects[i + 1:]:
                reach = 0.5 * (math.hypot(a.l, a.w) + math.hypot(b.l, b.w))
                assert math.hypot(a.x - b.x, a.z - b.z) >= reach
    assert 0.6 < names.count('Car') / len(names) < 0.9
    assert {'Pedestrian', 'Cyclist'} <= set(names)


def test_deterministic_same_seed(dataset, tmp_path):
    again = _generate(tmp_path / 'again', seed=0)
    assert _digest(again) == _digest(dataset)


def test_worker_count_does_not_change_output(dataset, tmp_path):
    pooled = _generate(tmp_path / 'pooled', seed=0, workers=2)
    assert _digest(pooled) == _digest(dataset)


def test_different_seed_differs(dataset, tmp_path):
    other = _generate(tmp_path / 'other', seed=1)
    a, b = _digest(dataset), _digest(other)
    assert a.keys() == b.keys()
    for name in a:
        if '/label_2/' in '/' + name or '/image_2/' in '/' + name:
            assert a[name] != b[name], name
        if '/calib/' in '/' + name:
            assert a[name] == b[name], name


#: Runs the tool as ``__main__`` in a Python where the plugin's info
#: converter cannot be imported (the renderer still can).
NO_CONVERTER = """
import runpy, sys
sys.modules['projects.MonoDGP.monodgp.converters.kitti_mono'] = None
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name='__main__')
"""


def test_convert_reports_missing_converter(tmp_path):
    tool = REPO_ROOT / 'tools' / TOOL
    proc = subprocess.run(
        [sys.executable, '-c', NO_CONVERTER, str(tool), '--out-dir',
         str(tmp_path), '--num-train', '1', '--num-val', '0', '--num-test',
         '0'], cwd=REPO_ROOT, capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert 'converter could not be imported' in proc.stderr
