# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Golden files of the official MonoDGP code's raw outputs, and the
plugin's comparison with them (``tools/analysis_tools/
compare_official_outputs.py``).

A golden file holds the official model's ``state_dict``, one input
(``inputs``: ``img`` (bs, 3, H, W) already normalised, ``calib`` (bs, 3, 4)
KITTI P2, ``img_sizes`` (bs, 2) original (W, H)) and the official raw
``outputs`` in eval mode; optionally ``intermediates``, the official
tensors of every stage, for locating a divergence; and ``meta``.

:func:`write_golden` runs in the official code's venv, which has no mmdet:
this module imports only torch at module level (the plugin side imports
the plugin in its functions), so that it can be loaded by its file path
there without the plugin package's ``__init__``; the plugin side imports
``projects.MonoDGP.monodgp`` by its absolute name for the same reason.
"""
import os.path as osp
import sys
from collections import OrderedDict

import torch

__all__ = ['DEFAULT_CONFIG', 'DEFAULT_ATOL', 'STAGE_ORDER', 'to_cpu',
           'max_abs_diff', 'Recorder', 'perturb_official', 'write_golden',
           'load_golden', 'make_data_samples',
           'run_plugin', 'class_permutation', 'output_pairs', 'compare']

#: the official recipe (its model and its decode), whose weights the golden
#: files hold (this folder is the repository's, never installed)
DEFAULT_CONFIG = osp.join(
    osp.dirname(osp.dirname(osp.abspath(__file__))), 'configs',
    'monodgp_kitti.py')
#: largest difference of an output that counts as equal
DEFAULT_ATOL = 1e-4

#: Stages in forward order: official intermediate key prefixes.
STAGE_ORDER = ('backbone', 'pos', 'input_proj', 'rsh', 'encoder', 'depth',
               'decoder2d', 'decoder3d')


# --------------------------------------------------------------- utilities
def to_cpu(obj):
    """Detached CPU copies of every tensor in a nested structure."""
    if torch.is_tensor(obj):
        return obj.detach().cpu().clone()
    if isinstance(obj, dict):
        return {k: to_cpu(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_cpu(v) for v in obj]
    return obj


def max_abs_diff(a: torch.Tensor, b: torch.Tensor) -> float:
    """Max abs difference; inf on a shape mismatch or a non-finite value."""
    if tuple(a.shape) != tuple(b.shape):
        return float('inf')
    if a.numel() == 0:
        return 0.0
    diff = (a.double() - b.double()).abs()
    diff[~(torch.isfinite(a) & torch.isfinite(b)) & (a != b)] = float('inf')
    return float(diff.max())


class Recorder:
    """Forward hooks that store module outputs (and inputs) under names."""

    def __init__(self):
        self.tensors = OrderedDict()
        self.calls = {}
        self.handles = []

    def _put(self, name, value):
        self.tensors[name] = value.detach().cpu().clone()

    def output(self, module, name, fn=None, repeated=False):
        """Record ``fn(output)`` (a tensor, or a dict / list of tensors).

        Args:
            module (nn.Module): Hooked module.
            name (str): Key prefix.
            fn (callable, optional): Maps the output to what is stored.
            repeated (bool): The module runs several times per forward;
                the n-th call is stored as ``{name}.{n}``.
        """

        def hook(mod, args, out):
            key = name
            if repeated:
                idx = self.calls.get(name, 0)
                self.calls[name] = idx + 1
                key = f'{name}.{idx}'
            self._store(key, out if fn is None else fn(out))

        self.handles.append(module.register_forward_hook(hook))

    def inputs(self, module, fn):
        """Record ``fn(args, kwargs)`` (a dict name -> tensor) at call."""

        def hook(mod, args, kwargs):
            for key, value in fn(args, kwargs).items():
                self._put(key, value)

        self.handles.append(
            module.register_forward_pre_hook(hook, with_kwargs=True))

    def _store(self, key, value):
        if torch.is_tensor(value):
            self._put(key, value)
        elif isinstance(value, dict):
            for k, v in value.items():
                self._store(f'{key}.{k}', v)
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                self._store(f'{key}.{i}', v)

    def remove(self):
        for handle in self.handles:
            handle.remove()
        self.handles = []


# --------------------------------------------------- official side (writer)
def perturb_official(model, seed: int) -> None:
    """Add seeded noise to every parameter and buffer, in place.

    Norm weights stay near 1 and BN running variances positive; constant
    (zero-initialised) tensors get absolute noise so that their mapping
    matters. ``depth_predictor.depth_bin_values`` (fixed LID bin centres)
    is left alone.
    """
    gen = torch.Generator().manual_seed(seed)

    def noise(t, std):
        return torch.randn(t.shape, generator=gen, dtype=t.dtype) * std

    with torch.no_grad():
        for name, t in list(model.named_parameters()) + list(
                model.named_buffers()):
            if not t.is_floating_point() or name.endswith('depth_bin_values'):
                continue
            if name.endswith('running_var'):
                t.mul_(torch.exp(noise(t, 0.2)))
            elif t.dim() <= 1:  # biases, norm affines, BN means
                t.add_(noise(t, 0.1))
            else:  # weights and embeddings
                std = float(t.std()) if t.numel() > 1 else 0.0
                t.add_(noise(t, 0.1 * std if std > 1e-8 else 0.02))


def official_recorder(model) -> Recorder:
    """Hooks on the official model; keys match :func:`plugin_recorder`."""
    rec = Recorder()
    rec.output(model.backbone[0].body, 'backbone',
               lambda out: [out[k] for k in sorted(out)])
    rec.output(model.backbone[1], 'pos', repeated=True)
    for lvl, proj in enumerate(model.input_proj):
        rec.output(proj, f'input_proj.{lvl}')
    rec.output(
        model.region_head, 'rsh', lambda out: dict(
            enhanced=out[0], region_probs=out[1], seg_masks=out[2]))
    enc = model.det2d_transformer.encoder
    for i, layer in enumerate(enc.layers):
        rec.output(layer, f'encoder.layer.{i}')
    rec.output(enc, 'encoder.memory')
    rec.output(
        model.depth_predictor, 'depth', lambda out: dict(
            logits=out[0],
            memory=out[1].flatten(2).transpose(1, 2),
            weighted=out[2]))
    for tag, dec in (('decoder2d', model.det2d_transformer.decoder),
                     ('decoder3d', model.det3d_transformer.decoder)):
        rec.inputs(dec, lambda args, kwargs, tag=tag: {
            f'{tag}.query_in': args[0],
            f'{tag}.reference_in': args[1]
        })
        for i, layer in enumerate(dec.layers):
            rec.output(layer, f'{tag}.layer.{i}')
        rec.output(dec, f'{tag}.references', lambda out: out[1])
    return rec


def write_golden(out_path: str, harness: str, perturb_seed=None,
                 input_seed: int = 0) -> int:
    """Run the official model (in the official venv) and write a golden.

    Args:
        out_path (str): Output ``.pth``.
        harness (str): Path of ``official_cpu_harness.py`` (its import
            installs the CPU patches; ``OFFICIAL_DIR`` must be set).
        perturb_seed (int, optional): Perturb the weights with this seed.
        input_seed (int): Seed of the random input image.

    Returns:
        int: The number of intermediate tensors written.
    """
    sys.path.insert(0, osp.dirname(osp.abspath(harness)))
    import official_cpu_harness as harness_mod  # noqa: E402

    _, model, _ = harness_mod.build()
    if perturb_seed is not None:
        perturb_official(model, perturb_seed)
    model.eval()
    img, calib, sizes = harness_mod.make_inputs(seed=input_seed)
    rec = official_recorder(model)
    with torch.no_grad():
        out = model(img, calib, None, sizes)
    rec.remove()
    torch.save(
        {
            'state_dict': model.state_dict(),
            'inputs': {
                'img': img,
                'calib': calib,
                'img_sizes': sizes
            },
            'outputs': to_cpu(out),
            'intermediates': rec.tensors,
            'meta': {
                'perturb_seed': perturb_seed,
                'input_seed': input_seed,
                'torch': str(torch.__version__),
                'patches': list(harness_mod.PATCHES)
            }
        }, out_path)
    return len(rec.tensors)


# ------------------------------------------------------ plugin side (check)
def load_golden(path: str) -> dict:
    """Read a golden file onto the CPU (tensors and containers only; older
    goldens stored torch's version string as a ``TorchVersion``)."""
    from torch.torch_version import TorchVersion
    with torch.serialization.safe_globals([TorchVersion]):
        return torch.load(path, map_location='cpu', weights_only=True)


def make_data_samples(inputs: dict) -> list:
    """One ``Det3DDataSample`` per golden image (no padding).

    ``cam2img`` is the golden P2 padded to 4x4, ``ori_shape`` the original
    (H, W) of ``img_sizes``, ``img_shape`` = ``batch_input_shape`` = the
    input's (H, W).
    """
    from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample

    img, calib, sizes = inputs['img'], inputs['calib'], inputs['img_sizes']
    input_shape = tuple(img.shape[-2:])
    samples = []
    for i in range(img.shape[0]):
        cam2img = torch.eye(4)
        cam2img[:3, :4] = calib[i]
        width, height = (int(round(float(v))) for v in sizes[i])
        sample = Det3DDataSample()
        sample.set_metainfo(
            dict(
                cam2img=cam2img.tolist(),
                ori_shape=(height, width),
                img_shape=input_shape,
                batch_input_shape=input_shape,
                pad_shape=input_shape,
                box_type_3d=CameraInstance3DBoxes,
                sample_idx=i))
        samples.append(sample)
    return samples


def plugin_recorder(model) -> Recorder:
    """Hooks on the plugin model; keys match :func:`official_recorder`."""
    rec = Recorder()
    rec.output(model.backbone, 'backbone')
    rec.output(model.positional_encoding, 'pos', repeated=True)
    rec.output(model.neck, 'input_proj')
    rec.output(
        model.region_seg_head, 'rsh', lambda out: dict(
            enhanced=out['mlvl_feats'],
            region_probs=out['region_probs'],
            seg_masks=out['seg_masks']))
    for i, layer in enumerate(model.encoder.layers):
        rec.output(layer, f'encoder.layer.{i}')
    rec.output(model.encoder, 'encoder.memory')
    rec.output(
        model.depth_predictor, 'depth', lambda out: dict(
            logits=out['depth_logits'],
            memory=out['depth_memory'],
            weighted=out['weighted_depth']))
    for tag, dec in (('decoder2d', model.decoder),
                     ('decoder3d', model.decoder_3d)):
        rec.inputs(dec, lambda args, kwargs, tag=tag: {
            f'{tag}.query_in': kwargs['query'],
            f'{tag}.reference_in': kwargs['reference_points']
        })
        for i, layer in enumerate(dec.layers):
            rec.output(layer, f'{tag}.layer.{i}')
        rec.output(dec, f'{tag}.references',
                   lambda out: torch.stack(out[1][1:]))
    return rec


def run_plugin(golden: dict, config: str = DEFAULT_CONFIG):
    """Convert the golden weights, run the plugin in eval mode.

    Returns:
        tuple: ``(model, head_outputs, transformer_outputs,
        intermediates)``: the dict of ``model._forward``, the dict of
        ``model.forward_transformer`` and the recorded stage tensors.
    """
    from projects.MonoDGP.monodgp.official_checkpoint import (
        build_plugin_model, convert_state_dict, extract_state_dict)
    model = build_plugin_model(config)

    state_dict = convert_state_dict(
        extract_state_dict(golden), model.state_dict())
    model.load_state_dict(state_dict, strict=True)
    model.eval()
    img = golden['inputs']['img'].float()
    samples = make_data_samples(golden['inputs'])
    with torch.no_grad():
        head_out = model._forward({'imgs': img}, samples)
        rec = plugin_recorder(model)
        trans_out = model.forward_transformer(model.extract_feat(img),
                                              samples)
        rec.remove()
    return model, to_cpu(head_out), to_cpu(trans_out), rec.tensors


def class_permutation():
    """Plugin class column k = official column ``perm[k]``."""
    from projects.MonoDGP.monodgp.official_checkpoint import \
        CLASS_PERMUTATION
    return list(CLASS_PERMUTATION)


def output_pairs(official: dict, head_out: dict, trans_out: dict) -> list:
    """``(name, official tensor, plugin tensor)`` for every official output.

    Plugin class logits are put back in the official class order (official
    column ``perm[k]`` = plugin column ``k``).
    """
    inverse = torch.argsort(torch.tensor(class_permutation()))

    def logits(t):
        return t[..., inverse]

    layer_3d = {
        'pred_logits': lambda i: logits(head_out['cls_scores'][i]),
        'pred_boxes': lambda i: head_out['box6d'][i],
        'pred_3d_dim': lambda i: head_out['size_3d'][i],
        'pred_depth': lambda i: head_out['depth'][i],
        'pred_angle': lambda i: head_out['heading'][i],
    }
    pairs = []
    for key, get in layer_3d.items():
        pairs.append((key, official[key], get(-1)))
    pairs.append(('pred_depth_map_logits', official['pred_depth_map_logits'],
                  trans_out['depth_logits']))
    for i, prob in enumerate(official['pred_region_prob']):
        pairs.append((f'pred_region_prob.{i}', prob,
                      trans_out['region_probs'][i]))
    for i, aux in enumerate(official.get('aux_outputs', [])):
        for key, value in aux.items():
            pairs.append((f'aux_outputs.{i}.{key}', value, layer_3d[key](i)))
    for i, inter in enumerate(official.get('inter_outputs', [])):
        pairs.append((f'inter_outputs.{i}.pred_logits', inter['pred_logits'],
                      logits(head_out['cls_scores_2d'][i])))
        pairs.append((f'inter_outputs.{i}.pred_boxes', inter['pred_boxes'],
                      head_out['box6d_2d'][i]))
    return pairs


def _stage_rank(name: str) -> int:
    head = name.split('.')[0]
    return STAGE_ORDER.index(head) if head in STAGE_ORDER else len(
        STAGE_ORDER)


def compare(golden: dict, config: str = DEFAULT_CONFIG,
            atol: float = DEFAULT_ATOL) -> dict:
    """Run the plugin on a golden file and compare.

    Returns:
        dict: ``outputs``: list of ``(name, max_abs_diff, max_abs_ref,
        ok)`` for every official output; ``stages``: the same for the
        official intermediates (empty when the golden has none), ``ok``
        within ``atol * max(1, max_abs_ref)``; ``first_divergent_stage``
        (name or None); ``ok``: every output within ``atol``.
    """
    _, head_out, trans_out, plugin_stages = run_plugin(golden, config)
    outputs = []
    for name, ref, got in output_pairs(golden['outputs'], head_out,
                                       trans_out):
        diff = max_abs_diff(got.float(), ref.float())
        outputs.append((name, diff, float(ref.abs().max()), diff <= atol))
    stages = []
    official_stages = golden.get('intermediates') or {}
    for name in sorted(official_stages, key=_stage_rank):
        ref = official_stages[name]
        if name not in plugin_stages:
            stages.append((name, float('inf'), float(ref.abs().max()), False))
            continue
        scale = max(1.0, float(ref.abs().max()))
        diff = max_abs_diff(plugin_stages[name].float(), ref.float())
        stages.append((name, diff, float(ref.abs().max()),
                       diff <= atol * scale))
    first = next((s[0] for s in stages if not s[3]), None)
    return dict(
        outputs=outputs,
        stages=stages,
        first_divergent_stage=first,
        ok=all(o[3] for o in outputs))
