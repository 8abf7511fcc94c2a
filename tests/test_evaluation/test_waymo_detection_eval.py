# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The CPU Waymo protocol (``evaluation/waymo_detection_eval.py``) against
the official op's recorded outputs
(``tests/data/waymo/official_op_cases.*``, written by
``tests/waymo_official_cases.py``, read by ``waymo_utils``)."""
import numpy as np
import pytest

from projects.MonoDGP.monodgp.evaluation import waymo_detection_eval as wde

from waymo_utils import CASES, max_diff

__all__ = []


@pytest.mark.parametrize('case', sorted(CASES))
def test_recorded_official_outputs(case):
    """Every AP / APH equals the official op's recorded output."""
    preds, gts, thrs, official = CASES[case]
    ours = wde.waymo_detection_metrics(preds, gts, thrs)
    worst = max(ours, key=lambda k: abs(ours[k] - official[k]))
    assert max_diff(ours, official) == 0, (worst, ours[worst],
                                           official[worst])


def test_mean_average_precision_in_float32():
    """Perfect curve -> 1 + one float32 ulp, as the op's output."""
    ap = wde.mean_average_precision([1.0, 1.0], [1.0, 0.5])
    assert ap == float(np.float32(1.0) + np.spacing(np.float32(1.0)))
    assert wde.mean_average_precision([], []) == 0.0
