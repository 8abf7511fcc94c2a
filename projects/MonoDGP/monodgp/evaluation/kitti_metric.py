# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""KittiMetric with two fixes of mmdet3d 1.4's.

- Submission files are named by ``sample_idx``, which mmengine sets to the
  dataset position: right for the contiguous KITTI test split, wrong for
  any other split or subset. Here they are ``{frame_id:06d}.txt`` with the
  frame id of the info file.
- ``format_results`` decides whether to evaluate the 3D (or 2D) entry from
  the truthiness of the FIRST frame's ``InstanceData``, i.e. its length: a
  first frame without detections silently drops the whole entry from the
  evaluation. Here an entry is evaluated when any frame has its fields.
"""
import os
import os.path as osp
import tempfile
from typing import List, Optional, Tuple

import numpy as np
from mmdet3d.evaluation.metrics import KittiMetric
from mmdet3d.registry import METRICS

__all__ = ['MonoDGPKittiMetric', 'write_kitti_result']

#: KITTI result line: type, truncation, occlusion (both -1 for results),
#: alpha, 2D box, h w l, x y z (bottom centre), ry, score.
KITTI_LINE = ('{name} -1 -1 {alpha:.4f} {x1:.4f} {y1:.4f} {x2:.4f} '
              '{y2:.4f} {h:.4f} {w:.4f} {l:.4f} {x:.4f} {y:.4f} {z:.4f} '
              '{ry:.4f} {score:.4f}')


def write_kitti_result(path: str, anno: dict) -> None:
    """Write one frame's detections (a KittiMetric anno) as KITTI txt.

    Args:
        path (str): Output file; an empty file for no detections.
        anno (dict): ``name``, ``alpha``, ``bbox`` (n, 4), ``dimensions``
            (n, 3) as (l, h, w), ``location`` (n, 3), ``rotation_y``,
            ``score``.
    """
    lines = []
    for i in range(len(anno['score'])):
        x1, y1, x2, y2 = anno['bbox'][i]
        length, height, width = anno['dimensions'][i]
        x, y, z = anno['location'][i]
        lines.append(
            KITTI_LINE.format(
                name=anno['name'][i], alpha=anno['alpha'][i], x1=x1, y1=y1,
                x2=x2, y2=y2, h=height, w=width, l=length, x=x, y=y, z=z,
                ry=anno['rotation_y'][i], score=anno['score'][i]))
    with open(path, 'w') as f:
        f.write(''.join(line + '\n' for line in lines))


@METRICS.register_module()
class MonoDGPKittiMetric(KittiMetric):
    """``KittiMetric`` that evaluates every frame's predictions even when
    the first frame has none, and names submission files by frame id."""

    def format_results(self,
                       results: List[dict],
                       pklfile_prefix: Optional[str] = None,
                       submission_prefix: Optional[str] = None,
                       classes: Optional[List[str]] = None
                       ) -> Tuple[dict, Optional[tempfile.TemporaryDirectory]]:
        """Convert the results of every entry that any frame filled.

        Returns:
            tuple: ``{entry name: KITTI annos}`` and the temporary directory
            of the pkl files (None if ``pklfile_prefix`` is given).
        """
        tmp_dir = None
        if pklfile_prefix is None:
            tmp_dir = tempfile.TemporaryDirectory()
            pklfile_prefix = osp.join(tmp_dir.name, 'results')
        sample_idx_list = [result['sample_idx'] for result in results]
        converters = dict(
            pred_instances_3d=self.bbox2result_kitti,
            pred_instances=self.bbox2result_kitti2d)
        result_dict = {}
        for name, convert in converters.items():
            outputs = [result[name] for result in results]
            if not any(len(output.keys()) for output in outputs):
                continue
            result_dict[name] = convert(
                outputs, sample_idx_list, classes,
                osp.join(pklfile_prefix, name) + '.pkl',
                None if submission_prefix is None else osp.join(
                    submission_prefix, name))
        return result_dict, tmp_dir

    def bbox2result_kitti(self,
                          net_outputs: List[dict],
                          sample_idx_list: List[int],
                          class_names: List[str],
                          pklfile_prefix: Optional[str] = None,
                          submission_prefix: Optional[str] = None
                          ) -> List[dict]:
        """As mmdet3d's, but the txt files are ``{frame_id:06d}.txt``."""
        annos = super().bbox2result_kitti(net_outputs, sample_idx_list,
                                          class_names, pklfile_prefix, None)
        if submission_prefix is not None:
            os.makedirs(submission_prefix, exist_ok=True)
            for anno, position in zip(annos, sample_idx_list):
                frame_id = int(np.asarray(
                    self.data_infos[position]['sample_idx']))
                write_kitti_result(
                    osp.join(submission_prefix, f'{frame_id:06d}.txt'), anno)
        return annos
