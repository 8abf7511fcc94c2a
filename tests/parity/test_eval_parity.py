# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Evaluation parity: the official writer + ``kitti_eval_python`` and
``MonoDGPKittiMetric(protocol='official')`` on the same detections.

The set: 49 synthetic demo val frames and KITTI training frame 000007
(renamed 000049; 50 frames, so that the official evaluation computes its
rotated IoUs frame by frame), some labels turned into Van, Person_sitting,
Truck and DontCare rows. The detections are each labelled object with
seeded noise (depth along the ray, position, size, yaw, an alpha of its
own, 2D box jitter), some dropped, some duplicated, 2D boxes leaving the
image, 2D heights at the 25 / 40 px limits to a few thousandths of a
pixel, false positives (on DontCare areas too, and 3D boxes whose
projection misses the image), random scores above 1 too, frames without
detections, all three classes.

The official side (``official/kitti_eval.py``) writes them with
``Tester.save_results`` and evaluates with ``get_official_eval_result``,
as ``KITTI_Dataset.eval`` does. The plugin side feeds the same values as
``Det3DDataSample`` predictions to ``MonoDGPKittiMetric``. Every AP11 and
AP40 (class, difficulty, 2D / BEV / 3D, strict and loose IoU, AOS) must
agree to 0.01, and the metric's result files must be the official ones,
byte for byte. The mmdet3d protocol's distance on the same detections is
printed (``-s``) and must exceed 0.01 somewhere: this test can tell the
two protocols apart.
"""
import json
import math
import os.path as osp
import shutil

import numpy as np
import pytest
import torch
from mmdet3d.structures import (CameraInstance3DBoxes, Det3DDataSample,
                                points_cam2img)
from mmengine.fileio import load
from mmengine.structures import InstanceData

from model_utils import REPO
from projects.MonoDGP.benchmarks.depth_error import move_along_rays
from projects.MonoDGP.monodgp.converters.kitti_mono import \
    create_kitti_mono_infos
from projects.MonoDGP.demo.synthetic_kitti import create_synthetic_kitti
from projects.MonoDGP.monodgp.evaluation import MonoDGPKittiMetric

#: The plugin's class order (labels) and the official one (class ids).
CLASSES = ['Pedestrian', 'Cyclist', 'Car']
OFFICIAL_CLASSES = ['Pedestrian', 'Car', 'Cyclist']
#: Detected class of each labelled class.
DETECTED_AS = dict(Car='Car', Van='Car', Truck='Car', Pedestrian='Pedestrian',
                   Person_sitting='Pedestrian', Cyclist='Cyclist')
NUM_DEMO = 49
REAL_FRAME, REAL_ID = '000007', '000049'
FRAME_ROOT = osp.join(REPO, 'tests', 'data', 'kitti_000007', 'training')
SEED = 7
TOLERANCE = 0.01
#: Plugin key part and official ``PR_detail_dict`` entry of each AP kind.
KINDS = dict(zip(('2D', 'BEV', '3D'), ('bbox', 'bev', '3d')))
DIFFICULTIES = ('easy', 'moderate', 'hard')
SETTINGS = ('strict', 'loose')
KEY = 'Kitti metric/pred_instances_3d/KITTI/'
#: Typical (l, h, w) of false positives per class.
FP_SIZE = dict(Car=(3.9, 1.5, 1.6), Pedestrian=(0.8, 1.75, 0.6),
               Cyclist=(1.8, 1.7, 0.6))
#: 2D heights (px) just around KITTI's 25 / 40 px limits.
LIMIT_HEIGHTS = (24.996, 25.0, 25.004, 39.995, 40.0, 40.005)
#: A DontCare area of the relabelled frames (x1, y1, x2, y2).
DONT_CARE_BOX = (620.0, 150.0, 720.0, 200.0)


# ------------------------------------------------------------- the set
def relabel(root):
    """Van / Person_sitting / Truck / DontCare rows in some demo frames."""
    for i in range(NUM_DEMO):
        path = root / 'training' / 'label_2' / f'{i:06d}.txt'
        rows = [line.split() for line in path.read_text().splitlines()]
        names = [row[0] for row in rows]
        for every, old, new in ((5, 'Car', 'Van'), (7, 'Pedestrian',
                                                    'Person_sitting'),
                                (11, 'Car', 'Truck')):
            if i % every == 0 and old in names:
                rows[names.index(old)][0] = new
        if i % 4 == 0:
            rows.append(['DontCare', '-1', '-1', '-10'] +
                        [f'{v:.2f}' for v in DONT_CARE_BOX] +
                        ['-1', '-1', '-1', '-1000', '-1000', '-1000', '-10'])
        path.write_text(''.join(' '.join(row) + '\n' for row in rows))


def make_set(root):
    create_synthetic_kitti(str(root), num_train=0, num_val=NUM_DEMO,
                           seed=SEED)
    relabel(root)
    for sub, ext in (('image_2', 'png'), ('calib', 'txt'), ('label_2', 'txt')):
        shutil.copy(osp.join(FRAME_ROOT, sub, f'{REAL_FRAME}.{ext}'),
                    root / 'training' / sub / f'{REAL_ID}.{ext}')
    with open(root / 'ImageSets' / 'val.txt', 'a') as f:
        f.write(REAL_ID + '\n')
    create_kitti_mono_infos(str(root), str(root))
    return root


def _wrap(angle):
    return (angle + math.pi) % (2 * math.pi) - math.pi


def frame_detections(info, categories, rng):
    """Noisy detections of one frame: name, 3D box (x, y, z, l, h, w, ry),
    2D box, alpha, score per detection."""
    names = {v: k for k, v in categories.items()}
    width = info['images']['CAM2']['width']
    dets = []
    for inst in info['instances']:
        name = names.get(inst['bbox_label'])
        if name not in DETECTED_AS or rng.random() < 0.1:
            continue
        det_name = DETECTED_AS[name]
        if rng.random() < 0.05:
            det_name = CLASSES[rng.integers(len(CLASSES))]
        for copy in range(2 if rng.random() < 0.15 else 1):
            noise = 1 + copy  # a duplicate is noisier
            box = move_along_rays(
                np.array([inst['bbox_3d']]),
                np.exp(0.02 * noise * rng.standard_normal(1)))[0]
            box[0] += 0.1 * noise * rng.standard_normal()
            box[3:6] *= np.exp(0.04 * noise * rng.standard_normal(3))
            box[6] = _wrap(box[6] + 0.08 * noise * rng.standard_normal())
            bbox = np.array(inst['bbox']) + 1.5 * noise * \
                rng.standard_normal(4)
            if rng.random() < 0.5:  # leave the image where the box touches
                bbox[0] -= rng.uniform(0, 40) * (bbox[0] < 5)
                bbox[2] += rng.uniform(0, 40) * (bbox[2] > width - 5)
            if rng.random() < 0.15:
                bbox[3] = bbox[1] + rng.choice(LIMIT_HEIGHTS)
            alpha = _wrap(inst['alpha'] + 0.15 * noise * rng.standard_normal())
            dets.append((det_name, box, bbox, alpha,
                         rng.uniform(0.05, 1.4) / noise))
    dont_care = any(i['bbox_label'] == -1 for i in info['instances'])
    for k in range(rng.poisson(1.5) + dont_care):
        name = CLASSES[rng.integers(len(CLASSES))]
        z = rng.uniform(5, 60)
        # every other false positive's projection misses the image
        x = rng.choice([-1, 1]) * (1.5 * z + 5) if k % 2 else \
            rng.uniform(-15, 15)
        box = np.array([x, 1.6, z, *FP_SIZE[name], rng.uniform(-3, 3)])
        if k == 0 and dont_care:
            bbox = np.array(DONT_CARE_BOX) + rng.standard_normal(4)
        else:
            x1, y1 = rng.uniform(0, width - 150), rng.uniform(120, 250)
            bbox = np.array([x1, y1, x1 + rng.uniform(15, 150),
                             y1 + rng.uniform(15, 100)])
        dets.append((name, box, bbox, rng.uniform(-math.pi, math.pi),
                     rng.uniform(0.05, 0.6)))
    return dets


def detections(ann_file):
    """Float32 detections of every frame, seeded; frames 5, 18, 31, 44
    without any."""
    data = load(ann_file)
    rng = np.random.default_rng(SEED)
    frames = []
    for position, info in enumerate(data['data_list']):
        dets = frame_detections(info, data['metainfo']['categories'], rng)
        if position % 13 == 5:
            dets = []
        frames.append(
            dict(
                frame_id=int(info['sample_idx']),
                cam2img=info['images']['CAM2']['cam2img'],
                image_size=(info['images']['CAM2']['width'],
                            info['images']['CAM2']['height']),
                names=[d[0] for d in dets],
                boxes_3d=np.array([d[1] for d in dets],
                                  np.float32).reshape(-1, 7),
                bboxes=np.array([d[2] for d in dets],
                                np.float32).reshape(-1, 4),
                alphas=np.array([d[3] for d in dets], np.float32),
                scores=np.array([d[4] for d in dets], np.float32)))
    return frames


def official_input(frames):
    """What ``decode_detections`` hands to the official tester."""
    out = {}
    for f in frames:
        out[f['frame_id']] = [[
            OFFICIAL_CLASSES.index(name),
            float(alpha), *map(float, bbox),
            *map(float, box[[4, 5, 3]]), *map(float, box[:3]),
            float(box[6]),
            float(score)
        ] for name, box, bbox, alpha, score in zip(
            f['names'], f['boxes_3d'], f['bboxes'], f['alphas'],
            f['scores'])]
    return out


def data_samples(frames):
    samples = []
    for position, f in enumerate(frames):
        labels = torch.tensor([CLASSES.index(n) for n in f['names']],
                              dtype=torch.long)
        scores = torch.from_numpy(f['scores'])
        sample = Det3DDataSample()
        sample.set_metainfo(dict(sample_idx=position))
        sample.pred_instances_3d = InstanceData(
            bboxes_3d=CameraInstance3DBoxes(torch.from_numpy(f['boxes_3d'])),
            scores_3d=scores,
            labels_3d=labels,
            alphas=torch.from_numpy(f['alphas']))
        sample.pred_instances = InstanceData(
            bboxes=torch.from_numpy(f['bboxes']),
            scores=scores,
            labels=labels)
        samples.append(sample.to_dict())
    return samples


def plugin_metrics(ann_file, frames, protocol, submission=None):
    metric = MonoDGPKittiMetric(
        ann_file=ann_file, protocol=protocol,
        submission_prefix=None if submission is None else str(submission))
    metric.dataset_meta = dict(classes=CLASSES)
    metric.process({}, data_samples(frames))
    return metric.evaluate(len(frames))


def pairs(plugin, official):
    """``(name, plugin AP, official AP)`` of every AP the official
    evaluation gives."""
    rows = []
    for name in CLASSES:
        for ap in ('AP11', 'AP40'):
            theirs = official[name][ap]
            for kind, entry in KINDS.items():
                for d, level in enumerate(DIFFICULTIES):
                    for s, setting in enumerate(SETTINGS):
                        key = f'{name}_{kind}_{ap}_{level}_{setting}'
                        rows.append((key, plugin[KEY + key],
                                     theirs[entry][d][s]))
            for d, level in enumerate(DIFFICULTIES):
                key = f'{name}_AOS_{ap}_{level}_strict'
                rows.append((key, plugin.get(KEY + key, math.nan),
                             theirs['aos'][d][0]))
    return rows


@pytest.fixture(scope='module')
def evaluated(official, tmp_path_factory):
    tmp = tmp_path_factory.mktemp('eval_parity')
    root = make_set(tmp / 'kitti')
    ann_file = str(root / 'kitti_infos_val.pkl')
    frames = detections(ann_file)
    dets_json = tmp / 'detections.json'
    dets_json.write_text(json.dumps(official_input(frames)))
    out = tmp / 'official'
    out.mkdir()
    official.run('kitti_eval', root, dets_json, out)
    return dict(
        frames=frames,
        official=json.loads((out / 'official_ap.json').read_text()),
        official_files=out / 'outputs' / 'data',
        plugin=plugin_metrics(ann_file, frames, 'official',
                              tmp / 'submission'),
        submission=tmp / 'submission' / 'pred_instances_3d',
        mmdet3d=plugin_metrics(ann_file, frames, 'mmdet3d'))


def print_table(title, rows):
    print(f'\n{title}: largest |plugin - official| '
          f'{max(abs(a - b) for _, a, b in rows):.4f}')
    for key, ours, theirs in rows:
        if 'AP40_moderate' in key:
            print(f'  {key:<36} plugin {ours:8.4f}  official {theirs:8.4f}'
                  f'  diff {ours - theirs:+.4f}')


def projection_misses_the_image(frame):
    """Whether each detection's projected 3D box misses the image."""
    if not frame['names']:
        return np.zeros(0, bool)
    corners = points_cam2img(
        CameraInstance3DBoxes(torch.from_numpy(frame['boxes_3d'])).corners,
        torch.tensor(frame['cam2img'])[:3])
    low, high = corners.min(1).values, corners.max(1).values
    width, height = frame['image_size']
    return ((low[:, 0] >= width) | (low[:, 1] >= height) |
            (high[:, 0] <= 0) | (high[:, 1] <= 0)).numpy()


