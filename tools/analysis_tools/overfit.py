# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Overfit MonoDGP on a few frames and evaluate on the same frames.

    python tools/analysis_tools/overfit.py --data-root DIR [--frames ID ...]
        [--iters 1000] [--repeat 41] [--config CFG] [--work-dir DIR]
        [--pretrained] [--cfg-options k=v ...] [--debug]

A check for a data set or a change: trained without augmentation on the
given frames of a converted KITTI-format folder, the model should reach
Car 3D AP40 = 100 at IoU 0.7 on those frames. KITTI AP samples 40 recall
points, so with fewer than 41 ground-truth objects even perfect
predictions score below 100: ``--repeat K`` evaluates K copies of each
frame as separate samples (and trains on them).

The default network is the CPU-sized ``monodgp_demo.py`` (384x128 input);
``--config projects/MonoDGP/configs/monodgp_kitti.py --pretrained`` checks
the full model (about 20x slower per step on CPU). Defaults: 1000
iterations, batch 2, AdamW 1e-3, x0.1 for the last fifth; the slow test
``tests/test_tools/test_overfit_tool.py`` runs them on KITTI frame 000007
when ``MONODGP_KITTI_ROOT`` names a converted folder holding it.
"""
import argparse
import copy
import os
import os.path as osp
import sys

sys.path.insert(0, osp.dirname(osp.dirname(osp.dirname(osp.abspath(
    __file__)))))

from mmengine.config import Config, DictAction  # noqa: E402
from mmengine.fileio import dump, load  # noqa: E402

from projects.MonoDGP.monodgp import MonoDGPRunner  # noqa: E402
from projects.MonoDGP.monodgp.apis.config import load_config  # noqa: E402
from projects.MonoDGP.monodgp.apis.cli import (  # noqa: E402
    add_debug_argument, run_tool)

DEFAULT_CONFIG = 'projects/MonoDGP/configs/monodgp_demo.py'
#: Train-time transforms removed for overfitting (random augmentation).
AUGMENTATIONS = ('MonoDGPPhotoMetricDistortion', 'MonoDGPRandomFlip3D',
                 'Mixup3D')
INFO_FILES = ('kitti_infos_trainval.pkl', 'kitti_infos_train.pkl',
              'kitti_infos_val.pkl')


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--data-root', required=True,
                        help='a converted KITTI-format folder')
    parser.add_argument('--frames', nargs='+', type=int, default=None,
                        help='KITTI frame ids (default: the first frame '
                        'with a Car)')
    parser.add_argument('--iters', type=int, default=1000,
                        help='training iterations')
    parser.add_argument('--repeat', type=int, default=41,
                        help='copies of each frame (AP40 needs 41 objects)')
    parser.add_argument('--config', default=DEFAULT_CONFIG,
                        help='the network (default: %(default)s)')
    parser.add_argument('--work-dir', default='work_dirs/overfit',
                        help='where logs and checkpoints go')
    parser.add_argument('--batch-size', type=int, default=2,
                        help='training batch size')
    parser.add_argument('--lr', type=float, default=1e-3,
                        help='AdamW learning rate')
    parser.add_argument('--input-size', nargs=2, type=int, default=None,
                        metavar=('W', 'H'),
                        help='network input (default: the config\'s)')
    parser.add_argument('--pretrained', action='store_true',
                        help='keep the config\'s pretrained backbone')
    parser.add_argument('--cfg-options', nargs='+', action=DictAction,
                        help='override config settings, key=value')
    add_debug_argument(parser)
    return parser.parse_args(argv)


def select_infos(data_root: str, frames, repeat: int) -> dict:
    """The infos of ``frames`` (each ``repeat`` times) from the first info
    file of ``INFO_FILES`` that holds them all."""
    for name in INFO_FILES:
        path = osp.join(data_root, name)
        if not osp.isfile(path):
            continue
        infos = load(path)
        by_id = {int(i['sample_idx']): i for i in infos['data_list']}
        if frames is None:
            frames = [next(idx for idx, info in by_id.items()
                           if any(inst['bbox_label'] == 2
                                  for inst in info['instances']))]
        if all(f in by_id for f in frames):
            data_list = [
                copy.deepcopy(by_id[f]) for f in frames for _ in range(repeat)
            ]
            return dict(metainfo=infos['metainfo'], data_list=data_list)
    raise FileNotFoundError(
        f'no info file in {data_root} ({", ".join(INFO_FILES)}) holds '
        f'frames {frames}; run tools/create_data.py first')


def build_cfg(args, ann_file: str) -> Config:
    """The config trained and evaluated on ``ann_file``, no augmentation."""
    cfg = load_config(args.config)
    root = osp.abspath(args.data_root) + '/'
    train = cfg.train_dataloader
    pipeline = [t for t in train.dataset.pipeline
                if t['type'] not in AUGMENTATIONS]
    test_pipeline = cfg.test_dataloader.dataset.pipeline
    for transform in pipeline + test_pipeline:
        if transform['type'] == 'MonoDGPAffineResize':
            transform['random_crop'] = 0.0
            if args.input_size:
                transform['input_size'] = tuple(args.input_size)
    train.update(batch_size=args.batch_size, num_workers=0,
                 persistent_workers=False)
    train.dataset.update(data_root=root, ann_file=ann_file,
                         pipeline=pipeline)
    for loader in ('val_dataloader', 'test_dataloader'):
        cfg[loader].update(num_workers=0, persistent_workers=False)
        cfg[loader].dataset.update(
            data_root=root, ann_file=ann_file, pipeline=test_pipeline)
    for evaluator in ('val_evaluator', 'test_evaluator'):
        cfg[evaluator].ann_file = ann_file
    cfg.train_cfg = dict(type='IterBasedTrainLoop', max_iters=args.iters,
                         val_interval=args.iters)
    cfg.log_processor = dict(type='LogProcessor', window_size=10,
                             by_epoch=False)
    # constant lr, then x0.1 for the last fifth: the fine regression
    # (depth to a few per cent) needs the small steps
    cfg.param_scheduler = [
        dict(type='MultiStepLR', by_epoch=False, begin=0, end=args.iters,
             milestones=[int(args.iters * 0.8)], gamma=0.1)
    ]
    cfg.optim_wrapper.optimizer.lr = args.lr
    cfg.default_hooks.checkpoint = dict(type='CheckpointHook',
                                        interval=args.iters)
    cfg.default_hooks.logger = dict(type='LoggerHook', interval=10)
    if not args.pretrained:
        cfg.model.backbone.init_cfg = None
    if args.cfg_options:
        cfg.merge_from_dict(args.cfg_options)
    cfg.work_dir = args.work_dir
    return cfg


def main(argv=None) -> dict:
    args = parse_args(argv)
    os.makedirs(args.work_dir, exist_ok=True)
    ann_file = osp.abspath(osp.join(args.work_dir, 'overfit_infos.pkl'))
    dump(select_infos(args.data_root, args.frames, args.repeat), ann_file)
    runner = MonoDGPRunner.from_cfg(build_cfg(args, ann_file))
    runner.train()
    metrics = runner.test()
    for key in sorted(metrics):
        if 'Car' in key:
            print(f'{key}: {metrics[key]:.2f}')
    return metrics


if __name__ == '__main__':
    sys.exit(run_tool(main))
