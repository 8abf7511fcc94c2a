# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The official settings have one home, ``configs/_base_/monodgp_r50.py``:
every argument default of a plugin component that the base config sets
equals the config's value, so a component built from a partial config (a
user's, mmdet3d's ``init_model``, the exported graph's decoding) is still
the official one."""
import inspect

import pytest
from mmdet3d.registry import MODELS, TASK_UTILS
from mmengine.config import Config

import projects.MonoDGP.monodgp  # noqa: F401
from model_utils import REPO

BASE = f'{REPO}/projects/MonoDGP/configs/_base_/monodgp_r50.py'
#: Generic components whose defaults are not MonoDGP's (mmdet's match
#: costs all default to weight 1; the config gives each its weight).
GENERIC = {('MonoDGPBoxSidesL1Cost', 'weight'),
           ('MonoDGPCenter3DL1Cost', 'weight')}


def components(cfg, path='model'):
    """(path, config dict) of every plugin component in ``cfg``."""
    if isinstance(cfg, dict):
        component = cfg.get('type')
        if isinstance(component, str):
            for registry in (MODELS, TASK_UTILS):
                cls = registry.get(component)
                if cls is not None and cls.__module__.startswith(
                        'projects.MonoDGP'):
                    yield path, cls, cfg
                    break
        for key, value in cfg.items():
            yield from components(value, f'{path}.{key}')
    elif isinstance(cfg, (list, tuple)):
        for i, value in enumerate(cfg):
            yield from components(value, f'{path}[{i}]')


def _defaults_agree(default, value):
    """A dict default (a sub-component) agrees when every key it sets has
    the config's value (the keys it leaves to that component's own
    defaults are checked there)."""
    if isinstance(default, dict) and isinstance(value, dict):
        return all(value.get(k) == v for k, v in default.items())
    return default == value


def test_component_defaults_are_the_base_configs():
    cfg = Config.fromfile(BASE).model.to_dict()
    checked, wrong = 0, []
    for path, cls, component_cfg in components(cfg):
        params = inspect.signature(cls.__init__).parameters
        for key, value in component_cfg.items():
            param = params.get(key)
            if key == 'type' or param is None or \
                    param.default in (inspect.Parameter.empty, None) or \
                    (cls.__name__, key) in GENERIC:
                continue  # required, or an off switch (None)
            checked += 1
            if not _defaults_agree(param.default, value):
                wrong.append(f'{path}.{key}: default {param.default!r}, '
                             f'config {value!r}')
    assert not wrong, '\n'.join(wrong)
    assert checked > 30  # the walk reached the nested components


@pytest.mark.parametrize('key', ['num_classes', 'embed_dims', 'num_layers'])
def test_a_changed_default_is_found(monkeypatch, key):
    """The check fails where a default leaves the base config's value."""
    from projects.MonoDGP.monodgp import MonoDGPHead
    original = MonoDGPHead.__init__
    signature = inspect.signature(original)
    changed = signature.replace(parameters=[
        p.replace(default=p.default + 1) if p.name == key else p
        for p in signature.parameters.values()])
    monkeypatch.setattr(MonoDGPHead.__init__, '__signature__', changed,
                        raising=False)
    with pytest.raises(AssertionError, match=f'bbox_head.{key}'):
        test_component_defaults_are_the_base_configs()
    monkeypatch.undo()
    assert MonoDGPHead.__init__ is original
