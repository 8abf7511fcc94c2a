# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""What tools/install.sh does about torch and mmcv, decided from facts.

    python tools/check_environment.py torch [--facts JSON]
    python tools/check_environment.py mmcv [--cpu-ops-only] [--facts JSON]
    python tools/check_environment.py wheel [--cpu-ops-only] [--facts JSON]
    python tools/check_environment.py facts [--cpu-ops-only]

``torch``: exit 0 when the installed torch (and, for a CUDA build, its CUDA)
is inside ``requirements/supported.txt``, else one line and exit 1.

``mmcv``: prints shell assignments for install.sh to ``eval``:
``action`` (``keep``: the installed mmcv is usable; ``build``: install it,
from a wheel pip finds or from source; ``refuse``: ``reason`` says what is
missing), ``cuda`` (1: its ops must be compiled with CUDA), ``build_env``
(``FORCE_CUDA=1`` when no GPU is visible), ``reason`` and ``note``. With a
CUDA build of torch, only an mmcv whose ops were compiled with CUDA (for
torch's CUDA major version) is kept, and, where a GPU is visible, only one
whose deformable-attention kernel runs and agrees with the CPU code;
``--cpu-ops-only`` accepts CPU ops for a machine that never trains on a
GPU. A build with CUDA needs nvcc (``$CUDA_HOME/bin/nvcc`` or on ``PATH``)
of torch's CUDA major version.

``wheel``: the same assignments for building an mmcv wheel for this torch
(``action`` is ``build`` or ``refuse``), for tools/build_wheelhouse.sh.

``facts``: the facts the decisions read, as JSON (``--facts`` takes such a
file instead of looking, which is how the tests give every case).

Only the standard library is imported here; torch and mmcv are probed in
child processes (a broken mmcv build can crash its importer).
"""
import argparse
import json
import os
import os.path as osp
import re
import shlex
import shutil
import subprocess
import sys

REPO = osp.dirname(osp.dirname(osp.abspath(__file__)))
SUPPORTED = osp.join(REPO, 'requirements', 'supported.txt')
MMCV_PIN = osp.join(REPO, 'requirements', 'mmcv.txt')
#: How to accept an mmcv without CUDA ops beside a CUDA build of torch.
CPU_ONLY_HINT = ('or pass --cpu-ops-only if this machine never trains on '
                 'a GPU')

#: Child process: torch's version, its CUDA and whether a GPU is visible.
TORCH_PROBE = '''
import json, torch
print(json.dumps(dict(version=torch.__version__, cuda=torch.version.cuda,
                      gpu=bool(torch.cuda.is_available()))))
'''
#: Child process: the installed mmcv, whether its ops import and run (an
#: op built against another torch can import and then crash: the facts
#: so far are printed first), the CUDA they were compiled with, and
#: (``gpu``) whether the deformable-attention kernel gives the CPU code's
#: values on the GPU.
MMCV_PROBE = '''
import json, sys
out = dict(version=None, ext_error=None, compiled_cuda=None, kernel=None)
try:
    import mmcv
    out['version'] = mmcv.__version__
    import mmcv._ext  # noqa: F401
    from mmcv.ops import get_compiling_cuda_version, nms
    out['compiled_cuda'] = get_compiling_cuda_version()
    print(json.dumps(dict(out, ext_error='crashed in mmcv.ops.nms')),
          flush=True)
    import torch
    boxes = torch.tensor([[0., 0., 10., 10.], [1., 1., 11., 11.],
                          [20., 20., 30., 30.]])
    _, keep = nms(boxes, torch.tensor([0.9, 0.8, 0.7]), 0.5)
    if keep.tolist() != [0, 2]:
        out['ext_error'] = f'mmcv.ops.nms kept {keep.tolist()}, not [0, 2]'
except Exception as err:  # noqa: BLE001
    if out['version'] is not None:
        out['ext_error'] = (str(err).splitlines() or [''])[0][:300] \\
            or type(err).__name__
if out['compiled_cuda'] not in (None, 'not available') and sys.argv[1:] \\
        == ['gpu']:
    print(json.dumps(dict(out, kernel='crashed')), flush=True)
    try:
        import torch
        from mmcv.ops.multi_scale_deform_attn import (
            MultiScaleDeformableAttnFunction,
            multi_scale_deformable_attn_pytorch)
        gen = torch.Generator().manual_seed(0)
        shapes = torch.tensor([[6, 8], [3, 4]])
        starts = torch.tensor([0, 48])
        value = torch.rand(1, 60, 2, 8, generator=gen)
        loc = torch.rand(1, 5, 2, 2, 2, 2, generator=gen) * 1.2 - 0.1
        weight = torch.rand(1, 5, 2, 2, 2, generator=gen)
        want = multi_scale_deformable_attn_pytorch(value, shapes, loc, weight)
        got = MultiScaleDeformableAttnFunction.apply(
            value.cuda(), shapes.cuda(), starts.cuda(), loc.cuda(),
            weight.cuda(), 64).cpu()
        diff = float((got - want).abs().max())
        out['kernel'] = 'ok' if diff < 1e-4 else f'{diff:.3g} off the CPU'
    except Exception as err:  # noqa: BLE001
        out['kernel'] = f'{type(err).__name__}: ' + \\
            (str(err).splitlines() or [''])[0][:200]
print(json.dumps(out))
'''


# ------------------------------------------------------------ versions
def version_tuple(text):
    """``'2.1.2+cu121'`` -> (2, 1, 2); ``'12.1'`` -> (12, 1)."""
    match = re.match(r'\d+(\.\d+)*', str(text).strip())
    if not match:
        raise ValueError(f'not a version: {text!r}')
    return tuple(int(part) for part in match.group(0).split('.'))


def in_range(version, spec):
    """Whether ``version`` meets every ``>=``, ``>``, ``<``, ``<=``,
    ``==`` clause of ``spec`` (``'>=2.1,<2.17'``), compared by release
    numbers (a shorter one padded with zeros)."""
    have = version_tuple(version)
    for clause in spec.split(','):
        op, bound = re.match(r'\s*(>=|<=|==|>|<)\s*(\S+)', clause).groups()
        bound = version_tuple(bound)
        width = max(len(have), len(bound))
        a = have + (0, ) * (width - len(have))
        b = bound + (0, ) * (width - len(bound))
        if not {'>=': a >= b, '<=': a <= b, '==': a == b, '>': a > b,
                '<': a < b}[op]:
            return False
    return True


def read_requirements(path):
    """``{name: spec}`` of a requirements file (comments dropped)."""
    out = {}
    with open(path) as f:
        for line in f:
            line = line.split('#')[0].strip()
            match = re.match(r'([A-Za-z0-9_.-]+)\s*([<>=!].*)', line)
            if match:
                out[match.group(1).lower()] = match.group(2).replace(' ', '')
    return out


def supported():
    """The ranges: ``torch`` and ``cuda`` of requirements/supported.txt,
    the ``mmcv`` pin of requirements/mmcv.txt."""
    ranges = read_requirements(SUPPORTED)
    ranges['mmcv'] = read_requirements(MMCV_PIN)['mmcv']
    return ranges


# --------------------------------------------------------------- facts
def _child_json(code, *args):
    """The last JSON line ``code`` printed, run in this interpreter (also
    when it crashed after printing it), or None."""
    proc = subprocess.run([sys.executable, '-c', code, *args],
                          capture_output=True, text=True)
    lines = proc.stdout.strip().splitlines()
    return json.loads(lines[-1]) if lines else None


def nvcc_facts():
    """``cuda_home`` and nvcc's CUDA release (None where there is none):
    ``$CUDA_HOME`` / ``$CUDA_PATH`` as torch's extension build reads them,
    else the toolkit of the nvcc on ``PATH``."""
    home = os.environ.get('CUDA_HOME') or os.environ.get('CUDA_PATH')
    nvcc = osp.join(home, 'bin', 'nvcc') if home else shutil.which('nvcc')
    if nvcc and not home:
        home = osp.dirname(osp.dirname(osp.realpath(nvcc)))
    release = None
    if nvcc and osp.isfile(nvcc):
        proc = subprocess.run([nvcc, '--version'], capture_output=True,
                              text=True)
        match = re.search(r'release (\d+\.\d+)', proc.stdout)
        release = match.group(1) if match else None
    return dict(cuda_home=home, nvcc_cuda=release)


def gather_facts(cpu_ops_only=False, with_mmcv=True):
    """Everything :func:`decide_mmcv` (``with_mmcv``) or
    :func:`check_torch` reads."""
    torch = _child_json(TORCH_PROBE)
    facts = dict(
        python=f'{sys.version_info[0]}.{sys.version_info[1]}', torch=torch,
        cpu_ops_only=cpu_ops_only,
        torch_cuda_arch_list=os.environ.get('TORCH_CUDA_ARCH_LIST'))
    facts.update(nvcc_facts())
    if with_mmcv:
        gpu = bool(torch and torch['gpu'])
        facts['mmcv'] = _child_json(MMCV_PROBE, *(['gpu'] if gpu else []))
    return facts


# ----------------------------------------------------------- decisions
def check_torch(facts, ranges):
    """One line of what is wrong with the torch of ``facts``, or None."""
    torch = facts['torch']
    where = ' (requirements/supported.txt)'
    if torch is None:
        return 'torch does not import in this environment'
    if not in_range(torch['version'], ranges['torch']):
        return (f"torch {torch['version']} is outside the supported range "
                f"torch{ranges['torch']}{where}: install a torch inside it")
    if torch['cuda'] and not facts.get('cpu_ops_only') and not in_range(
            torch['cuda'], ranges['cuda']):
        return (f"torch {torch['version']} is a CUDA {torch['cuda']} build; "
                f"mmcv's CUDA ops are supported for CUDA{ranges['cuda']}"
                f'{where}: install a torch built for one of those, '
                f'{CPU_ONLY_HINT}')
    return None


def _mmcv_problem(facts, ranges, want_cuda):
    """Why the installed mmcv cannot be kept, or None."""
    mmcv, torch = facts['mmcv'], facts['torch']
    if mmcv is None or mmcv['version'] is None:
        return 'mmcv is not installed'
    if not in_range(mmcv['version'], ranges['mmcv']):
        return f"mmcv {mmcv['version']} is installed, not mmcv{ranges['mmcv']}"
    if mmcv['ext_error']:
        return ("mmcv's compiled ops do not work here (built against another "
                f"torch?): {mmcv['ext_error']}")
    compiled = mmcv['compiled_cuda']
    if not want_cuda:
        return None
    if compiled in (None, 'not available'):
        return (f"mmcv's ops were compiled without CUDA, and torch "
                f"{torch['version']} is a CUDA {torch['cuda']} build")
    if version_tuple(compiled)[0] != version_tuple(torch['cuda'])[0]:
        return (f"mmcv's ops were compiled with CUDA {compiled}, torch "
                f"with CUDA {torch['cuda']}")
    if torch['gpu'] and mmcv.get('kernel') != 'ok':
        return ("mmcv's CUDA deformable-attention kernel fails on this GPU: "
                f"{mmcv.get('kernel')}")
    return None


def wheel_build_plan(facts, ranges):
    """How to build an mmcv wheel for this torch whatever is installed
    (``tools/build_wheelhouse.sh``): :func:`decide_mmcv`'s dict with
    ``action='build'`` or ``'refuse'``."""
    out = dict(action='build', cuda=0, build_env='', reason='', note='')
    torch_problem = check_torch(facts, ranges)
    if torch_problem:
        return dict(out, action='refuse', reason=torch_problem)
    out['cuda'] = int(bool(facts['torch']['cuda'])
                      and not facts.get('cpu_ops_only'))
    return _with_build_env(
        out, facts, f"mmcv's ops for torch {facts['torch']['version']} "
        'are to be compiled with CUDA')


def decide_mmcv(facts, ranges):
    """Keep, build or refuse: a dict of ``action``, ``cuda``,
    ``build_env``, ``reason`` and ``note`` (see the module doc)."""
    out = dict(action='keep', cuda=0, build_env='', reason='', note='')
    torch_problem = check_torch(facts, ranges)
    if torch_problem:
        return dict(out, action='refuse', reason=torch_problem)
    torch = facts['torch']
    want_cuda = bool(torch['cuda']) and not facts.get('cpu_ops_only')
    out['cuda'] = int(want_cuda)
    problem = _mmcv_problem(facts, ranges, want_cuda)
    if problem is None:
        return out
    out.update(action='build', reason=problem)
    return _with_build_env(out, facts, problem)


def _with_build_env(out, facts, problem):
    """``out`` with what a build of mmcv's ops needs here: ``build_env``
    and ``note``, or ``action='refuse'`` and the missing piece."""
    torch = facts['torch']
    if not out['cuda']:
        return out
    nvcc = facts.get('nvcc_cuda')
    if not nvcc:
        home = facts.get('cuda_home')
        where = (f'no nvcc in CUDA_HOME={home}' if home else
                 'no nvcc on PATH and CUDA_HOME is not set')
        return dict(out, action='refuse', reason=(
            f"{problem}; building its CUDA ops needs the CUDA "
            f"{torch['cuda']} toolkit, but there is {where}: install it "
            f'and set CUDA_HOME, {CPU_ONLY_HINT}'))
    if version_tuple(nvcc)[0] != version_tuple(torch['cuda'])[0]:
        return dict(out, action='refuse', reason=(
            f"{problem}; nvcc is CUDA {nvcc} ({facts.get('cuda_home')}), "
            f"torch {torch['version']} is built with CUDA {torch['cuda']}: "
            'set CUDA_HOME to a toolkit of the same major version, '
            f'{CPU_ONLY_HINT}'))
    if not torch['gpu']:
        out['build_env'] = 'FORCE_CUDA=1'
        if not facts.get('torch_cuda_arch_list'):
            out['note'] = ('no GPU is visible: the CUDA ops are built for '
                           "torch's default architectures; set "
                           'TORCH_CUDA_ARCH_LIST (e.g. "8.0;9.0") for yours')
    return out


# ----------------------------------------------------------------- cli
def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument(
        'what', choices=('torch', 'mmcv', 'wheel', 'facts'),
        help='check the torch, decide about the installed mmcv, plan the '
        'build of an mmcv wheel, or print the facts')
    parser.add_argument(
        '--cpu-ops-only', action='store_true',
        help='accept mmcv ops without CUDA beside a CUDA build of torch')
    parser.add_argument(
        '--facts', metavar='JSON',
        help='read the facts from this file instead of looking')
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    if args.facts:
        with open(args.facts) as f:
            facts = json.load(f)
        facts.setdefault('cpu_ops_only', args.cpu_ops_only)
    else:
        facts = gather_facts(args.cpu_ops_only,
                             args.what in ('mmcv', 'facts'))
    if args.what == 'facts':
        print(json.dumps(facts, indent=2))
        return 0
    ranges = supported()
    if args.what == 'torch':
        problem = check_torch(facts, ranges)
        if problem:
            print(problem, file=sys.stderr)
            return 1
        return 0
    decide = wheel_build_plan if args.what == 'wheel' else decide_mmcv
    for key, value in decide(facts, ranges).items():
        print(f'{key}={shlex.quote(str(value))}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
