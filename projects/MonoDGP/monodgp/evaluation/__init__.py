# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Evaluation: a CPU path for mmdet3d's KITTI BEV/3D overlaps, a
KittiMetric that names submission files by frame id and a CPU Waymo
metric that reproduces the official op."""
from .kitti_metric import MonoDGPKittiMetric, write_kitti_result
from .rotate_iou_cpu import (ROTATE_IOU_MODULE, cpu_rotate_iou_installed,
                             install_cpu_rotate_iou, rotate_iou_cpu_eval,
                             uninstall_cpu_rotate_iou)
from .waymo_detection_eval import WaymoDetectionEval, waymo_detection_metrics
from .waymo_mono_metric import WaymoMonoMetric

__all__ = [
    'MonoDGPKittiMetric', 'write_kitti_result', 'ROTATE_IOU_MODULE',
    'rotate_iou_cpu_eval', 'install_cpu_rotate_iou',
    'uninstall_cpu_rotate_iou', 'cpu_rotate_iou_installed',
    'WaymoMonoMetric', 'WaymoDetectionEval', 'waymo_detection_metrics'
]
