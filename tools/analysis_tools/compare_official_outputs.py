# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Check that the plugin, with converted official weights, reproduces the
raw outputs of the unmodified official MonoDGP code for the same input.

A "golden" file holds the official model's weights, one input and its raw
outputs (``projects/MonoDGP/benchmarks/official_outputs.py`` says
what it holds). Golden files are large (~175 MB) and derived from the
official weights: keep them out of git.

Compare (plugin environment)::

    python tools/analysis_tools/compare_official_outputs.py GOLDEN \
        [--atol 1e-4]

loads ``state_dict`` through
``projects.MonoDGP.monodgp.official_checkpoint.convert_state_dict``, runs
``model._forward`` and ``model.forward_transformer`` in eval mode, prints the
max abs difference of every official output (and of every stage, when the
golden has ``intermediates``) and exits with status 1 if an output differs
by more than ``--atol``.

Write a golden file (official environment: the venv of
``shared/tools/official_cpu_harness.py``, whose CPU patches are reused; no
mmdet import)::

    OFFICIAL_DIR=... $OFFICIAL_DIR/venv/bin/python \
        tools/analysis_tools/compare_official_outputs.py --write-golden OUT \
        [--perturb-seed 1] [--harness .../official_cpu_harness.py]

The harness's own ``golden`` section writes the official model straight
from its initialisation: every norm is (1, 0), many biases are 0 and the
deformable-attention weight / offset projections are 0, so a swapped norm
or attention projection would not change the outputs. ``--perturb-seed``
adds seeded noise to every parameter and buffer first (the LID bin values
excepted), which makes such mapping errors visible; ``--write-golden`` also
records the official ``intermediates``.
"""
import argparse
import importlib.util
import os
import os.path as osp
import sys

REPO_ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
#: the module of the golden files, loaded by its path (see
#: ``load_official_outputs``)
OFFICIAL_OUTPUTS = osp.join(REPO_ROOT, 'projects', 'MonoDGP', 'benchmarks',
                            'official_outputs.py')
DEFAULT_HARNESS = osp.join(REPO_ROOT, '..', 'shared', 'tools',
                           'official_cpu_harness.py')


def load_official_outputs():
    """``projects.MonoDGP.benchmarks.official_outputs``, loaded by its
    file path: ``--write-golden`` runs in the official venv, which cannot
    import the plugin package (its ``__init__`` imports mmdet3d)."""
    if REPO_ROOT not in sys.path:
        sys.path.insert(0, REPO_ROOT)  # the plugin side's absolute imports
    spec = importlib.util.spec_from_file_location('monodgp_official_outputs',
                                                  OFFICIAL_OUTPUTS)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def print_table(title: str, rows: list, atol: float, relative: bool) -> None:
    print(f'\n{title}')
    bound = 'atol*max(1,|ref|)' if relative else 'atol'
    print(f'{"tensor":<34} {"max_abs_diff":>13} {"max_abs_ref":>12}  '
          f'within {bound}={atol:g}')
    for name, diff, ref_max, ok in rows:
        print(f'{name:<34} {diff:>13.3e} {ref_max:>12.4g}  '
              f'{"ok" if ok else "FAIL"}')


def parse_args(argv=None, default_atol=None, default_config=None):
    parser = argparse.ArgumentParser(
        description='Compare the plugin with converted official weights to '
        'the official MonoDGP raw outputs of a golden file.')
    parser.add_argument('golden', nargs='?', help='golden .pth to compare')
    parser.add_argument('--atol', type=float, default=default_atol,
                        help='largest absolute difference accepted')
    parser.add_argument('--config', default=default_config,
                        help='plugin model config')
    parser.add_argument(
        '--write-golden', metavar='OUT',
        help='run the OFFICIAL model instead (official venv) and write a '
        'golden file with intermediates to OUT')
    parser.add_argument('--perturb-seed', type=int, default=None,
                        help='with --write-golden: perturb every weight')
    parser.add_argument('--input-seed', type=int, default=0,
                        help='with --write-golden: seed of the input')
    parser.add_argument(
        '--harness',
        default=os.environ.get('MONODGP_OFFICIAL_HARNESS', DEFAULT_HARNESS),
        help='official_cpu_harness.py (with --write-golden)')
    args = parser.parse_args(argv)
    if (args.golden is None) == (args.write_golden is None):
        parser.error('give a GOLDEN file to compare, or --write-golden OUT')
    return args


def main(argv=None):
    outputs = load_official_outputs()
    args = parse_args(argv, outputs.DEFAULT_ATOL, outputs.DEFAULT_CONFIG)
    if args.write_golden:
        count = outputs.write_golden(args.write_golden, args.harness,
                                     args.perturb_seed, args.input_seed)
        print(f'golden file written: {args.write_golden} ({count} '
              f'intermediate tensors, perturb_seed={args.perturb_seed})')
        return 0
    golden = outputs.load_golden(args.golden)
    meta = golden.get('meta', {})
    print(f'golden: {args.golden} (perturb_seed='
          f'{meta.get("perturb_seed")}, official torch '
          f'{meta.get("torch", "?")})')
    res = outputs.compare(golden, args.config, args.atol)
    print_table('official outputs', res['outputs'], args.atol, False)
    if res['stages']:
        print_table('stages (official intermediates)', res['stages'],
                    args.atol, True)
        print('\nfirst divergent stage:', res['first_divergent_stage'])
    worst = max(res['outputs'], key=lambda o: o[1])
    print(f'\nmax abs diff over all outputs: {worst[1]:.3e} ({worst[0]}); '
          f'{"PASS" if res["ok"] else "FAIL"} at atol={args.atol:g}')
    return 0 if res['ok'] else 1


if __name__ == '__main__':
    sys.exit(main())
