# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""tools/demo.py end to end on a tiny demo set: one training iteration of
the real demo config, the KittiMetric test, the printed AP table and the
prediction pictures."""
import re

from model_utils import make_demo_set, run_tool_script

#: the rows of the printed table (tools/demo.py's TABLE_ROWS)
TABLE_LABELS = ('Car 3D AP40 moderate @0.7', 'Car BEV AP40 moderate @0.7',
                'Car 3D AP40 moderate @0.5', 'Car BEV AP40 moderate @0.5',
                'Car 2D AP40 moderate @0.7')


def test_demo_trains_tests_prints_table_and_draws(tmp_path):
    root = tmp_path / 'demo_kitti'
    make_demo_set(root, num_train=2, num_val=2)
    work_dir = tmp_path / 'work'
    proc = run_tool_script(
        'demo.py', '--data-root', root, '--work-dir', work_dir,
        '--vis-interval', '1', '--cfg-options', 'train_cfg.max_epochs=1',
        'train_dataloader.batch_size=2', 'train_dataloader.num_workers=0',
        'train_dataloader.persistent_workers=False',
        'test_dataloader.num_workers=0',
        'test_dataloader.persistent_workers=False',
        # one iteration leaves the class probabilities near their prior:
        # keep and draw every query so that each frame has boxes to draw
        'model.test_cfg.score_thr=0.0',
        'default_hooks.visualization.score_thr=0.0')
    assert proc.returncode == 0, proc.stderr[-3000:]
    for label in TABLE_LABELS:
        row = re.search(rf'^\| {re.escape(label)} \| (\d+\.\d\d) \|$',
                        proc.stdout, re.M)
        assert row, (label, proc.stdout[-2000:])
        assert 0.0 <= float(row.group(1)) <= 100.0
    assert (work_dir / 'epoch_1.pth').is_file()
    pictures = sorted(p.name for p in work_dir.rglob('demo_vis/**/*.png'))
    assert pictures == ['000002.png', '000002_2d.png', '000003.png',
                        '000003_2d.png'], pictures
