# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The benchmark's measurements (``analysis/benchmark.py``): the configs it
expands to, what the official timing and the runtime backends need."""
import pytest

from model_utils import PEERS, fake_official
from projects.MonoDGP.benchmarks import benchmark


def test_expand_configs_skips_bases():
    found = benchmark.expand_configs(['projects/MonoDGP/configs', 'configs'])
    assert 'projects/MonoDGP/configs/monodgp_kitti.py' in found
    assert all('_base_' not in p for p in found)
    assert set(PEERS) <= set(found)


def test_official_needs_its_venv_and_shape(tmp_path):
    root, harness = fake_official(tmp_path)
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


def test_environment_records_glibc_malloc_settings(monkeypatch):
    settings = benchmark.BenchmarkSettings()
    monkeypatch.delenv('GLIBC_TUNABLES', raising=False)
    assert 'glibc_tunables' not in benchmark.environment(settings)
    monkeypatch.setenv('GLIBC_TUNABLES', 'glibc.malloc.mmap_max=0')
    assert benchmark.environment(settings)['glibc_tunables'] == \
        'glibc.malloc.mmap_max=0'
