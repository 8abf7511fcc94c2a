# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Cost of monocular 3D detectors: parameters, MACs, latency, training step.

Each config's model is built with its pretrained weights off
(:func:`.model_calls.load_config`) and fed a synthetic batch
(:mod:`.synthetic_batch`); the data preprocessor is not timed (the tensor
is already normalised). :func:`benchmark_config` measures, per config:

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
* ``backends``: inference latency of every backend of
  :data:`BACKENDS` asked for (MonoDGP configs): ``torch``
  (``model.predict``, fp32), ``torch-bf16`` (the same with
  ``model.inference_precision='bf16'``), ``torch-fused`` /
  ``torch-bf16-fused`` (the same on a copy whose batch norms mmcv's
  ``fuse_conv_bn`` folded into the convolutions, as ``tools/test.py
  --fuse-conv-bn``), ``onnxruntime`` / ``openvino``
  (the model exported to ONNX in float32, one session run plus the numpy
  decoding of ``deployment.decode_detections``), ``openvino-bf16`` (the
  same graph in OpenVINO's bfloat16), ``onnxruntime-int8`` /
  ``openvino-int8`` (the graph quantized by ``deployment.quantize_onnx``
  with its defaults, calibrated on the timed input: the time does not
  depend on the ranges). The top-level ``latency_*`` keys are
  the first backend's.

:func:`official_latency` times the official MonoDGP code with its
``official_cpu_harness.py latency`` in its own venv, with the same threads,
runs and warm-up (its input is the same 384x1280 KITTI-shaped batch of 1;
its time is the raw forward, the plugin's includes the decoding);
``tools/analysis_tools/benchmark.py`` times it before and after the plugin
and pools the runs (:func:`bracketed_official`).
"""
import contextlib
import copy
import dataclasses
import gc
import glob
import json
import math
import os
import os.path as osp
import platform
import statistics
import subprocess
import tempfile
import threading
import time
import warnings
from typing import Optional, Sequence, Tuple

import numpy as np
import psutil
import torch

from projects.MonoDGP.monodgp.layers import use_cpu_sampler
from .machine import cpu_model
from .model_calls import (MONOFLEX_NOTE, TensorForward, build_model,
                          build_optim_wrapper, count_params, load_config,
                          monoflex_head, predict, train_step)
from .synthetic_batch import camera, make_batch, trans_mat_stride

__all__ = [
    'BACKENDS', 'TRAIN_BACKENDS', 'OFFICIAL_SHAPE', 'BenchmarkSettings',
    'expand_configs',
    'PeakMemory', 'time_calls', 'measure_latency', 'backend_runner',
    'measure_training', 'count_macs', 'count_macs_torch', 'profile',
    'benchmark_config', 'official_latency', 'official_train_step',
    'official_timings', 'bracketed_official', 'environment'
]

#: what runs inference: torch fp32, torch bf16 autocast (each also with the
#: batch norms folded into the convolutions), exported graphs
BACKENDS = ('torch', 'torch-bf16', 'torch-fused', 'torch-bf16-fused',
            'torch-grid-sample', 'onnxruntime', 'openvino', 'openvino-bf16',
            'onnxruntime-int8', 'openvino-int8')
#: Backends whose training step is timed too: the default CPU sampler
#: (sparse) beside the mmcv fallback it replaces.
TRAIN_BACKENDS = ('torch', 'torch-grid-sample')
#: Suffix of the backends that run the INT8-quantized graph.
INT8_SUFFIX = '-int8'
#: the only input the official harness times (batch 1, KITTI-shaped)
OFFICIAL_SHAPE = (384, 1280)


@dataclasses.dataclass
class BenchmarkSettings:
    """What :func:`benchmark_config` and its steps measure, and how.

    Attributes:
        device (str): ``'cpu'`` or ``'cuda'``.
        shape (tuple[int]): Network input ``(h, w)``.
        batch (int): Inference batch size.
        threads (int, optional): Torch intra-op threads of the exported
            graphs' sessions (and of the official code); None: torch's.
        runs (int): Timed inference runs.
        warmup (int): Untimed runs before timing.
        train_batch (Sequence[int]): Batch sizes of the training step.
        train_runs (int): Timed training steps per batch (after 1 warm).
        num_gts (int): Ground-truth objects per training image.
        no_train (bool): Skip the training step.
        no_flops (bool): Skip the MAC counts.
        profile (str, optional): Folder of the profiler tables.
        seed (int): Seed of the weights and the synthetic batches.
        cfg_options (Sequence[str]): ``KEY=VALUE`` config overrides.
        backend (Sequence[str]): Backends of :data:`BACKENDS` to time.
        official (str, optional): ``OFFICIAL_DIR`` of the official code.
        official_harness (str, optional): Its ``official_cpu_harness.py``.
    """
    device: str = 'cpu'
    shape: Tuple[int, int] = (384, 1280)
    batch: int = 1
    threads: Optional[int] = None
    runs: int = 20
    warmup: int = 3
    train_batch: Sequence[int] = (2, 8)
    train_runs: int = 3
    num_gts: int = 4
    no_train: bool = False
    no_flops: bool = False
    profile: Optional[str] = None
    seed: int = 0
    cfg_options: Sequence[str] = ()
    backend: Sequence[str] = ('torch', )
    official: Optional[str] = None
    official_harness: Optional[str] = None

    @classmethod
    def from_namespace(cls, namespace) -> 'BenchmarkSettings':
        """The settings of the same-named attributes of ``namespace`` (an
        ``argparse.Namespace``); the others keep their defaults."""
        return cls(
            **{
                field.name: getattr(namespace, field.name)
                for field in dataclasses.fields(cls)
                if hasattr(namespace, field.name)
            })


def expand_configs(paths):
    """Config files of ``paths``; a folder gives its non-``_base_`` files."""
    found = []
    for path in paths:
        if osp.isdir(path):
            files = glob.glob(osp.join(path, '**', '*.py'), recursive=True)
            found += sorted(f for f in files if '_base_' not in f.split(os.sep)
                            and not osp.basename(f).startswith('_'))
        else:
            found.append(path)
    return found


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


def measure_latency(model, settings, backend='torch', cfg=None):
    """Inference latencies (s) and peak memory (MiB) of ``backend``."""
    inputs, samples = make_batch(settings.batch, settings.shape, 0,
                                 settings.device, settings.seed,
                                 trans_mat_stride(model))
    model.eval()
    with tempfile.TemporaryDirectory() as tmp, \
            backend_runner(model, backend, settings, cfg, inputs, samples,
                           tmp) as run:
        with PeakMemory(settings.device) as mem:
            times = time_calls(run, settings.runs, settings.warmup,
                               settings.device)
    return times, mem.peak_mb


def _require_monodgp(model, backend):
    if not hasattr(model, 'inference_precision'):
        raise ValueError(f'--backend {backend} needs a MonoDGP config')


@contextlib.contextmanager
def backend_runner(model, backend, settings, cfg, inputs, samples, workdir):
    """A no-argument callable that runs one inference with ``backend``.

    ``torch-bf16`` switches ``model.inference_precision`` for the block,
    ``torch-grid-sample`` the CPU sampler to mmcv's fallback;
    ``*-fused`` run a copy with the batch norms folded; ``onnxruntime`` /
    ``openvino`` export the model into ``workdir`` and time a session run
    plus the decoding of every image (``*-int8``: of the quantized graph).
    """
    from projects.MonoDGP.monodgp.precision import BF16
    if backend.endswith('-fused'):
        from mmcv.cnn import fuse_conv_bn
        fused = copy.deepcopy(model).eval()
        fuse_conv_bn(fused)
        with backend_runner(fused, backend[:-len('-fused')], settings, cfg,
                            inputs, samples, workdir) as run:
            yield run
        return
    if backend == 'torch':
        yield lambda: _no_grad_predict(model, inputs, samples)
        return
    _require_monodgp(model, backend)
    if backend == 'torch-grid-sample':
        with use_cpu_sampler(model, 'grid_sample'):
            yield lambda: _no_grad_predict(model, inputs, samples)
        return
    if backend == 'torch-bf16':
        saved = model.inference_precision
        model.inference_precision = BF16
        try:
            yield lambda: _no_grad_predict(model, inputs, samples)
        finally:
            model.inference_precision = saved
        return
    if settings.device != 'cpu':
        raise ValueError(f'--backend {backend} runs on the CPU only')
    yield _runtime_runner(model, backend, settings, cfg, inputs, workdir)


def _no_grad_predict(model, inputs, samples):
    with torch.no_grad():
        return predict(model, inputs, samples)


def _runtime_runner(model, backend, settings, cfg, inputs, workdir):
    """Session run + decoding of the exported ``model``."""
    from projects.MonoDGP.monodgp.deployment import (
        DecodeSettings, decode_detections, export_onnx, open_session,
        quantize_onnx)
    shape = tuple(settings.shape)
    path = export_onnx(
        model,
        osp.join(workdir, f'{backend}.onnx'),
        shape,
        batch=settings.batch)
    cam2img = np.repeat(
        camera(shape)[None].astype(np.float32), settings.batch, 0)
    # the input is the original image (identity transform)
    meta = dict(ori_shape=shape, img_shape=shape, trans_mat=np.eye(3))
    feeds = dict(
        img=inputs['imgs'].cpu().numpy(),
        cam2img=cam2img,
        original_height=np.full(settings.batch, shape[0], np.float32))
    runtime = backend
    if backend.endswith(INT8_SUFFIX):
        runtime = backend[:-len(INT8_SUFFIX)]
        path = quantize_onnx(
            path, osp.join(workdir, f'{backend}.quantized.onnx'), [feeds])
    session = open_session(runtime, path, settings.threads)
    decode_settings = DecodeSettings.from_model_cfg(cfg.model)

    def run():
        outs = session.run(feeds)
        return [
            decode_detections({
                k: v[i]
                for k, v in outs.items()
            }, cam2img[i], meta, decode_settings)
            for i in range(settings.batch)
        ]

    return run


def _fits(device, estimate_mb):
    """Whether ``estimate_mb`` more MiB are likely to fit on ``device``."""
    if device == 'cuda':
        free, _ = torch.cuda.mem_get_info()
        return estimate_mb * 2**20 < 0.9 * free
    return estimate_mb * 2**20 < 0.8 * psutil.virtual_memory().available


def measure_training(model, cfg, settings, backend='torch'):
    """Training-step time and peak memory per batch size, with the CPU
    sampler of ``backend`` (one of :data:`TRAIN_BACKENDS`).

    A batch is skipped where the previous batch's peak, scaled linearly,
    would not fit; an out-of-memory error is recorded, not raised.
    """
    sampler = contextlib.nullcontext() if backend == 'torch' else \
        use_cpu_sampler(model, 'grid_sample')
    with sampler:
        return _measure_training(model, cfg, settings)


def _measure_training(model, cfg, settings):
    results = {}
    optim_wrapper = build_optim_wrapper(model, cfg)
    model.train()
    last = None  # (batch, peak_mb)
    for batch in settings.train_batch:
        if last and not _fits(settings.device, last[1] * batch / last[0]):
            results[batch] = dict(skipped='estimated memory does not fit')
            continue
        inputs, samples = make_batch(batch, settings.shape, settings.num_gts,
                                     settings.device, settings.seed,
                                     trans_mat_stride(model))
        try:
            with PeakMemory(settings.device) as mem:
                times = time_calls(
                    lambda: train_step(model, optim_wrapper, inputs, samples),
                    settings.train_runs, 1, settings.device)
        except (torch.cuda.OutOfMemoryError, MemoryError) as err:
            results[batch] = dict(skipped=f'out of memory: {err}'[:200])
            break
        finally:
            optim_wrapper.zero_grad()
        results[batch] = dict(
            median_s=statistics.median(times),
            min_s=min(times),
            max_s=max(times),
            runs=len(times),
            peak_mem_mb=mem.peak_mb)
        last = (batch, mem.peak_mb)
    model.eval()
    return results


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


def count_macs(model, settings):
    """MACs of one inference forward with mmengine and torch counters.

    Deformable attention runs on mmcv's grid_sample fallback while
    counting: the tracer behind the counters cannot see inside the sparse
    CPU sampler (a custom autograd function); the fallback computes the
    same values with ops they count, so MACs do not depend on the sampler.
    """
    with use_cpu_sampler(model, 'grid_sample'):
        return _count_macs(model, settings)


def _count_macs(model, settings):
    from mmengine.analysis import FlopAnalyzer
    inputs, samples = make_batch(settings.batch, settings.shape, 0,
                                 settings.device, settings.seed,
                                 trans_mat_stride(model))
    model.eval()
    wrapper = TensorForward(model, samples)
    macs_torch = count_macs_torch(wrapper, inputs['imgs'])
    try:
        return _mmengine_macs(
            FlopAnalyzer(wrapper, (inputs['imgs'], )), macs_torch)
    except Exception as err:  # noqa: BLE001 - a trace failure, say which
        # e.g. mmdet3d's MonoFlex head builds numpy arrays from traced
        # shapes; torch's counter needs no trace
        return dict(
            macs_g=None,
            flops_g=None,
            macs_g_torch=macs_torch,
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
        macs_g_by_operator={
            k: v / 1e9
            for k, v in sorted(by_op.items())
        },
        macs_g_by_module={
            k: v / 1e9
            for k, v in by_module.items()
        },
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


def profile(model, cfg, settings, name):
    """Write profiler tables of one inference and one training step."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile
    os.makedirs(settings.profile, exist_ok=True)
    activities = [ProfilerActivity.CPU]
    if settings.device == 'cuda':
        activities.append(ProfilerActivity.CUDA)
    sort = 'self_cuda_time_total' if settings.device == 'cuda' else \
        'self_cpu_time_total'
    inputs, samples = make_batch(settings.batch, settings.shape, 0,
                                 settings.device, settings.seed,
                                 trans_mat_stride(model))
    model.eval()
    with torch.no_grad():
        predict(model, inputs, samples)  # warm
        with torch_profile(activities=activities, record_shapes=True) as prof:
            predict(model, inputs, samples)
            _sync(settings.device)
    paths = [_write_profile(prof, sort, settings.profile, name, 'inference')]
    if not settings.no_train:
        batch = settings.train_batch[0] if settings.train_batch else 2
        optim_wrapper = build_optim_wrapper(model, cfg)
        inputs, samples = make_batch(batch, settings.shape, settings.num_gts,
                                     settings.device, settings.seed,
                                     trans_mat_stride(model))
        model.train()
        train_step(model, optim_wrapper, inputs, samples)  # warm
        with torch_profile(activities=activities, record_shapes=True) as prof:
            train_step(model, optim_wrapper, inputs, samples)
            _sync(settings.device)
        optim_wrapper.zero_grad()
        model.eval()
        paths.append(
            _write_profile(prof, sort, settings.profile, name,
                           f'train_bs{batch}'))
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
                sort_by=sort,
                row_limit=30,
                max_name_column_width=40,
                max_shapes_column_width=80))
    return path


