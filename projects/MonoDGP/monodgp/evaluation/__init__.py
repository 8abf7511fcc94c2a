# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Evaluation: a CPU path for mmdet3d's KITTI BEV/3D overlaps, a
KittiMetric with the official MonoDGP protocol (its result files) or
mmdet3d's, and a CPU Waymo metric that reproduces the official op."""
from .kitti_metric import MonoDGPKittiMetric, kitti_aos
from .kitti_results import (KITTI_LINE, MMDET3D_PROTOCOL, OFFICIAL_PROTOCOL,
                            PROTOCOLS, format_kitti_lines, kitti_result_lines,
                            result_protocol, write_kitti_lines,
                            write_kitti_result)
from .official_results import (OFFICIAL_KITTI_LINE, official_kitti_anno,
                               round_as_written)
from .rotate_iou_selection import cpu_rotate_iou
from .waymo_detection_eval import WaymoDetectionEval, waymo_detection_metrics
from .waymo_mono_metric import MonoDGPWaymoMetric

__all__ = [
    'MonoDGPKittiMetric', 'write_kitti_result', 'write_kitti_lines',
    'format_kitti_lines', 'kitti_result_lines', 'result_protocol',
    'kitti_aos', 'KITTI_LINE', 'PROTOCOLS', 'OFFICIAL_PROTOCOL',
    'MMDET3D_PROTOCOL', 'OFFICIAL_KITTI_LINE',
    'official_kitti_anno', 'round_as_written', 'cpu_rotate_iou',
    'MonoDGPWaymoMetric', 'WaymoDetectionEval', 'waymo_detection_metrics'
]
