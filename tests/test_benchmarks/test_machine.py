# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The header of a benchmark's ``--markdown`` file
(``projects/MonoDGP/benchmarks/machine.py``)."""
import datetime

from projects.MonoDGP.benchmarks import machine


def test_header_names_date_machine_command_and_versions(monkeypatch):
    monkeypatch.setattr(machine, 'cpu_model', lambda: 'Some CPU')
    monkeypatch.setattr(machine, 'cpu_flags', lambda: ['avx2', 'amx_bf16'])
    started = datetime.datetime(2026, 12, 24, 9, 30,
                                tzinfo=datetime.timezone.utc)
    header = machine.markdown_header(
        'Benchmark', argv=['tools/x.py', 'a b', '--runs', '3'],
        packages=('torch', 'no-such-package'), started=started,
        load_before=0.5)
    lines = header.splitlines()
    assert lines[0] == '#### Benchmark'
    assert '- date: 2026-12-24 09:30 UTC' in lines
    assert any(line.startswith('- machine: Some CPU, ') and
               line.endswith('avx2 amx_bf16; load average 0.50 at the start')
               for line in lines)
    assert "- command: `python tools/x.py 'a b' --runs 3`" in lines
    versions = [line for line in lines if line.startswith('- versions: ')]
    assert versions[0].startswith('- versions: Python ')
    assert ', torch ' in versions[0] and 'no-such-package' not in header


def test_flags_are_the_cpus_own(monkeypatch, tmp_path):
    info = tmp_path / 'cpuinfo'
    info.write_text('model name\t: X\nflags\t\t: fpu avx2 avx512f sse\n')
    real_open = open
    monkeypatch.setattr(
        'builtins.open', lambda path, *a, **k: real_open(
            info if path == '/proc/cpuinfo' else path, *a, **k))
    assert machine.cpu_flags() == ['avx2', 'avx512f']
    assert machine.cpu_model() == 'X'


def test_the_file_is_the_header_and_what_was_printed(tmp_path):
    path = tmp_path / 'sub' / 'table.md'
    machine.write_markdown(str(path), '#### T\n', '| a |\n|---|\n\n')
    assert path.read_text() == '#### T\n\n| a |\n|---|\n'
