# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Official side of the decode parity test: the official tester's
inference on one KITTI folder, with perturbed official weights.

    decode_frame.py KITTI_ROOT OUT_DIR PERTURB_SEED

``KITTI_ROOT`` has ``ImageSets/{train,val}.txt`` and ``training/``. The
official model (``build()`` of the harness) gets the seeded noise of
``projects/MonoDGP/benchmarks/official_outputs.py`` (the golden files of
``tools/analysis_tools/compare_official_outputs.py``) on every weight, so that
a wrong mapping of a head shows; then two bias shifts make the decoding's
thresholds matter on this one frame (both are weights like any other: the
plugin gets them through the checkpoint converter):

- every class bias moves so that the classes' (top-k / 3)-th largest
  logits are equal (each class about a third of the top-k), then by one
  constant, so that the
  official 0.2 threshold falls between the 25th and the 26th of the 50
  top-k probabilities;
- the heading head's last weights are scaled up, so that the heading bin
  and residual vary between the detections;
- every 3D-size bias moves so that the top-k sizes are car-like and
  positive (the plugin writes sizes >= 0, the official code any sign).

Then the official ``build_dataloader`` (val split, batch 1, no workers)
and ``Tester.inference`` (``extract_dets_from_outputs``,
``decode_detections`` with the yaml's threshold and top-k, and
``save_results``) write ``OUT_DIR/outputs/monodgp/outputs/data/*.txt``.
``OUT_DIR/official_model.pth`` holds the weights, the network input and
the raw outputs (the layout of a golden file).
"""
import importlib.util
import logging
import math
import os
import os.path as osp
import sys

import official_env
import torch

from lib.helpers.dataloader_helper import build_dataloader  # noqa: E402
from lib.helpers.tester_helper import Tester  # noqa: E402

PLUGIN_ROOT = osp.dirname(osp.dirname(osp.dirname(osp.dirname(
    osp.abspath(__file__)))))
#: Where the tester's output goes, relative to OUT_DIR.
SAVE_PATH = 'outputs'
#: Detections kept by the 0.2 threshold after the class-bias shift.
NUM_KEPT = 25
#: Scale of the heading head's last-layer weights.
HEADING_WEIGHT_SCALE = 10.0
#: Car-like (h, w, l) mean of the top-k sizes after the size-bias shift,
#: and the smallest size allowed.
SIZE_MEAN = (1.5, 1.6, 3.9)
MIN_SIZE = 0.3


def _perturb(model, seed: int) -> None:
    # by its file path: this venv has no mmdet, which the plugin package's
    # __init__ imports (the module itself needs torch only)
    spec = importlib.util.spec_from_file_location(
        'monodgp_official_outputs',
        osp.join(PLUGIN_ROOT, 'projects', 'MonoDGP', 'benchmarks',
                 'official_outputs.py'))
    official_outputs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(official_outputs)
    official_outputs.perturb_official(model, seed)


def _logit(prob: float) -> float:
    return math.log(prob / (1 - prob))


@torch.no_grad()
def _shift_biases(model, batch, threshold: float, topk: int) -> None:
    """Class, heading and size shifts (module docstring)."""
    for head in model.angle_embed:
        head.layers[-1].weight *= HEADING_WEIGHT_SCALE
    inputs, calibs, targets, info = batch
    out = model(inputs, calibs, targets, info['img_size'], dn_args=0)
    num_classes = out['pred_logits'].shape[-1]
    # (num_classes, ): each class's (topk / num_classes)-th largest logit
    per_class = out['pred_logits'][0].sort(0, descending=True).values[
        topk // num_classes - 1]
    logits = (out['pred_logits'] - per_class).flatten().sort(
        descending=True).values
    middle = (logits[NUM_KEPT - 1] + logits[NUM_KEPT]) / 2
    for head in model.class_embed:
        head.bias += _logit(threshold) - float(middle) - per_class
    chosen = (out['pred_logits'] - per_class).flatten().topk(
        topk).indices // num_classes
    sizes = out['pred_3d_dim'][0, chosen]  # (topk, 3) as (h, w, l)
    shift = torch.tensor(SIZE_MEAN) - sizes.mean(0)
    shift += (MIN_SIZE - (sizes + shift).min(0).values).clamp(min=0)
    for head in model.dim_embed_3d:
        head.layers[-1].bias += shift


def main(root: str, out_dir: str, seed: int) -> None:
    cfg, model, _ = official_env.harness.build()
    _perturb(model, seed)
    model.eval()
    dataset_cfg = dict(cfg['dataset'], root_dir=root)
    _, loader = build_dataloader(dataset_cfg, workers=0)
    loader = torch.utils.data.DataLoader(
        loader.dataset, batch_size=1, shuffle=False, num_workers=0)
    batch = next(iter(loader))
    tester_cfg = cfg['tester']
    _shift_biases(model, batch, tester_cfg['threshold'], tester_cfg['topk'])
    inputs, calibs, targets, info = batch
    with torch.no_grad():
        outputs = model(inputs, calibs, targets, info['img_size'], dn_args=0)
    torch.save(
        dict(
            state_dict=model.state_dict(),
            inputs=dict(img=inputs, calib=calibs, img_sizes=info['img_size']),
            outputs={k: v for k, v in outputs.items() if torch.is_tensor(v)},
            meta=dict(perturb_seed=seed)),
        osp.join(out_dir, 'official_model.pth'))
    os.chdir(out_dir)
    tester = Tester(
        cfg=tester_cfg,
        model=model,
        dataloader=loader,
        logger=logging.getLogger('official-tester'),
        train_cfg=dict(save_path=SAVE_PATH),
        model_name='monodgp')
    tester.inference()


if __name__ == '__main__':
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