def benchmark_config(path, settings):
    """Every measurement of one config, as a JSON-ready dict."""
    cfg = load_config(path, settings.cfg_options)
    model = build_model(cfg, settings.device, settings.seed)
    total, trainable = count_params(model)
    result = dict(config=path, params_total=total, params_trainable=trainable)
    if monoflex_head(model) is not None:
        result['note'] = MONOFLEX_NOTE
    # first: the later phases raise the resident set the peak is taken above
    result['backends'] = {}
    for backend in settings.backend:
        times, peak = measure_latency(model, settings, backend, cfg)
        result['backends'][backend] = dict(
            latency_median_s=statistics.median(times),
            latency_min_s=min(times),
            latency_max_s=max(times),
            latency_runs=len(times),
            peak_mem_mb=peak)
    result.update(result['backends'][settings.backend[0]])
    if not settings.no_flops:
        result.update(count_macs(model, settings))
    result['train_step_median_s'] = None
    if not settings.no_train and settings.train_batch:
        train_backends = [b for b in settings.backend
                          if b in TRAIN_BACKENDS] or ['torch']
        if not hasattr(model, 'inference_precision'):  # not MonoDGP
            train_backends = ['torch']
        by_backend = {}
        for backend in train_backends:
            steps = measure_training(model, cfg, settings, backend)
            by_backend[backend] = {str(b): v for b, v in steps.items()}
        result['train_steps'] = by_backend[train_backends[0]]
        result['train_steps_by_backend'] = by_backend
        first = result['train_steps'].get(str(settings.train_batch[0]), {})
        result['train_step_median_s'] = first.get('median_s')
    if settings.profile:
        name = osp.splitext(osp.basename(path))[0]
        result['profile_files'] = profile(model, cfg, settings, name)
    del model
    gc.collect()
    return result


