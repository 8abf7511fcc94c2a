# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``tools/analysis_tools/benchmark_kitti_eval.py`` on a small synthetic
evaluation: it times mmdet3d's ``kitti_eval`` on the CPU IoU port and
writes its tables under the ``--markdown`` header."""
import re

from model_utils import run_tool_script


def test_tool_times_the_cpu_path_and_writes_markdown(tmp_path):
    out = tmp_path / 'kitti.md'
    proc = run_tool_script('analysis_tools/benchmark_kitti_eval.py',
                           '--frames', '30', '--markdown', out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = out.read_text()
    assert text.startswith('#### KITTI evaluation (CPU path)\n')
    assert '| rotated IoU backend | CPU port (numba njit, prange) |' in text
    assert '| frames | 30 |' in text
    pairs = re.search(r'\| rotate_iou .*\| ([\d,]+) box pairs', text)
    assert pairs and int(pairs.group(1).replace(',', '')) > 0
    # the printed report is the file's body
    assert proc.stdout.strip().endswith(text.strip().splitlines()[-1])
