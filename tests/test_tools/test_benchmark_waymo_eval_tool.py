# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``tools/analysis_tools/benchmark_waymo_eval.py`` on a tiny set
(official op if any)."""
import json

from model_utils import official_waymo_python, run_tool_script

__all__ = []


def test_benchmark_tool_reports_both(tmp_path):
    """Times, memory and the AP difference (0) come back in the table."""
    out = tmp_path / 'report.json'
    args = ['--frames', '20', '--cpus', '-1', '--json', out, '--markdown',
            tmp_path / 'table.md']
    python = official_waymo_python()
    if python:
        args += ['--waymo-venv-python', python]
    proc = run_tool_script('analysis_tools/benchmark_waymo_eval.py', *args)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(out.read_text())
    assert report['num_frames'] == 20 and report['num_gt'] > 0
    assert report['plugin']['seconds'] > 0
    assert report['plugin']['rss_peak_mb'] >= report['plugin'][
        'rss_before_mb'] > 0
    assert '| plugin, `MonoDGPWaymoMetric.compute_metrics` |' in proc.stdout
    written = (tmp_path / 'table.md').read_text()
    assert written.startswith('#### Waymo evaluation\n')
    assert '| plugin, `MonoDGPWaymoMetric.compute_metrics` |' in written
    if python:
        assert report['max_abs_diff'] == [0.0]
        assert report['official']['seconds'][0] > 0
