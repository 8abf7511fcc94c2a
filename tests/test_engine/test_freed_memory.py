# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""keep_freed_memory: a freed large block stays in the process.

Each case runs in its own process, since the setting is process-wide."""
import pytest

from model_utils import REPO
from script_runs import run_script
from projects.MonoDGP.monodgp.engine.freed_memory import on_glibc

PROBE = f"""
import resource
import sys
sys.path.insert(0, {str(REPO)!r})
import torch
from projects.MonoDGP.monodgp.engine.freed_memory import keep_freed_memory

def resident_mib():
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20

kept = sys.argv[1] == 'keep' and keep_freed_memory()
block = torch.empty(96 * 2**20, dtype=torch.uint8)  # above glibc's mmap limit
block.fill_(1)
in_use = resident_mib()
del block
print(kept, in_use - resident_mib())
"""


@pytest.mark.skipif(not on_glibc(), reason='glibc only')
def test_a_freed_block_stays_resident_only_when_kept(tmp_path):
    probe = tmp_path / 'probe.py'
    probe.write_text(PROBE)
    rows = {}
    for case in ('default', 'keep'):
        done = run_script(probe, case, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        kept, released = done.stdout.split()
        rows[case] = (kept, float(released))
    # by default the 96 MiB block goes back to the kernel when freed; kept,
    # it stays resident
    assert rows['default'][0] == 'False' and rows['default'][1] > 80
    assert rows['keep'][0] == 'True' and rows['keep'][1] < 16
