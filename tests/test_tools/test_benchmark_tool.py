# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Tests of ``tools/analysis_tools/benchmark.py``, of its measurements
(``projects.MonoDGP.monodgp.analysis``) and of the peer configs in
``configs/``.

The fast tests run the tool on the smallest MonoDGP config at 64x128 with
two timed runs and no training step, and build SMOKE / PGD / MonoFlex with
one tiny forward each; the training steps and profiles are ``slow``.
"""
import importlib.util
import json
import sys

import pytest
import torch
from mmengine.config import Config

from model_utils import run_tool_script
from projects.MonoDGP.monodgp.analysis import (benchmark, model_calls,
                                               synthetic_batch)

TOOL = 'analysis_tools/benchmark.py'

SMALL = 'projects/MonoDGP/configs/backbones/monodgp_r18_kitti.py'
PEERS = [
    'configs/smoke_dla34_kitti-mono3d.py',
    'configs/pgd_r101_kitti-mono3d.py',
    'configs/monoflex_dla34_kitti-mono3d.py',
]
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
    result = _run(tmp_path, SMALL, '--no-train')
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


def test_expand_configs_skips_bases():
    found = benchmark.expand_configs(['projects/MonoDGP/configs', 'configs'])
    assert 'projects/MonoDGP/configs/monodgp_kitti.py' in found
    assert all('_base_' not in p for p in found)
    assert set(PEERS) <= set(found)


def test_samples_carry_the_peer_metainfo():
    inputs, samples = synthetic_batch.make_batch(2, (64, 128), num_gts=3)
    assert inputs['imgs'].shape == (2, 3, 64, 128)
    meta = samples[0].metainfo
    for key in ('cam2img', 'trans_mat', 'affine_aug', 'pad_shape',
                'img_shape', 'scale_factor', 'box_type_3d'):
        assert key in meta
    assert len(samples[1].gt_instances_3d) == 3
    assert samples[1].gt_region_mask.shape == (64, 128)


def test_samples_carry_the_trans_mat_each_model_reads():
    """MonoDGP decodes through ``trans_mat`` (original -> input pixels):
    the synthetic original is the input, so its 2D heights and geometric
    depth must come out unscaled; SMOKE's heads read image -> heatmap."""
    from projects.MonoDGP.monodgp.geometry_error_coder import original_height
    from projects.MonoDGP.monodgp.monodgp import MonoDGP
    model = MonoDGP.__new__(MonoDGP)
    stride = synthetic_batch.trans_mat_stride(model)
    _, samples = synthetic_batch.make_batch(1, (64, 128),
                                            trans_mat_stride=stride)
    assert original_height(samples[0].metainfo, 'trans_mat') == 64
    assert synthetic_batch.trans_mat_stride(object()) == 4
    _, samples = synthetic_batch.make_batch(1, (64, 128))
    assert samples[0].metainfo['trans_mat'][0, 0] == 0.25


@pytest.mark.parametrize('path', PEERS)
def test_peer_config_settings(path):
    cfg = Config.fromfile(path)
    assert cfg.custom_imports['imports'] == ['projects.MonoDGP.monodgp']
    assert cfg.train_dataloader.dataset.data_root == 'data/kitti/'
    assert cfg.test_dataloader.dataset.data_root == 'data/kitti/'
    # mmdet3d's KittiMetric scoring, with the CPU rotated IoU
    assert cfg.val_evaluator.type == 'MonoDGPKittiMetric'
    assert cfg.val_evaluator.protocol == 'mmdet3d'
    assert cfg.test_evaluator.ann_file == 'data/kitti/kitti_infos_val.pkl'
    pipelines = (cfg.train_dataloader.dataset.pipeline,
                 cfg.test_dataloader.dataset.pipeline)
    for pipeline in pipelines:  # no resize that leaves cam2img unscaled
        assert not {'Resize', 'mmdet.Resize'} & {t.type for t in pipeline}
    assert cfg.model.backbone.init_cfg.type == 'Pretrained'


@pytest.mark.parametrize('path', PEERS)
def test_peer_builds_and_runs_tiny_forward(path):
    cfg = model_calls.load_config(path)
    assert cfg.model.backbone.init_cfg is None
    model = model_calls.build_model(cfg).eval()
    inputs, samples = synthetic_batch.make_batch(1, (64, 128))
    with torch.no_grad():
        out = model_calls.predict(model, inputs, samples)
    tensors = model_calls.output_tensors(out)
    if tensors:  # MonoFlex: the head's raw outputs
        assert all(torch.isfinite(t).all() for t in tensors)
    else:
        assert len(out) == 1 and 'pred_instances_3d' in out[0]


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


#: a stand-in for official_cpu_harness.py: writes its latency JSON
FAKE_HARNESS = '''
import json, os, sys
args = sys.argv[1:]
threads = args[args.index('--threads') + 1]
runs = int(args[args.index('--runs') + 1])
with open(os.path.join(os.environ['MONODGP_RESULTS'], 'latency.json'),
          'w') as f:
    json.dump({'by_threads': {threads: {'median_s': 2.0, 'min_s': 1.5,
                                        'max_s': 2.5,
                                        'times_s': [2.0] * runs}},
               '_env': {'torch': 'fake'}}, f)
'''


def _fake_official(tmp_path):
    root = tmp_path / 'official'
    (root / 'venv' / 'bin').mkdir(parents=True)
    (root / 'venv' / 'bin' / 'python').symlink_to(sys.executable)
    harness = tmp_path / 'harness.py'
    harness.write_text(FAKE_HARNESS)
    return root, harness


def test_backends_and_the_official_ratio(tmp_path):
    """Every backend gets a row; the official code is timed in the same
    run (here a stand-in harness) and each row shows its ratio."""
    backends = ['torch', 'torch-bf16'] + [
        name for name in ('onnxruntime', 'openvino')
        if importlib.util.find_spec(name) and importlib.util.find_spec('onnx')
    ]
    root, harness = _fake_official(tmp_path)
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
    result = data['results'][SMALL]
    assert list(result['backends']) == backends
    printed = proc.stdout
    assert '| official MonoDGP | torch fake | 2.000 / 1.500 / 2.500 | 1.00 |' \
        in printed
    for backend, timed in result['backends'].items():
        ratio = timed['latency_median_s'] / 2.0
        assert f'| {backend} | ' in printed
        assert f'| {ratio:.2f} |' in printed


def test_official_needs_its_venv_and_shape(tmp_path):
    root, harness = _fake_official(tmp_path)
    with pytest.raises(ValueError, match='384x1280'):
        benchmark.official_latency(benchmark.BenchmarkSettings(
            shape=(64, 128), official=str(root),
            official_harness=str(harness)))
    with pytest.raises(ValueError, match='venv'):
        benchmark.official_latency(benchmark.BenchmarkSettings(
            official=str(tmp_path), official_harness=str(harness)))


def test_runtime_backend_needs_a_monodgp_config():
    settings = benchmark.BenchmarkSettings(
        shape=(64, 128), runs=2, warmup=1, no_train=True, no_flops=True,
        backend=('torch-bf16', ))
    with pytest.raises(ValueError, match='MonoDGP'):
        benchmark.benchmark_config(PEERS[0], settings)
