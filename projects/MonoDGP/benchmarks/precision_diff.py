# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""What a lower-precision inference changes in MonoDGP's raw outputs
(``tools/analysis_tools/compare_precision.py``): torch fp32 against bf16
(:func:`differences`) or against an exported graph in ONNX Runtime /
OpenVINO (:func:`backend_differences`), over all queries of the last
decoder layer and over the confident ones (:func:`summarise`)."""
import os.path as osp
import tempfile

import torch

__all__ = ['ABS_KEYS', 'frame_batch', 'differences', 'backend_differences',
           'summarise']

#: outputs compared by their largest absolute difference (the depth also
#: by its relative one)
ABS_KEYS = ('cls_scores', 'box6d', 'size_3d', 'heading')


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
    from projects.MonoDGP.monodgp.deployment import (
        GraphFeeder, export_onnx, open_session, torch_outputs)
    shape = tuple(inputs['imgs'].shape[-2:])
    feeds = GraphFeeder(model.cfg, shape).graph_inputs(inputs['imgs'],
                                                       samples)
    ref = torch_outputs(model,
                        {k: torch.from_numpy(v) for k, v in feeds.items()},
                        shape)
    with tempfile.TemporaryDirectory() as tmp:
        path = export_onnx(model, osp.join(tmp, 'model.onnx'), shape)
        got = open_session(backend, path).run(feeds)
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
