# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The default suite's check that the plugin computes what the official
code computes: the committed golden file ``tests/data/official_golden.pth``
(``official/record_golden.py`` recorded it from the unmodified official
code: its model with :data:`SMALL_OPTIONS`, the fixed weights of
``official/fixed_weights.py``, KITTI frame 000007 resized) against the
plugin's ``monodgp_kitti.py`` with the same reductions and the same
weights converted by the checkpoint converter, no official code needed.

Compared: every eval-mode output of both decoders' layers, the depth map
and the region probabilities; the 35 weighted loss terms of a training
step and every layer's matches; the gradients of ten tensors from the
head to the backbone. The depth-map term is the one the official code
computes for its own input size only (its target map is painted at a
hard-coded 80 x 24); the slow tier compares it at 1280 x 384, and it is
left out here (of the gradients too). A plugin module whose forward is off
by 1e-3 relative fails the comparison (the last test checks that for the
main modules).
"""
import os.path as osp

import pytest
import torch

from model_utils import DATA, KITTI_CONFIG
from official_utils import (no_dropout, plugin_key, plugin_loss_name,
                            plugin_samples, same_matches, to_plugin)
from parity.official.fixed_weights import fixed_tensor, normalise
from projects.MonoDGP.benchmarks.official_outputs import (max_abs_diff,
                                                          output_pairs)
from projects.MonoDGP.monodgp.apis.config import load_config
from projects.MonoDGP.monodgp.official_checkpoint import convert_state_dict

GOLDEN = osp.join(DATA, 'official_golden.pth')
#: The plugin names of the official terms bound to the official input size.
SIZE_BOUND = {'loss_depth_map'}
#: The reductions of ``record_golden.SMALL`` in the plugin's config.
SMALL_OPTIONS = {
    'model.num_queries': 5, 'model.num_groups': 2,
    'model.encoder.num_layers': 1,
    'model.encoder.layer_cfg.self_attn_cfg.num_points': 2,
    'model.decoder.layer_cfg.cross_attn_cfg.num_points': 2,
    'model.decoder_3d.layer_cfg.cross_attn_cfg.num_points': 2,
    'model.backbone.init_cfg': None
}
#: Largest difference, relative to the largest reference value of the
#: tensor, of outputs and loss terms and of gradients (summed over more
#: terms): room for the two torch builds' other summation order, well below
#: what a module off by 1e-3 makes (the last test).
OUTPUT_RTOL = 3e-5
GRAD_RTOL = 1e-4


@pytest.fixture(scope='module')
def golden():
    return torch.load(GOLDEN, map_location='cpu', weights_only=True)


def official_state(golden) -> dict:
    """The official state dict, filled as the recorder filled it."""
    values = dict(golden['kept'])
    for name, shape, kind, source in golden['spec']:
        if kind != 'keep':
            values[name] = fixed_tensor(source, tuple(shape), kind)
    return values


def build_model(golden):
    from mmdet3d.registry import MODELS
    cfg = load_config(KITTI_CONFIG, SMALL_OPTIONS)
    model = MODELS.build(cfg.model)
    reference = model.state_dict()
    official = official_state(golden)
    model.load_state_dict(convert_state_dict(official, reference))
    no_dropout(model)
    return model, official


def run_plugin(golden, perturbed: str = None):
    """Eval outputs, then one training step's losses, matches and
    gradients of the plugin model (the forward of module ``perturbed``
    scaled by 1 + 1e-3)."""
    from projects.MonoDGP.benchmarks.official_outputs import \
        make_data_samples
    model, official = build_model(golden)
    if perturbed is not None:
        model.get_submodule(perturbed).register_forward_hook(
            lambda mod, args, out: _scaled(out))
    inputs = golden['inputs']
    img = normalise(inputs['rgb'].numpy())
    input_hw = tuple(img.shape[-2:])
    eval_inputs = dict(img=img, calib=inputs['calib'],
                       img_sizes=inputs['img_sizes'])
    samples = make_data_samples(eval_inputs)
    model.eval()
    with torch.no_grad():
        head_out = model._forward({'imgs': img}, samples)
        trans_out = model.forward_transformer(model.extract_feat(img),
                                              samples)
    model.train()
    matches = []
    head = model.bbox_head

    def assign(layers, targets, num_groups):
        found = type(head).assign(head, layers, targets, num_groups)
        matches.extend(found)
        return found

    head.assign = assign
    train_samples = plugin_samples(inputs['objects'], inputs['calib'][0],
                                   input_hw, input_hw)
    losses = model.loss({'imgs': img}, train_samples)
    skipped = {plugin_loss_name(k) for k in golden['size_bound_terms']}
    sum(v for k, v in losses.items() if k not in skipped).backward()
    del head.assign
    grads = {n: p.grad for n, p in model.named_parameters()
             if p.grad is not None}
    return dict(model=model, official=official, head_out=head_out,
                trans_out=trans_out, losses=losses, matches=matches,
                grads=grads)


@pytest.fixture(scope='module')
def plugin(golden):
    return run_plugin(golden)


def output_errors(golden, plugin) -> dict:
    """Per official output, max |diff| / max |ref|."""
    errors = {}
    for name, ref, got in output_pairs(golden['outputs'], plugin['head_out'],
                                       plugin['trans_out']):
        scale = max(float(ref.abs().max()), 1e-12)
        errors[name] = max_abs_diff(got.float(), ref.float()) / scale
    return errors


def loss_errors(golden, plugin) -> dict:
    """Per loss term but the size-bound ones, the relative difference."""
    official = {plugin_loss_name(k): float(v)
                for k, v in golden['losses'].items()
                if k not in golden['size_bound_terms']}
    mine = {k: float(v.detach()) for k, v in plugin['losses'].items()
            if k in official or k not in SIZE_BOUND}
    assert set(official) == set(mine)
    return {k: abs(mine[k] - v) / max(abs(v), 1e-12)
            for k, v in official.items()}


def grad_errors(golden, plugin) -> dict:
    converted = to_plugin(golden['grads'], plugin['official'],
                          plugin['model'].state_dict())
    errors = {}
    for key in golden['grads']:
        target = plugin_key(key)
        ref, got = converted[target], plugin['grads'][target]
        errors[key] = float((got - ref).abs().max() / ref.abs().max())
    return errors


def test_every_official_output(golden, plugin):
    errors = output_errors(golden, plugin)
    # the last layer's five outputs, the depth map, 4 region levels, the 2
    # aux (3D) and 3 inter (2D) layers
    assert len(errors) == 6 + 4 + 10 + 6, sorted(errors)
    worst = max(errors, key=errors.get)
    assert errors[worst] < OUTPUT_RTOL, (worst, errors[worst])


def test_every_loss_term_and_match(golden, plugin):
    assert len(plugin['losses']) == len(golden['losses']) == 35
    errors = loss_errors(golden, plugin)
    assert len(errors) == 34
    worst = max(errors, key=errors.get)
    assert errors[worst] < OUTPUT_RTOL, (worst, errors[worst])
    counts = [len(o['label']) for o in golden['inputs']['objects']]
    assert same_matches(golden['matches'], plugin['matches'], counts)


def test_gradients_from_head_to_backbone(golden, plugin):
    errors = grad_errors(golden, plugin)
    assert len(errors) == 10
    worst = max(errors, key=errors.get)
    assert errors[worst] < GRAD_RTOL, (worst, errors[worst])


#: Modules whose forward the last test puts off by 1e-3 relative.
PERTURBED = ('backbone', 'neck', 'region_seg_head', 'encoder',
             'depth_predictor', 'decoder', 'decoder_3d',
             'bbox_head.cls_branches.2', 'bbox_head.size_branches.1',
             'bbox_head.depth_branches.0')


def _scaled(out):
    if torch.is_tensor(out):
        return out * (1 + 1e-3) if out.is_floating_point() else out
    if isinstance(out, dict):
        return {k: _scaled(v) for k, v in out.items()}
    if isinstance(out, (list, tuple)):
        return type(out)(_scaled(v) for v in out)
    return out


@pytest.mark.parametrize('module', PERTURBED)
def test_a_module_off_by_1e_3_fails(golden, module):
    """The comparison sees a forward that is off by 1e-3 relative."""
    result = run_plugin(golden, perturbed=module)
    worst = max([max(output_errors(golden, result).values()) / OUTPUT_RTOL,
                 max(loss_errors(golden, result).values()) / OUTPUT_RTOL,
                 max(grad_errors(golden, result).values()) / GRAD_RTOL])
    assert worst > 1, f'{module} off by 1e-3 is not seen ({worst:.2f})'
