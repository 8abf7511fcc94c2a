# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The base class of the plugin's errors about bad user input.

Every error that means "this file / sample / field given by the user is
wrong" (a calib that cannot be a camera, a checkpoint that is not this
model's, an image that cannot be decoded, ...) derives from
:class:`InputError` and from the builtin it refines (``ValueError``,
``OSError``, ``RuntimeError``), and names what is wrong in its message.
The tools print such an error as one line and exit with status 2
(:func:`projects.MonoDGP.monodgp.apis.run_tool`).
"""

__all__ = ['InputError']


class InputError(Exception):
    """Bad user input; the message names the file, sample or field."""
