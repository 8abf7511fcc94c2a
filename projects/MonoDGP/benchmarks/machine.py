# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The machine and software a measurement ran on, and the header a
benchmark tool's ``--markdown`` file starts with (date, machine, command,
versions), so that a table pasted into the docs says where it came from."""
import datetime
import importlib.metadata
import os
import os.path as osp
import platform
import shlex
import sys
from typing import Iterable, Sequence

__all__ = ['ISA_FLAGS', 'PACKAGES', 'cpu_model', 'cpu_flags', 'versions',
           'command_line', 'markdown_header', 'write_markdown',
           'add_markdown_argument']

#: The CPU features the timings depend on (oneDNN's kernels, bfloat16 and
#: int8 paths), in the order they are reported.
ISA_FLAGS = ('avx2', 'avx512f', 'avx512_vnni', 'avx_vnni', 'avx512_bf16',
             'amx_tile', 'amx_bf16', 'amx_int8')
#: The packages whose versions a report names (those installed).
PACKAGES = ('torch', 'mmcv', 'mmengine', 'mmdet', 'mmdet3d', 'numpy',
            'numba', 'onnxruntime', 'openvino')


def _cpuinfo_field(name: str):
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith(name):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return None


def cpu_model() -> str:
    """The CPU's model name (Linux), else the platform's machine."""
    return (_cpuinfo_field('model name') or platform.processor()
            or platform.machine())


def cpu_flags(wanted: Sequence[str] = ISA_FLAGS) -> list:
    """Which of ``wanted`` the CPU has (Linux; empty elsewhere)."""
    flags = set((_cpuinfo_field('flags') or '').split())
    return [flag for flag in wanted if flag in flags]


def versions(packages: Iterable[str] = PACKAGES) -> str:
    """``Python 3.11.9, torch 2.13.0+cpu, ...`` for the installed ones."""
    found = [f'Python {platform.python_version()}']
    for name in packages:
        try:
            found.append(f'{name} {importlib.metadata.version(name)}')
        except importlib.metadata.PackageNotFoundError:
            continue
    return ', '.join(found)


def command_line(argv: Sequence[str] = None) -> str:
    """The command that is running, as one would type it again."""
    argv = list(sys.argv if argv is None else argv)
    script = argv[0]
    if osp.isabs(script):
        try:
            script = osp.relpath(script)
        except ValueError:  # another drive
            pass
    return ' '.join(['python', shlex.quote(script)] +
                    [shlex.quote(a) for a in argv[1:]])


def markdown_header(title: str, argv: Sequence[str] = None,
                    packages: Iterable[str] = PACKAGES,
                    started: datetime.datetime = None,
                    load_before: float = None) -> str:
    """The lines a benchmark's markdown file starts with."""
    started = started or datetime.datetime.now(datetime.timezone.utc)
    flags = ' '.join(cpu_flags()) or 'none of ' + ' '.join(ISA_FLAGS)
    load = '' if load_before is None else \
        f'; load average {load_before:.2f} at the start'
    return '\n'.join([
        f'#### {title}', '',
        f'- date: {started:%Y-%m-%d %H:%M} UTC',
        f'- machine: {cpu_model()}, {os.cpu_count()} logical CPUs; '
        f'{flags}{load}',
        f'- command: `{command_line(argv)}`',
        f'- versions: {versions(packages)}', ''
    ])


def write_markdown(path: str, header: str, body: str) -> None:
    """``header`` and ``body`` (what the tool printed) into ``path``."""
    folder = osp.dirname(osp.abspath(path))
    os.makedirs(folder, exist_ok=True)
    with open(path, 'w') as f:
        f.write(header + '\n' + body.rstrip('\n') + '\n')


def add_markdown_argument(parser) -> None:
    """The ``--markdown PATH`` flag every benchmark tool takes."""
    parser.add_argument(
        '--markdown', metavar='PATH',
        help='also write what is printed to PATH under a header (date, '
        'machine, command, versions), to paste whole into the docs')
