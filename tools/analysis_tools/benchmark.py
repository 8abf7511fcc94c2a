# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Cost of monocular 3D detectors: parameters, MACs, latency, training step.

For each config (a file, or a folder whose ``*.py`` outside ``_base_`` are
all taken) the model is built with its pretrained weights off and fed a
synthetic batch: a normalised random image tensor ``{'imgs': (B, 3, H, W)}``
and :class:`Det3DDataSample` s whose metainfo carries what the MonoDGP, SMOKE,
PGD and MonoFlex heads read (``cam2img``, ``trans_mat``, ``affine_aug``,
``scale_factor``, ``pad_shape``, ...) plus ground truth for the training
step. The data preprocessor is not timed (the tensor is already normalised).

Reported per config:

* ``params_total`` / ``params_trainable``: ``nn.Parameter`` elements, each
  shared parameter once.
* ``macs_g``: mmengine's ``FlopAnalyzer`` (fvcore rules; one multiply-add is
  one "flop") of the inference network (``mode='tensor'`` path), counting
  convolutions, linear layers and every matmul / bmm / einsum (so attention
  ``QK^T`` and ``AV``), batch / group / layer norm, upsampling, and
  ``grid_sampler`` as 4 per output element (the CPU fallback of mmcv's
  deformable attention, which MonoDGP's models are switched to while
  counting: the counters cannot trace its faster sparse CPU sampler, which
  computes the same values); ``aten::baddbmm`` (``nn.MultiheadAttention``'s
  masked ``QK^T``) is added as a bmm and
  ``aten::scaled_dot_product_attention`` (its fused path) as its two
  matmuls. Skipped ops (listed under
  ``macs_skipped_ops``, counted per call) include mmcv's compiled
  deformable conv (its MACs are missing: SMOKE/MonoFlex's DLA neck),
  softmax, activations, pooling and element-wise arithmetic.
  ``macs_g_by_operator`` / ``macs_g_by_module`` split the total.
  ``flops_g = 2 * macs_g``. ``macs_g_torch`` is a cross-check with
  ``torch.utils.flop_counter`` (convolutions and matmuls only; it skips
  ``grid_sample`` and the norms silently). MACs are not latency: latency is
  measured.
* ``latency_*_s``: ``model.predict`` in eval mode under ``torch.no_grad``
  after warm-up runs; CUDA is synchronised around each run.
* ``train_step_median_s``: forward + loss + backward + optimizer step of the
  config's ``optim_wrapper``, per training batch size (``train_steps``
  holds every batch; a batch whose memory would not fit is skipped).
* ``peak_mem_mb``: inference peak, measured first. CPU: resident-set peak
  above the level before the runs (sampled every 2 ms); CUDA:
  ``max_memory_allocated`` above the allocation before the runs. The
  training steps record theirs in ``train_steps``.

