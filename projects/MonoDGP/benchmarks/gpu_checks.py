# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The checks of ``tools/misc/gpu_check.py``: what must hold before a GPU
trains MonoDGP, each with its figure and its bound.

Every check returns :class:`Check` records; ``passed`` is True, False, or
None where the check does not apply on this device (a CPU run has no loss
scaler, no NCCL, no numba GPU). On ``device='cpu'`` the same code runs
against CPU counterparts (mmcv's grid_sample sampler for the kernel, gloo
for NCCL), so the checks themselves are tested without a GPU; ``plant``
plants an error (``'kernel'``: the kernel's output off by 1e-3 relative;
``'nan-loss'``: a NaN loss term in the mixed-precision steps) to show that
they fail.
"""
import contextlib
import copy
import dataclasses
import math
import os
import statistics
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional

import numpy as np
import torch
from torch import nn

from projects.MonoDGP.benchmarks.model_calls import (build_model,
                                                     quiet_mmengine)
from projects.MonoDGP.benchmarks.synthetic_batch import make_batch

__all__ = ['Check', 'CHECKS', 'CheckSettings', 'run_checks']

#: What the checks can plant.
PLANTS = ('kernel', 'nan-loss')


@dataclasses.dataclass
class Check:
    """One check: its ``figure`` against its ``bound``."""
    name: str
    passed: Optional[bool]
    figure: Any = None
    bound: Any = None
    note: str = ''


@dataclasses.dataclass
class CheckSettings:
    """What the checks run on.

    Attributes:
        cfg (Config): The model's config.
        device (str): ``'cuda'`` or ``'cpu'``.
        shape (tuple): Input (h, w) of the model checks and the overfit.
        bench_shape (tuple): Input of the speed rows.
        bench_batch (int): Batch of the speed rows.
        steps (int): Training steps per precision.
        overfit_iters (int): Iterations of the overfit check.
        runs (int): Timed runs of the speed rows (after 2 warm-up ones).
        plant (str, optional): One of :data:`PLANTS`.
    """
    cfg: Any
    device: str = 'cuda'
    shape: tuple = (384, 1280)
    bench_shape: tuple = (384, 1280)
    bench_batch: int = 8
    steps: int = 5
    overfit_iters: int = 100
    runs: int = 10
    plant: Optional[str] = None


# ------------------------------------------------------------- helpers
def _model(settings: CheckSettings, seed: int = 0) -> nn.Module:
    """The config's model on the check device, dropout off (the device
    comparisons need the same masks on both sides)."""
    model = build_model(settings.cfg, settings.device, seed)
    for module in model.modules():
        if isinstance(module, nn.Dropout):
            module.p = 0.
        elif isinstance(module, nn.MultiheadAttention):
            module.dropout = 0.
    return model


def _decisive(model: nn.Module) -> nn.Module:
    """Class logits fixed at +-4 and boxes from the parameters alone (the
    box branches' last weights zeroed), so that the matches of two devices
    cannot differ by float rounding of near-tied costs."""
    head = model.bbox_head
    with torch.no_grad():
        for cls_branch, reg_branch in zip(head.cls_branches,
                                          head.reg_branches):
            cls_branch.weight.zero_()
            signs = torch.tensor([1., -1.] * cls_branch.bias.numel())
            cls_branch.bias.copy_(4 * signs[:cls_branch.bias.numel()])
            reg_branch.layers[-1].weight.zero_()
    return model


def _batch(settings: CheckSettings, batch: int, shape=None, seed=0,
           device=None):
    return make_batch(batch, shape or settings.shape, 3,
                      device or settings.device, seed, trans_mat_stride=1)


def _sync(device: str) -> None:
    if device == 'cuda':
        torch.cuda.synchronize()


def _rel(a: torch.Tensor, b: torch.Tensor) -> float:
    """max |a - b| / max |b| (0 for two empty tensors)."""
    a, b = a.detach().double().cpu(), b.detach().double().cpu()
    if a.numel() == 0:
        return 0.
    return float((a - b).abs().max() / b.abs().max().clamp(min=1e-12))


@contextlib.contextmanager
def _no_tf32():
    """Full float32 matrix products on the GPU (TF32 would differ from the
    CPU by 1e-3)."""
    saved = (torch.backends.cuda.matmul.allow_tf32,
             torch.backends.cudnn.allow_tf32)
    torch.backends.cuda.matmul.allow_tf32 = False
    torch.backends.cudnn.allow_tf32 = False
    try:
        yield
    finally:
        (torch.backends.cuda.matmul.allow_tf32,
         torch.backends.cudnn.allow_tf32) = saved


# -------------------------------------------------------- environment
def check_environment(settings: CheckSettings) -> List[Check]:
    """torch, CUDA and mmcv: mmcv's ops compiled with CUDA of torch's
    major version, and this GPU's architecture among torch's builds."""
    import mmcv
    from mmcv.ops import get_compiling_cuda_version
    facts = dict(torch=torch.__version__, torch_cuda=torch.version.cuda,
                 mmcv=mmcv.__version__,
                 mmcv_cuda=get_compiling_cuda_version())
    if settings.device != 'cuda':
        return [Check('environment', True, facts, None,
                      'CPU run: no CUDA facts to check')]
    capability = torch.cuda.get_device_capability()
    facts.update(gpu=torch.cuda.get_device_name(),
                 capability=f'sm_{capability[0]}{capability[1]}',
                 torch_arch_list=torch.cuda.get_arch_list(),
                 cudnn=torch.backends.cudnn.version())
    same_major = facts['mmcv_cuda'] not in ('not available', None) and \
        facts['mmcv_cuda'].split('.')[0] == str(torch.version.cuda).split(
            '.')[0]
    archs = facts['torch_arch_list']
    built_for = facts['capability'] in archs or any(
        arch.startswith('compute_') and int(arch[8:]) <= 10 * capability[0]
        + capability[1] for arch in archs)
    return [
        Check('environment.mmcv_cuda', same_major, facts['mmcv_cuda'],
              f'CUDA {torch.version.cuda} (same major)'),
        Check('environment.arch', built_for, facts['capability'], archs),
        Check('environment', True, facts),
    ]


# ------------------------------------------------------------- kernel
#: Largest relative differences of the kernel check (TF32 off): the
#: bilinear weights are float32 on both sides, summed in another order.
KERNEL_BOUNDS = dict(forward=1e-5, grad_value=1e-4, grad_locations=1e-4,
                     grad_weights=1e-4)


def _sampling_inputs(device: str, seed: int = 0):
    """value, shapes, starts, locations (10 % outside [0, 1]), weights."""
    gen = torch.Generator().manual_seed(seed)
    shapes = torch.tensor([[24, 80], [12, 40], [6, 20], [3, 10]])
    starts = torch.cat([shapes.new_zeros(1), shapes.prod(1).cumsum(0)[:-1]])
    num_keys, heads, dims = int(shapes.prod(1).sum()), 8, 32
    value = torch.randn(2, num_keys, heads, dims, generator=gen)
    locations = torch.rand(2, 300, heads, 4, 4, 2, generator=gen) * 1.2 - 0.1
    weights = torch.rand(2, 300, heads, 4, 4, generator=gen).softmax(-1)
    return [t.to(device) for t in (value, shapes, starts, locations,
                                   weights)]


def check_kernel(settings: CheckSettings) -> List[Check]:
    """mmcv's CUDA deformable-attention kernel against the CPU samplers
    (mmcv's grid_sample fallback and the plugin's sparse one), forward and
    gradients. On CPU, the grid_sample sampler stands in for the
    kernel."""
    from mmcv.ops.multi_scale_deform_attn import (
        MultiScaleDeformableAttnFunction, multi_scale_deformable_attn_pytorch)

    from projects.MonoDGP.monodgp.layers.box_aware_deformable_attention \
        import CPU_SAMPLERS
    device = settings.device

    def kernel(value, shapes, starts, locations, weights):
        if device == 'cuda':
            out = MultiScaleDeformableAttnFunction.apply(
                value, shapes, starts, locations, weights, 64)
        else:
            out = multi_scale_deformable_attn_pytorch(value, shapes,
                                                      locations, weights)
        return out * (1 + 1e-3) if settings.plant == 'kernel' else out

    def run(fn, tensors):
        leaves = [t.detach().clone().requires_grad_(t.is_floating_point())
                  for t in tensors]
        out = fn(*leaves)
        out.backward(torch.randn(out.shape, generator=torch.Generator(
        ).manual_seed(1)).to(out.device))
        value, _, _, locations, weights = leaves
        return dict(forward=out, grad_value=value.grad,
                    grad_locations=locations.grad, grad_weights=weights.grad)

    with _no_tf32():
        got = run(kernel, _sampling_inputs(device))
    cpu_inputs = _sampling_inputs('cpu')
    checks = []
    for name in ('grid_sample', 'sparse'):
        sampler = CPU_SAMPLERS[name]
        want = run(lambda v, s, _, loc, w: sampler(v, s, loc, w),
                   cpu_inputs)
        for key, bound in KERNEL_BOUNDS.items():
            diff = _rel(got[key], want[key])
            checks.append(Check(f'kernel.{key}_vs_{name}', diff <= bound,
                                diff, bound))
    return checks


# --------------------------------------------------- model, two devices
class KernelCalls:
    """Counts the calls of mmcv's compiled deformable-attention function
    (``count``) in a ``with`` block."""

    def __enter__(self):
        from mmcv.ops import multi_scale_deform_attn as msda
        self._cls = msda.MultiScaleDeformableAttnFunction
        self._forward = self._cls.forward
        self.count = 0

        def counted(ctx, *args, **kwargs):
            self.count += 1
            return self._forward(ctx, *args, **kwargs)

        self._cls.forward = staticmethod(counted)
        return self

    def __exit__(self, *exc):
        self._cls.forward = staticmethod(self._forward)
        return False


#: Relative bounds of the whole-model comparison, CPU against CUDA, TF32
#: off: raw outputs, each of the 35 loss terms, each module's gradient
#: norm.
MODEL_BOUNDS = dict(outputs=1e-3, losses=1e-3, grad_norms=1e-2)


def _record_matches(model, matches: list) -> Callable:
    head = model.bbox_head

    def assign(layers, targets, num_groups):
        found = type(head).assign(head, layers, targets, num_groups)
        matches.extend([t.cpu() for t in layer] for layer in found)
        return found

    head.assign = assign
    return lambda: delattr(head, 'assign')


def _losses_matches_grads(model, inputs, samples):
    matches = []
    undo = _record_matches(model, matches)
    try:
        model.zero_grad()
        losses = model.loss(inputs, samples)
        sum(losses.values()).backward()
    finally:
        undo()
    norms = {}
    for name, param in model.named_parameters():
        if param.grad is not None:
            module = name.split('.')[0]
            norms[module] = norms.get(module, 0.) + float(
                param.grad.double().pow(2).sum())
    return ({k: float(v) for k, v in losses.items()}, matches,
            {k: math.sqrt(v) for k, v in norms.items()})


def check_model_devices(settings: CheckSettings) -> List[Check]:
    """The whole model on the CPU and on the check device with the same
    weights: raw outputs (sampled by mmcv's kernel on CUDA), the 35 loss
    terms, every layer's matches and per-module gradient norms."""
    model = _decisive(_model(settings))
    reference = copy.deepcopy(model).cpu()
    inputs, samples = _batch(settings, 2, device='cpu')
    dev_inputs = dict(imgs=inputs['imgs'].to(settings.device))
    dev_samples = [s.to(settings.device) for s in samples]
    checks = []
    with _no_tf32():
        for m in (model, reference):
            m.eval()
        with torch.no_grad(), KernelCalls() as calls:
            got = model._forward(dev_inputs, dev_samples)
        with torch.no_grad():
            want = reference._forward(inputs, samples)
        diff = max(_rel(got[k], want[k]) for k in want
                   if torch.is_tensor(want[k]))
        checks.append(Check('model.outputs', diff <= MODEL_BOUNDS['outputs'],
                            diff, MODEL_BOUNDS['outputs']))
        on_cuda = settings.device == 'cuda'
        checks.append(Check(
            'model.kernel_calls', calls.count > 0 if on_cuda else
            calls.count == 0, calls.count,
            '> 0 (mmcv\'s kernel, not a fallback)' if on_cuda else 0))
        for m in (model, reference):
            m.train()
        losses, matches, norms = _losses_matches_grads(model, dev_inputs,
                                                       dev_samples)
        ref_losses, ref_matches, ref_norms = _losses_matches_grads(
            reference, inputs, samples)
    diff = max(abs(losses[k] - ref_losses[k]) / max(abs(ref_losses[k]),
                                                    1e-12)
               for k in ref_losses)
    finite = all(math.isfinite(v) for v in losses.values())
    checks.append(Check(
        'model.losses', finite and len(losses) == len(ref_losses) and
        diff <= MODEL_BOUNDS['losses'], dict(terms=len(losses),
                                             max_rel=diff),
        MODEL_BOUNDS['losses']))
    same = len(matches) == len(ref_matches) and all(
        torch.equal(a, b) for layer, ref in zip(matches, ref_matches)
        for a, b in zip(layer, ref))
    checks.append(Check('model.matches', same, len(matches), 'all equal'))
    diff = max(abs(norms[k] - ref_norms[k]) / max(ref_norms[k], 1e-12)
               for k in ref_norms)
    checks.append(Check('model.grad_norms',
                        norms.keys() == ref_norms.keys() and
                        diff <= MODEL_BOUNDS['grad_norms'],
                        dict(modules=len(norms), max_rel=diff),
                        MODEL_BOUNDS['grad_norms']))
    return checks


# ---------------------------------------------------- mixed precision
PRECISIONS = dict(fp32=None, fp16=torch.float16, bf16=torch.bfloat16)


def _optim_wrapper(model, settings: CheckSettings, dtype=None):
    """The config's optimizer in mmengine's ``OptimWrapper``, or its
    ``AmpOptimWrapper`` (dynamic loss scaling) for ``dtype`` on CUDA."""
    from mmengine.optim import build_optim_wrapper
    quiet_mmengine()
    optim_cfg = copy.deepcopy(settings.cfg.optim_wrapper)
    if dtype is not None and settings.device == 'cuda':
        optim_cfg.update(type='AmpOptimWrapper', loss_scale='dynamic',
                         dtype='float16' if dtype is torch.float16 else
                         'bfloat16')
    return build_optim_wrapper(model, optim_cfg)


def _autocast(settings: CheckSettings, dtype):
    """The CPU stand-in of ``AmpOptimWrapper``'s autocast (mmengine's
    wrapper needs a GPU)."""
    if dtype is None or settings.device == 'cuda':
        return contextlib.nullcontext()
    return torch.autocast('cpu', dtype=dtype)


def _train_steps(model, wrapper, settings, dtype, steps, seed=0,
                 same_batch=False):
    """Losses (floats) of ``steps`` steps through mmengine's
    ``train_step``-like path: loss, ``parse_losses``, ``update_params``."""
    losses = []
    for step in range(steps):
        inputs, samples = _batch(settings, 2, seed=seed if same_batch
                                 else seed + step)
        with wrapper.optim_context(model), _autocast(settings, dtype):
            terms = model.loss(inputs, samples)
        if settings.plant == 'nan-loss' and step == 1 and dtype is not None:
            key = next(iter(terms))
            terms[key] = terms[key] * float('nan')
        loss, log_vars = model.parse_losses(terms)
        wrapper.update_params(loss)
        losses.append(log_vars['loss'])
    return losses


def _cpu_autocasts(dtype) -> bool:
    try:
        with torch.autocast('cpu', dtype=dtype):
            return torch.is_autocast_cpu_enabled()
    except RuntimeError:
        return False


def check_precisions(settings: CheckSettings) -> List[Check]:
    """``settings.steps`` training steps of fp32, fp16 AMP and bf16 AMP:
    every loss finite, fp16's dynamic loss scale above 1. A precision this
    torch cannot autocast to on CPU is reported as not run (torch 2.1 has
    no CPU fp16 autocast)."""
    checks = []
    for name, dtype in PRECISIONS.items():
        scaler = None
        if settings.device == 'cpu' and dtype is not None and \
                not _cpu_autocasts(dtype):
            checks.append(Check(f'amp.{name}', None,
                                note=f'no CPU autocast to {dtype} here'))
        else:
            model = _model(settings)
            model.train()
            wrapper = _optim_wrapper(model, settings, dtype)
            losses = _train_steps(model, wrapper, settings, dtype,
                                  settings.steps)
            checks.append(Check(f'amp.{name}',
                                all(math.isfinite(v) for v in losses),
                                [round(v, 4) for v in losses], 'finite'))
            scaler = getattr(wrapper, 'loss_scaler', None)
        if dtype is not torch.float16:
            continue
        if scaler is None:
            checks.append(Check('amp.fp16_loss_scale', None,
                                note='no loss scaler on CPU'))
        else:
            scale = float(scaler.get_scale())
            checks.append(Check('amp.fp16_loss_scale', scale > 1, scale,
                                '> 1'))
    return checks


# ------------------------------------------------------------ overfit
def check_overfit(settings: CheckSettings) -> List[Check]:
    """One batch trained ``settings.overfit_iters`` times: the loss falls
    to half its first value or less."""
    model = _model(settings)
    model.train()
    wrapper = _optim_wrapper(model, settings)
    losses = _train_steps(model, wrapper, settings, None,
                          settings.overfit_iters, seed=7, same_batch=True)
    ratio = losses[-1] / losses[0]
    return [Check('overfit', math.isfinite(ratio) and ratio <= 0.5,
                  dict(first=round(losses[0], 4), last=round(losses[-1], 4),
                       ratio=round(ratio, 4), iters=len(losses)), '<= 0.5')]


# -------------------------------------------------------------- speed
def _timed(fn, runs: int, device: str) -> List[float]:
    times = []
    for i in range(runs + 2):  # 2 warm-up runs
        _sync(device)
        start = time.perf_counter()
        fn()
        _sync(device)
        if i >= 2:
            times.append(time.perf_counter() - start)
    return times


def check_speed(settings: CheckSettings) -> List[Check]:
    """Training step time, images/s and peak memory per precision at
    ``bench_batch`` x ``bench_shape``, and batch-1 latency: measured,
    finite, within the device's memory."""
    checks = []
    device, batch = settings.device, settings.bench_batch
    total = torch.cuda.get_device_properties(0).total_memory \
        if device == 'cuda' else None
    for name, dtype in PRECISIONS.items():
        if device == 'cpu' and dtype is not None:
            continue  # CPU speed is benchmark.py's
        model = _model(settings)
        model.train()
        wrapper = _optim_wrapper(model, settings, dtype)
        inputs, samples = _batch(settings, batch, settings.bench_shape)

        def step(model=model, wrapper=wrapper):
            with wrapper.optim_context(model):
                loss, _ = model.parse_losses(model.loss(inputs, samples))
            wrapper.update_params(loss)

        if device == 'cuda':
            torch.cuda.reset_peak_memory_stats()
        times = _timed(step, settings.runs, device)
        median = statistics.median(times)
        peak = torch.cuda.max_memory_allocated() if device == 'cuda' \
            else None
        checks.append(Check(
            f'speed.train_{name}', math.isfinite(median) and
            (peak is None or peak < total),
            dict(batch=batch, shape=list(settings.bench_shape),
                 step_s=round(median, 4), images_per_s=round(
                     batch / median, 2), peak_memory_gib=None if peak is None
                 else round(peak / 2**30, 2)),
            'runs; peak < device memory'))
    model = _model(settings).eval()
    inputs, samples = _batch(settings, 1, settings.bench_shape)
    with torch.no_grad():
        times = _timed(lambda: model.predict(inputs, samples),
                       settings.runs, device)
    median = statistics.median(times)
    checks.append(Check('speed.latency_bs1', math.isfinite(median),
                        dict(median_ms=round(median * 1e3, 2),
                             min_ms=round(min(times) * 1e3, 2)), 'runs'))
    return checks


# ---------------------------------------------------------------- DDP
def check_ddp(settings: CheckSettings) -> List[Check]:
    """A single-process DDP (NCCL on CUDA, gloo on CPU) trains 3 steps
    through mmengine's wrapper: finite losses, weights moved."""
    import torch.distributed as dist
    from mmengine.model import MMDistributedDataParallel
    if dist.is_initialized():
        return [Check('ddp', None, note='a process group exists already')]
    backend = 'nccl' if settings.device == 'cuda' else 'gloo'
    with tempfile.TemporaryDirectory() as tmp:
        dist.init_process_group(backend, init_method=f'file://{tmp}/rdzv',
                                rank=0, world_size=1)
        try:
            model = _model(settings)
            model.train()
            ddp = MMDistributedDataParallel(
                module=model, device_ids=[0] if backend == 'nccl' else None,
                broadcast_buffers=False)
            wrapper = _optim_wrapper(model, settings)
            before = [p.detach().clone() for p in model.parameters()]
            losses = []
            for step in range(3):
                inputs, samples = _batch(settings, 2, seed=step)
                imgs = (inputs['imgs'] * 50 + 128).clamp(0, 255)
                data = dict(inputs=dict(img=list(imgs)),
                            data_samples=samples)
                losses.append(ddp.train_step(data, wrapper)['loss'])
            moved = any(not torch.equal(a, p)
                        for a, p in zip(before, model.parameters()))
        finally:
            dist.destroy_process_group()
    return [Check(f'ddp.{backend}', moved and all(
        math.isfinite(float(v)) for v in losses),
        [round(float(v), 4) for v in losses], 'finite; weights move')]


# ---------------------------------------------------------- numba IoU
def check_rotate_iou(settings: CheckSettings) -> List[Check]:
    """numba's CUDA rotated IoU (KITTI BEV / 3D AP) against the CPU
    port, on 500 x 500 random boxes."""
    from projects.MonoDGP.monodgp.evaluation.rotate_iou_selection import (
        PROBE_TOLERANCE, compare_cuda_rotate_iou)
    if settings.device != 'cuda':
        return [Check('rotate_iou', None, note='numba has no GPU on CPU')]
    rng = np.random.default_rng(0)
    boxes = np.concatenate([
        rng.uniform(-40, 40, (500, 2)), rng.uniform(0.5, 5, (500, 2)),
        rng.uniform(-np.pi, np.pi, (500, 1))], 1).astype(np.float32)
    diff, reason = compare_cuda_rotate_iou(boxes, boxes[::-1].copy())
    return [Check('rotate_iou', diff is not None and diff <= PROBE_TOLERANCE,
                  diff, PROBE_TOLERANCE, reason)]


# --------------------------------------------------------- checkpoint
def check_checkpoint(settings: CheckSettings) -> List[Check]:
    """A weights-only save and resume on the device: the resumed model and
    optimizer hold the saved tensors bit for bit, on the device, and train
    on (the next step is finite)."""
    from projects.MonoDGP.monodgp.engine import (load_checkpoint_file,
                                                 to_weights_only)
    from projects.MonoDGP.monodgp.engine.checkpoint_loader import \
        from_weights_only
    model = _model(settings)
    model.train()
    wrapper = _optim_wrapper(model, settings)
    _train_steps(model, wrapper, settings, None, 1)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, 'resume.pth')
        torch.save(to_weights_only(dict(
            state_dict=model.state_dict(), optimizer=wrapper.state_dict())),
                   path)
        saved = from_weights_only(
            load_checkpoint_file(path, map_location=settings.device))
    resumed = _model(settings, seed=1)
    resumed.train()
    resumed.load_state_dict(saved['state_dict'])
    resumed_wrapper = _optim_wrapper(resumed, settings)
    resumed_wrapper.load_state_dict(saved['optimizer'])
    tensors = list(resumed.state_dict().values()) + [
        t for state in resumed_wrapper.optimizer.state.values()
        for t in state.values() if torch.is_tensor(t)]
    originals = list(model.state_dict().values()) + [
        t for state in wrapper.optimizer.state.values()
        for t in state.values() if torch.is_tensor(t)]
    same = len(tensors) == len(originals) and all(
        a.device.type == settings.device and torch.equal(a, b)
        for a, b in zip(tensors, originals))
    losses = _train_steps(resumed, resumed_wrapper, settings, None, 1,
                          seed=5)
    return [Check('checkpoint.resume', same and math.isfinite(losses[0]),
                  dict(tensors=len(tensors), next_loss=round(losses[0], 4)),
                  'bitwise equal on the device; next step finite')]


#: Every check, by the name ``--checks`` takes.
CHECKS: Dict[str, Callable[[CheckSettings], List[Check]]] = dict(
    environment=check_environment, kernel=check_kernel,
    model=check_model_devices, amp=check_precisions, overfit=check_overfit,
    speed=check_speed, ddp=check_ddp, rotate_iou=check_rotate_iou,
    checkpoint=check_checkpoint)


def run_checks(settings: CheckSettings, names=tuple(CHECKS)) -> List[Check]:
    """The checks ``names``, in order; an exception is a failed check."""
    found = []
    for name in names:
        start = time.perf_counter()
        try:
            checks = CHECKS[name](settings)
        except Exception as err:  # noqa: BLE001 - reported, not raised
            first = (str(err).strip().splitlines() or [''])[0][:300]
            checks = [Check(name, False, note=f'{type(err).__name__}: '
                            f'{first}')]
        seconds = round(time.perf_counter() - start, 1)
        for check in checks:
            check.note = (check.note + ' ' if check.note else '') + \
                f'({seconds} s for {name})'
        found += checks
    return found
