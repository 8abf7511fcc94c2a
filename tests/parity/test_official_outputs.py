# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The plugin with converted official weights reproduces the official raw
outputs at the full input size (``projects.MonoDGP.benchmarks.
official_outputs``, the comparison of
``tools/analysis_tools/compare_official_outputs.py``); the default suite's
reduced model against the committed golden is ``test_official_golden.py``.

The official side writes a golden file (weights with seeded noise, one
input, its eval outputs and intermediates; ~175-280 MB, in a temporary
directory): ``OFFICIAL_DIR=... python -m pytest -m slow
tests/parity/test_official_outputs.py``. ``MONODGP_OFFICIAL_GOLDEN`` names
one written before (``compare_official_outputs.py --write-golden``)
instead. The noise (``--perturb-seed``) is what makes a swapped norm,
attention projection or class row show: the official initial weights
(norms (1, 0), zero attention projections, equal class biases) hide them.
"""
import os
import os.path as osp

import pytest

from projects.MonoDGP.benchmarks import official_outputs

GOLDEN_ENV = 'MONODGP_OFFICIAL_GOLDEN'
ATOL = 1e-4


@pytest.fixture(scope='module')
def comparison(request, tmp_path_factory):
    path = os.environ.get(GOLDEN_ENV)
    if path and not osp.isfile(path):
        pytest.fail(f'{GOLDEN_ENV}={path!r} is not a file')
    if not path:
        official = request.getfixturevalue('official')
        path = official.write_golden(
            str(tmp_path_factory.mktemp('official') / 'golden.pth'))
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
