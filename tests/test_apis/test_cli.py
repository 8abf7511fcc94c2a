# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The tools' error line (``apis/cli.py``): an error raised in a data worker
keeps its own message."""
from projects.MonoDGP.monodgp.apis.cli import error_line


def test_worker_errors_keep_their_own_message():
    wrapped = OSError('Caught ImageLoadError in DataLoader worker process 0.\n'
                      'Original Traceback (most recent call last):\n'
                      '  File "x.py", line 1, in f\n'
                      "ImageLoadError: Cannot load image 'a.png' of sample 3")
    assert error_line(wrapped) == \
        "ImageLoadError: Cannot load image 'a.png' of sample 3"
