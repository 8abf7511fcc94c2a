# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Evaluation helpers: a CPU path for mmdet3d's KITTI BEV/3D overlaps."""
from .rotate_iou_cpu import (ROTATE_IOU_MODULE, cpu_rotate_iou_installed,
                             install_cpu_rotate_iou, rotate_iou_cpu_eval,
                             uninstall_cpu_rotate_iou)

__all__ = [
    'ROTATE_IOU_MODULE', 'rotate_iou_cpu_eval', 'install_cpu_rotate_iou',
    'uninstall_cpu_rotate_iou', 'cpu_rotate_iou_installed'
]
