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

    python tools/analysis_tools/benchmark_kitti_eval.py [--frames 3769]
        [--seed 0] [--markdown PATH]
"""
import argparse
import contextlib
import datetime
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))))

from projects.MonoDGP.benchmarks.kitti_eval import (  # noqa
    CLASSES, StageTimer, synthesize)
from projects.MonoDGP.benchmarks.machine import (  # noqa: E402
    cpu_model, add_markdown_argument, markdown_header, write_markdown)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--frames', type=int, default=3769,
                        help='frames of the synthetic evaluation (KITTI val)')
    parser.add_argument('--gt-per-frame', type=float, default=4.0,
                        help='mean ground truths per frame')
    parser.add_argument('--max-dets', type=int, default=50,
                        help='detections per frame at most')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the synthetic set')
    parser.add_argument(
        '--keep-cuda',
        action='store_true',
        help='keep the CUDA kernel where numba has a GPU (default: force the '
        'CPU port)')
    parser.add_argument(
        '--no-profile',
        action='store_true',
        help='do not wrap eval.py functions with timers')
    add_markdown_argument(parser)
    args = parser.parse_args()
    started = datetime.datetime.now(datetime.timezone.utc)
    load_before = os.getloadavg()[0]

    import numba
    import torch

    import mmdet3d
    from projects.MonoDGP.monodgp.evaluation import cpu_rotate_iou
    from projects.MonoDGP.monodgp.evaluation.rotate_iou_selection import \
        ROTATE_IOU_MODULE

    # for the rest of main (a stack nothing refers to would be collected,
    # and its generator closed, at once)
    stack = contextlib.ExitStack()
    on_cpu = stack.enter_context(cpu_rotate_iou(force=not args.keep_cuda))
    backend = ('CPU port (numba njit, prange)'
               if on_cpu else 'mmdet3d CUDA kernel')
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

    lines = []
    emit = lines.append
    emit('| item | value |\n|---|---|')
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
        emit(f'| {key} | {value} |')

    if not args.no_profile:
        seconds, counts = stages
        emit('\n**Where the warm run spends its time**\n')
        emit('| stage | seconds | note |\n|---|---|---|')
        for metric in ('bbox', 'bev', '3d'):
            iou = seconds.get(f'iou/{metric}', 0.0)
            total = seconds.get(f'eval_class/{metric}', 0.0)
            emit(f'| {metric}: calculate_iou_partly | {iou:.2f} | '
                 f'{counts.get(f"iou/{metric}", 0)} call(s) |')
            emit(f'| {metric}: statistics (compute_statistics_jit, '
                 f'fused_compute_statistics, ...) | {total - iou:.2f} | |')
        pairs = counts.get('rotate_iou', 0)
        emit(f'| rotate_iou (bev + 3d, inside calculate_iou_partly) | '
             f'{seconds.get("rotate_iou", 0.0):.2f} | {pairs:,} box pairs, '
             f'{pairs / max(seconds.get("rotate_iou", 1e-9), 1e-9) / 1e6:.1f}'
             ' M pairs/s |')
        emit(f'| d3_box_overlap_kernel (height, parallel) | '
             f'{seconds.get("d3_height_kernel", 0.0):.2f} | |')
        other = runs[1] - sum(
            seconds.get(f'eval_class/{m}', 0.0) for m in ('bbox', 'bev', '3d'))
        emit(f'| rest of kitti_eval (aos, result string) | {other:.2f} | |')

    emit('\n**Sanity: a few APs of the synthetic detections**\n')
    emit('| key | AP |\n|---|---|')
    for key in ('Car_3D_AP40_moderate_strict', 'Car_BEV_AP40_moderate_strict',
                'Car_2D_AP40_moderate_strict', 'Overall_3D_AP40_moderate'):
        emit(f'| {key} | {ret["KITTI/" + key]:.2f} |')
    stack.close()
    report = '\n'.join(lines)
    print(report)
    if args.markdown:
        write_markdown(args.markdown,
                       markdown_header('KITTI evaluation (CPU path)',
                                       started=started,
                                       load_before=load_before), report)


if __name__ == '__main__':
    main()
