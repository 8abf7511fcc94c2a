# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Train and evaluate MonoDGP on the bundled synthetic demo data, on CPU.

    python tools/demo.py [--data-root data/demo_kitti] [--work-dir DIR]
        [--config projects/MonoDGP/configs/monodgp_demo.py]
        [--cfg-options k=v ...] [--debug]

Creates the demo data if missing, trains ``monodgp_demo.py`` with mmengine's
runner (glibc keeping freed memory in the process, see
``engine/freed_memory.py``), evaluates the final weights on the demo val
split with ``MonoDGPKittiMetric`` (the official scoring protocol), prints
the Car AP40 table and writes prediction pictures
(``<work-dir>/<timestamp>/demo_vis``). See ``docs/demo.md``.
"""
import argparse
import os.path as osp
import sys

sys.path.insert(0, osp.dirname(osp.dirname(osp.abspath(__file__))))

from mmengine.config import Config, DictAction  # noqa: E402

from projects.MonoDGP.monodgp import MonoDGPRunner  # noqa: E402
from projects.MonoDGP.monodgp.apis.config import load_config  # noqa: E402
from projects.MonoDGP.monodgp.apis.cli import (  # noqa: E402
    add_debug_argument, run_tool)
from projects.MonoDGP.monodgp.apis.tool_configs import (  # noqa: E402
    cfg_for_demo, fused_adamw_on_cpu)
from projects.MonoDGP.monodgp.engine import keep_freed_memory  # noqa: E402

DEMO_CONFIG = 'projects/MonoDGP/configs/monodgp_demo.py'
METRIC_PREFIX = 'Kitti metric/pred_instances_3d/KITTI/'
#: (row label, metric key suffix); "strict" is IoU 0.7, "loose" IoU 0.5
#: for Cars.
TABLE_ROWS = (
    ('Car 3D AP40 moderate @0.7', 'Car_3D_AP40_moderate_strict'),
    ('Car BEV AP40 moderate @0.7', 'Car_BEV_AP40_moderate_strict'),
    ('Car 3D AP40 moderate @0.5', 'Car_3D_AP40_moderate_loose'),
    ('Car BEV AP40 moderate @0.5', 'Car_BEV_AP40_moderate_loose'),
    ('Car 2D AP40 moderate @0.7', 'Car_2D_AP40_moderate_strict'),
)


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--config', default=DEMO_CONFIG,
                        help='the config to train (default: %(default)s)')
    parser.add_argument('--data-root', default='data/demo_kitti',
                        help='the demo data (made here if missing)')
    parser.add_argument('--work-dir', default='work_dirs/monodgp_demo',
                        help='where logs, checkpoints and pictures go')
    parser.add_argument('--vis-interval', type=int, default=10,
                        help='draw every N-th val image')
    parser.add_argument('--cfg-options', nargs='+', action=DictAction,
                        help='override config settings, key=value (e.g. '
                        'randomness.seed=0)')
    add_debug_argument(parser)
    return parser.parse_args(argv)


def ensure_demo_data(data_root: str) -> None:
    """Render and convert the demo set unless its val infos exist."""
    if osp.isfile(osp.join(data_root, 'kitti_infos_val.pkl')):
        return
    from projects.MonoDGP.monodgp.converters.kitti_mono import \
        create_kitti_mono_infos
    from projects.MonoDGP.demo.synthetic_kitti import create_synthetic_kitti
    print(f'[demo] creating the demo data in {data_root}')
    create_synthetic_kitti(data_root, workers=2)
    create_kitti_mono_infos(data_root, data_root, workers=2)


def build_cfg(args) -> Config:
    """The demo config with the command-line switches applied."""
    return cfg_for_demo(load_config(args.config), args.data_root,
                        args.work_dir, args.vis_interval,
                        fused_adamw_on_cpu(), args.cfg_options)


def format_table(metrics: dict) -> str:
    """Markdown table of the demo's headline numbers."""
    lines = ['| metric (demo val) | value |', '|---|---|']
    for label, key in TABLE_ROWS:
        lines.append(f'| {label} | {metrics[METRIC_PREFIX + key]:.2f} |')
    return '\n'.join(lines)


def main(argv=None) -> dict:
    args = parse_args(argv)
    # freed tensors stay in the process for the next step (same values)
    keep_freed_memory()
    ensure_demo_data(args.data_root)
    runner = MonoDGPRunner.from_cfg(build_cfg(args))
    runner.train()
    metrics = runner.test()
    print(format_table(metrics))
    return metrics


if __name__ == '__main__':
    sys.exit(run_tool(main))
