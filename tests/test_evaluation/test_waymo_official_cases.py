# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The probe cases recorded for the official op
(``evaluation/waymo_official_cases.py``): the builders still make the
recorded inputs, each probe sits where float64 / scipy would decide
differently."""
import numpy as np

from projects.MonoDGP.monodgp.evaluation.waymo_box_iou import paired_iou_3d
from projects.MonoDGP.monodgp.evaluation.waymo_hungarian import \
    quantized_iou_weights
from waymo_official_cases import \
    official_cases

from waymo_utils import CASES

__all__ = []


def test_recorded_inputs_are_current():
    """The probe builders still make the recorded inputs."""
    for name, (preds, gts, thrs) in official_cases().items():
        rec_preds, rec_gts, rec_thrs, _ = CASES[name]
        assert rec_thrs == thrs
        for frames, recorded in ((preds, rec_preds), (gts, rec_gts)):
            assert len(frames) == len(recorded)
            for frame, rec in zip(frames, recorded):
                for key, value in rec.items():
                    np.testing.assert_array_equal(
                        np.asarray(frame[key], value.dtype).astype(
                            np.float32 if key in ('box', 'score') else
                            np.int64), value, err_msg=f'{name} {key}')


def test_probes_sit_on_the_edges():
    """Each probe is where float64 / scipy would decide differently."""
    f32 = np.float32
    preds, gts, _, _ = CASES['score_cutoff_float32']
    score = preds[0]['score'][0]
    assert score < 0.29 and f32(score) >= f32(0.29)  # float64 drops it
    preds, gts, thrs, _ = CASES['iou_threshold_float32']
    iou = paired_iou_3d(preds[0]['box'], gts[0]['box'])
    for value, wtype in zip(iou, preds[0]['type']):
        thr = thrs[int(wtype)]
        assert value < thr and f32(value) >= f32(thr)
    preds, gts, _, _ = CASES['matcher_ties']
    iou = paired_iou_3d(preds[0]['box'], np.repeat(gts[0]['box'], 2, 0))
    weight = quantized_iou_weights(iou)
    assert iou[0] < iou[1] and weight[0] == weight[1]