def official_latency(settings):
    """The official model's latency, timed by its harness in its venv.

    Runs ``official_cpu_harness.py latency`` (``OFFICIAL_DIR/venv``'s
    Python, ``OFFICIAL_DIR/MonoDGP``) with this run's threads, runs and
    warm-up, and reads the JSON it writes.

    Returns:
        dict: ``latency_median_s`` / ``min`` / ``max``, ``latency_runs``,
        ``latency_times_s``, ``threads``, ``torch`` (the official venv's)
        and the harness path.

    Raises:
        ValueError: If the official folder, its venv or the harness is
            missing, or the shape is not the harness's 384x1280.
    """
    if tuple(settings.shape) != OFFICIAL_SHAPE or settings.batch != 1:
        raise ValueError('--official times batch 1 at 384x1280 only')
    threads = _harness_threads(settings)
    data = _run_harness(settings, 'latency', 'latency.json', '--runs',
                        str(settings.runs), '--warmup', str(settings.warmup))
    timed = data['by_threads'][str(threads)]
    return dict(
        latency_median_s=timed['median_s'],
        latency_min_s=timed['min_s'],
        latency_max_s=timed['max_s'],
        latency_runs=len(timed['times_s']),
        latency_times_s=list(timed['times_s']),
        threads=threads,
        torch=data['_env']['torch'],
        harness=settings.official_harness)


