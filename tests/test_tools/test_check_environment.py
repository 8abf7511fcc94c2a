# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""tools/check_environment.py: what tools/install.sh does about torch and
mmcv, for every kind of machine, from faked facts (``--facts``); the real
facts of this machine; tools/build_wheelhouse.sh's commands."""
import json
import os
import os.path as osp
import re
import shlex
import subprocess
import sys

import pytest
import torch

from model_utils import REPO, run_tool_script

TOOL = 'check_environment.py'
CPU_TORCH = dict(version='2.13.0+cpu', cuda=None, gpu=False)
CUDA_TORCH = dict(version='2.1.2+cu121', cuda='12.1', gpu=False)
GPU_TORCH = dict(CUDA_TORCH, gpu=True)
CPU_MMCV = dict(version='2.1.0', ext_error=None,
                compiled_cuda='not available', kernel=None)
CUDA_MMCV = dict(CPU_MMCV, compiled_cuda='12.1')


def facts(torch=CPU_TORCH, mmcv=CPU_MMCV, nvcc='12.1', cuda_home='/cuda',
          **extra):
    return dict(python='3.11', torch=torch, mmcv=mmcv, nvcc_cuda=nvcc,
                cuda_home=cuda_home, torch_cuda_arch_list=None, **extra)


def decide(tmp_path, what='mmcv', *args, **kwargs):
    path = tmp_path / 'facts.json'
    path.write_text(json.dumps(facts(**kwargs)))
    proc = run_tool_script(TOOL, what, '--facts', path, *args)
    assert proc.returncode == 0, proc.stderr
    return dict(shlex.split(line)[0].split('=', 1)
                for line in proc.stdout.splitlines())


@pytest.mark.parametrize('case,kwargs,action,cuda,reason', [
    # a CPU torch: any mmcv 2.1.0 whose ops import
    ('cpu kept', dict(), 'keep', '0', ''),
    ('cpu, none', dict(mmcv=dict(CPU_MMCV, version=None)), 'build', '0',
     'not installed'),
    ('cpu, 2.2.0', dict(mmcv=dict(CPU_MMCV, version='2.2.0')), 'build', '0',
     'mmcv 2.2.0 is installed'),
    ('another torch', dict(mmcv=dict(
        CPU_MMCV, ext_error='mmcv/_ext.so: undefined symbol: _ZN3c104cuda')),
     'build', '0', 'undefined symbol'),
    # a CUDA torch: only CUDA ops of its CUDA major version
    ('cuda kept', dict(torch=CUDA_TORCH, mmcv=CUDA_MMCV), 'keep', '1', ''),
    ('cpu ops, cuda torch', dict(torch=CUDA_TORCH), 'build', '1',
     'compiled without CUDA'),
    ('cuda 11 ops', dict(torch=CUDA_TORCH,
                         mmcv=dict(CUDA_MMCV, compiled_cuda='11.8')),
     'build', '1', 'compiled with CUDA 11.8, torch with CUDA 12.1'),
    ('gpu, kernel runs', dict(torch=GPU_TORCH,
                              mmcv=dict(CUDA_MMCV, kernel='ok')),
     'keep', '1', ''),
    ('gpu, kernel fails', dict(torch=GPU_TORCH, mmcv=dict(
        CUDA_MMCV, kernel='RuntimeError: no kernel image')),
     'build', '1', 'no kernel image'),
    ('no nvcc', dict(torch=CUDA_TORCH, nvcc=None, cuda_home=None),
     'refuse', '1', 'no nvcc on PATH and CUDA_HOME is not set'),
    ('nvcc missing in CUDA_HOME', dict(torch=CUDA_TORCH, nvcc=None),
     'refuse', '1', 'no nvcc in CUDA_HOME=/cuda'),
    ('nvcc of another cuda', dict(torch=CUDA_TORCH, nvcc='13.0'),
     'refuse', '1', 'nvcc is CUDA 13.0 (/cuda), torch 2.1.2+cu121 is built '
     'with CUDA 12.1'),
    # torch outside requirements/supported.txt
    ('torch 2.0', dict(torch=dict(CPU_TORCH, version='2.0.1')), 'refuse',
     '0', 'torch 2.0.1 is outside the supported range torch>=2.1,<2.17'),
    ('torch 2.17', dict(torch=dict(CPU_TORCH, version='2.17.0')), 'refuse',
     '0', 'outside the supported range'),
    ('cuda 13 torch', dict(torch=dict(CUDA_TORCH, cuda='13.0')), 'refuse',
     '0', 'is a CUDA 13.0 build'),
])
def test_mmcv_decision(tmp_path, case, kwargs, action, cuda, reason):
    plan = decide(tmp_path, **kwargs)
    assert plan['action'] == action, (case, plan)
    assert plan['cuda'] == cuda or action == 'refuse', (case, plan)
    assert reason in plan['reason'], (case, plan)
    if action == 'refuse' and cuda == '1':
        assert '--cpu-ops-only' in plan['reason']  # the named way out


def test_cuda_build_without_a_gpu_forces_cuda(tmp_path):
    plan = decide(tmp_path, torch=CUDA_TORCH)
    assert plan['build_env'] == 'FORCE_CUDA=1'
    assert 'TORCH_CUDA_ARCH_LIST' in plan['note']
    path = tmp_path / 'facts.json'
    path.write_text(json.dumps(dict(facts(torch=CUDA_TORCH),
                                    torch_cuda_arch_list='8.0;9.0')))
    proc = run_tool_script(TOOL, 'mmcv', '--facts', path)
    assert "note=''" in proc.stdout  # the user's list: nothing to add
    # a visible GPU: torch's build finds its architecture itself
    plan = decide(tmp_path, torch=GPU_TORCH)
    assert plan['action'] == 'build' and plan['build_env'] == ''


