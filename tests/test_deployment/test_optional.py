# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The optional deployment packages (``deployment/optional.py``): a missing
one is named with ``requirements/deploy.txt``."""
import pytest

from deployment_utils import CONFIG, INPUT_SHAPE, model_options
from projects.MonoDGP.monodgp.apis import init_model
from projects.MonoDGP.monodgp.deployment import (BackendUnavailableError,
                                                 export_onnx, open_session)


def test_missing_packages_are_named(monkeypatch, tmp_path):
    from projects.MonoDGP.monodgp.deployment import optional, runtimes
    model = init_model(CONFIG, None, cfg_options=model_options())
    for module in (optional, runtimes):
        monkeypatch.setattr(module, 'package_available', lambda name: False)
    with pytest.raises(BackendUnavailableError, match='deploy.txt'):
        open_session('onnxruntime', str(tmp_path / 'x.onnx'))
    with pytest.raises(BackendUnavailableError, match='onnx package'):
        export_onnx(model, str(tmp_path / 'x.onnx'), INPUT_SHAPE)
