# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""A synthetic KITTI evaluation and timers of mmdet3d's KITTI eval stages
(``tools/analysis_tools/benchmark_kitti_eval.py``).

:func:`synthesize` builds ground truth and detections in mmdet3d's
``kitti_eval`` annotation format: about ``gt_per_frame``
Car/Pedestrian/Cyclist objects per frame with KITTI-like sizes, 2D boxes
projected with a KITTI P2, truncation, occlusion and DontCare regions; up
to ``max_dets`` detections per frame (perturbed ground truth plus random
false positives). :class:`StageTimer` wraps functions of mmdet3d's eval
module to see where the time goes.
"""
import time
from collections import defaultdict

import numpy as np

from projects.MonoDGP.monodgp.angles import wrap_angle
from projects.MonoDGP.monodgp.kitti_io import EVAL_CLASSES
from .synthetic_batch import ORI_SHAPE, P2

__all__ = ['CLASSES', 'project_boxes', 'random_objects', 'make_anno',
           'synthesize', 'StageTimer']

IMG_H, IMG_W = ORI_SHAPE
CLASSES = list(EVAL_CLASSES)
CLASS_PROB = [0.72, 0.18, 0.10]
# mean (l, h, w) and std per class, roughly KITTI's label statistics
DIMS = {
    'Car': ((3.88, 1.53, 1.63), (0.43, 0.14, 0.10)),
    'Pedestrian': ((0.84, 1.76, 0.66), (0.23, 0.11, 0.14)),
    'Cyclist': ((1.76, 1.74, 0.60), (0.18, 0.09, 0.12)),
}


def project_boxes(loc, dims, rot):
    """Image boxes of camera-frame 3D boxes (bottom centre, l/h/w, ry).

    Args:
        loc (np.ndarray): ``(N, 3)`` bottom centres.
        dims (np.ndarray): ``(N, 3)`` l, h, w.
        rot (np.ndarray): ``(N,)`` rotation around the camera y axis.

    Returns:
        tuple[np.ndarray, np.ndarray, np.ndarray]: clipped boxes ``(N, 4)``,
        the truncated fraction of the unclipped box area ``(N,)`` and a mask
        of boxes in front of the camera with a non-empty clipped box.
    """
    if len(loc) == 0:
        return np.zeros((0, 4)), np.zeros(0), np.zeros(0, bool)
    sx = np.array([1, 1, -1, -1, 1, 1, -1, -1]) / 2
    sy = np.array([0, 0, 0, 0, -1, -1, -1, -1])
    sz = np.array([1, -1, -1, 1, 1, -1, -1, 1]) / 2
    dx = dims[:, :1] * sx
    dz = dims[:, 2:] * sz
    cos, sin = np.cos(rot)[:, None], np.sin(rot)[:, None]
    x = loc[:, :1] + cos * dx + sin * dz
    y = loc[:, 1:2] + dims[:, 1:2] * sy
    z = loc[:, 2:] - sin * dx + cos * dz
    pts = np.stack([x, y, z, np.ones_like(x)], -1) @ P2[:3].T
    depth = pts[..., 2]
    u = pts[..., 0] / depth
    v = pts[..., 1] / depth
    raw = np.stack([u.min(1), v.min(1), u.max(1), v.max(1)], 1)
    clipped = raw.copy()
    clipped[:, [0, 2]] = clipped[:, [0, 2]].clip(0, IMG_W)
    clipped[:, [1, 3]] = clipped[:, [1, 3]].clip(0, IMG_H)

    def area(b):
        return (b[:, 2] - b[:, 0]).clip(0) * (b[:, 3] - b[:, 1]).clip(0)

    raw_area = area(raw)
    truncated = 1 - area(clipped) / np.maximum(raw_area, 1e-9)
    valid = (depth.min(1) > 0.5) & (area(clipped) > 1)
    return clipped, truncated.clip(0, 1), valid


def random_objects(rng, num, names=None):
    """KITTI-like camera-frame objects (location, dimensions, yaw, names)."""
    if names is None:
        names = rng.choice(CLASSES, num, p=CLASS_PROB)
    z = rng.uniform(4.0, 60.0, num)
    x = rng.uniform(-0.65, 0.65, num) * z + rng.normal(0, 1.0, num)
    y = 1.65 + rng.normal(0, 0.1, num)
    dims = np.empty((num, 3))
    for i, name in enumerate(names):
        mean, std = DIMS[name]
        dims[i] = np.maximum(rng.normal(mean, std), 0.2)
    rot = rng.uniform(-np.pi, np.pi, num)
    return np.stack([x, y, z], 1), dims, rot, np.asarray(names)


def make_anno(names, loc, dims, rot, bbox, truncated, occluded, score):
    loc, dims = np.asarray(loc).reshape(-1, 3), np.asarray(dims).reshape(-1, 3)
    return dict(
        name=np.asarray(names),
        truncated=np.asarray(truncated, dtype=np.float64),
        occluded=np.asarray(occluded, dtype=np.int64),
        alpha=-np.arctan2(loc[:, 0], loc[:, 2]) + rot,
        bbox=np.asarray(bbox, dtype=np.float64).reshape(-1, 4),
        dimensions=dims,
        location=loc,
        rotation_y=np.asarray(rot, dtype=np.float64),
        score=np.asarray(score, dtype=np.float64))


def synthesize(num_frames, gt_per_frame, max_dets, seed):
    """GT and detection annos in mmdet3d's KITTI anno format."""
    rng = np.random.default_rng(seed)
    gt_annos, dt_annos = [], []
    for frame in range(num_frames):
        # -- ground truth -------------------------------------------------
        num = rng.poisson(gt_per_frame * 1.15)  # some get dropped below
        loc, dims, rot, names = random_objects(rng, max(num, int(frame == 0)))
        bbox, trunc, valid = project_boxes(loc, dims, rot)
        loc, dims, rot, names = loc[valid], dims[valid], rot[valid], names[
            valid]
        bbox, trunc = bbox[valid], trunc[valid]
        occl = rng.choice([0, 1, 2, 3], len(names), p=[0.55, 0.25, 0.15, 0.05])
        num_dc = rng.poisson(1.2)
        dc_x = rng.uniform(0, IMG_W - 40, num_dc)
        dc_y = rng.uniform(120, 220, num_dc)
        dc_bbox = np.stack([
            dc_x, dc_y, dc_x + rng.uniform(8, 40, num_dc),
            dc_y + rng.uniform(6, 25, num_dc)
        ], 1)
        gt_annos.append(
            make_anno(
                np.concatenate([names, ['DontCare'] * num_dc]),
                np.concatenate([loc, np.full((num_dc, 3), -1000.)]),
                np.concatenate([dims, np.full((num_dc, 3), -1.)]),
                np.concatenate([rot, np.full(num_dc, -10.)]),
                np.concatenate([bbox, dc_bbox]),
                np.concatenate([trunc, np.full(num_dc, -1.)]),
                np.concatenate([occl, np.full(num_dc, -1)]),
                np.zeros(len(names) + num_dc)))
        # -- detections: perturbed GT + random false positives --------------
        hit = rng.random(len(names)) < 0.85
        d_loc = loc[hit] + rng.normal(size=(hit.sum(), 3)) * np.stack(
            [0.01 * loc[hit, 2],
             np.full(hit.sum(), 0.05), 0.02 * loc[hit, 2]], 1)
        d_dims = dims[hit] * (1 + rng.normal(0, 0.05, (hit.sum(), 3)))
        d_rot = rng.normal(rot[hit], 0.1) + np.pi * (
            rng.random(hit.sum()) < 0.05)
        d_rot = wrap_angle(d_rot)
        d_names = names[hit]
        d_score = rng.normal(0.7, 0.15, hit.sum()).clip(0.05, 1.0)
        num_fp = int(rng.integers(0, max_dets - hit.sum() + 1))
        f_loc, f_dims, f_rot, f_names = random_objects(rng, num_fp)
        d_loc = np.concatenate([d_loc, f_loc])
        d_dims = np.concatenate([d_dims, f_dims])
        d_rot = np.concatenate([d_rot, f_rot])
        d_names = np.concatenate([d_names, f_names])
        d_score = np.concatenate([d_score, rng.uniform(0.05, 0.6, num_fp)])
        d_bbox, _, d_valid = project_boxes(d_loc, d_dims, d_rot)
        order = np.argsort(-d_score[d_valid], kind='stable')[:max_dets]
        sel = np.flatnonzero(d_valid)[order]
        dt_annos.append(
            make_anno(d_names[sel], d_loc[sel], d_dims[sel],
                      d_rot[sel], d_bbox[sel], np.zeros(len(sel)),
                      np.zeros(len(sel), int), d_score[sel]))
    return gt_annos, dt_annos


class StageTimer:
    """Wrap functions of mmdet3d's eval module to see where the time goes."""

    def __init__(self):
        self.seconds = defaultdict(float)
        self.counts = defaultdict(int)
        self._undo = []

    def wrap(self, owner, attr, key_fn):

        original = getattr(owner, attr)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                key, count = key_fn(args, kwargs)
                self.seconds[key] += time.perf_counter() - start
                self.counts[key] += count

        setattr(owner, attr, timed)
        self._undo.append((owner, attr, original))

    def reset(self):
        self.seconds.clear()
        self.counts.clear()

    def restore(self):
        for owner, attr, original in reversed(self._undo):
            setattr(owner, attr, original)
        self._undo.clear()
