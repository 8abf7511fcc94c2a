# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""CPU Waymo metric vs the official op: recorded outputs, live op, matcher.

The recorded outputs (``tests/data/waymo/official_op_cases.*``, written by
``tools/misc/record_waymo_official_cases.py``) are checked in the default
suite; with a venv holding ``waymo-open-dataset`` (``WAYMO_VENV_PYTHON``,
or ``wod-venv`` beside the checkout) the op itself is run too.
"""
import os.path as osp

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from projects.MonoDGP.monodgp.evaluation import waymo_detection_eval as wde
from projects.MonoDGP.monodgp.evaluation.waymo_box_iou import paired_iou_3d
from projects.MonoDGP.monodgp.evaluation.waymo_hungarian import (
    assign_predictions, kuhn_munkres, quantized_iou_weights)
from projects.MonoDGP.monodgp.evaluation.waymo_official_cases import (
    load_official_cases, official_cases)
from projects.MonoDGP.monodgp.evaluation.waymo_official_op import \
    official_waymo_metrics
from projects.MonoDGP.monodgp.evaluation.waymo_shard_counts import \
    shard_counts

from model_utils import DATA, official_waymo_python

__all__ = []

WAYMO_DATA = osp.join(DATA, 'waymo')
CASES = load_official_cases(osp.join(WAYMO_DATA, 'official_op_cases.npz'),
                            osp.join(WAYMO_DATA, 'official_op_cases.json'))


def _max_diff(ours, theirs):
    assert set(ours) == set(theirs)
    return max(abs(ours[k] - theirs[k]) for k in theirs)


@pytest.mark.parametrize('case', sorted(CASES))
def test_recorded_official_outputs(case):
    """Every AP / APH equals the official op's recorded output."""
    preds, gts, thrs, official = CASES[case]
    ours = wde.waymo_detection_metrics(preds, gts, thrs)
    worst = max(ours, key=lambda k: abs(ours[k] - official[k]))
    assert _max_diff(ours, official) == 0, (worst, ours[worst],
                                            official[worst])


@pytest.mark.skipif(official_waymo_python() is None,
                    reason='no venv with waymo-open-dataset')
@pytest.mark.parametrize('case', sorted(CASES))
def test_live_official_op(case):
    """The op itself gives the recorded outputs and ours."""
    preds, gts, thrs, recorded = CASES[case]
    official = official_waymo_metrics(preds, gts, thrs,
                                      official_waymo_python())
    assert _max_diff(official, recorded) == 0
    assert _max_diff(wde.waymo_detection_metrics(preds, gts, thrs),
                     official) == 0


def test_recorded_inputs_are_current():
    """The probe builders still make the recorded inputs."""
    for name, (preds, gts, thrs) in official_cases().items():
        rec_preds, rec_gts, rec_thrs, _ = CASES[name]
        assert rec_thrs == thrs
        for frames, recorded in ((preds, rec_preds), (gts, rec_gts)):
            assert len(frames) == len(recorded)
            for frame, rec in zip(frames, recorded):
                for key, value in rec.items():
                    np.testing.assert_array_equal(
                        np.asarray(frame[key], value.dtype).astype(
                            np.float32 if key in ('box', 'score') else
                            np.int64), value, err_msg=f'{name} {key}')


def test_probes_sit_on_the_edges():
    """Each probe is where float64 / scipy would decide differently."""
    f32 = np.float32
    preds, gts, _, _ = CASES['score_cutoff_float32']
    score = preds[0]['score'][0]
    assert score < 0.29 and f32(score) >= f32(0.29)  # float64 drops it
    preds, gts, thrs, _ = CASES['iou_threshold_float32']
    iou = paired_iou_3d(preds[0]['box'], gts[0]['box'])
    for value, wtype in zip(iou, preds[0]['type']):
        thr = thrs[int(wtype)]
        assert value < thr and f32(value) >= f32(thr)
    preds, gts, _, _ = CASES['matcher_ties']
    iou = paired_iou_3d(preds[0]['box'], np.repeat(gts[0]['box'], 2, 0))
    weight = quantized_iou_weights(iou)
    assert iou[0] < iou[1] and weight[0] == weight[1]


