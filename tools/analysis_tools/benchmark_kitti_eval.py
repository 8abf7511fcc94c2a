# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Time mmdet3d's KITTI evaluation (2D, BEV and 3D AP) on the CPU path.

Builds a synthetic evaluation the size of KITTI val (3,769 frames, about
4 Car/Pedestrian/Cyclist objects per frame with KITTI-like sizes, 2D boxes
projected with a KITTI P2, truncation, occlusion and DontCare regions; up to
50 detections per frame: perturbed GT plus random false positives), routes
mmdet3d's ``rotate_iou_gpu_eval`` to the numba CPU port of MonoDGP and times
``mmdet3d.evaluation.functional.kitti_eval(..., eval_types=['bbox', 'bev',
'3d'])`` twice: the first run includes numba's JIT compilation, the second is
warm.  Prints markdown tables (sizes, timings, machine, where the time goes).

Usage::

    python tools/benchmark_kitti_eval.py [--frames 3769] [--seed 0]
"""
import argparse
import os
import platform
import subprocess
import sys
import time
from collections import defaultdict

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

P2 = np.array([[721.5377, 0., 609.5593, 44.85728],
               [0., 721.5377, 172.854, 0.2163791], [0., 0., 1., 0.002745884]])
IMG_W, IMG_H = 1242, 375
CLASSES = ['Car', 'Pedestrian', 'Cyclist']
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
    pts = np.stack([x, y, z, np.ones_like(x)], -1) @ P2.T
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
        d_rot = (d_rot + np.pi) % (2 * np.pi) - np.pi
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


def cpu_model():
    try:
        out = subprocess.run(['lscpu'], capture_output=True, text=True).stdout
        for line in out.splitlines():
            if line.startswith('Model name:'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--frames', type=int, default=3769)
    parser.add_argument('--gt-per-frame', type=float, default=4.0)
    parser.add_argument('--max-dets', type=int, default=50)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument(
        '--keep-cuda',
        action='store_true',
        help='keep the CUDA kernel where numba has a GPU (default: force the '
        'CPU port)')
    parser.add_argument(
        '--no-profile',
        action='store_true',
        help='do not wrap eval.py functions with timers')
    args = parser.parse_args()

    import numba
    import torch

    import mmdet3d
    from projects.MonoDGP.monodgp.evaluation import (ROTATE_IOU_MODULE,
                                                     cpu_rotate_iou_installed,
                                                     install_cpu_rotate_iou)
    install_cpu_rotate_iou(force=not args.keep_cuda)
    backend = ('CPU port (numba njit, prange)'
               if cpu_rotate_iou_installed() else 'mmdet3d CUDA kernel')
    from mmdet3d.evaluation.functional import kitti_eval
    from mmdet3d.evaluation.functional.kitti_utils import eval as kitti_mod

    t0 = time.perf_counter()
    gt_annos, dt_annos = synthesize(args.frames, args.gt_per_frame,
                                    args.max_dets, args.seed)
    t_synth = time.perf_counter() - t0
    num_gt = sum(int(np.isin(a['name'], CLASSES).sum()) for a in gt_annos)
    num_dc = sum(int((a['name'] == 'DontCare').sum()) for a in gt_annos)
    num_dt = sum(len(a['name']) for a in dt_annos)
    per_class = {
        c: sum(int((a['name'] == c).sum()) for a in gt_annos)
        for c in CLASSES
    }

    timer = StageTimer()
    if not args.no_profile:
        metric_name = {0: 'bbox', 1: 'bev', 2: '3d'}
        timer.wrap(kitti_mod, 'calculate_iou_partly', lambda a, k:
                   (f'iou/{metric_name[a[2]]}', 1))
        timer.wrap(kitti_mod, 'eval_class', lambda a, k:
                   (f'eval_class/{metric_name[a[4]]}', 1))
        timer.wrap(
            kitti_mod, 'd3_box_overlap_kernel', lambda a, k:
            ('d3_height_kernel', a[0].shape[0] * a[1].shape[0]))
        timer.wrap(sys.modules[ROTATE_IOU_MODULE], 'rotate_iou_gpu_eval',
                   lambda a, k: ('rotate_iou', a[0].shape[0] * a[1].shape[0]))

    runs, cpu_runs, ret = [], [], None
    for _ in range(2):
        timer.reset()
        start, cpu_start = time.perf_counter(), time.process_time()
        _, ret = kitti_eval(
            gt_annos, dt_annos, CLASSES, eval_types=['bbox', 'bev', '3d'])
        runs.append(time.perf_counter() - start)
        cpu_runs.append(time.process_time() - cpu_start)
    stages = dict(timer.seconds), dict(timer.counts)
    timer.restore()

    print('\n## KITTI evaluation benchmark (CPU path)\n')
    print('| item | value |\n|---|---|')
    rows = [
        ('frames', f'{args.frames}'),
        ('GT objects (Car / Ped / Cyc)', f'{num_gt} ({per_class["Car"]} / '
         f'{per_class["Pedestrian"]} / {per_class["Cyclist"]})'),
        ('DontCare regions', f'{num_dc}'),
        ('detections', f'{num_dt} ({num_dt / args.frames:.1f} per frame, '
         f'max {args.max_dets})'),
        ('eval types', "bbox, bev, 3d (+ aos, computed by kitti_eval)"),
        ('rotated IoU backend', backend),
        ('1st run, incl. numba JIT [s]', f'{runs[0]:.1f}'),
        ('2nd run, warm [s]', f'{runs[1]:.1f}'),
        ('process CPU time, 1st / 2nd run [s]',
         f'{cpu_runs[0]:.1f} / {cpu_runs[1]:.1f} (all threads)'),
        ('load average at the end', ' / '.join(f'{x:.1f}'
                                               for x in os.getloadavg())),
        ('CPU', f'{cpu_model()} ({os.cpu_count()} logical CPUs, numba '
         f'{numba.config.NUMBA_NUM_THREADS} threads)'),
        ('versions', f'python {platform.python_version()}, torch '
         f'{torch.__version__}, numba {numba.__version__}, numpy '
         f'{np.__version__}, mmdet3d {mmdet3d.__version__}'),
        ('synthesis [s]', f'{t_synth:.1f}'),
    ]
    for key, value in rows:
        print(f'| {key} | {value} |')

    if not args.no_profile:
        seconds, counts = stages
        print('\n### Where the warm run spends its time\n')
        print('| stage | seconds | note |\n|---|---|---|')
        for metric in ('bbox', 'bev', '3d'):
            iou = seconds.get(f'iou/{metric}', 0.0)
            total = seconds.get(f'eval_class/{metric}', 0.0)
            print(f'| {metric}: calculate_iou_partly | {iou:.2f} | '
                  f'{counts.get(f"iou/{metric}", 0)} call(s) |')
            print(f'| {metric}: statistics (compute_statistics_jit, '
                  f'fused_compute_statistics, ...) | {total - iou:.2f} | |')
        pairs = counts.get('rotate_iou', 0)
        print(f'| rotate_iou (bev + 3d, inside calculate_iou_partly) | '
              f'{seconds.get("rotate_iou", 0.0):.2f} | {pairs:,} box pairs, '
              f'{pairs / max(seconds.get("rotate_iou", 1e-9), 1e-9) / 1e6:.1f}'
              ' M pairs/s |')
        print(f'| d3_box_overlap_kernel (height, parallel) | '
              f'{seconds.get("d3_height_kernel", 0.0):.2f} | |')
        other = runs[1] - sum(
            seconds.get(f'eval_class/{m}', 0.0) for m in ('bbox', 'bev', '3d'))
        print(f'| rest of kitti_eval (aos, result string) | {other:.2f} | |')

    print('\n### Sanity: a few APs of the synthetic detections\n')
    print('| key | AP |\n|---|---|')
    for key in ('Car_3D_AP40_moderate_strict', 'Car_BEV_AP40_moderate_strict',
                'Car_2D_AP40_moderate_strict', 'Overall_3D_AP40_moderate'):
        print(f'| {key} | {ret["KITTI/" + key]:.2f} |')


if __name__ == '__main__':
    main()
