# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""KittiMetric with two scoring protocols and two fixes of mmdet3d 1.4's.

Protocols (``MonoDGPKittiMetric(protocol=...)``):

- ``'official'`` (default): what the official MonoDGP tester writes and
  its ``kitti_eval_python`` scores (:mod:`.official_results`): the
  network's own 2D box (not clipped) for the 2D AP and for KITTI's
  minimum-height rule, every detection kept, the network's predicted
  alpha, every value rounded to the 2 decimals of the official result
  files; the submission files are the official result files.
- ``'mmdet3d'``: mmdet3d's ``KittiMetric`` conversion (``bbox2result_kitti``):
  the 2D box of each detection replaced by its projected 3D box clipped to
  the image, detections whose projected box misses the image dropped,
  ``alpha = ry - atan2(x, z)``. mmdet3d's own monocular models (SMOKE, PGD,
  MonoFlex) have no 2D head and are scored this way; a table that puts
  MonoDGP beside them says which protocol each row used.

Fixes, under both protocols:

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
from typing import Dict, List, Optional, Sequence, Tuple

import mmengine
import numpy as np
from mmdet3d.evaluation.functional import do_eval
from mmdet3d.evaluation.metrics import KittiMetric
from mmdet3d.registry import METRICS

from ..kitti_io import EVAL_CLASSES
from .kitti_results import (KITTI_LINE, OFFICIAL_PROTOCOL, PROTOCOLS,
                            write_kitti_result)
from .official_results import OFFICIAL_KITTI_LINE, official_kitti_anno
from .rotate_iou_selection import cpu_rotate_iou

__all__ = ['MonoDGPKittiMetric', 'kitti_aos']

#: Result entries of ``process``: 3D detections and 2D detections.
ENTRY_3D, ENTRY_2D = 'pred_instances_3d', 'pred_instances'
#: KITTI's 2D IoU threshold per class, which AOS is computed at.
KITTI_2D_MIN_IOU = dict(Car=0.7, Pedestrian=0.5, Cyclist=0.5)
#: Evaluation types of ``do_eval`` that give AOS.
AOS_EVAL_TYPES = ('bbox', 'aos')
#: Rows of ``do_eval``'s ``min_overlaps``: 2D, BEV, 3D.
MIN_OVERLAP_ROWS = 3
#: Difficulty names, in KITTI's order.
DIFFICULTIES = ('easy', 'moderate', 'hard')
#: Decimals of the AP values in the metric dict (mmdet3d's).
AP_DECIMALS = 4