def _run_harness(settings, section: str, result_file: str, *args) -> dict:
    """Run one section of the official harness with this run's threads in
    the official venv; the JSON it writes."""
    root = settings.official
    python = osp.join(root or '', 'venv', 'bin', 'python')
    if not root or not osp.isfile(python):
        raise ValueError('--official needs OFFICIAL_DIR with venv/bin/python '
                         f'and MonoDGP/ (got {root!r})')
    if not (settings.official_harness
            and osp.isfile(settings.official_harness)):
        raise ValueError(
            f'official harness {settings.official_harness!r} does '
            'not exist (--official-harness)')
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, OFFICIAL_DIR=root, MONODGP_RESULTS=tmp)
        subprocess.run(
            [python, settings.official_harness, section, *args, '--threads',
             str(_harness_threads(settings))],
            check=True, env=env, stdout=subprocess.DEVNULL)
        with open(osp.join(tmp, result_file)) as f:
            return json.load(f)


def _harness_threads(settings) -> int:
    return settings.threads or torch.get_num_threads()


def official_train_step(settings):
    """The official training step at ``settings.train_batch[0]``, timed by
    its harness (``train --batch B --steps train_runs``, 1 warm-up).

    Returns:
        dict: ``train_step_median_s`` / ``min`` / ``max``,
        ``train_step_times_s`` and ``train_batch``.

    Raises:
        ValueError: As :func:`official_latency`.
    """
    batch = settings.train_batch[0]
    data = _run_harness(settings, 'train', 'train.json', '--batch',
                        str(batch), '--steps', str(settings.train_runs),
                        '--train-warmup', '1')
    times = [s['step_s'] for s in data['steps'] if not s.get('warmup')]
    return dict(
        train_step_median_s=statistics.median(times),
        train_step_min_s=min(times),
        train_step_max_s=max(times),
        train_step_times_s=times,
        train_batch=batch)


