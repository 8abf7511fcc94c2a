# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The official Waymo detection metric op, run in a side venv.

``waymo-open-dataset`` pins TensorFlow and numpy versions that clash with
this project's stack, so the op (``py_metrics_ops.detection_metrics``,
configured as ``compute_detection_metrics_main.cc``: OBJECT_TYPE and
RANGE breakdowns at LEVEL_1 and LEVEL_2, Hungarian matcher, 3D boxes)
runs in a subprocess of a separate venv's python. Inputs go as an npz
file (:func:`prepare_op_run`), results come back as JSON
(:func:`read_op_run`); :func:`run_official_op` does both.

Set-up of such a venv (CPU, Python 3.11)::

    python3 -m venv wod-venv
    wod-venv/bin/pip install 'numpy==1.23.5' 'tensorflow==2.13.1'
    wod-venv/bin/pip install --no-deps waymo-open-dataset-tf-2-12-0==1.6.7
"""
import json
import os.path as osp
import subprocess
import tempfile
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .waymo_detection_eval import SCORE_CUTOFFS, TYPE_NAMES

__all__ = ['official_waymo_metrics', 'run_official_op', 'prepare_op_run',
           'read_op_run', 'OFFICIAL_SCRIPT']

#: Script run by the side venv's python: npz in, JSON out.
OFFICIAL_SCRIPT = r'''
import json, sys
import numpy as np, tensorflow as tf
from google.protobuf import text_format
from waymo_open_dataset.protos import metrics_pb2
from waymo_open_dataset.metrics.ops import py_metrics_ops
from waymo_open_dataset.metrics.python import config_util_py
d = np.load(sys.argv[1])
n_pd = len(d['pd_type'])
inputs = dict(
    prediction_bbox=tf.constant(d['pd_box'], tf.float32),
    prediction_type=tf.constant(d['pd_type'], tf.uint8),
    prediction_score=tf.constant(d['pd_score'], tf.float32),
    prediction_frame_id=tf.constant(d['pd_frame'], tf.int64),
    prediction_overlap_nlz=tf.constant(np.zeros(n_pd, bool)),
    ground_truth_bbox=tf.constant(d['gt_box'], tf.float32),
    ground_truth_type=tf.constant(d['gt_type'], tf.uint8),
    ground_truth_frame_id=tf.constant(d['gt_frame'], tf.int64),
    ground_truth_difficulty=tf.constant(d['gt_level'], tf.uint8))
outputs = []
for thrs in d['iou_thrs']:
    cfg = metrics_pb2.Config()
    text_format.Parse("""
    breakdown_generator_ids: OBJECT_TYPE
    difficulties { levels: LEVEL_1 levels: LEVEL_2 }
    breakdown_generator_ids: RANGE
    difficulties { levels: LEVEL_1 levels: LEVEL_2 }
    matcher_type: TYPE_HUNGARIAN
    box_type: TYPE_3D
    """, cfg)
    cfg.iou_thresholds.extend(float(t) for t in thrs)
    cfg.score_cutoffs.extend(float(c) for c in d['cutoffs'])
    out = py_metrics_ops.detection_metrics(
        config=cfg.SerializeToString(), **inputs)
    ap = out.average_precision.numpy()
    aph = out.average_precision_ha_weighted.numpy()
    names = config_util_py.get_breakdown_names_from_config(cfg)
    outputs.append({n: [float(a), float(h)]
                    for n, a, h in zip(names, ap, aph)})
json.dump(outputs, open(sys.argv[2], 'w'))
'''
#: Official breakdown name parts -> our key parts.
_OFFICIAL_TYPES = {'VEHICLE': 1, 'PEDESTRIAN': 2, 'CYCLIST': 4}
#: Official ``Label.Type`` count (thresholds are indexed by type).
_NUM_OFFICIAL_TYPES = 5


def _concat(objs: List[dict], key: str, shape: tuple, dtype) -> np.ndarray:
    """Concatenate ``objs[i][key]`` (empty-safe)."""
    arrays = [np.asarray(o[key], dtype).reshape((-1, ) + shape) for o in objs]
    return np.concatenate(arrays) if arrays else np.zeros((0, ) + shape,
                                                          dtype)


def _frame_ids(objs: List[dict], key: str) -> np.ndarray:
    """Frame index of every object (the op's ``frame_id``)."""
    sizes = [len(np.asarray(o[key]).reshape(-1)) for o in objs]
    return np.repeat(np.arange(len(objs), dtype=np.int64), sizes)


def prepare_op_run(folder: str, preds: List[dict], gts: List[dict],
                   iou_thr_sets: Sequence[Dict[int, float]],
                   score_cutoffs: Sequence[float] = SCORE_CUTOFFS
                   ) -> Tuple[str, str, str]:
    """Write the op's script and inputs into ``folder``.

    Args:
        folder (str): An existing folder.
        preds (list[dict]): As for :func:`waymo_detection_metrics`.
        gts (list[dict]): As for :func:`waymo_detection_metrics`.
        iou_thr_sets (Sequence[dict[int, float]]): IoU threshold per Waymo
            type, one op call each.
        score_cutoffs (Sequence[float]): Score cutoffs. Defaults to
            0, 0.01, ..., 1.

    Returns:
        tuple[str]: The script, its npz input and its JSON output path:
        the side venv runs ``python SCRIPT NPZ OUT``.
    """
    thrs = np.zeros((len(iou_thr_sets), _NUM_OFFICIAL_TYPES))
    for row, iou_thrs in zip(thrs, iou_thr_sets):
        for wtype, thr in iou_thrs.items():
            row[wtype] = thr
    npz, out = osp.join(folder, 'in.npz'), osp.join(folder, 'out.json')
    script = osp.join(folder, 'official.py')
    with open(script, 'w') as f:
        f.write(OFFICIAL_SCRIPT)
    np.savez(
        npz, pd_box=_concat(preds, 'box', (7, ), np.float32),
        pd_type=_concat(preds, 'type', (), np.uint8),
        pd_score=_concat(preds, 'score', (), np.float32),
        pd_frame=_frame_ids(preds, 'score'),
        gt_box=_concat(gts, 'box', (7, ), np.float32),
        gt_type=_concat(gts, 'type', (), np.uint8),
        gt_level=_concat(gts, 'level', (), np.uint8),
        gt_frame=_frame_ids(gts, 'level'), iou_thrs=thrs,
        cutoffs=np.asarray(score_cutoffs))
    return script, npz, out


def read_op_run(out: str, iou_thr_sets: Sequence[Dict[int, float]]
                ) -> List[Dict[str, float]]:
    """The metrics (keys as :func:`waymo_detection_metrics`) of each
    threshold set from the JSON output of :func:`prepare_op_run`'s
    script."""
    with open(out) as f:
        raw = json.load(f)
    return [_rename_official(r, thrs) for r, thrs in zip(raw, iou_thr_sets)]


def run_official_op(preds: List[dict],
                    gts: List[dict],
                    iou_thr_sets: Sequence[Dict[int, float]],
                    python: str,
                    score_cutoffs: Sequence[float] = SCORE_CUTOFFS
                    ) -> List[Dict[str, float]]:
    """The official op's metrics for several threshold sets, one process.

    Args:
        preds, gts, iou_thr_sets, score_cutoffs: As
            :func:`prepare_op_run`.
        python (str): Python of a venv with ``waymo-open-dataset``.

    Returns:
        list[dict[str, float]]: Per threshold set, the metrics (keys as
        :func:`waymo_detection_metrics`).
    """
    with tempfile.TemporaryDirectory() as tmp:
        script, npz, out = prepare_op_run(tmp, preds, gts, iou_thr_sets,
                                          score_cutoffs)
        subprocess.run([python, script, npz, out], check=True,
                       capture_output=True)
        return read_op_run(out, iou_thr_sets)


def official_waymo_metrics(preds: List[dict],
                           gts: List[dict],
                           iou_thrs: Dict[int, float],
                           python: str,
                           score_cutoffs: Optional[Sequence[float]] = None
                           ) -> Dict[str, float]:
    """The metrics of :func:`waymo_detection_metrics` from the official op.

    Args:
        preds (list[dict]): As for :func:`waymo_detection_metrics`.
        gts (list[dict]): As for :func:`waymo_detection_metrics`.
        iou_thrs (dict[int, float]): IoU threshold per Waymo type.
        python (str): Python of a venv with ``waymo-open-dataset``.
        score_cutoffs (Sequence[float], optional): Score cutoffs.
            Defaults to 0, 0.01, ..., 1.

    Returns:
        dict[str, float]: Keys as :func:`waymo_detection_metrics`.
    """
    cutoffs = SCORE_CUTOFFS if score_cutoffs is None else score_cutoffs
    return run_official_op(preds, gts, [iou_thrs], python, cutoffs)[0]


def _rename_official(raw: Dict[str, list],
                     iou_thrs: Dict[int, float]) -> Dict[str, float]:
    """Official breakdown names -> our keys (types in ``iou_thrs``)."""
    results = {}
    for name, (ap, aph) in raw.items():
        parts = name.replace('TYPE_', '').split('_')
        wtype = _OFFICIAL_TYPES.get(parts[1])
        if wtype not in iou_thrs:
            continue
        level = name.rsplit('_', 1)[-1]
        shard = name[name.index('['):name.rindex(')') + 1] if '[' in name \
            else ''
        shard = f' {shard}' if shard else ''
        base = f'{TYPE_NAMES[wtype]}/L{level}'
        results[f'{base} AP3D{shard}'] = ap
        results[f'{base} APH3D{shard}'] = aph
    return results