@pytest.mark.slow
def test_the_set_covers_the_rules(evaluated):
    frames = evaluated['frames']
    names = [n for f in frames for n in f['names']]
    assert min(names.count(n) for n in CLASSES) >= 41
    assert sum(not f['names'] for f in frames) >= 3
    heights = np.concatenate(
        [f['bboxes'][:, 3] - f['bboxes'][:, 1] for f in frames])
    assert ((np.abs(heights - 25) < 0.01) |
            (np.abs(heights - 40) < 0.01)).sum() >= 20
    assert sum((f['bboxes'][:, 0] < 0).sum() for f in frames) >= 10
    assert sum(projection_misses_the_image(f).sum() for f in frames) >= 20


@pytest.mark.slow
def test_official_protocol_reproduces_the_official_evaluation(evaluated):
    rows = pairs(evaluated['plugin'], evaluated['official'])
    print_table('official protocol', rows)
    assert len(rows) == 3 * 2 * (3 * 3 * 2 + 3)
    worst = [(k, a, b) for k, a, b in rows if not abs(a - b) <= TOLERANCE]
    assert not worst, worst
    # the set is not degenerate: most APs are neither 0 nor 100
    assert sum(0 < b < 100 for _, _, b in rows) > len(rows) * 3 // 4


@pytest.mark.slow
def test_the_metric_writes_the_official_result_files(evaluated):
    theirs = sorted(p.name for p in evaluated['official_files'].iterdir())
    ours = sorted(p.name for p in evaluated['submission'].iterdir())
    assert ours == theirs and len(ours) == NUM_DEMO + 1
    for name in ours:
        assert (evaluated['submission'] / name).read_text() == \
            (evaluated['official_files'] / name).read_text(), name


@pytest.mark.slow
def test_mmdet3d_protocol_differs_from_the_official_evaluation(evaluated):
    rows = [row for row in pairs(evaluated['mmdet3d'], evaluated['official'])
            if '_AOS_' not in row[0]]
    print_table('mmdet3d protocol', rows)
    assert max(abs(a - b) for _, a, b in rows) > TOLERANCE
