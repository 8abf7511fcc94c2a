# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Record the committed golden file of the unmodified official code
(``tests/data/official_golden.pth``), which the default suite compares the
plugin with (``tests/parity/test_official_golden.py``).

    OFFICIAL_DIR=DIR DIR/venv/bin/python \\
        tests/parity/official/record_golden.py [OUT]

(``DIR/MonoDGP`` the official repository, ``DIR/venv`` its venv; the CPU
patches are those of ``../shared/tools/official_cpu_harness.py``, or
``OFFICIAL_HARNESS``.) The official model of ``configs/monodgp.yaml`` with
:data:`SMALL` (one encoder layer, 5 queries in 2 groups, 2 sampling
points: what the plugin's tests build with the same overrides) and the
weights of ``fixed_weights.py`` (the file holds their names, shapes and
kinds, no values, but for the few tensors it keeps as built: the LID bin
centres) runs on KITTI training frame 000007 of ``tests/data``,
resized to :data:`INPUT_HW` (the resized frame is its own original image),
with its Car and Cyclist labels as targets, dropout off. Written: the
normalised input, calibration and objects, the eval-mode outputs, the 35
weighted loss terms of one training step, every matcher call and the
gradients of :data:`GRAD_KEYS` (of every term but
:data:`SIZE_BOUND_TERMS`). The input is kept as the resized uint8
frame (``fixed_weights.normalise`` makes the network input on both
sides).
"""
import os
import os.path as osp
import sys

HERE = osp.dirname(osp.abspath(__file__))
REPO = osp.dirname(osp.dirname(osp.dirname(HERE)))
DEFAULT_OUT = osp.join(REPO, 'tests', 'data', 'official_golden.pth')
FRAME = osp.join(REPO, 'tests', 'data', 'kitti_000007', 'training')
os.environ.setdefault('OFFICIAL_HARNESS', osp.join(
    osp.dirname(REPO), 'shared', 'tools', 'official_cpu_harness.py'))
os.environ.setdefault('MONODGP_ROOT', osp.join(
    os.environ.get('OFFICIAL_DIR', ''), 'MonoDGP'))
sys.path.insert(0, HERE)

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import official_env  # noqa: E402
import torch  # noqa: E402
from fixed_weights import fixed_tensor, normalise, tensor_kind  # noqa: E402
from train_step import encode_targets, no_dropout, record_matches  # noqa

#: Overrides of the official ``configs/monodgp.yaml`` model section.
SMALL = dict(enc_layers=1, num_queries=5, group_num=2, enc_n_points=2,
             dec_n_points=2)
#: Network input (H, W) of the golden frame: each of the 4 levels (strides
#: 8 to 64) exactly twice the next, as the official region head adds them.
INPUT_HW = (128, 384)
#: The loss term computed for the official input size only: its target map
#: is painted at the hard-coded 80 x 24 (1280 x 384 / 16) whatever the
#: input; the plugin paints at its logits' size, the same there. Left out
#: of the gradients (the slow tier compares it at 1280 x 384).
SIZE_BOUND_TERMS = ('loss_depth_map', )
#: The official classes kept as targets (``cls2id``: Car 1, Cyclist 2).
CLASSES = {'Car': 1, 'Cyclist': 2}
#: Official parameters whose gradients are written.
GRAD_KEYS = ('class_embed.2.weight', 'bbox_embed.2.layers.2.weight',
             'dim_embed_3d.2.layers.1.weight', 'angle_embed.1.layers.1.bias',
             'depth_embed.0.layers.1.weight', 'query_embed.weight',
             'depth_predictor.depth_encoder.layers.0.linear1.weight',
             'region_head.pred.1.2.weight', 'input_proj.1.0.bias',
             'backbone.0.body.layer2.0.conv1.weight')


def fill_fixed_weights(model) -> list:
    """Set every floating parameter and buffer to ``fixed_tensor`` of its
    first name (a shared tensor keeps one value); returns the spec of
    every ``state_dict`` entry: ``(name, shape, kind, source name)``."""
    first = {}
    kinds = {}
    for module_name, module in model.named_modules(remove_duplicate=False):
        for leaf, tensor in list(module.named_parameters(recurse=False)) + \
                list(module.named_buffers(recurse=False)):
            name = f'{module_name}.{leaf}' if module_name else leaf
            first.setdefault(id(tensor), name)
            kinds[name] = tensor_kind(name, tensor, type(module).__name__)
    with torch.no_grad():
        for name, tensor in list(model.named_parameters()) + list(
                model.named_buffers()):
            kind = kinds[name]
            if kind != 'keep':
                tensor.copy_(fixed_tensor(name, tuple(tensor.shape), kind))
    state = model.state_dict(keep_vars=True)
    return [(name, tuple(t.shape), kinds.get(name, 'keep'),
             first.get(id(t), name)) for name, t in state.items()]


def frame_batch() -> dict:
    """KITTI 000007 resized to INPUT_HW, its calibration scaled alike, its
    Car / Cyclist labels in input pixels."""
    image = cv2.imread(osp.join(FRAME, 'image_2', '000007.png'))
    ori_h, ori_w = image.shape[:2]
    height, width = INPUT_HW
    scale = np.array([width / ori_w, height / ori_h], np.float64)
    rgb = cv2.resize(image, (width, height),
                     interpolation=cv2.INTER_AREA)[..., ::-1].copy()
    with open(osp.join(FRAME, 'calib', '000007.txt')) as f:
        p2 = next(np.array(line.split()[1:], np.float64).reshape(3, 4)
                  for line in f if line.startswith('P2:'))
    calib = np.diag([scale[0], scale[1], 1.0]) @ p2
    rows = [line.split() for line in open(
        osp.join(FRAME, 'label_2', '000007.txt')) if line.split()[0] in
        CLASSES]
    values = np.array([[float(v) for v in row[1:15]] for row in rows])
    box2d = values[:, 3:7] * np.tile(scale, 2)
    h, w, length = values[:, 7], values[:, 8], values[:, 9]
    loc = values[:, 10:13]
    centre = loc - np.stack([0 * h, h / 2, 0 * h], -1)  # the 3D centre
    uvw = np.concatenate([centre, np.ones((len(loc), 1))], 1) @ calib.T
    center_3d = uvw[:, :2] / uvw[:, 2:]
    region = np.zeros(INPUT_HW, bool)
    for x1, y1, x2, y2 in box2d:  # as the official dataset rounds
        region[int(max(y1, 0)):int(min(y2, height)),
               int(max(x1, 0)):int(min(x2, width))] = True
    objects = dict(
        label=torch.tensor([CLASSES[row[0]] for row in rows]),
        box2d=torch.from_numpy(box2d), center_3d=torch.from_numpy(center_3d),
        depth=torch.from_numpy(loc[:, 2].copy()),
        size_3d=torch.from_numpy(np.stack([h, w, length], -1)),
        alpha=torch.from_numpy(values[:, 2].copy()),
        obj_region=torch.from_numpy(region))
    return dict(
        rgb=torch.from_numpy(rgb), img=normalise(rgb),
        calib=torch.tensor(calib[None], dtype=torch.float32),
        img_sizes=torch.tensor([[width, height]], dtype=torch.float32),
        objects=[objects])


def main(out_path: str = DEFAULT_OUT) -> None:
    harness = official_env.harness
    cfg = harness.load_cfg()
    cfg['model'].update(SMALL)
    torch.manual_seed(0)
    model, criterion = harness.build_model(cfg['model'])
    spec = fill_fixed_weights(model)
    no_dropout(model)
    batch = frame_batch()
    model.eval()
    with torch.no_grad():
        outputs = model(batch['img'], batch['calib'], None, batch['img_sizes'])
    model.train()
    criterion.train()
    resolution = np.array(INPUT_HW[::-1], np.float32)
    targets = [encode_targets({k: v.numpy() for k, v in obj.items()},
                              batch['calib'][i], resolution)
               for i, obj in enumerate(batch['objects'])]
    matches = record_matches(criterion)
    train_out = model(batch['img'], batch['calib'], targets,
                      batch['img_sizes'], dn_args=None)
    terms = criterion(train_out, targets, None)
    losses = {k: terms[k] * criterion.weight_dict[k] for k in terms
              if k in criterion.weight_dict}
    sum(v for k, v in losses.items() if k not in SIZE_BOUND_TERMS).backward()
    params = dict(model.named_parameters(remove_duplicate=False))
    inputs = {k: v for k, v in batch.items() if k != 'img'}  # from rgb
    state = model.state_dict()
    kept = {name: state[name].clone() for name, _, kind, _ in spec
            if kind == 'keep'}
    torch.save(dict(
        small_cfg=SMALL, spec=spec, kept=kept, inputs=inputs,
        size_bound_terms=SIZE_BOUND_TERMS,
        outputs=harness_to_cpu(outputs),
        losses={k: v.detach() for k, v in losses.items()},
        matches=matches,
        grads={k: grad_of(params, k) for k in GRAD_KEYS},
        meta=dict(torch=str(torch.__version__),
                  official_repo=official_env.REPO,
                  patches=list(harness.PATCHES))), out_path)
    print(f'wrote {out_path}: {len(spec)} state-dict entries, '
          f'{len(losses)} loss terms, {len(matches)} matcher calls')


def grad_of(params: dict, name: str) -> torch.Tensor:
    """The gradient of one parameter; one that got none is an error."""
    grad = params[name].grad
    if grad is None:
        raise SystemExit(f'{name}: no gradient from the recorded loss terms')
    return grad.detach().clone()


def harness_to_cpu(obj):
    """Detached copies of every tensor in a nested output."""
    if torch.is_tensor(obj):
        return obj.detach().clone()
    if isinstance(obj, dict):
        return {k: harness_to_cpu(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [harness_to_cpu(v) for v in obj]
    return obj


if __name__ == '__main__':
    main(*sys.argv[1:2])
