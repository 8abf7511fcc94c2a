# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``shard_counts`` (``evaluation/waymo_shard_counts.py``): components and
running maxima give the per-cutoff official matching."""
import numpy as np

from projects.MonoDGP.monodgp.evaluation.waymo_hungarian import \
    assign_predictions
from projects.MonoDGP.monodgp.evaluation.waymo_shard_counts import \
    shard_counts

__all__ = []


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
