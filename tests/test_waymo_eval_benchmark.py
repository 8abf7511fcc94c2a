# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``tools/benchmark_waymo_eval.py`` on a tiny set (official op if any)."""
import json

from model_utils import load_tool, official_waymo_python

__all__ = []


def test_benchmark_tool_reports_both(tmp_path, capsys):
    """Times, memory and the AP difference (0) come back in the table."""
    out = tmp_path / 'report.json'
    args = ['--frames', '20', '--cpus', '-1', '--json', str(out)]
    python = official_waymo_python()
    if python:
        args += ['--waymo-venv-python', python]
    load_tool('benchmark_waymo_eval').main(args)
    report = json.loads(out.read_text())
    assert report['num_frames'] == 20 and report['num_gt'] > 0
    assert report['plugin']['seconds'] > 0
    assert report['plugin']['rss_peak_mb'] >= report['plugin'][
        'rss_before_mb'] > 0
    assert '| plugin, `WaymoMonoMetric.compute_metrics` |' in \
        capsys.readouterr().out
    if python:
        assert report['max_abs_diff'] == [0.0]
        assert report['official']['seconds'][0] > 0
