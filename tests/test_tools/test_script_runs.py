# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``script_runs.run_script``, the tests' way to run a tool: a forked run
behaves as a fresh interpreter's run of the same script."""
import json
import subprocess
import sys

import pytest

import script_runs

PROBE = '''
import json, os, random, sys, threading, time
import numpy as np
def late():
    time.sleep(0.2)
    print('thread done', flush=True)
threading.Thread(target=late).start()
print(json.dumps(dict(argv=sys.argv, cwd=os.getcwd(), path0=sys.path[0],
                      name=__name__, file=__file__, mmdet3d='mmdet3d' in
                      sys.modules, draw=[random.random(),
                                         float(np.random.rand())])))
print('to stderr', file=sys.stderr)
if sys.argv[1] == 'raise':
    raise ValueError('bad input')
sys.exit(int(sys.argv[1]))
'''


def _probe(tmp_path):
    folder = tmp_path / 'scripts'
    folder.mkdir()
    script = folder / 'probe.py'
    script.write_text(PROBE)
    return script


def _fresh(script, *args, cwd):
    return subprocess.run([sys.executable, str(script), *args], cwd=cwd,
                          capture_output=True, text=True)


def test_forked_run_is_the_fresh_run(tmp_path):
    script = _probe(tmp_path)
    if script_runs._get_server() is None:
        pytest.skip('runs start fresh interpreters (MONODGP_TEST_FORK=0)')
    forked = script_runs.run_script(script, '3', cwd=tmp_path)
    fresh = _fresh(script, '3', cwd=tmp_path)
    assert forked.returncode == fresh.returncode == 3
    assert forked.stderr == fresh.stderr == 'to stderr\n'
    (out, thread), (fresh_out, fresh_thread) = (
        p.stdout.splitlines() for p in (forked, fresh))
    assert thread == fresh_thread == 'thread done'  # joined before exit
    out, fresh_out = json.loads(out), json.loads(fresh_out)
    assert out['mmdet3d']  # imported before the fork
    for key in ('argv', 'cwd', 'path0', 'name', 'file'):
        assert out[key] == fresh_out[key], key
    again = json.loads(
        script_runs.run_script(script, '0',
                               cwd=tmp_path).stdout.splitlines()[0])
    # each run seeds Python's and numpy's generators afresh
    assert again['draw'][0] != out['draw'][0]
    assert again['draw'][1] != out['draw'][1]


def test_uncaught_exception_exits_1_with_its_traceback(tmp_path):
    script = _probe(tmp_path)
    forked = script_runs.run_script(script, 'raise', cwd=tmp_path)
    assert forked.returncode == 1
    assert forked.stderr.splitlines()[-1] == 'ValueError: bad input'
    assert 'Traceback (most recent call last)' in forked.stderr


def test_other_arguments_run_a_fresh_interpreter(tmp_path):
    script = _probe(tmp_path)
    done = script_runs.run_script(script, '0', cwd=tmp_path, timeout=60)
    assert done.returncode == 0
    assert not json.loads(done.stdout.splitlines()[0])['mmdet3d']
