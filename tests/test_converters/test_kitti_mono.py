# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Tests of the mono-only KITTI converter (``converters/kitti_mono.py``).

Fixture ``tests/data/kitti_000007/`` holds KITTI frame 000007:
``training/label_2/000007.txt`` and ``training/calib/000007.txt`` were
written once, by hand, from the v1 info ``tests/data/kitti/
kitti_infos_mono3d.pkl`` of the mmdetection3d v1.4.0 repository (labels with
``%.2f``, calib with ``%.12e``; both parse back to the pkl's float64 values
bit for bit). The image (1242x375 in mmdet3d's repo) is replaced by a black
PNG of the same size written into ``tmp_path``.

``expected_v2_info.json`` is mmdet3d's own v2 result for that frame: the
mmdetection3d v1.4.0 file ``tools/dataset_converters/update_infos_to_v2.py``
was run outside this project as ``update_kitti_infos(<copy of
kitti_infos_mono3d.pkl>, out_dir)`` and the resulting pkl was dumped to JSON
(numpy scalars as Python numbers). It is the second half of mmdet3d's
``create_data.py kitti`` pipeline (create_kitti_info_file -> update_pkl_infos)
applied to the same frame, so comparing against it needs neither the
mmdetection3d repository nor velodyne files at test time.
"""
import json
import os.path as osp
import pickle
import re
import shutil
import warnings

import numpy as np
import pytest
from PIL import Image

from model_utils import KITTI_000007, REPO, stderr_lines
from script_runs import run_script
from projects.MonoDGP.monodgp.converters import kitti_mono
from projects.MonoDGP.monodgp.converters.kitti_mono import (
    KittiFormatError, compute_difficulty, create_kitti_mono_infos)

FIXTURE = KITTI_000007
LABEL = osp.join('training', 'label_2', '000007.txt')
CALIB = osp.join('training', 'calib', '000007.txt')
MONO_CLASSES = ['Pedestrian', 'Cyclist', 'Car']


def _write_png(path, width=1242, height=375):
    """Write a black RGB PNG of the given size."""
    Image.fromarray(np.zeros((height, width, 3), np.uint8)).save(path)


def _kitti_root(tmp_path, splits=None, test_ids=()):
    """Build a KITTI root with frame 000007 under ``training/``.

    Args:
        tmp_path (Path): pytest temporary directory.
        splits (dict, optional): split name -> list of id strings written to
            ``ImageSets/{split}.txt``. Defaults to ``{'train': ['000007']}``.
        test_ids (Sequence[str]): ids copied (calib and image) into
            ``testing/``.

    Returns:
        Path: The root directory.
    """
    root = tmp_path / 'kitti'
    # the fixture's training/ holds KITTI's own image 000007 (1242x375)
    shutil.copytree(osp.join(FIXTURE, 'training'), root / 'training')
    (root / 'ImageSets').mkdir()
    for split, ids in (splits or {'train': ['000007']}).items():
        (root / 'ImageSets' / f'{split}.txt').write_text(''.join(f'{i}\n'
                                                                 for i in ids))
    for idx in test_ids:
        for sub in ('calib', 'image_2'):
            (root / 'testing' / sub).mkdir(parents=True, exist_ok=True)
        shutil.copy(root / CALIB, root / 'testing' / 'calib' / f'{idx}.txt')
        _write_png(root / 'testing' / 'image_2' / f'{idx}.png')
    return root


def _load(path):
    with open(path, 'rb') as f:
        return pickle.load(f)


def _convert(root, **kwargs):
    """Run the converter on ``root``, ignoring missing-split warnings."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return create_kitti_mono_infos(str(root), workers=0, **kwargs)


def _assert_same(actual, expected, where='info'):
    """Recursively compare: same keys / lengths, allclose for floats."""
    if isinstance(expected, dict):
        assert isinstance(actual, dict), where
        assert set(actual) == set(expected), (where, set(actual),
                                              set(expected))
        for key in expected:
            _assert_same(actual[key], expected[key], f'{where}.{key}')
    elif isinstance(expected, list):
        assert isinstance(actual, list) and len(actual) == len(expected), where
        for i, (a, e) in enumerate(zip(actual, expected)):
            _assert_same(a, e, f'{where}[{i}]')
    elif isinstance(expected, float):
        assert isinstance(actual, float), (where, type(actual))
        assert np.allclose(actual, expected), (where, actual, expected)
    else:  # int, bool, str: exact, and of the same type
        assert type(actual) is type(expected), (where, actual, expected)
        assert actual == expected, (where, actual, expected)


def test_frame_000007_equals_mmdet3d(tmp_path):
    root = _kitti_root(tmp_path)
    written = _convert(root)
    assert list(written) == ['train']
    got = _load(written['train'])
    with open(osp.join(FIXTURE, 'expected_v2_info.json')) as f:
        expected = json.load(f)
    expected.pop('_comment')

    # mmdet3d counts LiDAR points per box; without velodyne we write -1.
    exp_pts = [
        i.pop('num_lidar_pts') for i in expected['data_list'][0]['instances']
    ]
    got_pts = [
        i.pop('num_lidar_pts') for i in got['data_list'][0]['instances']
    ]
    assert exp_pts == [182, 20, 5, 25, -1, -1]
    assert got_pts == [-1] * 6
    _assert_same(got, expected)

    info = got['data_list'][0]
    assert info['sample_idx'] == 7
    assert info['images']['CAM2']['img_path'] == '000007.png'
    assert (info['images']['CAM2']['height'],
            info['images']['CAM2']['width']) == (375, 1242)
    # DontCare rows are kept in instances, dropped from cam_instances.
    assert [i['bbox_label'] for i in info['instances']] == [2, 2, 2, 1, -1, -1]
    assert [i['index'] for i in info['instances']] == [0, 1, 2, 3, -1, -1]
    assert [i['difficulty']
            for i in info['instances']] == [0, -1, -1, 1, -1, -1]
    cams = info['cam_instances']['CAM2']
    assert [c['bbox_label'] for c in cams] == [2, 2, 2, 1]
    # cam_instances bbox is the clipped projection, not the label_2 box.
    assert not np.allclose(cams[0]['bbox'], info['instances'][0]['bbox'])
    assert got['metainfo']['categories']['DontCare'] == -1


def test_cam_instances_edge_cases_equal_mmdet3d():
    """Rows mmdet3d drops or clips: behind the camera, outside the image.

    ``edge_cases_cam_instances.json`` was produced by hand, outside this
    project, with mmdet3d 1.4.0's ``get_kitti_style_2d_boxes`` on
    ``edge_cases_label_2.txt`` parsed by mmdet3d's ``get_label_anno``.
    """
    annos = kitti_mono.parse_label_file(
        osp.join(FIXTURE, 'edge_cases_label_2.txt'))
    calib = kitti_mono.parse_calib_file(osp.join(FIXTURE, CALIB))
    got = kitti_mono.build_cam_instances(annos, calib['P2'], (375, 1242))
    with open(osp.join(FIXTURE, 'edge_cases_cam_instances.json')) as f:
        expected = json.load(f)['cam_instances']
    # kept: Pedestrian clipped at the bottom border, Misc, Truck partly behind
    # the camera; dropped: Van with depth < 0 (occluded=3), Car outside the
    # image, Tram with depth < 0, DontCare.
    assert [c['bbox_label'] for c in expected] == [0, 7, 4]
    assert expected[0]['bbox'][3] == 375  # hull clipped to the image
    _assert_same(got, expected, 'cam_instances')
    insts = kitti_mono.build_instances(annos, calib['P2'])
    assert [i['bbox_label'] for i in insts] == [3, 2, 0, 7, 6, 4, -1]
    assert [i['index'] for i in insts] == [0, 1, 2, 3, 4, 5, -1]


def test_image_size_is_read_from_file(tmp_path):
    root = _kitti_root(tmp_path)
    _write_png(root / 'training' / 'image_2' / '000007.png', 640, 200)
    info = _load(_convert(root)['train'])['data_list'][0]
    assert (info['images']['CAM2']['height'],
            info['images']['CAM2']['width']) == (200, 640)
    # the clipping canvas follows the image size
    assert max(c['bbox'][2] for c in info['cam_instances']['CAM2']) <= 640


@pytest.mark.parametrize('rel_path,kind', [(CALIB, 'calib'), (LABEL, 'label')])
def test_missing_frame_file(tmp_path, rel_path, kind):
    root = _kitti_root(tmp_path)
    (root / rel_path).unlink()
    with pytest.raises(KittiFormatError) as err:
        _convert(root)
    msg = str(err.value)
    assert rel_path in msg and f'{kind} file not found' in msg
    assert osp.join('ImageSets', 'train.txt') + ':1' in msg


def _replace_label_line(root, lineno, text):
    path = root / LABEL
    lines = path.read_text().splitlines()
    lines[lineno - 1] = text
    path.write_text('\n'.join(lines) + '\n')


@pytest.mark.parametrize(
    'lineno,text,reason',
    [(2, 'Car 0.00 0 1.71 481.59 180.09 512.55 202.42 1.40 1.51 3.70',
      'expected 15 fields (16 with score), got 11'),
     (3, 'Car 0.00 0 1.64 542.05 175.55 565.27 193.79 1.46 1.66 4.05 -4.71 '
      '1.71 60.52 1.56 0.9 7', 'expected 15 fields (16 with score), got 17'),
     (3, 'Car 0.00 0 1.64 542.05 175.55 565.27 193.79 1.46 1.66 4.05 -4.71 '
      '1.71 60.52 1.56 0.9', '16 fields, but line 1 has 15'),
     (4, 'Bicycle 0.00 0 1.89 330.60 176.09 355.61 213.60 1.72 0.50 1.95 '
      '-12.63 1.88 34.09 1.54', "unknown class 'Bicycle'"),
     (1, 'Car 0.00 0 -1.56 564.62 174.59 616.43 224.74 1.61 1.66 3.20 -0.69 '
      '1.69 x25 -1.59', "could not convert string to float: 'x25'"),
     (1, 'Car 0.00 0 -1.56 564.62 174.59 616.43 224.74 nan 1.66 3.20 -0.69 '
      '1.69 25.0 -1.59', "non-finite number 'nan'"),
     (2, 'Car 0.00 0 -1.56 564.62 174.59 616.43 224.74 1.61 1.66 3.20 -0.69 '
      '1.69 -inf -1.59', "non-finite number '-inf'")])
def test_bad_label_line(tmp_path, lineno, text, reason):
    root = _kitti_root(tmp_path)
    _replace_label_line(root, lineno, text)
    with pytest.raises(ValueError) as err:
        _convert(root)
    assert isinstance(err.value, KittiFormatError)
    assert f'{LABEL}:{lineno}: {reason}' in str(err.value)


def test_non_finite_calib_value(tmp_path):
    root = _kitti_root(tmp_path)
    path = root / CALIB
    lines = path.read_text().splitlines()
    fields = lines[2].split()
    fields[1] = 'inf'  # P2's focal length
    lines[2] = ' '.join(fields)
    path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(KittiFormatError) as err:
        _convert(root)
    assert f"{CALIB}:3: non-finite number 'inf'" in str(err.value)


def test_bad_calib_line(tmp_path):
    root = _kitti_root(tmp_path)
    path = root / CALIB
    lines = path.read_text().splitlines()
    lines[2] = ' '.join(lines[2].split()[:-1])  # P2 with 11 values
    path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(KittiFormatError, match='P2 needs 12 values, got 11'):
        _convert(root)
    with pytest.raises(KittiFormatError) as err:
        kitti_mono.parse_calib_file(str(path))
    assert f'{CALIB}:3:' in str(err.value)


def test_score_column_and_difficulty():
    bbox = np.array([[0, 0, 10, 50], [0, 0, 10, 30], [0, 0, 10, 30],
                     [0, 0, 10, 20], [0, 0, 10, 60]],
                    dtype=float)
    occluded = np.array([0, 1, 2, 0, -1])
    truncated = np.array([0.1, 0.2, 0.4, 0.0, -1.0])
    # a tall DontCare row (occluded = truncated = -1) counts as easy.
    assert compute_difficulty(bbox, occluded,
                              truncated).tolist() == [0, 1, 2, -1, 0]


def test_label_score_column(tmp_path):
    root = _kitti_root(tmp_path)
    path = root / LABEL
    lines = path.read_text().splitlines()
    path.write_text(''.join(f'{line} 0.{i}5\n'
                            for i, line in enumerate(lines)))
    annos = kitti_mono.parse_label_file(str(path))
    assert np.allclose(annos['score'], [0.05, 0.15, 0.25, 0.35, 0.45, 0.55])
    assert annos['dimensions'][0].tolist() == [3.20, 1.61, 1.66]  # lhw


def test_splits_trainval_and_test(tmp_path):
    root = _kitti_root(
        tmp_path,
        splits={
            'train': ['000007'],
            'val': ['000007'],
            'test': ['000000', '000001']
        },
        test_ids=['000000', '000001'])
    out = tmp_path / 'out'
    written = create_kitti_mono_infos(str(root), str(out), 'mono', workers=2)
    assert sorted(written) == ['test', 'train', 'trainval', 'val']
    assert written['trainval'] == str(out / 'mono_infos_trainval.pkl')
    trainval = _load(written['trainval'])['data_list']
    assert [i['sample_idx'] for i in trainval] == [7, 7]
    test = _load(written['test'])
    assert [i['sample_idx'] for i in test['data_list']] == [0, 1]
    for info in test['data_list']:
        assert info['instances'] == []
        assert info['cam_instances'] == {'CAM2': []}
        assert info['images']['CAM2'][
            'img_path'] == f'{info["sample_idx"]:06d}.png'
    assert 'DontCare' not in test['metainfo']['categories']
    assert test['metainfo']['info_version'] == '1.1'

    # an explicit ImageSets/trainval.txt wins over train + val
    (root / 'ImageSets' / 'trainval.txt').write_text('000007\n')
    create_kitti_mono_infos(str(root), str(out), 'mono', splits=['trainval'])
    trainval = _load(written['trainval'])['data_list']
    assert [i['sample_idx'] for i in trainval] == [7]


def test_missing_split_files_warn(tmp_path):
    root = _kitti_root(tmp_path, splits={'val': ['000007']})
    with pytest.warns(UserWarning) as record:
        written = create_kitti_mono_infos(str(root), workers=0)
    assert list(written) == ['val']
    assert [str(w.message).split(osp.sep)[-1] for w in record] == [
        f'{split}.txt not found: skipping the {split} split'
        for split in ('train', 'trainval', 'test')
    ]


def _mono_pipeline():
    return [
        dict(type='LoadImageFromFileMono3D'),
        dict(
            type='LoadAnnotations3D',
            with_bbox=True,
            with_label=True,
            with_bbox_3d=True,
            with_label_3d=True,
            with_bbox_depth=True),
        dict(
            type='Pack3DDetInputs',
            keys=[
                'img', 'gt_bboxes', 'gt_bboxes_labels', 'gt_bboxes_3d',
                'gt_labels_3d', 'centers_2d', 'depths'
            ]),
    ]


def test_kitti_dataset_loads_infos(tmp_path):
    from mmdet3d.datasets import KittiDataset
    from mmdet3d.utils import register_all_modules
    register_all_modules()
    root = _kitti_root(tmp_path, {
        'train': ['000007'],
        'test': ['000000']
    }, ['000000'])
    _convert(root)
    dataset = KittiDataset(
        data_root=str(root),
        ann_file='kitti_infos_train.pkl',
        data_prefix=dict(img='training/image_2'),
        load_type='fov_image_based',
        modality=dict(use_camera=True, use_lidar=False),
        box_type_3d='Camera',
        pipeline=_mono_pipeline(),
        metainfo=dict(classes=MONO_CLASSES))
    assert len(dataset) == 1
    data = dataset[0]
    sample = data['data_samples']
    info = _load(root / 'kitti_infos_train.pkl')['data_list'][0]
    cams = info['cam_instances']['CAM2']
    assert tuple(data['inputs']['img'].shape) == (3, 375, 1242)
    assert sample.img_path == str(root / 'training' / 'image_2' / '000007.png')
    assert np.allclose(sample.cam2img, info['images']['CAM2']['cam2img'])
    gt3d = sample.gt_instances_3d
    assert gt3d.labels_3d.tolist() == [2, 2, 2, 1]
    assert np.allclose(gt3d.bboxes_3d.tensor.numpy(),
                       [c['bbox_3d'] for c in cams])
    # bottom-centre boxes: gravity centre is 0.5 h above
    assert np.allclose(gt3d.bboxes_3d.gravity_center[0].numpy(),
                       [-0.69, 1.69 - 1.61 / 2, 25.01])
    assert np.allclose(gt3d.centers_2d.numpy(), [c['center_2d'] for c in cams])
    assert np.allclose(gt3d.depths.numpy(), [c['depth'] for c in cams])
    assert np.allclose(sample.gt_instances.bboxes.numpy(),
                       [c['bbox'] for c in cams])
    assert sample.gt_instances.labels.tolist() == [2, 2, 2, 1]

    test_set = KittiDataset(
        data_root=str(root),
        ann_file='kitti_infos_test.pkl',
        data_prefix=dict(img='testing/image_2'),
        load_type='fov_image_based',
        modality=dict(use_camera=True, use_lidar=False),
        box_type_3d='Camera',
        test_mode=True,
        load_eval_anns=False,  # mmdet3d 1.4 fails on frames without GT
        pipeline=_mono_pipeline()[:1],
        metainfo=dict(classes=MONO_CLASSES))
    assert test_set[0]['img'].shape == (375, 1242, 3)


def test_kitti_metric_reads_instances(tmp_path):
    from mmdet3d.evaluation import KittiMetric
    root = _kitti_root(tmp_path)
    ann_file = _convert(root)['train']
    metric = KittiMetric(ann_file=ann_file, metric='img_bbox')
    annos = metric.convert_annos_to_kitti_annos(_load(ann_file))
    kitti = annos[0]['kitti_annos']
    assert kitti['name'].tolist() == ['Car'] * 3 + ['Cyclist'
                                                    ] + ['DontCare'] * 2
    assert np.allclose(kitti['bbox'][0], [564.62, 174.59, 616.43, 224.74])
    assert np.allclose(kitti['dimensions'][3], [1.95, 1.72, 0.50])
    assert kitti['occluded'].tolist() == [0, 0, 0, 0, -1, -1]


def _create_data(cwd, *args):
    """``tools/create_data.py ARGS`` run from ``cwd``."""
    return run_script(osp.join(REPO, 'tools', 'create_data.py'), *args,
                      cwd=cwd)


def test_cli_from_other_cwd(tmp_path):
    root = _kitti_root(tmp_path)
    out = tmp_path / 'infos'
    proc = _create_data(tmp_path, 'kitti', '--root-path', root, '--out-dir',
                        out, '--extra-tag', 'kitti', '--workers', '1')
    assert proc.returncode == 0, proc.stderr
    # the splits without an ImageSets file are skipped with a warning
    assert re.search(r'UserWarning: .*txt not found: skipping the \w+ split',
                     proc.stderr)
    assert _load(out /
                 'kitti_infos_train.pkl')['data_list'][0]['sample_idx'] == 7
    (root / LABEL).write_text('Car 0 0\n')
    proc = _create_data(tmp_path, 'kitti', '--root-path', root, '--out-dir',
                        out)
    err = stderr_lines(proc.stderr)
    assert proc.returncode == 2 and len(err) == 1
    assert f'{LABEL}:1: expected 15 fields' in err[0]
    # a non-finite number: the same one line, and no infos written
    (out / 'kitti_infos_train.pkl').unlink()
    _replace_label_line(root, 1, 'Car 0.00 0 -1.56 564.62 174.59 616.43 '
                        '224.74 nan 1.66 3.20 -0.69 1.69 25.0 -1.59')
    proc = _create_data(tmp_path, 'kitti', '--root-path', root, '--out-dir',
                        out)
    err = stderr_lines(proc.stderr)
    assert proc.returncode == 2 and len(err) == 1, proc.stderr
    assert f"{LABEL}:1: non-finite number 'nan'" in err[0]
    assert not (out / 'kitti_infos_train.pkl').exists()
