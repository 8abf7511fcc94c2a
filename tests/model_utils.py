# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Shared helpers of the tests: the repository's and the test data's paths,
configs, tiny synthetic batches, the real KITTI frame 000007, running a
tool. (The helpers of one part of the suite are in the other ``*_utils``
modules beside this one.)"""
import copy
import math
import os
import os.path as osp
import re
import shutil
import socket
import sys

import numpy as np
import torch
from mmdet3d.registry import DATASETS
from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample
from mmengine.config import Config
from mmengine.registry import DefaultScope, init_default_scope
from mmengine.structures import InstanceData

import projects.MonoDGP.monodgp  # noqa: F401
from script_runs import run_script

#: KITTI P2 of the 1242x375 camera.
P2 = [[721.5377, 0.0, 609.5593, 44.85728], [0.0, 721.5377, 172.854, 0.2163791],
      [0.0, 0.0, 1.0, 0.002745884], [0.0, 0.0, 0.0, 1.0]]
ORI_SHAPE = (375, 1242)
#: The repository root (this file is ``tests/model_utils.py``).
REPO = osp.dirname(osp.dirname(osp.abspath(__file__)))
#: What the tests read: ``tests/data`` (its README says where each file is
#: from).
DATA = osp.join(REPO, 'tests', 'data')
#: KITTI root with training frame 000007 (as mmdet3d's tests ship it).
KITTI_000007 = osp.join(DATA, 'kitti_000007')
KITTI_CONFIG = osp.join(REPO, 'projects', 'MonoDGP', 'configs',
                        'monodgp_kitti.py')
DEMO_CONFIG = osp.join(REPO, 'projects', 'MonoDGP', 'configs',
                       'monodgp_demo.py')
#: The peer models' configs (relative to the repository root).
PEERS = [
    'configs/smoke_dla34_kitti-mono3d.py',
    'configs/pgd_r101_kitti-mono3d.py',
    'configs/monoflex_dla34_kitti-mono3d.py',
]
#: The first line of a warning Python prints: ``file:line: Category: msg``.
WARNING_RECORD = re.compile(r'^\S.*:\d+: \w*Warning: ')
#: Train-pipeline steps that draw random numbers -> arguments that turn them
#: off (the photometric distortion always fires: it is left out).
NO_AUGMENTATION = dict(
    MonoDGPRandomFlip3D=dict(flip_ratio_bev_horizontal=0.0),
    Mixup3D=dict(prob=0.0),
    MonoDGPAffineResize=dict(random_crop=0.0))


def run_tool_script(path, *args, **kwargs):
    """Run ``tools/<path>`` (e.g. ``'misc/gpu_check.py'``) with this
    Python from the repository root, as its command line does (through
    :func:`script_runs.run_script`).

    Returns:
        subprocess.CompletedProcess: With ``returncode`` and the text of
        ``stdout`` / ``stderr``.
    """
    return run_script(osp.join(REPO, 'tools', path), *args, cwd=REPO,
                      **kwargs)


def free_port() -> int:
    """A free local TCP port (for a process group's rendezvous)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def spawn_ranks(fn, args, nprocs, timeout=300):
    """``torch.multiprocessing.spawn(fn, args, nprocs)``, failing after
    ``timeout`` seconds instead of waiting for ever (ranks that fell out of
    step hang in a collective)."""
    import time

    import torch.multiprocessing as mp
    context = mp.spawn(fn, args=args, nprocs=nprocs, join=False)
    deadline = time.monotonic() + timeout
    while not context.join(timeout=1):
        if time.monotonic() > deadline:
            for process in context.processes:
                process.kill()
            raise TimeoutError(f'{nprocs} ranks still running after '
                               f'{timeout} s: a collective that not every '
                               'rank reached?')


def stderr_lines(stderr):
    """The lines of a tool's stderr without Python's warning records (the
    ``file:line: SomeWarning: ...`` line and its indented source line),
    which the installed packages may add at import."""
    lines, skip_source = [], False
    for line in stderr.strip().splitlines():
        if WARNING_RECORD.match(line):
            skip_source = True
            continue
        if skip_source and line.startswith('  '):
            skip_source = False
            continue
        skip_source = False
        lines.append(line)
    return lines


def official_waymo_python():
    """Python of a venv with ``waymo-open-dataset``, or None.

    ``WAYMO_VENV_PYTHON``, else ``wod-venv`` beside the checkout.
    """
    candidates = [os.environ.get('WAYMO_VENV_PYTHON'),
                  osp.join(osp.dirname(REPO), 'wod-venv', 'bin', 'python')]
    return next((c for c in candidates if c and osp.isfile(c)), None)


#: a stand-in for official_cpu_harness.py: writes its latency / train JSON
FAKE_HARNESS = '''
import json, os, sys
args = sys.argv[1:]
threads = args[args.index('--threads') + 1]
out = os.environ['MONODGP_RESULTS']
if args[0] == 'latency':
    runs = int(args[args.index('--runs') + 1])
    with open(os.path.join(out, 'latency.json'), 'w') as f:
        json.dump({'by_threads': {threads: {'median_s': 2.0, 'min_s': 1.5,
                                            'max_s': 2.5,
                                            'times_s': [2.0] * runs}},
                   '_env': {'torch': 'fake'}}, f)
else:
    steps = int(args[args.index('--steps') + 1])
    with open(os.path.join(out, 'train.json'), 'w') as f:
        json.dump({'steps': [{'step_s': 99.0, 'warmup': True}] +
                   [{'step_s': 40.0 + i} for i in range(steps)]}, f)
'''


def fake_official(tmp_path):
    """A stand-in official code folder (its venv's python is this one) and
    harness (``FAKE_HARNESS``) under ``tmp_path``: (root, harness)."""
    root = tmp_path / 'official'
    (root / 'venv' / 'bin').mkdir(parents=True)
    (root / 'venv' / 'bin' / 'python').symlink_to(sys.executable)
    harness = tmp_path / 'harness.py'
    harness.write_text(FAKE_HARNESS)
    return root, harness


def make_demo_set(root, num_train, num_val, num_test=0, workers=1,
                  **render_kwargs):
    """Renders a tiny synthetic KITTI-format set into ``root`` and converts
    it to mmdet3d infos (``kitti_infos_*.pkl`` beside the frames)."""
    from projects.MonoDGP.monodgp.converters.kitti_mono import \
        create_kitti_mono_infos
    from projects.MonoDGP.demo.synthetic_kitti import create_synthetic_kitti
    create_synthetic_kitti(str(root), num_train=num_train, num_val=num_val,
                           num_test=num_test, workers=workers,
                           **render_kwargs)
    create_kitti_mono_infos(str(root), str(root), workers=workers)
    return root


def converted_kitti_000007(tmp_path_factory) -> str:
    """A copy of ``KITTI_000007`` with ``kitti_infos_train.pkl`` from the
    plugin's (mmdet3d-equal) converter; returns the root."""
    from projects.MonoDGP.monodgp.converters.kitti_mono import \
        create_kitti_mono_infos
    root = tmp_path_factory.mktemp('kitti7') / 'kitti'
    shutil.copytree(KITTI_000007, root)
    create_kitti_mono_infos(str(root), str(root), workers=0,
                            splits=('train', ))
    return str(root)


def config_train_dataset(root, augment=True, config=KITTI_CONFIG, **kwargs):
    """The config's train dataset on ``root`` (and the config).

    Args:
        root (str): KITTI root with ``kitti_infos_train.pkl``.
        augment (bool): False leaves out the photometric distortion and
            sets the flip, Mixup3D and crop probabilities to 0.
        config (str): Config file.
        **kwargs: Dataset arguments to override.
    """
    init_default_scope('mmdet3d')
    cfg = Config.fromfile(config)
    ds_cfg = copy.deepcopy(cfg.train_dataloader.dataset)
    ds_cfg.update(data_root=osp.join(root, ''), **kwargs)
    if not augment:
        ds_cfg.pipeline = [
            dict(step, **NO_AUGMENTATION.get(step['type'], {}))
            for step in ds_cfg.pipeline
            if step['type'] != 'MonoDGPPhotoMetricDistortion'
        ]
    return DATASETS.build(ds_cfg), cfg


def set_scope():
    DefaultScope.get_instance('monodgp-test', scope_name='mmdet3d')


def model_cfg(path='projects/MonoDGP/configs/_base_/monodgp_r50.py'):
    """The model dict of a config, pretrained weights off."""
    cfg = Config.fromfile(path)
    model = cfg.model
    model.backbone.init_cfg = None
    return model


def small_model(depth=18, seed=0):
    """The base config's MonoDGP with a ResNet-``depth`` backbone, freshly
    initialised at ``seed`` (train mode)."""
    from mmdet3d.registry import MODELS
    set_scope()
    cfg = model_cfg()
    cfg.backbone.depth = depth
    torch.manual_seed(seed)
    model = MODELS.build(cfg)
    model.init_weights()
    return model


def make_sample(num_gts, input_shape=(128, 256), seed=0):
    """A Det3DDataSample with the MonoDGP training fields (``trans_mat``:
    the test-time affine of the original image to ``input_shape``)."""
    from projects.MonoDGP.monodgp.datasets.transforms.affine_resize import \
        affine_matrix
    gen = torch.Generator().manual_seed(seed)
    h, w = input_shape
    trans_mat = affine_matrix(
        np.array([ORI_SHAPE[1] / 2, ORI_SHAPE[0] / 2]), ORI_SHAPE[1], (w, h))
    sample = Det3DDataSample()
    sample.set_metainfo(
        dict(
            cam2img=P2,
            ori_shape=ORI_SHAPE,
            trans_mat=trans_mat.astype(np.float32),
            img_shape=input_shape,
            batch_input_shape=input_shape,
            pad_shape=input_shape,
            box_type_3d=CameraInstance3DBoxes,
            sample_idx=seed))
    cx = torch.rand(num_gts, generator=gen) * 0.6 + 0.2
    cy = torch.rand(num_gts, generator=gen) * 0.3 + 0.5
    half_w = torch.rand(num_gts, generator=gen) * 0.05 + 0.02
    half_h = torch.rand(num_gts, generator=gen) * 0.05 + 0.02
    bboxes = torch.stack(
        [cx - half_w, cy - half_h, cx + half_w, cy + half_h], -1)
    bboxes = bboxes * torch.tensor([w, h, w, h])
    centers = torch.stack([cx * w, cy * h], -1)
    depth = torch.rand(num_gts, generator=gen) * 40 + 5
    dims = torch.tensor([3.9, 1.5, 1.6]).repeat(num_gts, 1)  # l, h, w
    ry = (torch.rand(num_gts, generator=gen) * 2 - 1) * math.pi
    locs = torch.stack([cx * 10 - 5, torch.full_like(cx, 1.65), depth], -1)
    boxes_3d = torch.cat([locs, dims, ry[:, None]], -1)
    sample.gt_instances_3d = InstanceData(
        bboxes_3d=CameraInstance3DBoxes(boxes_3d),
        labels_3d=torch.full((num_gts, ), 2, dtype=torch.long),
        centers_2d=centers,
        depths=depth,
        alphas=ry - torch.atan2(locs[:, 0], locs[:, 2]))
    sample.gt_instances = InstanceData(
        bboxes=bboxes, labels=torch.full((num_gts, ), 2, dtype=torch.long))
    mask = torch.zeros(h, w, dtype=torch.bool)
    for x1, y1, x2, y2 in bboxes.long().tolist():
        mask[y1:y2, x1:x2] = True
    sample.gt_region_mask = mask
    return sample


def make_batch(num_gts=(3, 1), input_shape=(128, 256)):
    """Normalised images (bs, 3, h, w) and their data samples."""
    samples = [
        make_sample(n, input_shape, seed=i) for i, n in enumerate(num_gts)
    ]
    imgs = torch.randn(len(num_gts), 3, *input_shape,
                       generator=torch.Generator().manual_seed(0))
    return dict(imgs=imgs), samples


def feats(shapes=((16, 32), (8, 16), (4, 8), (2, 4)), dim=256, bs=2):
    """Seeded multi-level feature maps ``(bs, dim, h, w)``, one per shape."""
    gen = torch.Generator().manual_seed(0)
    return [torch.randn(bs, dim, h, w, generator=gen) for h, w in shapes]
