# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""What bfloat16 inference costs in precision, with converted official
weights: fp32 and bf16 raw outputs of the same input, side by side.

    python tools/analysis_tools/compare_precision.py GOLDEN
        [--image IMG --calib CALIB] [--config CONFIG]

GOLDEN is a golden file of ``tools/analysis_tools/compare_official_outputs.py
--write-golden`` (the official weights, converted here as that tool does).
Two inputs are compared: the golden's own (a random normalised image) and
a real frame (default: KITTI training frame 000007 of ``tests/data``) run
through the config's test pipeline and data preprocessor. For each it
prints the largest absolute difference of the class logits, the 6-D boxes,
the 3D sizes and the heading, and the largest absolute and relative
difference of the depth (and the median relative one), over all queries
of the last decoder layer (and over the queries whose class probability
is at least the config's threshold, if any). ``--backend`` adds the same
comparison for exported graphs in ONNX Runtime / OpenVINO (against torch
fp32, on the real frame; needs ``requirements/deploy.txt``). The
comparisons are ``projects.MonoDGP.benchmarks.precision_diff``'s.
"""
import argparse
import json
import os.path as osp
import sys

import torch

REPO_ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
sys.path.insert(0, REPO_ROOT)

FRAME = osp.join(REPO_ROOT, 'tests', 'data', 'kitti_000007', 'training')
DEFAULT_IMAGE = osp.join(FRAME, 'image_2', '000007.png')
DEFAULT_CALIB = osp.join(FRAME, 'calib', '000007.txt')
DEFAULT_CONFIG = osp.join(REPO_ROOT, 'projects', 'MonoDGP', 'configs',
                          'monodgp_kitti.py')


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('golden', help='golden file (official weights)')
    parser.add_argument('--image', default=DEFAULT_IMAGE,
                        help='input image (default: KITTI 000007)')
    parser.add_argument('--calib', default=DEFAULT_CALIB,
                        help='its KITTI calibration file')
    parser.add_argument('--config', default=DEFAULT_CONFIG,
                        help='plugin model config')
    parser.add_argument('--backend', nargs='*', default=[],
                        help='exported-graph backends to compare too, '
                        'e.g. openvino-bf16')
    parser.add_argument('--json', help='write the differences here')
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    from projects.MonoDGP.benchmarks.official_outputs import (
        load_golden, make_data_samples)
    from projects.MonoDGP.benchmarks.precision_diff import (
        backend_differences, differences, frame_batch)
    from projects.MonoDGP.monodgp.apis import init_model
    from projects.MonoDGP.monodgp.official_checkpoint import (
        convert_state_dict, extract_state_dict)
    golden = load_golden(args.golden)
    model = init_model(args.config)
    model.load_state_dict(
        convert_state_dict(extract_state_dict(golden), model.state_dict()),
        strict=True)
    results = dict(
        golden_input=differences(
            model, {'imgs': golden['inputs']['img'].float()},
            make_data_samples(golden['inputs'])),
        real_frame=differences(model, *frame_batch(model, args.image,
                                                   args.calib)))
    for backend in args.backend:
        results[f'real_frame_{backend}'] = backend_differences(
            model, backend, *frame_batch(model, args.image, args.calib))
    for name, diffs in results.items():
        versus = 'torch fp32 vs ' + (name.split('_', 2)[-1]
                                     if name.count('_') > 1 else 'bf16')
        print(f'\n{name} ({versus}, last decoder layer, '
              f'{torch.get_num_threads()} threads)')
        for key, value in diffs.items():
            print(f'  {key}: {value}')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(results, f, indent=2)
    return results


if __name__ == '__main__':
    main()