* ``backends``: inference latency of every ``--backend`` (MonoDGP
  configs): ``torch`` (``model.predict``, fp32), ``torch-bf16`` (the same
  with ``model.inference_precision='bf16'``), ``onnxruntime`` /
  ``openvino`` (the model exported to ONNX in float32, one session run
  plus the numpy decoding of ``deployment.decode_detections``),
  ``openvino-bf16`` (the same graph in OpenVINO's bfloat16). The
  top-level ``latency_*`` keys are the first backend's.
* ``official`` (``--official``): the official MonoDGP code timed by
  ``official_cpu_harness.py latency`` in its own venv, in this run, before
  the plugin, with the same threads, runs and warm-up (its input is the
  same 384x1280 KITTI-shaped batch of 1; its time is the raw forward, the
  plugin's includes the decoding); every backend's ratio to it is printed.

Usage::

    python tools/benchmark.py CONFIG [CONFIG ...] [--device cpu|cuda]
        [--shape 384 1280] [--batch 1] [--threads N] [--runs 20]
        [--warmup 3] [--train-batch 2 8] [--train-runs 3] [--no-train]
        [--no-flops] [--json PATH] [--profile DIR]
        [--backend torch torch-bf16 onnxruntime openvino openvino-bf16]
        [--official [OFFICIAL_DIR]] [--official-harness PATH]
"""
import argparse
import contextlib
import gc
import glob
import json
import logging
import math
import os
import os.path as osp
import platform
import statistics
import subprocess
import sys
import threading
import time
import warnings

import numpy as np
import psutil
import torch
from torch import nn

sys.path.insert(0, osp.dirname(osp.dirname(osp.abspath(__file__))))

#: KITTI P2 of the 1242x375 camera, scaled to the input by ``camera``.
P2 = np.array([[721.5377, 0.0, 609.5593, 44.85728],
               [0.0, 721.5377, 172.854, 0.2163791],
               [0.0, 0.0, 1.0, 0.002745884], [0.0, 0.0, 0.0, 1.0]])
ORI_SHAPE = (375, 1242)
#: output stride of the centre-heatmap heads (SMOKE, MonoFlex)
HEATMAP_STRIDE = 4
REPO_ROOT = osp.dirname(osp.dirname(osp.abspath(__file__)))
#: what runs inference: torch fp32, torch bf16 autocast, exported graphs
BACKENDS = ('torch', 'torch-bf16', 'onnxruntime', 'openvino',
            'openvino-bf16')
#: the official code's CPU harness (shared/ beside the clone)
DEFAULT_HARNESS = osp.join(REPO_ROOT, '..', 'shared', 'tools',
                           'official_cpu_harness.py')
#: the only input the harness times (batch 1, KITTI-shaped)
OFFICIAL_SHAPE = (384, 1280)


def parse_args(argv=None):
    """Command-line arguments."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('configs', nargs='+', help='config files or folders')
    parser.add_argument('--device', default='cpu', choices=['cpu', 'cuda'])
    parser.add_argument('--shape', type=int, nargs=2, default=[384, 1280],
                        metavar=('H', 'W'), help='network input size')
    parser.add_argument('--batch', type=int, default=1,
                        help='inference batch size')
    parser.add_argument('--threads', type=int, default=None,
                        help='torch intra-op threads (default: torch)')
    parser.add_argument('--runs', type=int, default=20,
                        help='timed inference runs')
    parser.add_argument('--warmup', type=int, default=3,
                        help='untimed runs before timing')
    parser.add_argument('--train-batch', type=int, nargs='*', default=[2, 8],
                        help='batch sizes of the training-step timing')
    parser.add_argument('--train-runs', type=int, default=3,
                        help='timed training steps per batch (after 1 warm)')
    parser.add_argument('--num-gts', type=int, default=4,
                        help='ground-truth objects per training image')
    parser.add_argument('--no-train', action='store_true',
                        help='skip the training-step timing')
    parser.add_argument('--no-flops', action='store_true',
                        help='skip the MAC counts')
    parser.add_argument('--json', help='write the results to this file')
    parser.add_argument('--profile', metavar='DIR',
                        help='write torch.profiler tables of one inference '
                        'and one training step to DIR')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--cfg-options', nargs='+', default=[],
                        metavar='KEY=VALUE',
                        help='override config settings of every config, '
                        'as in tools/train.py')
    parser.add_argument('--backend', nargs='+', default=['torch'],
                        choices=BACKENDS,
                        help='inference backends to time (MonoDGP configs; '
                        'default: torch)')
    parser.add_argument(
        '--official', nargs='?', const=os.environ.get('OFFICIAL_DIR', ''),
        metavar='OFFICIAL_DIR',
        help='also time the official code in this run (DIR/MonoDGP, '
        'DIR/venv; default: $OFFICIAL_DIR)')
    parser.add_argument(
        '--official-harness',
        default=os.environ.get('MONODGP_OFFICIAL_HARNESS', DEFAULT_HARNESS),
        help='official_cpu_harness.py (with --official)')
    parser.add_argument('--in-process', action='store_true',
                        help='benchmark several configs in this process '
                        '(default: one subprocess each, so that one '
                        "config's memory does not hide the next one's peak)")
    return parser.parse_args(argv)


def expand_configs(paths):
    """Config files of ``paths``; a folder gives its non-``_base_`` files."""
    found = []
    for path in paths:
        if osp.isdir(path):
            files = glob.glob(osp.join(path, '**', '*.py'), recursive=True)
            found += sorted(
                f for f in files
                if '_base_' not in f.split(os.sep)
                and not osp.basename(f).startswith('_'))
        else:
            found.append(path)
    return found


# ---------------------------------------------------------------- building
def _drop_pretrained(cfg):
    """Remove every ``init_cfg`` / ``pretrained`` that loads weights."""
    if isinstance(cfg, dict):
        init = cfg.get('init_cfg')
        if isinstance(init, dict) and init.get('type') == 'Pretrained':
            cfg['init_cfg'] = None
        if 'pretrained' in cfg and isinstance(cfg['pretrained'], str):
            cfg['pretrained'] = None
        for value in cfg.values():
            _drop_pretrained(value)
    elif isinstance(cfg, (list, tuple)):
        for value in cfg:
            _drop_pretrained(value)


def _quiet_mmengine():
    """Silence mmengine's INFO logs (weight init, paramwise options)."""
    from mmengine.logging import MMLogger
    MMLogger.get_current_instance().setLevel(logging.WARNING)


def load_config(path, options=()):
    """The config with ``options`` (``KEY=VALUE`` strings) merged,
    pretrained weights off and its custom imports done."""
    from mmengine.config import Config, DictAction
    from mmengine.utils import import_modules_from_strings
    cfg = Config.fromfile(path)
    for option in options:
        key, value = option.split('=', 1)
        cfg.merge_from_dict({key: DictAction._parse_iterable(value)})
    if cfg.get('custom_imports'):
        import_modules_from_strings(**cfg.custom_imports)
    _drop_pretrained(cfg.model)
    return cfg


def build_model(cfg, device='cpu', seed=0):
    """Build and initialise ``cfg.model`` in mmdet3d's scope."""
    from mmdet3d.registry import MODELS
    from mmdet3d.utils import register_all_modules
    register_all_modules(init_default_scope=True)
    _quiet_mmengine()
    torch.manual_seed(seed)
    model = MODELS.build(cfg.model)
    if _monoflex_head(model) is None:
        model.init_weights()
    else:
        _init_monoflex(model)
    return model.to(device)


def _init_monoflex(model):
    """``init_weights`` of a MonoFlex detector.

    mmdet3d 1.4.0's ``MonoFlexHead.init_weights`` calls the parent's, which
    reads ``cls_convs`` / ``reg_convs`` that MonoFlex never builds
    (``AttributeError``); this does the rest of it.
    """
    from mmengine.model import xavier_init
    for name, child in model.named_children():
        if name != 'bbox_head' and hasattr(child, 'init_weights'):
            child.init_weights()
    head = model.bbox_head
    for m in head.modules():
        if isinstance(m, nn.Conv2d):
            nn.init.normal_(m.weight, std=0.01)
    head.conv_cls.bias.data.fill_(head.init_bias)
    xavier_init(head.conv_regs[4][0], gain=0.01)
    xavier_init(head.conv_regs[7][0], gain=0.01)
    for m in head.conv_regs.modules():
        if isinstance(m, nn.Conv2d) and m.bias is not None:
            nn.init.constant_(m.bias, 0)


def count_params(model):
    """``(total, trainable)`` parameter elements, shared ones once."""
    params = list(model.parameters())  # nn.Module yields each once
    total = sum(p.numel() for p in params)
    trainable = sum(p.numel() for p in params if p.requires_grad)
    return total, trainable


# ------------------------------------------------------------------ inputs
def camera(shape):
    """KITTI P2 scaled to an input of ``shape`` (h, w)."""
    cam = P2.copy()
    cam[0] *= shape[1] / ORI_SHAPE[1]
    cam[1] *= shape[0] / ORI_SHAPE[0]
    return cam


def _gt_fields(num_gts, shape, gen):
    """Random car-like ground truth inside an image of ``shape``."""
    from mmdet3d.structures import CameraInstance3DBoxes
    from mmengine.structures import InstanceData
    h, w = shape
    cx = torch.rand(num_gts, generator=gen) * 0.6 + 0.2
    cy = torch.rand(num_gts, generator=gen) * 0.2 + 0.5
    half = torch.rand(num_gts, 2, generator=gen) * 0.05 + 0.03
    boxes = torch.stack([cx - half[:, 0], cy - half[:, 1], cx + half[:, 0],
                         cy + half[:, 1]], -1) * torch.tensor([w, h, w, h])
    depth = torch.rand(num_gts, generator=gen) * 30 + 10
    cam = camera(shape)
    x = (cx * w - cam[0, 2]) * depth / cam[0, 0]
    locs = torch.stack([x, torch.full_like(x, 1.65), depth], -1)
    dims = torch.tensor([3.9, 1.56, 1.6]).repeat(num_gts, 1)
    ry = (torch.rand(num_gts, generator=gen) * 2 - 1) * np.pi
    labels = torch.full((num_gts, ), 2, dtype=torch.long)  # Car
    gt_3d = InstanceData(
        bboxes_3d=CameraInstance3DBoxes(torch.cat([locs, dims, ry[:, None]],
                                                  -1)),
        labels_3d=labels,
        centers_2d=torch.stack([cx * w, cy * h], -1),
        depths=depth,
        alphas=ry - torch.atan2(locs[:, 0], locs[:, 2]))
    gt_2d = InstanceData(bboxes=boxes, labels=labels.clone())
    mask = torch.zeros(h, w, dtype=torch.bool)
    for x1, y1, x2, y2 in boxes.long().tolist():
        mask[y1:y2, x1:x2] = True
    return gt_3d, gt_2d, mask


def make_samples(batch, shape, num_gts=0, seed=0):
    """Data samples with the metainfo (and ground truth) the heads read.

    Args:
        batch (int): Number of samples.
        shape (tuple[int]): Network input ``(h, w)``; no padding.
        num_gts (int): Ground-truth objects per sample (0 for inference).
        seed (int): Seed of the random ground truth.

    Returns:
        list[Det3DDataSample]: The samples.
    """
    from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample
    gen = torch.Generator().manual_seed(seed)
    shape = tuple(shape)
    samples = []
    for i in range(batch):
        sample = Det3DDataSample()
        sample.set_metainfo(
            dict(
                cam2img=camera(shape).tolist(),
                ori_shape=shape,
                img_shape=shape,
                pad_shape=shape,
                batch_input_shape=shape,
                scale_factor=np.ones(2, dtype=np.float32),
                # image -> heatmap, as SMOKE's AffineResize(down_ratio=4)
                trans_mat=np.diag([1 / HEATMAP_STRIDE, 1 / HEATMAP_STRIDE,
                                   1.0]).astype(np.float32),
                affine_aug=False,
                flip=False,
                box_type_3d=CameraInstance3DBoxes,
                sample_idx=i))
        if num_gts:
            gt_3d, gt_2d, mask = _gt_fields(num_gts, shape, gen)
            sample.gt_instances_3d = gt_3d
            sample.gt_instances = gt_2d
            sample.gt_region_mask = mask
        samples.append(sample)
    return samples


def make_batch(batch, shape, num_gts=0, device='cpu', seed=0):
    """``({'imgs': tensor}, samples)`` on ``device``."""
    gen = torch.Generator().manual_seed(seed)
    imgs = torch.randn(batch, 3, *shape, generator=gen).to(device)
    samples = make_samples(batch, shape, num_gts, seed)
    samples = [sample.to(device) for sample in samples]
    return dict(imgs=imgs), samples


# ----------------------------------------------------------------- running
def _monoflex_head(model):
    """The model's ``MonoFlexHead``, or None."""
    from mmdet3d.models.dense_heads import MonoFlexHead
    head = getattr(model, 'bbox_head', None)
    return head if isinstance(head, MonoFlexHead) else None


def _metas(samples):
    return [s.metainfo for s in samples]


#: what the MonoFlex numbers leave out (see ``predict`` / ``compute_loss``)
MONOFLEX_NOTE = (
    'mmdet3d 1.4.0 MonoFlexHead: predict/loss/init_weights and the decode '
    'calls of predict_by_feat/loss_by_feat are broken; latency is the '
    'network forward without post-processing, the training step uses a '
    'surrogate loss (mean of the outputs), not the MonoFlex losses')


def predict(model, inputs, samples):
    """Inference of one batch.

    mmdet3d 1.4.0's ``MonoFlexHead.predict`` calls ``forward`` without the
    image metas it needs, and ``predict_by_feat`` calls
    ``MonoFlexCoder.decode`` with a wrong signature, so MonoFlex stops at
    the head's outputs (the skipped top-k decoding is small).
    """
    head = _monoflex_head(model)
    if head is None:
        return model.predict(inputs, samples)
    return head(model.extract_feat(inputs), _metas(samples))


def compute_loss(model, inputs, samples):
    """Loss dict of one batch.

    mmdet3d 1.4.0's ``MonoFlexHead.loss`` recurses into itself and
    ``loss_by_feat`` calls ``MonoFlexCoder.decode`` with a wrong signature,
    so MonoFlex gets a surrogate loss over all its outputs: the forward and
    backward of the network are timed, the MonoFlex losses are not.
    """
    head = _monoflex_head(model)
    if head is None:
        return model.loss(inputs, samples)
    outs = head(model.extract_feat(inputs), _metas(samples))
    return dict(loss_surrogate=sum(t.mean() for t in _tensors(outs)))


def network_forward(model, inputs, samples):
    """The network part of inference (``mode='tensor'``), for MAC counts."""
    head = _monoflex_head(model)
    if head is None:
        return model._forward(inputs, samples)
    return head(model.extract_feat(inputs), _metas(samples))


def _tensors(obj):
    """The tensors in a nested output, flattened to a tuple."""
    if isinstance(obj, torch.Tensor):
        return (obj, )
    if isinstance(obj, dict):
        obj = list(obj.values())
    if isinstance(obj, (list, tuple)):
        return tuple(t for item in obj for t in _tensors(item))
    return ()


class TensorForward(nn.Module):
    """``network_forward`` as a module of the image tensor (for tracing)."""

    def __init__(self, model, samples):
        super().__init__()
        self.model = model
        self.samples = samples

    def forward(self, imgs):
        return _tensors(
            network_forward(self.model, dict(imgs=imgs), self.samples))


def _sync(device):
    if device == 'cuda':
        torch.cuda.synchronize()


class PeakMemory:
    """Peak memory above the level at entry (MiB) of a ``with`` block.

    CPU: resident set size of this process sampled by a thread every
    ``interval`` s; CUDA: ``torch.cuda.max_memory_allocated``.
    """

    def __init__(self, device, interval=0.002):
        self.device = device
        self.interval = interval
        self.peak_mb = None

    def __enter__(self):
        gc.collect()
        if self.device == 'cuda':
            torch.cuda.synchronize()
            torch.cuda.reset_peak_memory_stats()
            self._base = torch.cuda.memory_allocated()
            return self
        self._proc = psutil.Process()
        self._base = self._peak = self._proc.memory_info().rss
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()
        return self

    def _sample(self):
        while not self._stop.is_set():
            self._peak = max(self._peak, self._proc.memory_info().rss)
            time.sleep(self.interval)

    def __exit__(self, *exc):
        if self.device == 'cuda':
            torch.cuda.synchronize()
            peak = torch.cuda.max_memory_allocated()
        else:
            self._stop.set()
            self._thread.join()
            peak = max(self._peak, self._proc.memory_info().rss)
        self.peak_mb = (peak - self._base) / 2**20
        return False


def time_calls(fn, runs, warmup, device):
    """Seconds of each of ``runs`` calls of ``fn`` after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
        _sync(device)
    times = []
    for _ in range(runs):
        _sync(device)
        start = time.perf_counter()
        fn()
        _sync(device)
        times.append(time.perf_counter() - start)
    return times


def measure_latency(model, args, backend='torch', cfg=None):
    """Inference latencies (s) and peak memory (MiB) of ``backend``."""
    import tempfile
    inputs, samples = make_batch(args.batch, args.shape, 0, args.device,
                                 args.seed)
    model.eval()
    with tempfile.TemporaryDirectory() as tmp, \
            backend_runner(model, backend, args, cfg, inputs, samples,
                           tmp) as run:
        with PeakMemory(args.device) as mem:
            times = time_calls(run, args.runs, args.warmup, args.device)
    return times, mem.peak_mb


def _require_monodgp(model, backend):
    if not hasattr(model, 'inference_precision'):
        raise ValueError(f'--backend {backend} needs a MonoDGP config')


@contextlib.contextmanager
def backend_runner(model, backend, args, cfg, inputs, samples, workdir):
    """A no-argument callable that runs one inference with ``backend``.

    ``torch-bf16`` switches ``model.inference_precision`` for the block;
    ``onnxruntime`` / ``openvino`` export the model into ``workdir`` and
    time a session run plus the numpy decoding of every image.
    """
    from projects.MonoDGP.monodgp.precision import BF16
    if backend == 'torch':
        yield lambda: _no_grad_predict(model, inputs, samples)
        return
    _require_monodgp(model, backend)
    if backend == 'torch-bf16':
        saved = model.inference_precision
        model.inference_precision = BF16
        try:
            yield lambda: _no_grad_predict(model, inputs, samples)
        finally:
            model.inference_precision = saved
        return
    if args.device != 'cpu':
        raise ValueError(f'--backend {backend} runs on the CPU only')
    yield _runtime_runner(model, backend, args, cfg, inputs, workdir)


def _no_grad_predict(model, inputs, samples):
    with torch.no_grad():
        return predict(model, inputs, samples)


def _runtime_runner(model, backend, args, cfg, inputs, workdir):
    """Session run + numpy decoding of the exported ``model``."""
    from projects.MonoDGP.monodgp.deployment import (DecodeSettings,
                                                     decode_detections,
                                                     export_onnx,
                                                     open_session)
    shape = tuple(args.shape)
    path = export_onnx(model, osp.join(workdir, f'{backend}.onnx'), shape,
                       batch=args.batch)
    session = open_session(backend, path, args.threads)
    cam2img = np.repeat(camera(shape)[None].astype(np.float32), args.batch,
                        0)
    feeds = dict(img=inputs['imgs'].cpu().numpy(), cam2img=cam2img,
                 ori_shape=np.array([shape] * args.batch, np.float32))
    settings = DecodeSettings.from_model_cfg(cfg.model)

    def run():
        outs = session.run(feeds)
        return [
            decode_detections({k: v[i] for k, v in outs.items()},
                              cam2img[i], shape, shape, settings)
            for i in range(args.batch)
        ]

    return run


def build_optim_wrapper(model, cfg):
    """The config's optimizer wrapper (AdamW lr 1e-4 if it has none)."""
    from mmengine.optim import build_optim_wrapper as build
    _quiet_mmengine()
    optim_cfg = cfg.get('optim_wrapper') or dict(
        type='OptimWrapper', optimizer=dict(type='AdamW', lr=1e-4))
    return build(model, optim_cfg)


def train_step(model, optim_wrapper, inputs, samples):
    """Forward + loss + backward + optimizer step; returns the loss."""
    losses = compute_loss(model, inputs, samples)
    loss, _ = model.parse_losses(losses)
    optim_wrapper.update_params(loss)
    return loss.detach()


def _fits(device, estimate_mb):
    """Whether ``estimate_mb`` more MiB are likely to fit on ``device``."""
    if device == 'cuda':
        free, _ = torch.cuda.mem_get_info()
        return estimate_mb * 2**20 < 0.9 * free
    return estimate_mb * 2**20 < 0.8 * psutil.virtual_memory().available


def measure_training(model, cfg, args):
    """Training-step time and peak memory per batch size.

    A batch is skipped where the previous batch's peak, scaled linearly,
    would not fit; an out-of-memory error is recorded, not raised.
    """
    results = {}
    optim_wrapper = build_optim_wrapper(model, cfg)
    model.train()
    last = None  # (batch, peak_mb)
    for batch in args.train_batch:
        if last and not _fits(args.device, last[1] * batch / last[0]):
            results[batch] = dict(skipped='estimated memory does not fit')
            continue
        inputs, samples = make_batch(batch, args.shape, args.num_gts,
                                     args.device, args.seed)
        try:
            with PeakMemory(args.device) as mem:
                times = time_calls(
                    lambda: train_step(model, optim_wrapper, inputs,
                                       samples), args.train_runs, 1,
                    args.device)
        except (torch.cuda.OutOfMemoryError, MemoryError) as err:
            results[batch] = dict(skipped=f'out of memory: {err}'[:200])
            break
        finally:
            optim_wrapper.zero_grad()
        results[batch] = dict(
            median_s=statistics.median(times), min_s=min(times),
            max_s=max(times), runs=len(times), peak_mem_mb=mem.peak_mb)
        last = (batch, mem.peak_mb)
    model.eval()
    return results


# -------------------------------------------------------------- complexity
def _baddbmm_macs(inputs, outputs):
    """MACs of ``baddbmm(input, batch1, batch2)``: those of the bmm."""
    from mmengine.analysis.jit_handles import get_shape
    batch, rows, inner = get_shape(inputs[1])
    return batch * rows * inner * get_shape(inputs[2])[-1]


def _sdpa_macs(inputs, outputs):
    """MACs of ``scaled_dot_product_attention(q, k, v)``: QK^T and AV."""
    from mmengine.analysis.jit_handles import get_shape
    *lead, queries, dim = get_shape(inputs[0])
    keys, value_dim = get_shape(inputs[2])[-2:]
    return math.prod(lead) * queries * keys * (dim + value_dim)


def count_macs(model, args):
    """MACs of one inference forward with mmengine and torch counters.

    Deformable attention runs on mmcv's grid_sample fallback while
    counting: the tracer behind the counters cannot see inside the sparse
    CPU sampler (a custom autograd function); the fallback computes the
    same values with ops they count, so MACs do not depend on the sampler.
    """
    from projects.MonoDGP.monodgp.layers import use_cpu_sampler
    with use_cpu_sampler(model, 'grid_sample'):
        return _count_macs(model, args)


def _count_macs(model, args):
    from mmengine.analysis import FlopAnalyzer
    inputs, samples = make_batch(args.batch, args.shape, 0, args.device,
                                 args.seed)
    model.eval()
    wrapper = TensorForward(model, samples)
    macs_torch = count_macs_torch(wrapper, inputs['imgs'])
    try:
        return _mmengine_macs(FlopAnalyzer(wrapper, (inputs['imgs'], )),
                              macs_torch)
    except Exception as err:  # noqa: BLE001 - a trace failure, say which
        # e.g. mmdet3d's MonoFlex head builds numpy arrays from traced
        # shapes; torch's counter needs no trace
        return dict(macs_g=None, flops_g=None, macs_g_torch=macs_torch,
                    macs_error=f'{type(err).__name__}: {err}')


def _mmengine_macs(analyzer, macs_torch):
    """Totals of an mmengine ``FlopAnalyzer`` (run here)."""
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter('ignore')
        # nn.MultiheadAttention's QK^T when it has a mask
        analyzer.set_op_handle('aten::baddbmm', _baddbmm_macs)
        # nn.MultiheadAttention's fused path (need_weights=False)
        analyzer.set_op_handle('aten::scaled_dot_product_attention',
                               _sdpa_macs)
        analyzer.unsupported_ops_warnings(False)
        analyzer.uncalled_modules_warnings(False)
        analyzer.tracer_warnings('none')
        total = analyzer.total()
        by_op = analyzer.by_operator()
        skipped = dict(analyzer.unsupported_ops())
        by_module = {
            name[len('model.'):]: analyzer.by_module()[name]
            for name in analyzer.by_module()
            if name.count('.') == 1 and name.startswith('model.')
        }
    return dict(
        macs_g=total / 1e9,
        flops_g=2 * total / 1e9,
        macs_g_torch=macs_torch,
        macs_g_by_operator={k: v / 1e9 for k, v in sorted(by_op.items())},
        macs_g_by_module={k: v / 1e9 for k, v in by_module.items()},
        macs_skipped_ops=skipped)


def count_macs_torch(wrapper, imgs):
    """MACs (G) by ``torch.utils.flop_counter`` (convolutions, matmuls).

    Runs with autograd on: the counter's module tracker fails under
    ``no_grad`` on parameter views (``Expected gradient function``).
    """
    from torch.utils.flop_counter import FlopCounterMode
    counter = FlopCounterMode(display=False)
    with counter:
        wrapper(imgs)
    return counter.get_total_flops() / 2e9


# --------------------------------------------------------------- profiling
def profile(model, cfg, args, name):
    """Write profiler tables of one inference and one training step."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile
    os.makedirs(args.profile, exist_ok=True)
    activities = [ProfilerActivity.CPU]
    if args.device == 'cuda':
        activities.append(ProfilerActivity.CUDA)
    sort = 'self_cuda_time_total' if args.device == 'cuda' else \
        'self_cpu_time_total'
    inputs, samples = make_batch(args.batch, args.shape, 0, args.device,
                                 args.seed)
    model.eval()
    with torch.no_grad():
        predict(model, inputs, samples)  # warm
        with torch_profile(activities=activities, record_shapes=True) as prof:
            predict(model, inputs, samples)
            _sync(args.device)
    paths = [_write_profile(prof, sort, args.profile, name, 'inference')]
    if not args.no_train:
        batch = args.train_batch[0] if args.train_batch else 2
        optim_wrapper = build_optim_wrapper(model, cfg)
        inputs, samples = make_batch(batch, args.shape, args.num_gts,
                                     args.device, args.seed)
        model.train()
        train_step(model, optim_wrapper, inputs, samples)  # warm
        with torch_profile(activities=activities, record_shapes=True) as prof:
            train_step(model, optim_wrapper, inputs, samples)
            _sync(args.device)
        optim_wrapper.zero_grad()
        model.eval()
        paths.append(
            _write_profile(prof, sort, args.profile, name, f'train_bs{batch}'))
    return paths


def _write_profile(prof, sort, folder, name, tag):
    """Two tables: by operator, and by operator and input shapes."""
    path = osp.join(folder, f'{name}_{tag}.txt')
    averages = prof.key_averages()
    with open(path, 'w') as f:
        f.write(f'# {name} {tag}: top operators by {sort}\n\n')
        f.write(averages.table(sort_by=sort, row_limit=30))
        f.write('\n\n# by operator and input shapes\n\n')
        f.write(
            prof.key_averages(group_by_input_shape=True).table(
                sort_by=sort, row_limit=30, max_name_column_width=40,
                max_shapes_column_width=80))
    return path


# -------------------------------------------------------------- reporting
def benchmark_config(path, args):
    """Every measurement of one config, as a JSON-ready dict."""
    cfg = load_config(path, args.cfg_options)
    model = build_model(cfg, args.device, args.seed)
    total, trainable = count_params(model)
    result = dict(config=path, params_total=total, params_trainable=trainable)
    if _monoflex_head(model) is not None:
        result['note'] = MONOFLEX_NOTE
    # first: the later phases raise the resident set the peak is taken above
    result['backends'] = {}
    for backend in args.backend:
        times, peak = measure_latency(model, args, backend, cfg)
        result['backends'][backend] = dict(
            latency_median_s=statistics.median(times),
            latency_min_s=min(times),
            latency_max_s=max(times),
            latency_runs=len(times),
            peak_mem_mb=peak)
    result.update(result['backends'][args.backend[0]])
    if not args.no_flops:
        result.update(count_macs(model, args))
    result['train_step_median_s'] = None
    if not args.no_train and args.train_batch:
        steps = measure_training(model, cfg, args)
        result['train_steps'] = {str(b): v for b, v in steps.items()}
        first = steps.get(args.train_batch[0], {})
        result['train_step_median_s'] = first.get('median_s')
    if args.profile:
        name = osp.splitext(osp.basename(path))[0]
        result['profile_files'] = profile(model, cfg, args, name)
    del model
    gc.collect()
    return result


def benchmark_subprocess(path, args):
    """``benchmark_config`` of ``path`` in a fresh Python process."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        out = osp.join(tmp, 'result.json')
        argv = [sys.executable, osp.abspath(__file__), path, '--json', out,
                '--device', args.device, '--shape', *map(str, args.shape),
                '--batch', str(args.batch), '--runs', str(args.runs),
                '--warmup', str(args.warmup), '--train-runs',
                str(args.train_runs), '--num-gts', str(args.num_gts),
                '--seed', str(args.seed), '--train-batch',
                *map(str, args.train_batch)]
        flags = dict(threads=args.threads, profile=args.profile)
        for name, value in flags.items():
            if value:
                argv += [f'--{name}', str(value)]
        argv += [f'--{name.replace("_", "-")}' for name in
                 ('no_train', 'no_flops') if getattr(args, name)]
        argv += ['--backend', *args.backend]
        if args.cfg_options:
            argv += ['--cfg-options', *args.cfg_options]
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
        with open(out) as f:
            return json.load(f)['results'][path]


def cpu_model() -> str:
    """The CPU's model name (Linux), else the platform's machine."""
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


# ----------------------------------------------------------- official
def official_latency(args):
    """The official model's latency, timed by its harness in its venv.

    Runs ``official_cpu_harness.py latency`` (``OFFICIAL_DIR/venv``'s
    Python, ``OFFICIAL_DIR/MonoDGP``) with this run's threads, runs and
    warm-up, and reads the JSON it writes.

    Returns:
        dict: ``latency_median_s`` / ``min`` / ``max``, ``latency_runs``,
        ``threads``, ``torch`` (the official venv's) and the harness path.

    Raises:
        ValueError: If the official folder, its venv or the harness is
            missing, or the shape is not the harness's 384x1280.
    """
    import tempfile
    root = args.official
    python = osp.join(root, 'venv', 'bin', 'python')
    if not root or not osp.isfile(python):
        raise ValueError('--official needs OFFICIAL_DIR with venv/bin/python '
                         f'and MonoDGP/ (got {root!r})')
    if not osp.isfile(args.official_harness):
        raise ValueError(f'official harness {args.official_harness!r} does '
                         'not exist (--official-harness)')
    if tuple(args.shape) != OFFICIAL_SHAPE or args.batch != 1:
        raise ValueError('--official times batch 1 at 384x1280 only')
    threads = args.threads or torch.get_num_threads()
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, OFFICIAL_DIR=root, MONODGP_RESULTS=tmp)
        subprocess.run([
            python, args.official_harness, 'latency', '--runs',
            str(args.runs), '--warmup', str(args.warmup), '--threads',
            str(threads)
        ], check=True, env=env, stdout=subprocess.DEVNULL)
        with open(osp.join(tmp, 'latency.json')) as f:
            data = json.load(f)
    timed = data['by_threads'][str(threads)]
    return dict(
        latency_median_s=timed['median_s'], latency_min_s=timed['min_s'],
        latency_max_s=timed['max_s'], latency_runs=len(timed['times_s']),
        threads=threads, torch=data['_env']['torch'],
        harness=args.official_harness)


