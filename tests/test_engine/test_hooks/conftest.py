# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Fixtures of the hook tests: the uninterrupted toy run."""
import pytest

from training_utils import TOTAL, Recorder, make_runner


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """Losses and batches of the uninterrupted run."""
    recorder = Recorder()
    make_runner(tmp_path_factory.mktemp('ref'), recorder).train()
    assert len(recorder.losses) == TOTAL
    return recorder