def test_cpu_ops_only_accepts_cpu_ops_beside_a_cuda_torch(tmp_path):
    plan = decide(tmp_path, 'mmcv', '--cpu-ops-only', torch=CUDA_TORCH,
                  nvcc=None)
    assert plan['action'] == 'keep' and plan['cuda'] == '0'
    # it also lifts the CUDA range: no CUDA op is built
    plan = decide(tmp_path, 'mmcv', '--cpu-ops-only',
                  torch=dict(CUDA_TORCH, cuda='13.0'))
    assert plan['action'] == 'keep'


def test_wheel_plan_builds_whatever_is_installed(tmp_path):
    plan = decide(tmp_path, 'wheel', torch=CUDA_TORCH, mmcv=CUDA_MMCV)
    assert plan['action'] == 'build' and plan['cuda'] == '1'
    assert plan['build_env'] == 'FORCE_CUDA=1'
    plan = decide(tmp_path, 'wheel', torch=CUDA_TORCH, nvcc=None)
    assert plan['action'] == 'refuse' and 'no nvcc' in plan['reason']
    plan = decide(tmp_path, 'wheel')
    assert plan['action'] == 'build' and plan['cuda'] == '0'


@pytest.mark.parametrize('version,ok', [
    ('2.1.0', True), ('2.1.2+cu121', True), ('2.16.0', True),
    ('2.0.1', False), ('2.17.0', False)])
def test_torch_check_exits_with_one_line(tmp_path, version, ok):
    path = tmp_path / 'facts.json'
    path.write_text(json.dumps(facts(torch=dict(CPU_TORCH,
                                                version=version))))
    proc = run_tool_script(TOOL, 'torch', '--facts', path)
    assert proc.returncode == (0 if ok else 1)
    assert proc.stderr.count('\n') == (0 if ok else 1), proc.stderr


#: How this test machine was installed: a CUDA build of torch (PyPI's) on a
#: machine without a GPU gets CPU ops
CPU_MACHINE = () if torch.cuda.is_available() else ('--cpu-ops-only', )


def test_this_machine_is_supported_and_keeps_its_mmcv():
    """The real facts: this test environment was installed by
    tools/install.sh, so its torch passes and its mmcv is kept."""
    proc = run_tool_script(TOOL, 'facts')
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout)
    import mmcv
    assert found['torch']['version'] == torch.__version__
    assert found['mmcv']['version'] == mmcv.__version__
    proc = run_tool_script(TOOL, 'torch', *CPU_MACHINE)
    assert proc.returncode == 0, proc.stderr
    proc = run_tool_script(TOOL, 'mmcv', *CPU_MACHINE)
    assert 'action=keep' in proc.stdout, proc.stdout


def test_the_pinned_torch_is_supported(tmp_path):
    pinned = re.search(r'^torch==(\S+)', open(osp.join(
        REPO, 'requirements', 'torch.txt')).read(), re.M).group(1)
    path = tmp_path / 'facts.json'
    path.write_text(json.dumps(facts(torch=dict(CPU_TORCH, version=pinned))))
    assert run_tool_script(TOOL, 'torch', '--facts', path).returncode == 0


def test_wheelhouse_script_downloads_every_requirement(tmp_path):
    proc = subprocess.run(
        ['bash', osp.join(REPO, 'tools', 'build_wheelhouse.sh'),
         str(tmp_path / 'wheels'), '--dry-run', *CPU_MACHINE],
        capture_output=True, text=True, timeout=300,
        env=dict(os.environ, PYTHON=sys.executable))
    assert proc.returncode == 0, proc.stderr
    download = next(line for line in proc.stdout.splitlines()
                    if ' pip download ' in line)
    for name in ('build', 'runtime', 'tests', 'deploy'):
        assert f'-r requirements/{name}.txt' in download
    assert 'pip wheel' in proc.stdout and '--no-binary mmcv' in proc.stdout
    assert 'PIP_NO_INDEX=1 PIP_FIND_LINKS=' in proc.stdout


def test_an_op_that_crashes_is_found(tmp_path):
    """An mmcv whose ops import but crash (what a build against another
    torch can do): the probe's child dies in the op and the installer is
    told to rebuild, naming the op."""
    ops = tmp_path / 'mmcv' / 'ops'
    ops.mkdir(parents=True)
    (tmp_path / 'mmcv' / '__init__.py').write_text("__version__ = '2.1.0'\n")
    (tmp_path / 'mmcv' / '_ext.py').write_text('')
    (ops / '__init__.py').write_text(
        'import ctypes\n'
        "def get_compiling_cuda_version(): return 'not available'\n"
        'def nms(*args): ctypes.string_at(0)  # a segmentation fault\n')
    proc = subprocess.run(
        [sys.executable, osp.join(REPO, 'tools', TOOL), 'mmcv',
         *CPU_MACHINE],
        env=dict(os.environ, PYTHONPATH=str(tmp_path)), capture_output=True,
        text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'action=build' in proc.stdout
    assert 'crashed in mmcv.ops.nms' in proc.stdout
