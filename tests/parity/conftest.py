# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Parity tests: the unmodified official MonoDGP code against the plugin on
the same input, value by value.

The official code runs on CPU in its own virtual environment, with the
import-time patches of ``../shared/tools/official_cpu_harness.py`` (its
docstring has the set-up: ``$OFFICIAL_DIR/MonoDGP`` is the official
repository, ``$OFFICIAL_DIR/venv`` its venv). The scripts it runs are in
``tests/parity/official/``; they write their results into a file that the
test compares with the plugin's. Run them all with::

    OFFICIAL_DIR=... python -m pytest -m slow tests/parity

Every test skips when ``OFFICIAL_DIR``, its venv, the repository or the
harness (``OFFICIAL_HARNESS`` overrides its path) is absent.
"""
import os
import os.path as osp
import subprocess
from typing import Sequence

import pytest

REPO = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
OFFICIAL_SCRIPTS = osp.join(osp.dirname(osp.abspath(__file__)), 'official')
DEFAULT_HARNESS = osp.join(REPO, '..', 'shared', 'tools',
                           'official_cpu_harness.py')
#: One official script may run a model forward and backward on CPU.
TIMEOUT_S = 1800


class OfficialCode:
    """Runs the scripts of ``tests/parity/official`` with the official
    venv's python."""

    def __init__(self, root: str, harness: str) -> None:
        self.root = root
        self.python = osp.join(root, 'venv', 'bin', 'python')
        self.repo = osp.join(root, 'MonoDGP')
        self.harness = harness

    def run(self, script: str, *args: str) -> str:
        """Run ``official/<script>.py ARGS``; return its stdout.

        Raises:
            AssertionError: With the script's stderr, if it fails.
        """
        return self.run_file(osp.join(OFFICIAL_SCRIPTS, f'{script}.py'),
                             *args)

    def run_file(self, path: str, *args: str) -> str:
        """Run the python file ``path`` with the official venv."""
        env = dict(os.environ, OFFICIAL_DIR=self.root,
                   MONODGP_ROOT=self.repo, OFFICIAL_HARNESS=self.harness,
                   PYTHONPATH=OFFICIAL_SCRIPTS)
        done = subprocess.run([self.python, path, *map(str, args)],
                              env=env, capture_output=True, text=True,
                              timeout=TIMEOUT_S)
        assert done.returncode == 0, (
            f'official run of {osp.basename(path)} failed:\n'
            f'{done.stderr[-4000:]}')
        return done.stdout

    def write_golden(self, path: str, perturb_seed: int = 1) -> str:
        """The official model with seeded weight noise, its input and raw
        outputs (``tools/analysis_tools/compare_official_outputs.py
        --write-golden``)."""
        self.run_file(
            osp.join(REPO, 'tools', 'analysis_tools',
                     'compare_official_outputs.py'),
            '--write-golden', path, '--perturb-seed', perturb_seed,
            '--harness', self.harness)
        return path


def _missing(root: str, harness: str) -> Sequence[str]:
    official = OfficialCode(root, harness)
    return [path for path in (official.python, official.repo, harness)
            if not osp.exists(path)]


@pytest.fixture(scope='session')
def official() -> OfficialCode:
    """The official code, or a skip saying what is missing."""
    root = os.environ.get('OFFICIAL_DIR')
    if not root:
        pytest.skip('OFFICIAL_DIR is not set: no official MonoDGP code to '
                    'compare with (see tests/parity/conftest.py)')
    harness = os.environ.get('OFFICIAL_HARNESS', DEFAULT_HARNESS)
    missing = _missing(root, harness)
    if missing:
        pytest.skip(f'official code incomplete, missing: {missing}')
    return OfficialCode(root, harness)
