# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The set-up scripts: README's commands, CI and the prerequisite checks
(``tools/run.sh``, ``tools/install.sh``, ``tools/prerequisites.sh``)."""
import os
import os.path as osp
import re
import subprocess
import sys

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


def test_old_python_fails_in_one_line(tmp_path):
    fake = tmp_path / 'python3'
    fake.write_text('#!/bin/sh\necho 3.7\n')
    fake.chmod(0o755)
    code, err = _check(f'require_python {fake}', tmp_path)
    assert code == 1
    assert err.count('\n') == 1 and 'Python 3.7' in err and '3.8+' in err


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
