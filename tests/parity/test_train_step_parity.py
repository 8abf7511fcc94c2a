# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""One training step, official code vs plugin, on the same batch.

The official model with seeded weight noise (a golden of
``tools/analysis_tools/compare_official_outputs.py``), converted into the
plugin model of ``monodgp_kitti.py``, dropout off on both sides, trains one
step on the same batch of three images holding 3, 1 and 0 objects (Cars, a
Pedestrian and a Cyclist: the class rows are permuted by the conversion). The
official side (``official/train_step.py``) encodes the targets as its
dataset does; the plugin gets the same objects as ``Det3DDataSample``s.
Compared: every weighted loss term of both decoders, the depth map and the
region (35), the Hungarian matching of every layer and group, the
gradients per part of the model, the parameters after one step of each
side's optimizer (official ``AdamW`` / ``MonoDGPAdamW`` with the config's
parameter groups) and which parameters get no weight decay.

    OFFICIAL_DIR=... python -m pytest -m slow tests/parity -k train_step -s

prints the measured differences (the README's Fidelity table).
"""
import math
import os.path as osp

import numpy as np
import pytest
import torch
from mmdet3d.registry import MODELS
from mmengine.config import Config
from mmengine.optim import build_optim_wrapper
from mmengine.registry import DefaultScope

from official_utils import (no_dropout, plugin_key, plugin_loss_name,
                            plugin_samples, same_matches, to_plugin)
from projects.MonoDGP.monodgp.official_checkpoint import convert_state_dict

REPO = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_kitti.py')
INPUT_H, INPUT_W = 384, 1280
ORI_H, ORI_W = 375, 1242
P2 = [[721.5377, 0.0, 609.5593, 44.85728], [0.0, 721.5377, 172.854, 0.2163791],
      [0.0, 0.0, 1.0, 0.002745884]]
#: Objects per image: unequal counts, and an image without any.
COUNTS = (3, 1, 0)
#: Plugin parameter prefix -> part of the model, for the gradients.
PARTS = ('backbone', 'neck', 'region_seg_head', 'encoder', 'depth_predictor',
         'decoder.', 'decoder_3d', 'bbox_head')
LOSS_RTOL = 2e-6  # measured 3.6e-7; sqrt(2) for 1.4142 is 9.6e-6
#: Gradients below this share of their tensor's largest are within the
#: float noise of the two sides (the gradient test: max |diff| up to 5e-4
#: of max |g|).
NOISE_SHARE = 1e-2


def make_batch(seed: int = 0) -> dict:
    """Random normalised images and objects in network-input pixels."""
    gen = np.random.default_rng(seed)
    objects = []
    for count in COUNTS:
        x1 = gen.uniform(100, 1000, count)
        y1 = gen.uniform(140, 240, count)
        w, h = gen.uniform(30, 200, count), gen.uniform(20, 110, count)
        box2d = np.stack([x1, y1, x1 + w, y1 + h], -1)
        center = np.stack([x1 + w * gen.uniform(0.3, 0.7, count),
                           y1 + h * gen.uniform(0.3, 0.7, count)], -1)
        region = np.zeros((INPUT_H, INPUT_W), bool)
        for bx1, by1, bx2, by2 in box2d:  # as the official dataset rounds
            region[int(max(by1, 0)):int(min(by2, INPUT_H)),
                   int(max(bx1, 0)):int(min(bx2, INPUT_W))] = True
        objects.append(dict(
            label=torch.tensor(gen.choice([1, 1, 0, 2], count)),
            box2d=torch.from_numpy(box2d),
            center_3d=torch.from_numpy(center),
            depth=torch.from_numpy(gen.uniform(5, 50, count)),
            size_3d=torch.from_numpy(np.stack([
                gen.uniform(1.4, 1.7, count), gen.uniform(1.5, 1.8, count),
                gen.uniform(3.5, 4.5, count)], -1)),
            alpha=torch.from_numpy(gen.uniform(-math.pi, math.pi, count)),
            obj_region=torch.from_numpy(region)))
    img = gen.standard_normal((len(COUNTS), 3, INPUT_H, INPUT_W))
    return dict(
        img=torch.from_numpy(img.astype(np.float32)),
        calib=torch.tensor([P2] * len(COUNTS), dtype=torch.float32),
        img_sizes=torch.tensor([[ORI_W, ORI_H]] * len(COUNTS),
                               dtype=torch.float32),
        objects=objects)


def batch_samples(batch: dict) -> list:
    """The batch's objects as the plugin's training data samples."""
    return plugin_samples(batch['objects'], P2, (ORI_H, ORI_W),
                          (INPUT_H, INPUT_W))


@pytest.fixture(scope='module')
def step(official, tmp_path_factory):
    """Both sides' results of the same training step."""
    tmp = tmp_path_factory.mktemp('train_step')
    batch = make_batch()
    torch.save(batch, tmp / 'batch.pth')
    golden = official.write_golden(str(tmp / 'golden.pth'))
    official.run('train_step', tmp / 'batch.pth', golden, tmp / 'out.pth')
    ref = torch.load(tmp / 'out.pth', weights_only=True)
    golden_state = torch.load(golden, weights_only=True)['state_dict']

    DefaultScope.get_instance('train-step-parity', scope_name='mmdet3d')
    cfg = Config.fromfile(CONFIG)
    cfg.model.backbone.init_cfg = None
    model = MODELS.build(cfg.model)
    reference = model.state_dict()
    model.load_state_dict(convert_state_dict(golden_state, reference))
    no_dropout(model)
    model.train()
    calls, assign = [], model.bbox_head.assign

    def recorded(layers, targets, num_groups):
        result = assign(layers, targets, num_groups)
        calls.extend(result)
        return result

    model.bbox_head.assign = recorded
    before = {n: p.detach().clone() for n, p in model.named_parameters()}
    losses = model.loss({'imgs': batch['img']}, batch_samples(batch))
    optim = build_optim_wrapper(model, cfg.optim_wrapper)
    optim.zero_grad()
    sum(losses.values()).backward()
    grads = {n: p.grad.detach().clone() for n, p in model.named_parameters()
             if p.grad is not None}
    optim.step()
    after = {n: p.detach().clone() for n, p in model.named_parameters()}
    # the official gradients through the plugin's optimizer
    official_grads = to_plugin(ref['grads'], golden_state, reference)
    model.load_state_dict(convert_state_dict(golden_state, reference))
    optim_again = build_optim_wrapper(model, cfg.optim_wrapper)
    for name, param in model.named_parameters():
        param.grad = official_grads.get(name)
    optim_again.step()
    after_official_grads = {
        n: p.detach().clone() for n, p in model.named_parameters()}
    return dict(
        ref=ref, losses=losses, calls=calls, grads=grads, before=before,
        after=after,
        official_grads=official_grads,
        official_after=to_plugin(ref['after'], golden_state, reference),
        after_official_grads=after_official_grads, optim=optim, model=model)


@pytest.mark.slow
def test_every_loss_term_matches(step):
    official = {
        plugin_loss_name(k): v for k, v in step['ref']['losses'].items()}
    plugin = {k: v.detach() for k, v in step['losses'].items()}
    assert set(official) == set(plugin) and len(plugin) == 35
    worst = max(
        ((abs(float(plugin[k]) - float(v)) / max(abs(float(v)), 1e-12), k)
         for k, v in official.items()))
    print(f'\nloss terms: {len(plugin)}, largest relative difference '
          f'{worst[0]:.2e} ({worst[1]})')
    for key, value in official.items():
        assert float(plugin[key]) == pytest.approx(
            float(value), rel=LOSS_RTOL, abs=1e-7), key


@pytest.mark.slow
def test_matching_is_identical(step):
    assert same_matches(step['ref']['matches'], step['calls'], COUNTS)
    print(f'\nmatching: {len(step["calls"])} layers x 11 groups identical')


#: largest |diff| / max |g| of a part's gradients: the official side runs
#: another torch build, whose kernels sum in another order; through the
#: 50-layer backbone that reaches ~1e-3 on some CPUs (AVX2), while a wrong
#: mapping or formula gives differences of the gradients' own size
GRAD_REL_TOL = 2e-3


@pytest.mark.slow
def test_gradients_match_per_part(step):
    official, plugin = step['official_grads'], step['grads']
    assert set(official) == set(plugin)
    lines = []
    for part in PARTS + ('',):
        keys = [k for k in plugin
                if k.startswith(part) and (part or not any(
                    k.startswith(p) for p in PARTS))]
        mine = torch.cat([plugin[k].flatten().double() for k in keys])
        ref = torch.cat([official[k].flatten().double() for k in keys])
        cosine = float(torch.nn.functional.cosine_similarity(mine, ref, 0))
        rel = float((mine - ref).abs().max() / ref.abs().max())
        lines.append(f'{part or "other":16s} {len(keys):4d} tensors  '
                     f'cosine {cosine:.8f}  max |diff| / max |g| {rel:.2e}')
        assert cosine > 1 - 1e-6, lines[-1]
        assert rel < GRAD_REL_TOL, lines[-1]
    print('\ngradients:\n' + '\n'.join(lines))


@pytest.mark.slow
def test_optimizer_step_on_the_same_gradients(step):
    """MonoDGPAdamW with the config's parameter groups, given the official
    gradients, makes the official optimizer's update."""
    official, before = step['official_after'], step['before']
    after = step['after_official_grads']
    lr = step['optim'].optimizer.param_groups[0]['lr']
    worst = max(
        float((after[k] - official[k]).abs().max()) for k in step['grads'])
    moved = sum(int((official[k] != before[k]).sum()) for k in step['grads'])
    print(f'\noptimizer step on the official gradients: {moved} parameters '
          f'moved, largest difference {worst / lr:.2e} of lr')
    assert moved > 0 and worst < 1e-5 * lr


@pytest.mark.slow
def test_training_step_end_to_end(step):
    """Each side's own step: at Adam's first step an update is about ``lr
    * sign(g)``, so where a gradient is within the two sides' float noise
    of 0 its update can differ; everywhere else the updates agree."""
    official, after, before = (step['official_after'], step['after'],
                               step['before'])
    lr = step['optim'].optimizer.param_groups[0]['lr']
    total = differ = outside_noise = 0
    for key, grad in step['grads'].items():
        g_ref = step['official_grads'][key]
        off = ((after[key] - before[key]) -
               (official[key] - before[key])).abs() > 0.01 * lr
        near_zero = g_ref.abs() <= NOISE_SHARE * g_ref.abs().max()
        total += grad.numel()
        differ += int(off.sum())
        outside_noise += int((off & ~near_zero).sum())
    print(f'\ntraining step: {differ} of {total} updates differ by more '
          f'than 1 % of lr, all with |g| <= {NOISE_SHARE:g} max |g| of their '
          f'tensor' if outside_noise == 0 else
          f'\ntraining step: {outside_noise} updates differ outside noise')
    assert outside_noise == 0 and differ < 1e-3 * total


@pytest.mark.slow
def test_no_decay_groups_match(step):
    trainable = {n for n, p in step['model'].named_parameters()
                 if p.requires_grad}
    official = {plugin_key(k) for k in step['ref']['no_decay']} & trainable
    names = {id(p): n for n, p in step['model'].named_parameters()}
    plugin = {
        names[id(p)] for group in step['optim'].optimizer.param_groups
        if group['weight_decay'] == 0 for p in group['params']
    } & trainable
    assert official == plugin
    assert any('in_proj_bias' in k for k in plugin)
