# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The set-up scripts: README's commands, CI and the prerequisite checks
(``tools/run.sh``, ``tools/install.sh``, ``tools/prerequisites.sh``)."""
import os
import os.path as osp
import re
import subprocess
import sys

import pytest

from model_utils import REPO


def _check(call, tmp_path, **env):
    """Run one check of ``tools/prerequisites.sh``; (exit code, stderr)."""
    proc = subprocess.run(
        ['bash', '-c', f'tag=[t]; . tools/prerequisites.sh; {call}'],
        cwd=REPO, env=dict(os.environ, **env), capture_output=True,
        text=True, timeout=60)
    return proc.returncode, proc.stderr


def test_ci_runs_the_readme_test_command():
    readme = open(osp.join(REPO, 'README.md')).read()
    commands = re.findall(r'^(bash tools/run\.sh (?:demo|test))\b', readme,
                          re.M)
    assert commands[:2] == ['bash tools/run.sh demo', 'bash tools/run.sh test']
    ci = open(osp.join(REPO, '.ci', 'run')).read()
    assert 'bash tools/run.sh test --find-links ../shared/wheels\n' in ci


def _fake_python(tmp_path, version):
    fake = tmp_path / 'python3'
    fake.write_text(f'#!/bin/sh\necho {version}\n')
    fake.chmod(0o755)
    return fake


@pytest.mark.parametrize('version,word', [('3.7', 'too old'),
                                          ('3.8', 'too old'),
                                          ('3.13', 'too new')])
def test_python_outside_the_range_fails_in_one_line(tmp_path, version, word):
    code, err = _check(f'require_python {_fake_python(tmp_path, version)}',
                       tmp_path)
    assert code == 1 and err.count('\n') == 1
    assert f'Python {version}' in err and word in err
    assert '>=3.9,<3.13' in err  # pyproject.toml's requires-python


@pytest.mark.parametrize('version', ['3.9', '3.12'])
def test_python_inside_the_range_passes(tmp_path, version):
    fake = _fake_python(tmp_path, version)
    assert _check(f'require_python {fake}', tmp_path) == (0, '')


def test_missing_python_fails_in_one_line(tmp_path):
    code, err = _check(f'require_python {tmp_path}/none', tmp_path)
    assert code == 1 and err.count('\n') == 1 and 'no Python' in err


def test_current_python_passes(tmp_path):
    assert _check(f'require_python {sys.executable}', tmp_path) == (0, '')


def test_no_space_fails_in_one_line(tmp_path):
    code, err = _check(f'require_space {tmp_path} 1000000', tmp_path)
    assert code == 1 and err.count('\n') == 1 and 'no space left' in err


def test_no_compiler_fails_in_one_line(tmp_path):
    code, err = _check(f'require_compiler {sys.executable}', tmp_path,
                       CXX=str(tmp_path / 'no-c++'))
    assert code == 1 and err.count('\n') == 1
    assert 'no C++ compiler' in err and '--find-links' in err


def test_run_without_a_verb_prints_usage():
    proc = subprocess.run(['bash', osp.join(REPO, 'tools', 'run.sh')],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.startswith('usage:')


def test_readme_table_states_the_supported_ranges():
    """The README's table says the ranges the installer enforces, from
    the files it reads them from."""
    readme = open(osp.join(REPO, 'README.md')).read()
    rows = dict(
        (line.split('|')[1].strip(), line.split('|')[2].strip())
        for line in readme.splitlines()
        if line.startswith('| ') and line.count('|') == 4)
    python = re.search(r'^requires-python = "(.*)"', open(
        osp.join(REPO, 'pyproject.toml')).read(), re.M).group(1)
    supported = open(osp.join(REPO, 'requirements', 'supported.txt')).read()
    torch_range = re.search(r'^torch(\S+)', supported, re.M).group(1)
    cuda_range = re.search(r'^cuda(\S+)', supported, re.M).group(1)
    mmcv = re.search(r'^mmcv(==\S+)', open(
        osp.join(REPO, 'requirements', 'mmcv.txt')).read(), re.M).group(1)
    assert rows['Python'] == f'`{python}`'
    assert rows['torch'] == f'`{torch_range}`'
    assert rows['CUDA of a CUDA torch and of nvcc'] == f'`{cuda_range}`'
    assert rows['mmcv'].startswith(f'`{mmcv}`')


def test_ci_runs_the_suite_in_the_torch21_environment():
    ci = open(osp.join(REPO, '.ci', 'run')).read()
    assert 'bash tools/run.sh test-torch2.1 --find-links ' \
        '../shared/wheels/torch2.1\n' in ci
    pinned = open(osp.join(REPO, 'requirements', 'torch2.1.txt')).read()
    assert re.search(r'^torch==2\.1\.\d+', pinned, re.M)
