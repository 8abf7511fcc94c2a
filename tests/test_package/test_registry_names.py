# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Every name the plugin adds to mmdet3d's global registries carries the
``MonoDGP`` prefix, so that another project's component cannot take it,
except the design card's names (README, Layout)."""
import inspect

import mmdet3d.registry as registries
from mmengine.registry import Registry

import projects.MonoDGP.monodgp  # noqa: F401  (registers the components)

#: Unprefixed on purpose: the names of the paper's design card.
DESIGN_CARD_NAMES = {
    'RegionSegmentationHead', 'RegionDiceLoss', 'GeometryErrorCoder',
    'Mixup3D'
}


def plugin_entries():
    """(registry, name) of every entry whose class the plugin defines."""
    for _, registry in inspect.getmembers(registries):
        if not isinstance(registry, Registry):
            continue
        for name, obj in registry.module_dict.items():
            if getattr(obj, '__module__', '').startswith('projects.MonoDGP'):
                yield registry.name, name


def test_plugin_registers_only_prefixed_names():
    entries = list(plugin_entries())
    # the detector, a loss, a hook, a metric and a transform at least
    assert {'MonoDGP', 'MonoDGPLaplacianDepthLoss',
            'MonoDGPMidEpochResumeHook', 'MonoDGPKittiMetric',
            'MonoDGPAffineResize'} <= {name for _, name in entries}
    unprefixed = [(registry, name) for registry, name in entries
                  if 'MonoDGP' not in name and name not in DESIGN_CARD_NAMES]
    assert not unprefixed, unprefixed
