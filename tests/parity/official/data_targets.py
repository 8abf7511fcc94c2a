# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Official side of ``tests/parity/test_data_parity.py``.

Usage: ``data_targets.py KITTI_ROOT CASES_JSON OUT_NPZ``.

For each case of CASES_JSON (``{"cases": [{"name", "index", "cfg",
"draws"}]}``) builds the official ``KITTI_Dataset('train', cfg)`` from
``configs/monodgp.yaml`` (``root_dir`` = KITTI_ROOT, then the case's
``cfg`` overrides), forces its random draws when ``draws`` is given
(``{"dataset": {...}, "pd": {...}}``: the scripts of
``scripted_random.ScriptedRandom`` for the module globals ``np.random`` of
``lib/datasets/kitti/kitti_dataset.py`` and ``random`` of
``lib/datasets/kitti/pd.py``), and runs ``__getitem__(index)``. Every
scripted draw must be used.

Writes, per case, ``<name>/<field>``: ``inputs`` (3, 384, 1280) float32,
``calib`` (3, 4), ``img_size`` (2, ), ``obj_region`` (384, 1280) bool,
the target fields at the ``mask_2d`` slots (what
``Trainer.prepare_targets`` hands to the loss), ``slots`` and ``rows``:
(frame id, label row) of each of those slots (slots below ``object_num``
are rows of the main frame, the others rows of the Mixup3D partner).
"""
import official_env  # noqa: F401  (first: harness patches, sys.path)
import json
import os
import sys

import numpy as np
import yaml

import lib.datasets.kitti.kitti_dataset as kitti_dataset
import lib.datasets.kitti.pd as pd
from scripted_random import NumpyWithRandom, ScriptedRandom

#: Target fields that ``Trainer.prepare_targets`` selects by ``mask_2d``.
MASKED_FIELDS = ('labels', 'boxes', 'calibs', 'depth', 'size_3d',
                 'heading_bin', 'heading_res', 'boxes_3d', 'size_2d',
                 'src_size_3d')


def dataset_cfg(root):
    """The ``dataset`` section of the official yaml, on ``root``."""
    with open(os.path.join(official_env.REPO, 'configs', 'monodgp.yaml')) as f:
        cfg = yaml.safe_load(f)['dataset']
    cfg['root_dir'] = root
    return cfg


def run_case(root, case):
    """``__getitem__`` of one case, with its draws forced."""
    cfg = dict(dataset_cfg(root), **case.get('cfg', {}))
    dataset = kitti_dataset.KITTI_Dataset('train', cfg)
    draws = case.get('draws')
    saved = kitti_dataset.np, pd.random
    sources = []
    if draws is not None:
        sources = [ScriptedRandom('kitti_dataset', draws['dataset']),
                   ScriptedRandom('pd', draws['pd'])]
        kitti_dataset.np = NumpyWithRandom(sources[0])
        pd.random = sources[1]
    try:
        inputs, calib, targets, info = dataset[case['index']]
    finally:
        kitti_dataset.np, pd.random = saved
    for source in sources:
        assert not source.unused(), (case['name'], source.site,
                                     source.unused())
    frame = int(dataset.idx_list[case['index']])
    object_num = min(len(dataset.get_label(frame)), dataset.max_objs)
    partner = case.get('partner_frame')
    slots = np.flatnonzero(targets['mask_2d'])
    rows = [(frame, s) if s < object_num else (partner, s - object_num)
            for s in slots]
    out = dict(inputs=inputs, calib=calib, img_size=info['img_size'],
               obj_region=targets['obj_region'], slots=slots,
               rows=np.array(rows, np.int64).reshape(-1, 2))
    for field in MASKED_FIELDS:
        out[field] = targets[field][targets['mask_2d']]
    return out


def main(root, cases_json, out_npz):
    with open(cases_json) as f:
        cases = json.load(f)['cases']
    arrays = {}
    for case in cases:
        for field, value in run_case(root, case).items():
            arrays[f"{case['name']}/{field}"] = np.asarray(value)
    np.savez(out_npz, **arrays)


if __name__ == '__main__':
    main(*sys.argv[1:4])
