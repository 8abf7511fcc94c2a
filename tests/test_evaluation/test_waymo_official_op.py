# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The official Waymo op run from a venv holding ``waymo-open-dataset``
(``evaluation/waymo_official_op.py``; ``WAYMO_VENV_PYTHON``, or ``wod-venv``
beside the checkout, else skipped): the recorded outputs, and ours."""
import pytest

from projects.MonoDGP.monodgp.evaluation import waymo_detection_eval as wde
from projects.MonoDGP.monodgp.evaluation.waymo_official_op import \
    official_waymo_metrics

from model_utils import official_waymo_python
from waymo_utils import CASES, max_diff

__all__ = []


@pytest.mark.skipif(official_waymo_python() is None,
                    reason='no venv with waymo-open-dataset')
@pytest.mark.parametrize('case', sorted(CASES))
def test_live_official_op(case):
    """The op itself gives the recorded outputs and ours."""
    preds, gts, thrs, recorded = CASES[case]
    official = official_waymo_metrics(preds, gts, thrs,
                                      official_waymo_python())
    assert max_diff(official, recorded) == 0
    assert max_diff(wde.waymo_detection_metrics(preds, gts, thrs),
                    official) == 0
