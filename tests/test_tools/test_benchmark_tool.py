# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``tools/analysis_tools/benchmark.py``, run as its command line does.

The fast tests run the tool on the smallest MonoDGP config at 64x128 with
two timed runs and no training step; the training steps and profiles are
``slow``.
"""
import importlib.util
import json

import pytest

from model_utils import PEERS, fake_official, run_tool_script
from projects.MonoDGP.benchmarks import model_calls

TOOL = 'analysis_tools/benchmark.py'

SMALL = 'projects/MonoDGP/configs/backbones/monodgp_r18_kitti.py'
TINY = ['--shape', '64', '128', '--runs', '2', '--warmup', '1']
KEYS = ('params_total', 'params_trainable', 'macs_g', 'latency_median_s',
        'latency_min_s', 'latency_max_s', 'train_step_median_s',
        'peak_mem_mb')


def _run(tmp_path, config, *extra):
    """Run the tool and return the JSON entry of ``config``."""
    out = tmp_path / 'bench.json'
    proc = run_tool_script(TOOL, config, *TINY, '--json', out, *extra)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert set(data['environment']) >= {'torch', 'threads', 'load_avg_1m'}
    return data['results'][config]


def test_tool_writes_documented_keys(tmp_path):
    result = _run(tmp_path, SMALL, '--no-train', '--markdown',
                  tmp_path / 'table.md')
    text = (tmp_path / 'table.md').read_text()
    assert text.startswith('#### Benchmark\n')
    for field in ('- date: ', '- machine: ', '- command: `python ',
                  '- versions: Python '):
        assert field in text
    assert '--markdown' in text
    # the header, then what the tool printed
    assert '\n\n| config | params (M) |' in text
    assert set(KEYS) <= set(result)
    model = model_calls.build_model(model_calls.load_config(SMALL))
    assert result['params_total'] == sum(p.numel()
                                         for p in model.parameters())
    assert result['params_trainable'] == sum(
        p.numel() for p in model.parameters() if p.requires_grad)
    assert result['params_trainable'] < result['params_total']  # frozen stem
    assert 0 < result['latency_min_s'] <= result['latency_median_s'] \
        <= result['latency_max_s']
    assert result['latency_runs'] == 2
    assert result['train_step_median_s'] is None
    assert result['peak_mem_mb'] is not None
    # counted MACs: convolutions, linear layers, attention matmuls, the
    # deformable attention's grid_sample; both counters roughly agree
    assert result['macs_g'] > 0
    assert result['flops_g'] == pytest.approx(2 * result['macs_g'])
    by_op = result['macs_g_by_operator']
    assert {'conv', 'linear', 'grid_sampler',
            'scaled_dot_product_attention'} <= set(by_op)
    assert sum(by_op.values()) == pytest.approx(result['macs_g'])
    assert result['macs_g_torch'] == pytest.approx(result['macs_g'], rel=0.1)
    assert not {'aten::baddbmm', 'aten::scaled_dot_product_attention'} & set(
        result['macs_skipped_ops'])


@pytest.mark.slow
@pytest.mark.parametrize('path', PEERS + [SMALL])
def test_train_step_and_profile(tmp_path, path):
    result = _run(tmp_path, path, '--train-batch', '2', '--train-runs', '1',
                  '--no-flops', '--profile', str(tmp_path / 'prof'))
    assert result['train_step_median_s'] > 0
    assert result['train_steps']['2']['peak_mem_mb'] > 0
    assert len(result['profile_files']) == 2
    for file in result['profile_files']:
        assert 'Self CPU' in open(file).read()


@pytest.mark.slow
def test_several_configs_run_in_subprocesses(tmp_path):
    out = tmp_path / 'bench.json'
    configs = [SMALL, PEERS[2]]
    proc = run_tool_script(TOOL, *configs, *TINY, '--no-train', '--no-flops',
                           '--json', out)
    assert proc.returncode == 0, proc.stderr
    results = json.loads(out.read_text())['results']
    assert list(results) == configs
    for result in results.values():
        assert result['latency_median_s'] > 0
        assert result['peak_mem_mb'] > 0
    assert 'note' in results[PEERS[2]]  # MonoFlex: what it leaves out


def test_failing_config_is_reported_and_the_run_goes_on(tmp_path):
    bad = [tmp_path / 'bad1.py', tmp_path / 'bad2.py']
    for path in bad:
        path.write_text("model = dict(type='NoSuchDetector')\n")
    out = tmp_path / 'bench.json'
    proc = run_tool_script(TOOL, *bad, *TINY, '--no-train', '--no-flops',
                           '--json', out)
    assert proc.returncode == 1  # some config failed
    data = json.loads(out.read_text())['results']
    assert set(data) == set(map(str, bad))
    assert all('exit status' in r['error'] for r in data.values())
    assert 'failed: exit status' in proc.stdout


def test_every_backend_gets_a_row(tmp_path):
    backends = ['torch', 'torch-bf16', 'torch-fused', 'torch-grid-sample'] + [
        name for name in ('onnxruntime', 'openvino', 'openvino-int8')
        if importlib.util.find_spec(name.split('-')[0])
        and importlib.util.find_spec('onnx')
    ]
    out = tmp_path / 'bench.json'
    proc = run_tool_script(TOOL, SMALL, *TINY, '--no-train', '--no-flops',
                           '--json', out, '--backend', *backends)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())['results'][SMALL]
    assert list(result['backends']) == backends
    for backend, timed in result['backends'].items():
        assert timed['latency_median_s'] > 0
        # no official code timed: no ratio
        assert (f"| monodgp_r18_kitti.py | {backend} | "
                f"{timed['latency_median_s']:.3f} / ") in proc.stdout
        assert f"{timed['latency_max_s']:.3f} | - |" in proc.stdout


def test_backends_and_the_official_ratio(tmp_path):
    """The official code is timed in the same run (here a stand-in
    harness) and each backend's row shows its ratio (the rows of the
    exported backends are those of the test above)."""
    backends = ['torch', 'torch-fused']
    root, harness = fake_official(tmp_path)
    out = tmp_path / 'bench.json'
    proc = run_tool_script(
        TOOL, SMALL, '--shape', '384', '1280', '--runs', '1', '--warmup',
        '0', '--threads', '1', '--no-train', '--no-flops', '--json', out,
        '--backend', *backends, '--official', root, '--official-harness',
        harness)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data['official']['latency_median_s'] == 2.0
    assert data['official']['threads'] == 1
    # timed before and after the plugin, the runs pooled
    assert data['official']['latency_runs'] == 2
    assert data['official']['latency_median_after_s'] == 2.0
    result = data['results'][SMALL]
    assert list(result['backends']) == backends
    printed = proc.stdout
    assert '| official MonoDGP | torch fake | 2.000 / 1.500 / 2.500 | 1.00 |' \
        in printed
    for backend, timed in result['backends'].items():
        ratio = timed['latency_median_s'] / 2.0
        assert f'| {backend} | ' in printed
        assert f'| {ratio:.2f} |' in printed
    assert 'ratio to official' in printed and \
        '| official MonoDGP | 40' not in printed  # --no-train


def test_official_training_step_beside_the_plugin(tmp_path):
    """Without --no-train the official step is timed too (before and after
    the plugin, its warm-up step dropped) and the plugin's gets a ratio."""
    root, harness = fake_official(tmp_path)
    out = tmp_path / 'bench.json'
    proc = run_tool_script(
        TOOL, SMALL, '--shape', '384', '1280', '--runs', '1', '--warmup',
        '0', '--threads', '2', '--train-batch', '1', '--train-runs', '2',
        '--no-flops', '--json', out, '--official', root,
        '--official-harness', harness)
    assert proc.returncode == 0, proc.stderr
    official = json.loads(out.read_text())['official']
    assert official['train_step_times_s'] == [40.0, 41.0] * 2
    assert official['train_step_median_s'] == 40.5
    step = json.loads(out.read_text())['results'][SMALL]['train_steps']['1']
    assert '| official MonoDGP | | 40.50 / 40.00 / 41.00 | 1.00 |' \
        in proc.stdout
    assert f"| {step['median_s'] / 40.5:.2f} |" in proc.stdout


def test_the_sparse_sampler_beside_the_one_it_replaces(tmp_path):
    """``torch-grid-sample`` times inference and the training step with
    mmcv's fallback sampler, beside the default sparse one, in one run."""
    out = tmp_path / 'bench.json'
    proc = run_tool_script(TOOL, SMALL, *TINY, '--no-flops', '--train-batch',
                           '1', '--train-runs', '1', '--json', out,
                           '--backend', 'torch', 'torch-grid-sample')
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())['results'][SMALL]
    assert list(result['backends']) == ['torch', 'torch-grid-sample']
    steps = result['train_steps_by_backend']
    assert list(steps) == ['torch', 'torch-grid-sample']
    for backend, by_batch in steps.items():
        median = by_batch['1']['median_s']
        assert median > 0
        assert (f'| monodgp_r18_kitti.py | {backend} | {median:.2f} / '
                in proc.stdout)