def official_timings(settings):
    """:func:`official_latency` and, unless ``no_train``,
    :func:`official_train_step`, in one dict."""
    timed = official_latency(settings)
    if not settings.no_train and settings.train_batch:
        timed.update(official_train_step(settings))
    return timed


def bracketed_official(before: dict, after: dict) -> dict:
    """One official timing from runs before and after the plugin's.

    The machine's speed drifts within a run; timing the official code on
    both sides of the plugin and pooling the runs keeps the ratio from
    depending on which side of a drift each landed.

    Args:
        before, after (dict): :func:`official_timings` results.

    Returns:
        dict: ``before`` with, for the latency and (where timed) the
        training step, the median of the pooled runs, the smaller minimum,
        the larger maximum and ``*_median_before_s`` /
        ``*_median_after_s``.
    """
    pooled = dict(before)
    for key in ('latency', 'train_step'):
        if f'{key}_times_s' not in before:
            continue
        times = before[f'{key}_times_s'] + after[f'{key}_times_s']
        pooled.update({
            f'{key}_median_s': statistics.median(times),
            f'{key}_min_s': min(before[f'{key}_min_s'],
                                after[f'{key}_min_s']),
            f'{key}_max_s': max(before[f'{key}_max_s'],
                                after[f'{key}_max_s']),
            f'{key}_times_s': times,
            f'{key}_median_before_s': before[f'{key}_median_s'],
            f'{key}_median_after_s': after[f'{key}_median_s'],
        })
    pooled['latency_runs'] = len(pooled['latency_times_s'])
    return pooled


def environment(settings):
    """Machine and software facts the numbers depend on."""
    env = dict(
        torch=torch.__version__,
        python=platform.python_version(),
        machine=cpu_model(),
        cpu_count=os.cpu_count(),
        threads=torch.get_num_threads(),
        load_avg_1m=os.getloadavg()[0],
        device=settings.device,
        shape=list(settings.shape),
        batch=settings.batch,
        runs=settings.runs,
        warmup=settings.warmup,
        cfg_options=list(settings.cfg_options))
    if settings.device == 'cuda':
        env['gpu'] = torch.cuda.get_device_name()
    if os.environ.get('GLIBC_TUNABLES'):  # glibc's malloc settings
        env['glibc_tunables'] = os.environ['GLIBC_TUNABLES']
    return env
