# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Time :class:`MonoDGPWaymoMetric` beside the official Waymo metric op.

One run builds a synthetic set (:mod:`.waymo_synthetic`), writes it as
mmdet3d infos plus collected predictions, and times in child processes
pinned to the same CPU(s):

- the plugin: ``MonoDGPWaymoMetric.compute_metrics`` (reading the infos,
  moving boxes to the vehicle frame, the metric) in this venv;
- the official op (``py_metrics_ops.detection_metrics``) in the side venv
  of ``waymo_venv_python``, on the boxes the plugin's metric produced;

and reports per IoU threshold set the seconds, the peak resident memory
of each process and the largest |difference| between their AP / APH.
"""
import json
import os
import os.path as osp
import pickle
import resource
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional, Sequence

from projects.MonoDGP.monodgp.evaluation.waymo_mono_metric import (
    MonoDGPWaymoMetric, metric_key)
from projects.MonoDGP.monodgp.evaluation.waymo_official_op import (
    prepare_op_run, read_op_run)
from .waymo_synthetic import synthetic_waymo_frames, synthetic_waymo_infos

__all__ = ['benchmark_waymo_eval', 'time_plugin_metric']

#: Repository root (for the child's import path).
_ROOT = osp.abspath(osp.join(osp.dirname(__file__), *(['..'] * 3)))
_CHILD = ('import sys; from projects.MonoDGP.benchmarks.waymo_eval import '
          'time_plugin_metric; time_plugin_metric(*sys.argv[1:])')
_OTHER_IOU_THR = 0.5


def _peak_rss_mb() -> float:
    """Peak resident memory of this process (MB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def time_plugin_metric(ann_file: str, results_file: str, out_file: str,
                       vehicle_iou_thrs: str) -> None:
    """Child process: time ``compute_metrics``; write JSON and the boxes.

    Args:
        ann_file (str): Infos pkl.
        results_file (str): Pickled results of ``process``.
        out_file (str): JSON output; the metric's Waymo-frame ground
            truths and predictions go to ``out_file + '.pkl'``.
        vehicle_iou_thrs (str): Comma-separated vehicle thresholds.
    """
    import torch
    from mmengine.logging import MMLogger
    torch.set_num_threads(1)
    MMLogger.get_instance('waymo_eval', log_level='WARNING')
    thrs = tuple(float(t) for t in vehicle_iou_thrs.split(','))
    with open(results_file, 'rb') as f:
        results = pickle.load(f)
    metric = MonoDGPWaymoMetric(
        ann_file=ann_file, vehicle_iou_thrs=thrs, other_iou_thr=_OTHER_IOU_THR)
    metric.dataset_meta = dict(classes=['Car', 'Pedestrian', 'Cyclist'])
    rss_before = _peak_rss_mb()
    start = time.perf_counter()
    metrics = metric.compute_metrics(results)
    seconds = time.perf_counter() - start
    rss_peak = _peak_rss_mb()
    preds, gts = metric.waymo_frames(results)
    with open(out_file + '.pkl', 'wb') as f:
        pickle.dump((preds, gts), f)
    with open(out_file, 'w') as f:
        json.dump(dict(seconds=seconds, metrics=metrics,
                       rss_before_mb=rss_before, rss_peak_mb=rss_peak), f)


#: Runs the plugin's op script (argv: SCRIPT NPZ OUT) with every
#: ``detection_metrics`` call timed, TensorFlow's start-up left out, and
#: writes those seconds and the process's peak memory to ``OUT.timing``.
_TIMING_WRAPPER = r'''
import json, resource, runpy, sys, time
from waymo_open_dataset.metrics.ops import py_metrics_ops
op, seconds = py_metrics_ops.detection_metrics, []
def timed(*args, **kwargs):
    start = time.perf_counter()
    out = op(*args, **kwargs)
    seconds.append(time.perf_counter() - start)
    return out
py_metrics_ops.detection_metrics = timed
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name='__main__')
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
json.dump(dict(seconds=seconds, rss_peak_mb=peak),
          open(sys.argv[-1] + '.timing', 'w'))
'''


def _timed_official_op(preds, gts, thr_sets, python, cpus):
    """The official op's metrics per threshold set and its ``seconds`` per
    call and ``rss_peak_mb``, in a child pinned to ``cpus``."""
    with tempfile.TemporaryDirectory() as tmp:
        script, npz, out = prepare_op_run(tmp, preds, gts, thr_sets)
        wrapper = osp.join(tmp, 'timed.py')
        with open(wrapper, 'w') as f:
            f.write(_TIMING_WRAPPER)
        subprocess.run([python, wrapper, script, npz, out], check=True,
                       capture_output=True, preexec_fn=_pin(cpus))
        with open(out + '.timing') as f:
            return read_op_run(out, thr_sets), json.load(f)


def _pin(cpus: Optional[Sequence[int]]):
    """``preexec_fn`` that pins a child to ``cpus`` (None: no pinning)."""
    if cpus is None:
        return None
    return lambda: os.sched_setaffinity(0, set(cpus))


def benchmark_waymo_eval(num_frames: int = 13000,
                         boxes_per_frame: int = 10,
                         seed: int = 0,
                         vehicle_iou_thrs: Sequence[float] = (0.7, ),
                         waymo_venv_python: Optional[str] = None,
                         cpus: Optional[Sequence[int]] = None) -> Dict:
    """Time the plugin's metric and the official op on one synthetic set.

    Args:
        num_frames (int): Frames of the set. Defaults to 13000.
        boxes_per_frame (int): Mean ground truths per frame. Defaults to
            10.
        seed (int): Seed of the set. Defaults to 0.
        vehicle_iou_thrs (Sequence[float]): Vehicle thresholds (one
            evaluation each; 0.5 for pedestrians and cyclists). Defaults
            to (0.7, ).
        waymo_venv_python (str, optional): Python of the official op's
            venv; without it only the plugin is timed.
        cpus (Sequence[int], optional): CPUs to pin both children to.
            Defaults to no pinning.

    Returns:
        dict: ``num_frames``, ``num_gt``, ``num_pred``, ``plugin``
        (``seconds``, ``rss_before_mb``, ``rss_peak_mb``, ``metrics``) and,
        with the official op, ``official`` (``seconds`` per threshold set,
        ``wall_seconds`` with TensorFlow's start, ``rss_peak_mb``) and
        ``max_abs_diff`` per threshold set.
    """
    preds, gts = synthetic_waymo_frames(num_frames, boxes_per_frame, seed)
    infos, results = synthetic_waymo_infos(preds, gts)
    report = dict(num_frames=num_frames,
                  num_gt=int(sum(len(g['type']) for g in gts)),
                  num_pred=int(sum(len(p['type']) for p in preds)),
                  vehicle_iou_thrs=list(vehicle_iou_thrs))
    with tempfile.TemporaryDirectory() as tmp:
        ann_file, results_file = osp.join(tmp, 'infos.pkl'), osp.join(
            tmp, 'results.pkl')
        out_file = osp.join(tmp, 'plugin.json')
        for path, obj in ((ann_file, infos), (results_file, results)):
            with open(path, 'wb') as f:
                pickle.dump(obj, f)
        del infos, results, preds, gts
        env = dict(os.environ, OMP_NUM_THREADS='1',
                   PYTHONPATH=os.pathsep.join(
                       [_ROOT, os.environ.get('PYTHONPATH', '')]))
        subprocess.run([
            sys.executable, '-c', _CHILD, ann_file, results_file, out_file,
            ','.join(str(t) for t in vehicle_iou_thrs)
        ], check=True, env=env, cwd=_ROOT, preexec_fn=_pin(cpus))
        with open(out_file) as f:
            report['plugin'] = json.load(f)
        if waymo_venv_python:
            with open(out_file + '.pkl', 'rb') as f:
                preds, gts = pickle.load(f)
            thr_sets = [{1: t, 2: _OTHER_IOU_THR, 4: _OTHER_IOU_THR}
                        for t in vehicle_iou_thrs]
            start = time.perf_counter()
            outs, timing = _timed_official_op(preds, gts, thr_sets,
                                              waymo_venv_python, cpus)
            report['official'] = dict(
                timing, wall_seconds=time.perf_counter() - start)
            report['max_abs_diff'] = [
                _max_abs_diff(report['plugin']['metrics'], out, thr)
                for out, thr in zip(outs, vehicle_iou_thrs)
            ]
    return report


def _max_abs_diff(plugin: Dict[str, float], official: Dict[str, float],
                  vehicle_thr: float) -> float:
    """Largest |plugin - official| over the official's keys."""
    return float(
        max(abs(plugin[metric_key(key, vehicle_thr, _OTHER_IOU_THR)] - value)
            for key, value in official.items()))


def format_report(report: Dict, machine: str) -> List[str]:
    """Markdown table lines of :func:`benchmark_waymo_eval`'s report.

    Args:
        report (dict): The report.
        machine (str): Machine / condition description.

    Returns:
        list[str]: Lines.
    """
    thrs = ', '.join(str(t) for t in report['vehicle_iou_thrs'])
    plugin = report['plugin']
    lines = [
        f'{report["num_frames"]:,} frames, {report["num_gt"]:,} ground '
        f'truths, {report["num_pred"]:,} predictions; vehicle IoU {thrs}; '
        f'{machine}', '',
        '| | time (s) | peak memory (MB) | max abs AP/APH diff |',
        '|---|---|---|---|',
        f'| plugin, `MonoDGPWaymoMetric.compute_metrics` | '
        f'{plugin["seconds"]:.1f} | {plugin["rss_peak_mb"]:.0f} '
        f'(of which {plugin["rss_before_mb"]:.0f} before the call) | |'
    ]
    if 'official' in report:
        official = report['official']
        lines.append(
            f'| official op (`detection_metrics`, TF 2.13, wod 1.6.7) | '
            f'{sum(official["seconds"]):.1f} | '
            f'{official["rss_peak_mb"]:.0f} | '
            f'{max(report["max_abs_diff"]):.1e} |')
        lines.append('')
        lines.append(f'plugin / official: '
                     f'{plugin["seconds"] / sum(official["seconds"]):.2f}x')
    return lines
