# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Small evaluation sets with the official op's recorded outputs (the
fixture ``tests/data/waymo/official_op_cases.*`` and its recorder).

Lets the test suite compare ``waymo_detection_metrics`` with the official
Waymo metric op without TensorFlow: :func:`record_official_cases` runs the
op (side venv, ``evaluation/waymo_official_op.py``) on the probe sets of
``benchmarks/waymo_synthetic.py`` and writes their inputs (npz, float32 as
the op reads them) and outputs (JSON); :func:`load_official_cases` reads
them back. To record them again::

    python tests/waymo_official_cases.py --waymo-venv-python PATH
"""
import argparse
import json
import os.path as osp
import sys
from typing import Dict, List, Tuple

import numpy as np

# the recorder runs as a script from anywhere: the repository importable
sys.path.insert(1, osp.dirname(osp.dirname(osp.abspath(__file__))))
from projects.MonoDGP.benchmarks.waymo_synthetic import (  # noqa: E402
    official_probe_cases, synthetic_tie_frames, synthetic_waymo_frames)
from projects.MonoDGP.monodgp.evaluation.waymo_official_op import \
    run_official_op  # noqa: E402

__all__ = ['official_cases', 'record_official_cases', 'load_official_cases']

#: Sizes of the random sets recorded next to the probes.
TIE_FRAMES = 40
SYNTHETIC_FRAMES = 60
_DEFAULT_THRS = {1: 0.7, 2: 0.5, 4: 0.5}
_FIELDS = (('pd', ('box', 'type', 'score')),
           ('gt', ('box', 'type', 'level')))


def official_cases() -> Dict[str, Tuple[List[dict], List[dict], Dict]]:
    """The recorded sets: the probes, a tie-heavy and a synthetic set.

    Returns:
        dict[str, tuple]: Per case predictions, ground truths and IoU
        thresholds per Waymo type.
    """
    cases = dict(official_probe_cases())
    cases['tie_heavy'] = synthetic_tie_frames(TIE_FRAMES) + (_DEFAULT_THRS, )
    cases['synthetic'] = synthetic_waymo_frames(SYNTHETIC_FRAMES) + (
        _DEFAULT_THRS, )
    return cases


def _flatten(name: str, frames: List[dict], prefix: str,
             keys: Tuple[str, ...]) -> Dict[str, np.ndarray]:
    """npz arrays of one side of a case (float32 as the op's inputs)."""
    out = {}
    for key in keys:
        dtype = {'box': np.float32, 'score': np.float32}.get(key, np.int64)
        shape = (-1, 7) if key == 'box' else (-1, )
        out[f'{name}/{prefix}_{key}'] = np.concatenate(
            [np.asarray(f[key], dtype).reshape(shape) for f in frames])
    out[f'{name}/{prefix}_sizes'] = np.array(
        [len(f['type']) for f in frames], np.int64)
    return out


def record_official_cases(npz_path: str, json_path: str,
                          python: str) -> Dict[str, Dict[str, float]]:
    """Run the official op on :func:`official_cases` and write both files.

    Args:
        npz_path (str): Inputs file.
        json_path (str): Outputs file.
        python (str): Python of a venv with ``waymo-open-dataset``.

    Returns:
        dict[str, dict[str, float]]: The official metrics per case.
    """
    arrays, outputs = {}, {}
    for name, (preds, gts, thrs) in official_cases().items():
        for (prefix, keys), frames in zip(_FIELDS, (preds, gts)):
            arrays.update(_flatten(name, frames, prefix, keys))
        metrics = run_official_op(preds, gts, [thrs], python)[0]
        outputs[name] = dict(iou_thrs={str(k): v for k, v in thrs.items()},
                             metrics=metrics)
    np.savez_compressed(npz_path, **arrays)
    with open(json_path, 'w') as f:
        json.dump(dict(op='waymo-open-dataset-tf-2-12-0 1.6.7, '
                       'py_metrics_ops.detection_metrics',
                       cases=outputs), f, indent=1, sort_keys=True)
    return {name: out['metrics'] for name, out in outputs.items()}


def load_official_cases(
        npz_path: str, json_path: str
) -> Dict[str, Tuple[List[dict], List[dict], Dict, Dict[str, float]]]:
    """Read the recorded sets.

    Args:
        npz_path (str): Inputs file of :func:`record_official_cases`.
        json_path (str): Outputs file.

    Returns:
        dict[str, tuple]: Per case predictions, ground truths (per-frame
        dicts, float32 values), IoU thresholds and the official metrics.
    """
    arrays = np.load(npz_path)
    with open(json_path) as f:
        recorded = json.load(f)['cases']
    cases = {}
    for name, out in recorded.items():
        sides = []
        for prefix, keys in _FIELDS:
            sizes = arrays[f'{name}/{prefix}_sizes']
            bounds = np.cumsum(sizes)[:-1]
            parts = {
                key: np.split(arrays[f'{name}/{prefix}_{key}'].astype(
                    np.float64 if key in ('box', 'score') else np.int64),
                              bounds)
                for key in keys
            }
            sides.append([{key: parts[key][i] for key in keys}
                          for i in range(len(sizes))])
        thrs = {int(k): v for k, v in out['iou_thrs'].items()}
        cases[name] = (sides[0], sides[1], thrs, out['metrics'])
    return cases


def main(argv=None):
    parser = argparse.ArgumentParser(
        description='Record the official Waymo op on the test probe sets')
    parser.add_argument('--waymo-venv-python', required=True,
                        help='python of a venv with waymo-open-dataset')
    parser.add_argument('--out-dir', default=osp.join(
        osp.dirname(osp.abspath(__file__)), 'data', 'waymo'),
                        help='where official_op_cases.npz / .json go')
    args = parser.parse_args(argv)
    outputs = record_official_cases(
        osp.join(args.out_dir, 'official_op_cases.npz'),
        osp.join(args.out_dir, 'official_op_cases.json'),
        args.waymo_venv_python)
    for name, metrics in outputs.items():
        print(f'{name}: {len(metrics)} metrics, Vehicle/L1 AP3D '
              f'{metrics["Vehicle/L1 AP3D"]:.6f}')


if __name__ == '__main__':
    sys.exit(main())
