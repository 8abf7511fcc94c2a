# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The plugin with converted official weights reproduces the official raw
outputs (``projects.MonoDGP.benchmarks.official_outputs``, the
comparison of ``tools/analysis_tools/compare_official_outputs.py``).

Needs a golden file of the official model (weights, one input, its eval
outputs; ~175-280 MB, never in git), named by ``MONODGP_OFFICIAL_GOLDEN``::

    OFFICIAL_DIR=... $OFFICIAL_DIR/venv/bin/python \\
        tools/analysis_tools/compare_official_outputs.py \\
        --write-golden golden.pth --perturb-seed 1
    MONODGP_OFFICIAL_GOLDEN=golden.pth python -m pytest -m slow \\
        tests/test_integration/test_official_equivalence.py

The ``golden`` section of ``official_cpu_harness.py`` also works, but its
unperturbed initial weights (norms (1, 0), zero attention projections,
equal class biases) cannot reveal a swapped norm, attention projection or
class bias; ``--perturb-seed`` can.
"""
import os
import os.path as osp

import pytest

from projects.MonoDGP.benchmarks import official_outputs

GOLDEN_ENV = 'MONODGP_OFFICIAL_GOLDEN'
ATOL = 1e-4


@pytest.fixture(scope='module')
def comparison():
    path = os.environ.get(GOLDEN_ENV)
    if not path:
        pytest.skip(f'{GOLDEN_ENV} is not set: no golden file of the '
                    'official model to compare with (see the module '
                    'docstring to write one)')
    if not osp.isfile(path):
        pytest.skip(f'{GOLDEN_ENV}={path!r} is not a file')
    return official_outputs.compare(official_outputs.load_golden(path),
                                    atol=ATOL)


def _failures(rows):
    return [f'{name}: max abs diff {diff:.3e} (|ref| <= {ref:.4g})'
            for name, diff, ref, ok in rows if not ok]


@pytest.mark.slow
def test_every_official_output_matches(comparison):
    outputs = comparison['outputs']
    names = {row[0] for row in outputs}
    # every head output of the last layer, the depth map and the region
    # probabilities, the 2 aux (3D) and 3 inter (2D) layers
    assert {'pred_logits', 'pred_boxes', 'pred_3d_dim', 'pred_depth',
            'pred_angle', 'pred_depth_map_logits'} <= names
    assert sum(n.startswith('pred_region_prob.') for n in names) == 4
    assert sum(n.startswith('aux_outputs.') for n in names) == 10
    assert sum(n.startswith('inter_outputs.') for n in names) == 6
    failures = _failures(outputs)
    assert not failures, f'outputs beyond atol={ATOL}:\n' + '\n'.join(
        failures)


@pytest.mark.slow
def test_every_official_stage_matches(comparison):
    stages = comparison['stages']
    if not stages:
        pytest.skip('the golden file has no intermediates (write it with '
                    'tools/analysis_tools/compare_official_outputs.py '
                    '--write-golden)')
    failures = _failures(stages)
    assert not failures, (
        f'stages beyond atol*max(1, |ref|) (atol={ATOL}); first divergent: '
        f'{comparison["first_divergent_stage"]}\n' + '\n'.join(failures))
