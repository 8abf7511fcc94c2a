# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""tools/demo.py end to end on a tiny demo set: one training iteration of
the real demo config, the KittiMetric test, the printed AP table and the
prediction pictures."""
from model_utils import load_tool, make_demo_set


def test_demo_trains_tests_prints_table_and_draws(tmp_path, capsys):
    root = tmp_path / 'demo_kitti'
    make_demo_set(root, num_train=2, num_val=2)
    demo = load_tool('demo')
    work_dir = tmp_path / 'work'
    metrics = demo.main([
        '--data-root', str(root), '--work-dir', str(work_dir),
        '--vis-interval', '1', '--cfg-options', 'train_cfg.max_epochs=1',
        'train_dataloader.batch_size=2', 'train_dataloader.num_workers=0',
        'train_dataloader.persistent_workers=False',
        'test_dataloader.num_workers=0',
        'test_dataloader.persistent_workers=False',
        # one iteration leaves the class probabilities near their prior:
        # keep and draw every query so that each frame has boxes to draw
        'model.test_cfg.score_thr=0.0',
        'default_hooks.visualization.score_thr=0.0'
    ])
    table = capsys.readouterr().out
    for label, key in demo.TABLE_ROWS:
        value = metrics[demo.METRIC_PREFIX + key]
        assert 0.0 <= value <= 100.0
        assert f'| {label} | {value:.2f} |' in table
    assert (work_dir / 'epoch_1.pth').is_file()
    pictures = sorted(p.name for p in work_dir.rglob('demo_vis/**/*.png'))
    assert pictures == ['000002.png', '000002_2d.png', '000003.png',
                        '000003_2d.png'], pictures


def test_demo_takes_fused_adamw_where_torch_has_it(monkeypatch):
    demo = load_tool('demo')
    for supported, fused in ((True, True), (False, None)):
        monkeypatch.setattr(demo, 'fused_adamw_on_cpu', lambda: supported)
        cfg = demo.build_cfg(demo.parse_args([]))
        assert cfg.optim_wrapper.optimizer.get('fused') is fused
    monkeypatch.setattr(demo, 'fused_adamw_on_cpu', lambda: True)
    cfg = demo.build_cfg(
        demo.parse_args(['--cfg-options',
                         'optim_wrapper.optimizer.fused=False']))
    assert cfg.optim_wrapper.optimizer.fused is False