def environment(args):
    """Machine and software facts the numbers depend on."""
    env = dict(
        torch=torch.__version__,
        python=platform.python_version(),
        machine=cpu_model(),
        cpu_count=os.cpu_count(),
        threads=torch.get_num_threads(),
        load_avg_1m=os.getloadavg()[0],
        device=args.device,
        shape=list(args.shape),
        batch=args.batch,
        runs=args.runs,
        warmup=args.warmup,
        cfg_options=list(args.cfg_options))
    if args.device == 'cuda':
        env['gpu'] = torch.cuda.get_device_name()
    return env


def _fmt(value, spec):
    return '-' if value is None else format(value, spec)


def _macs_cell(result):
    """mmengine's MACs, or torch's counter where mmengine could not trace."""
    if result.get('macs_g') is None and result.get('macs_g_torch'):
        return f"{result['macs_g_torch']:.2f} (torch counter)"
    return _fmt(result.get('macs_g'), '.2f')


def markdown_table(results):
    """One row per config."""
    rows = [
        '| config | params (M) | trainable (M) | MACs (G) | latency median '
        '/ min / max (s) | train step (s) by batch | peak mem (MiB) |',
        '|---|---|---|---|---|---|---|'
    ]
    for r in results:
        if 'error' in r:
            rows.append(f"| {osp.basename(r['config'])} | failed: "
                        f"{r['error']} | | | | | |")
            continue
        steps = ', '.join(
            f'bs{b}: ' + (_fmt(s.get('median_s'), '.2f')
                          if 'median_s' in s else 'skipped')
            for b, s in r.get('train_steps', {}).items()) or '-'
        rows.append(
            f"| {osp.basename(r['config'])} | {r['params_total'] / 1e6:.3f} "
            f"| {r['params_trainable'] / 1e6:.3f} "
            f"| {_macs_cell(r)} "
            f"| {r['latency_median_s']:.3f} / {r['latency_min_s']:.3f} / "
            f"{r['latency_max_s']:.3f} | {steps} "
            f"| {_fmt(r['peak_mem_mb'], '.0f')} |")
    return '\n'.join(rows)


