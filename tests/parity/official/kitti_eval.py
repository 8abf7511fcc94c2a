# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Official side of the evaluation parity test: the official writer and
the official KITTI evaluation of given detections.

    kitti_eval.py KITTI_ROOT DETECTIONS_JSON OUT_DIR

``DETECTIONS_JSON`` maps each frame id of ``ImageSets/val.txt`` to its
detections, one list ``[class id, alpha, x1, y1, x2, y2, h, w, l, x, y,
z, ry, score]`` each, class ids in the official order (``KITTI_Dataset
.class_name``): what ``decode_detections`` hands to the tester.
``Tester.save_results`` writes them to ``OUT_DIR/outputs/data``; then, as
``KITTI_Dataset.eval``, ``kitti_common.get_label_annos`` reads them and the
val labels back and ``get_official_eval_result`` evaluates each class.
The AP arrays (``get_mAP`` / ``get_mAP_R40`` of the precision curves that
``PR_detail_dict`` returns: both IoU settings, every difficulty, 2D, BEV,
3D and AOS) go to ``OUT_DIR/official_ap.json`` as ``{class: {AP11 |
AP40: {bbox | bev | 3d | aos: [difficulty][setting]}}}``.
"""
import json
import os.path as osp
import sys
import types

import official_env  # noqa: F401

import lib.datasets.kitti.kitti_eval_python.kitti_common as kitti  # noqa
from lib.datasets.kitti.kitti_dataset import KITTI_Dataset  # noqa: E402
from lib.datasets.kitti.kitti_eval_python.eval import (  # noqa: E402
    get_mAP, get_mAP_R40, get_official_eval_result)
from lib.helpers.tester_helper import Tester  # noqa: E402

#: ``test_id`` of ``KITTI_Dataset.eval``.
EVAL_CLASSES = {'Car': 0, 'Pedestrian': 1, 'Cyclist': 2}
#: ``PR_detail_dict`` entries.
KINDS = ('bbox', 'bev', '3d', 'aos')


def main(root: str, detections: str, out_dir: str) -> None:
    dataset = KITTI_Dataset('val', dict(root_dir=root))
    with open(detections) as f:
        results = {int(k): v for k, v in json.load(f).items()}
    writer = types.SimpleNamespace(
        output_dir=out_dir, dataset_type='KITTI',
        class_name=dataset.class_name)
    Tester.save_results(writer, results)
    results_dir = osp.join(out_dir, 'outputs', 'data')
    img_ids = [int(i) for i in dataset.idx_list]
    dt_annos = kitti.get_label_annos(results_dir)
    gt_annos = kitti.get_label_annos(dataset.label_dir, img_ids)
    aps = {}
    for name, class_id in EVAL_CLASSES.items():
        curves = {}
        get_official_eval_result(gt_annos, dt_annos, class_id,
                                 PR_detail_dict=curves)
        aps[name] = {
            ap: {kind: ap_of(curves[kind])[0].tolist()
                 for kind in KINDS}
            for ap, ap_of in (('AP11', get_mAP), ('AP40', get_mAP_R40))
        }
    with open(osp.join(out_dir, 'official_ap.json'), 'w') as f:
        json.dump(aps, f)


if __name__ == '__main__':
    main(*sys.argv[1:4])
