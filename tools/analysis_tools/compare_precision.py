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
fp32, on the real frame; needs ``requirements/deploy.txt``).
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
ABS_KEYS = ('cls_scores', 'box6d', 'size_3d', 'heading')


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('golden', help='golden file (official weights)')
    parser.add_argument('--image', default=DEFAULT_IMAGE)
    parser.add_argument('--calib', default=DEFAULT_CALIB)
    parser.add_argument('--config', default=DEFAULT_CONFIG)
    parser.add_argument('--backend', nargs='*', default=[],
                        help='exported-graph backends to compare too, '
                        'e.g. openvino-bf16')
    parser.add_argument('--json', help='write the differences here')
    return parser.parse_args(argv)


def frame_batch(model, image, calib):
    """The normalised input and samples of a real frame."""
    from mmengine.dataset import Compose, pseudo_collate

    from projects.MonoDGP.monodgp.apis import (build_pipeline_input,
                                               load_cam2img)
    pipeline = Compose(model.cfg.test_dataloader.dataset.pipeline)
    data = pipeline(build_pipeline_input(image, load_cam2img(calib)))
    data = model.data_preprocessor(pseudo_collate([data]), False)
    return data['inputs'], data['data_samples']


def differences(model, inputs, samples):
    """fp32 vs bf16 raw outputs of the last 3D decoder layer."""
    from projects.MonoDGP.monodgp.precision import BF16, FP32
    outs = {}
    for precision in (FP32, BF16):
        model.inference_precision = precision
        with torch.no_grad():
            outs[precision] = {
                k: v[-1]
                for k, v in model._forward(inputs, samples).items()
                if k in ABS_KEYS + ('depth', )
            }
    model.inference_precision = FP32
    return summarise(model, outs[FP32], outs[BF16])


def backend_differences(model, backend, inputs, samples):
    """torch fp32 vs an exported graph in ``backend``, same input."""
    import tempfile

    import numpy as np

    from projects.MonoDGP.monodgp.deployment import (export_onnx,
                                                     open_session,
                                                     torch_outputs)
    from projects.MonoDGP.monodgp.monodgp_head import original_cam2img
    shape = tuple(inputs['imgs'].shape[-2:])
    graph_inputs = dict(
        img=inputs['imgs'],
        cam2img=torch.tensor(
            np.array([original_cam2img(s.metainfo) for s in samples]),
            dtype=torch.float32),
        ori_shape=torch.tensor([s.metainfo['ori_shape'][:2]
                                for s in samples], dtype=torch.float32))
    ref = torch_outputs(model, graph_inputs, shape)
    with tempfile.TemporaryDirectory() as tmp:
        path = export_onnx(model, osp.join(tmp, 'model.onnx'), shape)
        got = open_session(backend, path).run(
            {k: v.numpy() for k, v in graph_inputs.items()})
    return summarise(model, {k: torch.from_numpy(v) for k, v in ref.items()},
                     {k: torch.from_numpy(v) for k, v in got.items()})


def summarise(model, ref, low):
    """Largest differences of ``low`` from ``ref`` (raw output dicts)."""
    probs = ref['cls_scores'].sigmoid().amax(-1)
    confident = probs >= model.bbox_head.test_cfg['score_thr']
    result = {f'{k}_max_abs': float((low[k] - ref[k]).abs().max())
              for k in ABS_KEYS}
    rel = ((low['depth'][..., 0] - ref['depth'][..., 0]).abs() /
           ref['depth'][..., 0].abs())
    result.update(
        depth_max_abs_m=float(
            (low['depth'][..., 0] - ref['depth'][..., 0]).abs().max()),
        depth_max_rel=float(rel.max()),
        depth_median_rel=float(rel.median()),
        depth_range_m=[float(ref['depth'][..., 0].min()),
                       float(ref['depth'][..., 0].max())],
        confident_queries=int(confident.sum()),
        depth_max_rel_confident=(float(rel[confident].max())
                                 if confident.any() else None))
    return result


def main(argv=None):
    args = parse_args(argv)
    from projects.MonoDGP.monodgp.analysis.official_outputs import (
        load_golden, make_data_samples)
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