def test_matcher_prefers_the_first_of_equal_weights():
    """Ties: the earlier row keeps its column; columns by index."""
    rows, cols = assign_predictions(np.array([[5, 0], [5, 0]]))
    assert rows.tolist() == [0] and cols.tolist() == [0]
    rows, cols = assign_predictions(np.array([[5, 5]]))
    assert rows.tolist() == [0] and cols.tolist() == [0]
    rows, cols = assign_predictions(np.array([[3, 0], [5, 0], [5, 0]]))
    assert rows.tolist() == [1] and cols.tolist() == [0]


def test_kuhn_munkres_is_optimal():
    """Same total weight as scipy on random matrices with many ties."""
    rng = np.random.default_rng(0)
    for _ in range(300):
        size = int(rng.integers(1, 8))
        weight = rng.integers(0, 4, (size, size)) * (rng.random(
            (size, size)) < 0.5)
        perm = kuhn_munkres(weight)
        assert sorted(perm.tolist()) == list(range(size))
        rows, cols = linear_sum_assignment(weight, maximize=True)
        assert weight[np.arange(size), perm].sum() == weight[rows,
                                                             cols].sum()


def _brute_force_counts(pred_frame, nsel, gt_frame, level, edge_pred,
                        edge_gt, weight, heading_acc, num_cutoffs, levels):
    """The official procedure: one assignment per frame and cutoff."""
    out = np.zeros((len(levels), num_cutoffs, 4))
    out[..., 3] = np.float32(0)
    for frame in np.unique(np.r_[pred_frame, gt_frame]):
        preds = np.flatnonzero(pred_frame == frame)
        gts = np.flatnonzero(gt_frame == frame)
        full = np.zeros((len(preds), len(gts)), np.int64)
        acc = np.zeros(full.shape)
        on = pred_frame[edge_pred] == frame
        idx = (np.searchsorted(preds, edge_pred[on]),
               np.searchsorted(gts, edge_gt[on]))
        full[idx], acc[idx] = weight[on], heading_acc[on]
        for cut in range(num_cutoffs):
            sel = np.flatnonzero(nsel[preds] > cut)
            rows, cols = assign_predictions(full[sel])
            matched = np.zeros(len(gts), bool)
            matched[cols] = True
            frame_sum = np.float32(0)
            for value in acc[sel[rows], cols]:
                frame_sum = np.float32(frame_sum + np.float32(value))
            for li, lvl in enumerate(levels):
                out[li, cut, :3] += (len(rows), len(sel) - len(rows),
                                     np.sum(~matched & (level[gts] <= lvl)))
                out[li, cut, 3] = np.float32(
                    np.float32(out[li, cut, 3]) + frame_sum)
    return out


def test_shard_counts_match_per_cutoff_assignments():
    """Components + running maxima = the per-cutoff official matching."""
    rng = np.random.default_rng(1)
    for _ in range(300):
        num_frames = int(rng.integers(1, 4))
        pred_frame = np.repeat(np.arange(num_frames),
                               rng.integers(0, 8, num_frames))
        gt_frame = np.repeat(np.arange(num_frames),
                             rng.integers(0, 6, num_frames))
        pairs = [(p, g) for p in range(len(pred_frame))
                 for g in np.flatnonzero(gt_frame == pred_frame[p])
                 if rng.random() < 0.4]
        edge_pred, edge_gt = (np.array(x, np.int64).reshape(-1)
                              for x in zip(*pairs)) if pairs else (
                                  np.zeros(0, np.int64), ) * 2
        args = (pred_frame, rng.integers(0, 7, len(pred_frame)), gt_frame,
                rng.integers(1, 3, len(gt_frame)), edge_pred, edge_gt,
                rng.integers(1, 4, len(edge_pred)) * 100000,
                rng.random(len(edge_pred)).astype(np.float32).astype(
                    np.float64), 6, (1, 2))
        np.testing.assert_array_equal(shard_counts(*args),
                                      _brute_force_counts(*args))


def test_mean_average_precision_in_float32():
    """Perfect curve -> 1 + one float32 ulp, as the op's output."""
    ap = wde.mean_average_precision([1.0, 1.0], [1.0, 0.5])
    assert ap == float(np.float32(1.0) + np.spacing(np.float32(1.0)))
    assert wde.mean_average_precision([], []) == 0.0