@METRICS.register_module()
class MonoDGPKittiMetric(KittiMetric):
    """``KittiMetric`` with the official MonoDGP protocol or mmdet3d's.

    Both protocols evaluate with mmdet3d's ``kitti_eval`` (a port of the
    python KITTI evaluation that the official code uses) and return its
    keys, ``{entry}/KITTI/{class}_{2D|BEV|3D}_AP{11|40}_{difficulty}_
    {strict|loose}``:

    - ``pred_instances_3d``: under ``'official'`` the 2D AP is that of the
      network's 2D boxes, the official tester's 2D AP; the entry also gets
      ``{class}_AOS_AP{11|40}_{difficulty}_strict`` (AOS at the 2D IoU
      threshold, which is the same in the strict and loose settings),
      which the official evaluation reports and mmdet3d's only prints.
      Under ``'mmdet3d'`` the 2D AP is that of the projected 3D boxes.
    - ``pred_instances``: the network's 2D boxes under both protocols,
      neither rounded nor with KITTI's alpha (mmdet3d's 2D entry).

    Args:
        protocol (str): ``'official'`` or ``'mmdet3d'`` (module
            docstring). Defaults to ``'official'``.
        **kwargs: ``KittiMetric``'s arguments.
    """

    def __init__(self,
                 *args,
                 protocol: str = OFFICIAL_PROTOCOL,
                 **kwargs) -> None:
        if protocol not in PROTOCOLS:
            raise ValueError(f'protocol must be one of {PROTOCOLS}, got '
                             f'{protocol!r}')
        super().__init__(*args, **kwargs)
        self.protocol = protocol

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
        result_dict = {}
        for name in (ENTRY_3D, ENTRY_2D):
            outputs = [result[name] for result in results]
            if not any(len(output.keys()) for output in outputs):
                continue
            pkl_path = osp.join(pklfile_prefix, name) + '.pkl'
            sub_dir = None if submission_prefix is None else osp.join(
                submission_prefix, name)
            if name == ENTRY_2D:
                result_dict[name] = self.bbox2result_kitti2d(
                    outputs, sample_idx_list, classes, pkl_path, sub_dir)
            elif self.protocol == OFFICIAL_PROTOCOL:
                result_dict[name] = self.official_results(
                    outputs, [result[ENTRY_2D] for result in results],
                    sample_idx_list, classes, pkl_path, sub_dir)
            else:
                result_dict[name] = self.bbox2result_kitti(
                    outputs, sample_idx_list, classes, pkl_path, sub_dir)
        return result_dict, tmp_dir

    def _frame_id(self, position: int) -> int:
        """KITTI frame id of the frame at dataset position ``position``."""
        return int(np.asarray(self.data_infos[position]['sample_idx']))

    def _write_submission(self, submission_prefix: str, annos: List[dict],
                          sample_idx_list: List[int], line: str) -> None:
        """One ``{frame_id:06d}.txt`` per frame (empty: no detection)."""
        os.makedirs(submission_prefix, exist_ok=True)
        for anno, position in zip(annos, sample_idx_list):
            write_kitti_result(
                osp.join(submission_prefix,
                         f'{self._frame_id(position):06d}.txt'), anno, line)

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
            self._write_submission(submission_prefix, annos, sample_idx_list,
                                   KITTI_LINE)
        return annos

    def official_results(self,
                         outputs_3d: List[dict],
                         outputs_2d: List[dict],
                         sample_idx_list: List[int],
                         class_names: Sequence[str],
                         pklfile_prefix: Optional[str] = None,
                         submission_prefix: Optional[str] = None
                         ) -> List[dict]:
        """The official result files' detections, one KITTI anno a frame.

        Args:
            outputs_3d (list[dict]): ``pred_instances_3d`` of every frame
                (``bboxes_3d``, ``scores_3d``, ``labels_3d``, ``alphas``).
            outputs_2d (list[dict]): ``pred_instances`` of every frame (the
                same detections' 2D ``bboxes``).
            sample_idx_list (list[int]): Dataset positions of the frames.
            class_names (Sequence[str]): Names of the label indices.
            pklfile_prefix (str, optional): Pkl file of the annos.
            submission_prefix (str, optional): Folder of the official
                result files, ``{frame_id:06d}.txt``.

        Returns:
            list[dict]: KITTI annos (:func:`official_kitti_anno`) with
            ``sample_idx``.
        """
        assert len(outputs_3d) == len(self.data_infos), \
            'invalid list length of network outputs'
        annos = []
        for pred_3d, pred_2d, position in zip(outputs_3d, outputs_2d,
                                              sample_idx_list):
            anno = official_kitti_anno(pred_3d, pred_2d, class_names)
            anno['sample_idx'] = np.full(
                len(anno['score']), position, dtype=np.int64)
            annos.append(anno)
        if pklfile_prefix is not None:
            mmengine.dump(annos, pklfile_prefix)
        if submission_prefix is not None:
            self._write_submission(submission_prefix, annos, sample_idx_list,
                                   OFFICIAL_KITTI_LINE)
        return annos

    def kitti_evaluate(self,
                       results_dict: dict,
                       gt_annos: List[dict],
                       metric: Optional[str] = None,
                       classes: Optional[List[str]] = None,
                       logger=None) -> Dict[str, float]:
        """mmdet3d's evaluation, plus AOS of the 3D entry under the
        official protocol; the BEV / 3D overlaps run on the CPU where numba
        sees no CUDA device (:func:`cpu_rotate_iou`, this call only)."""
        with cpu_rotate_iou():
            ap_dict = super().kitti_evaluate(results_dict, gt_annos, metric,
                                             classes, logger)
            if self.protocol == OFFICIAL_PROTOCOL and \
                    ENTRY_3D in results_dict:
                for key, ap in kitti_aos(gt_annos, results_dict[ENTRY_3D],
                                         classes).items():
                    ap_dict[f'{ENTRY_3D}/{key}'] = ap
        return ap_dict


def kitti_aos(gt_annos: List[dict], dt_annos: List[dict],
              classes: Sequence[str]) -> Dict[str, float]:
    """KITTI's average orientation similarity (mmdet3d's ``do_eval``).

    Args:
        gt_annos (list[dict]): Ground-truth KITTI annos of every frame.
        dt_annos (list[dict]): Detection KITTI annos of the same frames.
        classes (Sequence[str]): Classes to evaluate; those KITTI's
            evaluation has no index for are skipped.

    Returns:
        dict: ``KITTI/{class}_AOS_AP{11|40}_{difficulty}_strict``.
    """
    names = [name for name in classes if name in EVAL_CLASSES]
    if not names:
        return {}
    # (overlap settings, 2D / BEV / 3D, classes); AOS reads the 2D row
    min_overlaps = np.tile(
        np.array([KITTI_2D_MIN_IOU[name] for name in names]),
        (1, MIN_OVERLAP_ROWS, 1))
    out = do_eval(gt_annos, dt_annos,
                  [EVAL_CLASSES.index(name) for name in names],
                  min_overlaps, eval_types=list(AOS_EVAL_TYPES))
    aos = dict(AP11=out[3], AP40=out[7])  # (classes, difficulties, 1)
    return {
        f'KITTI/{name}_AOS_{ap}_{difficulty}_strict':
        float(f'{values[j, d, 0]:.{AP_DECIMALS}f}')
        for ap, values in aos.items() for j, name in enumerate(names)
        for d, difficulty in enumerate(DIFFICULTIES)
    }