def latency_table(results, official=None):
    """One row per (config, backend), with the ratio to the official
    median when the official code was timed."""
    rows = [
        '| config | backend | latency median / min / max (s) | ratio to '
        'official (median) |', '|---|---|---|---|'
    ]

    def cells(r):
        return (f"{r['latency_median_s']:.3f} / {r['latency_min_s']:.3f} / "
                f"{r['latency_max_s']:.3f}")

    if official:
        rows.append(f"| official MonoDGP | torch {official['torch']} | "
                    f'{cells(official)} | 1.00 |')
    for r in results:
        for backend, timed in r.get('backends', {}).items():
            ratio = '-'
            if official:
                ratio = format(
                    timed['latency_median_s'] /
                    official['latency_median_s'], '.2f')
            rows.append(f"| {osp.basename(r['config'])} | {backend} | "
                        f'{cells(timed)} | {ratio} |')
    return '\n'.join(rows)


def main(argv=None):
    """Benchmark every config and print / write the results."""
    args = parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    configs = expand_configs(args.configs)
    load_before = os.getloadavg()[0]
    official = None
    if args.official is not None:
        print('timing the official code', file=sys.stderr, flush=True)
        official = official_latency(args)
    results = {}
    for path in configs:
        print(f'benchmarking {path}', file=sys.stderr, flush=True)
        if len(configs) == 1 or args.in_process:
            results[path] = benchmark_config(path, args)
            continue
        try:
            results[path] = benchmark_subprocess(path, args)
        except subprocess.CalledProcessError as err:  # keep the others
            results[path] = dict(
                config=path,
                error=f'exit status {err.returncode} (traceback above; '
                'run this config alone to reproduce)')
    env = environment(args)
    env['load_avg_1m_before'] = load_before
    print(markdown_table(list(results.values())))
    if official or len(args.backend) > 1 or args.backend != ['torch']:
        print('\n' + latency_table(list(results.values()), official))
    print('\n' + ', '.join(f'{k}={v}' for k, v in env.items()))
    if args.json:
        os.makedirs(osp.dirname(osp.abspath(args.json)), exist_ok=True)
        with open(args.json, 'w') as f:
            json.dump(dict(environment=env, official=official,
                           results=results), f, indent=2, default=str)
    return results


if __name__ == '__main__':
    sys.exit(any('error' in r for r in main().values()))
