# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Map an official MonoDGP checkpoint onto the plugin model.

The official trainer (``lib/helpers/save_helper.py`` of PuFanqi23/MonoDGP,
HEAD ``aa059a1``) saves ``{'epoch', 'model_state', 'optimizer_state',
'best_result', 'best_epoch'}``; :func:`extract_state_dict` also accepts a
``'state_dict'`` or ``'model'`` entry or a bare state dict, and strips a
``module.`` prefix carried by every key.

Every official key matches exactly one rule of exactly one table (an
unmatched or doubly matched key is an error that names it):

- :data:`KEY_RULES`: ``(official regex, plugin template)``; the template is
  expanded with the match groups (``re.Match.expand``). The mapped tensor
  must exist in the plugin state dict with the same shape.
- :data:`DUPLICATE_RULES`: the copies of the shared ``bbox_embed`` that the
  official ``state_dict`` lists again under ``det2d_transformer.decoder`` and
  ``det3d_transformer.decoder`` (one module, three names). Each copy must
  equal its original; it then stands for the same plugin tensor
  (``bbox_head.reg_branches.*``) and is not written twice.
- :data:`DEAD_KEY_PATTERNS`: official parameters that the official forward
  never uses, dropped: ``region_head.deconv.*`` (787,200 parameters), index
  3 of the five head clones ``{class,bbox,angle,depth}_embed.3.*`` and
  ``dim_embed_3d.3.*`` (338,726; the official heads have ``dec_layers + 1``
  clones, the plugin one per decoder layer) and
  ``depth_predictor.depth_pos_embed.weight`` (15,616): 1,141,542 in all
  (:data:`DEAD_PARAM_COUNT`).

Plugin tensors without an official source are only those of
:data:`FILLED_PLUGIN_KEY_PATTERNS`: the ``num_batches_tracked`` counters of
the 53 mmdet ``BN`` layers of the backbone (the official backbone uses
FrozenBatchNorm2d, which has none). They are written as ``0``; the plugin
keeps the backbone BN frozen (``norm_eval=True``), so the counter is never
read. Any other plugin key left without a source is an error.

Class order: the official logits are (Pedestrian, Car, Cyclist)
(``cls2id`` of ``lib/datasets/kitti/kitti_dataset.py``); the plugin uses
mmdet3d's KITTI order (Pedestrian, Cyclist, Car). The rows of
``class_embed.{i}.weight`` / ``.bias`` are reordered with
:data:`CLASS_PERMUTATION`: plugin row ``k`` = official row
``CLASS_PERMUTATION[k]``. No other tensor has a class axis.
"""
import numbers
import re
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Tuple, Union

import torch

from .engine.checkpoint_loader import load_checkpoint_file
from .errors import InputError
from .kitti_io import MONO3D_CLASSES

__all__ = [
    'OfficialCheckpointError', 'OFFICIAL_REPO', 'OFFICIAL_COMMIT',
    'OFFICIAL_CLASSES', 'PLUGIN_CLASSES', 'CLASS_PERMUTATION',
    'NUM_DECODER_LAYERS', 'KEY_RULES', 'DUPLICATE_RULES', 'DEAD_KEY_PATTERNS',
    'DEAD_PARAM_COUNT', 'FILLED_PLUGIN_KEY_PATTERNS', 'STATE_DICT_ENTRIES',
    'resolve_key', 'extract_state_dict',
    'permute_class_rows', 'convert_state_dict', 'build_plugin_model',
    'load_official_checkpoint', 'convert_checkpoint'
]

OFFICIAL_REPO = 'PuFanqi23/MonoDGP'
OFFICIAL_COMMIT = 'aa059a1'

#: Official class order (``cls2id`` of the official KITTI dataset).
OFFICIAL_CLASSES = ('Pedestrian', 'Car', 'Cyclist')
#: The plugin's class order: mmdet3d's ``KittiDataset`` classes.
PLUGIN_CLASSES = MONO3D_CLASSES
#: Plugin class row ``k`` is official row ``CLASS_PERMUTATION[k]``, i.e.
#: ``OFFICIAL_CLASSES.index(PLUGIN_CLASSES[k])``.
CLASS_PERMUTATION = (0, 2, 1)

#: ``dec_layers`` of ``configs/monodgp.yaml``: head clones 0..2 are used,
#: clone 3 is dead.
NUM_DECODER_LAYERS = 3

#: Entries of a training checkpoint that may hold the model state, in the
#: order they are tried (the official trainer writes ``model_state``).
STATE_DICT_ENTRIES = ('model_state', 'state_dict', 'model')

_NamePairs = Tuple[Tuple[str, str], ...]
_USED = f'([0-{NUM_DECODER_LAYERS - 1}])'
_WB = r'(weight|bias)'

# (official submodule, plugin submodule) inside one transformer layer; the
# norm order follows the order each layer's forward applies them.
_ENCODER_LAYER = (
    ('self_attn', 'self_attn'),  # MSDeformAttn: same tensors as mmcv's
    ('norm1', 'norms.0'),
    ('linear1', 'ffn.layers.0.0'),
    ('linear2', 'ffn.layers.1'),
    ('norm2', 'norms.1'),
)
_DECODER_2D_LAYER = (
    ('self_attn', 'self_attn.attn'),  # mmcv MultiheadAttention wraps nn's
    ('norm1', 'norms.0'),
    ('cross_attn', 'cross_attn'),
    ('norm2', 'norms.1'),
    ('linear1', 'ffn.layers.0.0'),
    ('linear2', 'ffn.layers.1'),
    ('norm3', 'norms.2'),
)
_DECODER_3D_LAYER = (  # forward: depth x-attn, self-attn, x-attn, ffn
    ('cross_attn_depth', 'depth_cross_attn.attn'),
    ('norm_depth', 'norms.0'),
    ('self_attn', 'self_attn.attn'),
    ('norm2', 'norms.1'),
    ('cross_attn', 'cross_attn'),
    ('norm1', 'norms.2'),
    ('linear1', 'ffn.layers.0.0'),
    ('linear2', 'ffn.layers.1'),
    ('norm3', 'norms.3'),
)
_DEPTH_ENCODER_LAYER = (
    ('self_attn', 'self_attn.attn'),
    ('linear1', 'ffn.layers.0.0'),
    ('linear2', 'ffn.layers.1'),
    ('norm1', 'norms.0'),
    ('norm2', 'norms.1'),
)
# (official head, plugin branch of ``bbox_head``)
_HEADS = (
    ('class_embed', 'cls_branches'),
    ('bbox_embed', 'reg_branches'),
    ('dim_embed_3d', 'size_branches'),
    ('angle_embed', 'heading_branches'),
    ('depth_embed', 'depth_branches'),
)


def _layer_rules(official: str, plugin: str, names: _NamePairs) -> tuple:
    """Rules of every layer of one transformer stack.

    Args:
        official (str): Official prefix of the stack (its ``layers``).
        plugin (str): Plugin prefix of the stack.
        names (tuple): ``(official, plugin)`` submodule names of a layer.

    Returns:
        tuple[tuple[str, str]]: ``(regex, template)`` per submodule.
    """
    return tuple((rf'{re.escape(official)}\.layers\.(\d+)\.'
                  rf'{re.escape(src)}\.(.+)', rf'{plugin}.layers.\1.{dst}.\2')
                 for src, dst in names)


#: ``(official regex, plugin template)``, matched with ``re.fullmatch``.
KEY_RULES = (
    # ResNet-50: torchvision names == mmdet names (no fc in either).
    (r'backbone\.0\.body\.((?:layer[1-4]\.\d+\.)?(?:conv[1-3]|bn[1-3]|'
     r'downsample\.[01])\.(?:weight|bias|running_mean|running_var))',
     r'backbone.\1'),
    # input_proj: 3 lateral 1x1 convs + 1 extra 3x3 s2 conv, each + GN.
    (rf'input_proj\.([0-2])\.0\.{_WB}', r'neck.convs.\1.conv.\2'),
    (rf'input_proj\.([0-2])\.1\.{_WB}', r'neck.convs.\1.gn.\2'),
    (rf'input_proj\.3\.0\.{_WB}', r'neck.extra_convs.0.conv.\1'),
    (rf'input_proj\.3\.1\.{_WB}', r'neck.extra_convs.0.gn.\1'),
    # Region segmentation head.
    (rf'region_head\.input_proj\.(\d+)\.0\.{_WB}',
     r'region_seg_head.input_proj.\1.conv.\2'),
    (rf'region_head\.input_proj\.(\d+)\.1\.{_WB}',
     r'region_seg_head.input_proj.\1.gn.\2'),
    (rf'region_head\.(attention\.\d+\.fc[12]\.{_WB})', r'region_seg_head.\1'),
    (rf'region_head\.(pred\.\d+\.[02]\.{_WB})', r'region_seg_head.\1'),
    # Depth predictor (Sequential(conv, GN[, ReLU]) -> ConvModule).
    (rf'depth_predictor\.(downsample|proj|upsample)\.0\.{_WB}',
     r'depth_predictor.\1.conv.\2'),
    (rf'depth_predictor\.(downsample|proj|upsample)\.1\.{_WB}',
     r'depth_predictor.\1.gn.\2'),
    (rf'depth_predictor\.depth_head\.0\.{_WB}',
     r'depth_predictor.depth_head.0.conv.\1'),
    (rf'depth_predictor\.depth_head\.1\.{_WB}',
     r'depth_predictor.depth_head.0.gn.\1'),
    (rf'depth_predictor\.depth_head\.3\.{_WB}',
     r'depth_predictor.depth_head.1.conv.\1'),
    (rf'depth_predictor\.depth_head\.4\.{_WB}',
     r'depth_predictor.depth_head.1.gn.\1'),
    (rf'depth_predictor\.depth_classifier\.{_WB}',
     r'depth_predictor.depth_classifier.\1'),
    (r'depth_predictor\.depth_bin_values', r'depth_predictor.bin_values'),
    *_layer_rules('depth_predictor.depth_encoder',
                  'depth_predictor.depth_encoder', _DEPTH_ENCODER_LAYER),
    # Visual encoder, 2D decoder, query / reference embeddings.
    (r'det2d_transformer\.level_embed', r'level_embed'),
    (rf'det2d_transformer\.reference_points\.{_WB}',
     r'reference_points_fc.\1'),
    (r'query_embed\.weight', r'query_embedding.weight'),
    *_layer_rules('det2d_transformer.encoder', 'encoder', _ENCODER_LAYER),
    *_layer_rules('det2d_transformer.decoder', 'decoder', _DECODER_2D_LAYER),
    # Depth-guided 3D decoder.
    *_layer_rules('det3d_transformer.decoder', 'decoder_3d',
                  _DECODER_3D_LAYER),
    # Prediction heads (one clone per decoder layer).
    *((rf'{src}\.{_USED}\.(.+)', rf'bbox_head.{dst}.\1.\2')
      for src, dst in _HEADS),
)

#: ``(official regex, template of the official key it must equal)``.
DUPLICATE_RULES = (
    (r'det2d_transformer\.decoder\.(bbox_embed\.\d+\..+)', r'\1'),
    (r'det3d_transformer\.decoder\.(bbox_embed\.\d+\..+)', r'\1'),
)

#: Official keys the official forward never uses; dropped.
DEAD_KEY_PATTERNS = (
    r'region_head\.deconv\.\d+\.(?:weight|bias)',
    rf'(?:{"|".join(src for src, _ in _HEADS)})\.{NUM_DECODER_LAYERS}\..+',
    r'depth_predictor\.depth_pos_embed\.weight',
)
#: Parameters under :data:`DEAD_KEY_PATTERNS` in the official model.
DEAD_PARAM_COUNT = 1_141_542


def _zero_counter(reference: torch.Tensor) -> torch.Tensor:
    """A ``num_batches_tracked`` of 0 like ``reference``."""
    return torch.zeros_like(reference, device='cpu')


#: ``(plugin regex, fill function)`` of the plugin keys with no official
#: source: the backbone BN ``num_batches_tracked`` counters.
FILLED_PLUGIN_KEY_PATTERNS = ((
    r'backbone\.(?:bn1|layer[1-4]\.\d+\.(?:bn[1-3]|downsample\.1))\.'
    r'num_batches_tracked', _zero_counter), )


class OfficialCheckpointError(InputError, ValueError):
    """An official checkpoint does not map onto the plugin model."""


def permute_class_rows(tensor: torch.Tensor) -> torch.Tensor:
    """Reorder dim 0 from the official to the plugin class order.

    Args:
        tensor (Tensor): ``class_embed`` weight (3, C) or bias (3, ).

    Returns:
        Tensor: Row ``k`` is ``tensor[CLASS_PERMUTATION[k]]``.
    """
    return tensor[list(CLASS_PERMUTATION)].clone()


#: ``(plugin regex, transform)`` applied to the mapped tensor.
_VALUE_TRANSFORMS = ((r'bbox_head\.cls_branches\.\d+\.(?:weight|bias)',
                      permute_class_rows), )

_KIND_TABLES = (
    ('mapped', KEY_RULES),
    ('duplicate', DUPLICATE_RULES),
    ('dead', tuple((pattern, None) for pattern in DEAD_KEY_PATTERNS)),
)


def resolve_key(key: str) -> Tuple[str, Optional[str]]:
    """Classify an official key by the one rule it matches.

    Args:
        key (str): Official state-dict key.

    Returns:
        tuple[str, str | None]: ``('mapped', plugin_key)``,
        ``('duplicate', original_official_key)`` or ``('dead', None)``.

    Raises:
        OfficialCheckpointError: If no rule or more than one rule matches.
    """
    hits = [(kind, pattern, template) for kind, table in _KIND_TABLES
            for pattern, template in table if re.fullmatch(pattern, key)]
    if not hits:
        raise OfficialCheckpointError(
            f'unknown official key {key!r}: no conversion rule matches it')
    if len(hits) > 1:
        raise OfficialCheckpointError(
            f'official key {key!r} matches several rules: '
            f'{[pattern for _, pattern, _ in hits]}')
    kind, pattern, template = hits[0]
    if template is None:
        return kind, None
    return kind, re.fullmatch(pattern, key).expand(template)


def _strip_module_prefix(state_dict: Mapping) -> Mapping:
    """Drop a ``module.`` prefix that every key carries (DataParallel)."""
    if state_dict and all(k.startswith('module.') for k in state_dict):
        return OrderedDict(
            (k[len('module.'):], v) for k, v in state_dict.items())
    return state_dict


def extract_state_dict(checkpoint: Any) -> Mapping[str, torch.Tensor]:
    """The model state dict inside a loaded official checkpoint.

    Args:
        checkpoint (Any): What ``torch.load`` returned: a dict with one of
            :data:`STATE_DICT_ENTRIES`, or a bare state dict.

    Returns:
        Mapping[str, Tensor]: The official model state dict.

    Raises:
        OfficialCheckpointError: If no model state dict is found.
    """
    if not isinstance(checkpoint, Mapping):
        raise OfficialCheckpointError(
            f'checkpoint is a {type(checkpoint).__name__}, not a dict')
    for entry in STATE_DICT_ENTRIES:
        if isinstance(checkpoint.get(entry), Mapping):
            return _strip_module_prefix(checkpoint[entry])
    if checkpoint and all(
            isinstance(v, torch.Tensor) for v in checkpoint.values()):
        return _strip_module_prefix(checkpoint)
    raise OfficialCheckpointError(
        f'no model state dict in the checkpoint: expected one of '
        f'{list(STATE_DICT_ENTRIES)} or a bare state dict, got the entries '
        f'{sorted(map(str, checkpoint))}')


def _check_shape(key: str, value: Any, target: str,
                 reference: Mapping[str, torch.Tensor]) -> None:
    """Raise unless ``value`` fits the plugin tensor ``target``."""
    if not isinstance(value, torch.Tensor):
        raise OfficialCheckpointError(
            f'official key {key!r} holds a {type(value).__name__}, '
            f'not a tensor')
    if target not in reference:
        raise OfficialCheckpointError(
            f'official key {key!r} maps to {target!r}, which the plugin '
            f'model does not have')
    if tuple(value.shape) != tuple(reference[target].shape):
        raise OfficialCheckpointError(
            f'shape mismatch: official key {key!r} has shape '
            f'{tuple(value.shape)}, plugin key {target!r} has shape '
            f'{tuple(reference[target].shape)}')


def _check_duplicate(key: str, value: Any, original: str,
                     official: Mapping[str, torch.Tensor]) -> None:
    """Raise unless the shared-module copy ``key`` equals ``original``."""
    if original not in official:
        raise OfficialCheckpointError(
            f'official key {key!r} is a copy of {original!r}, which the '
            f'checkpoint lacks')
    source = official[original]
    if not (isinstance(value, torch.Tensor) and value.shape == source.shape
            and torch.equal(value, source)):
        raise OfficialCheckpointError(
            f'official key {key!r} differs from {original!r}: both name the '
            f'shared bbox_embed and must be equal')


def _transform(target: str, value: torch.Tensor) -> torch.Tensor:
    """Apply the value transform of the plugin key ``target``, if any."""
    for pattern, transform in _VALUE_TRANSFORMS:
        if re.fullmatch(pattern, target):
            return transform(value)
    return value


def _fill_function(key: str) -> Optional[Callable]:
    """The fill function of a source-less plugin key, if documented."""
    for pattern, fill in FILLED_PLUGIN_KEY_PATTERNS:
        if re.fullmatch(pattern, key):
            return fill
    return None


def _fill_missing(converted: Dict[str, torch.Tensor],
                  reference: Mapping[str, torch.Tensor]) -> None:
    """Fill the documented source-less plugin keys; raise on the others."""
    missing = [key for key in reference if key not in converted]
    unfilled = [key for key in missing if _fill_function(key) is None]
    if unfilled:
        raise OfficialCheckpointError(
            f'{len(unfilled)} plugin key(s) have no official source: '
            f'{unfilled}')
    for key in missing:
        converted[key] = _fill_function(key)(reference[key])


def convert_state_dict(
    official: Mapping[str, torch.Tensor],
    reference: Mapping[str, torch.Tensor],
) -> 'OrderedDict[str, torch.Tensor]':
    """Convert an official state dict to the plugin's.

    Args:
        official (Mapping[str, Tensor]): Official model state dict.
        reference (Mapping[str, Tensor]): The plugin model's state dict;
            gives the keys and shapes to produce (its values are only used
            as templates of the filled keys).

    Returns:
        OrderedDict[str, Tensor]: A state dict with exactly the keys of
        ``reference``, in its order.

    Raises:
        OfficialCheckpointError: On an unknown official key, a shape
            mismatch, a copy of the shared ``bbox_embed`` that differs from
            its original, two official keys for one plugin key, or a plugin
            key that is neither mapped nor documented as filled.
    """
    converted, sources = {}, {}
    for key, value in official.items():
        kind, target = resolve_key(key)
        if kind == 'duplicate':
            _check_duplicate(key, value, target, official)
        if kind != 'mapped':
            continue
        _check_shape(key, value, target, reference)
        if target in sources:
            raise OfficialCheckpointError(
                f'official keys {sources[target]!r} and {key!r} both map to '
                f'{target!r}')
        sources[target] = key
        converted[target] = _transform(target, value)
    _fill_missing(converted, reference)
    return OrderedDict((key, converted[key]) for key in reference)


def build_plugin_model(config: str) -> torch.nn.Module:
    """Build the plugin model of a config (no weights are loaded): the
    official architecture is ``configs/_base_/monodgp_r50.py``'s.

    Args:
        config (str): Path of a config with a ``model`` dict.

    Returns:
        nn.Module: The model, freshly initialised.
    """
    from mmdet3d.registry import MODELS

    from .apis.config import load_config
    cfg = load_config(config)
    return MODELS.build(cfg.model)


def load_official_checkpoint(path: str, trusted: bool = False) -> Any:
    """Read an official checkpoint file onto the CPU without running code.

    The official files hold a numpy scalar (``best_result``) next to the
    tensors; :func:`load_checkpoint_file` allow-lists it.

    Args:
        path (str): The official ``.pth`` file.
        trusted (bool): Read it with the full pickle. Defaults to False.

    Returns:
        Any: The loaded object.
    """
    return load_checkpoint_file(str(path), map_location='cpu', trusted=trusted)


def _plain_number(value: Any) -> Optional[Union[int, float]]:
    """``value`` as a python int / float, or None when it is not one."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return int(number) if isinstance(value, numbers.Integral) else number


def _meta(source: str, checkpoint: Any, official: Mapping) -> dict:
    """The ``meta`` of a converted checkpoint (plain python types only)."""
    info = checkpoint if isinstance(checkpoint, Mapping) else {}
    return dict(
        converted_from=str(source),
        converter=__name__,
        official_repo=OFFICIAL_REPO,
        official_commit=OFFICIAL_COMMIT,
        official_epoch=_plain_number(info.get('epoch')),
        official_best_result=_plain_number(info.get('best_result')),
        official_best_epoch=_plain_number(info.get('best_epoch')),
        class_permutation=list(CLASS_PERMUTATION),
        dataset_meta=dict(classes=list(PLUGIN_CLASSES)),
        dropped_official_keys=[
            key for key in official if resolve_key(key)[0] != 'mapped'
        ],
        time=time.asctime())


def convert_checkpoint(src: str,
                       dst: str,
                       config: str,
                       trusted: bool = False) -> Dict[str, Any]:
    """Convert an official checkpoint file to an mmengine checkpoint.

    Args:
        src (str): Official checkpoint.
        dst (str): Output ``.pth``: ``{'meta': ..., 'state_dict': ...}``,
            loadable with ``mmengine.runner.load_checkpoint(model, dst,
            strict=True)``.
        config (str): Plugin config whose model gives the target keys
            (the official architecture: ``configs/_base_/monodgp_r50.py``).
        trusted (bool): Read ``src`` with the full pickle. Defaults to
            False.

    Returns:
        dict: ``meta`` of the written file.
    """
    checkpoint = load_official_checkpoint(src, trusted)
    official = extract_state_dict(checkpoint)
    for key in official:  # fail on unknown keys before building the model
        resolve_key(key)
    reference = build_plugin_model(config).state_dict()
    state_dict = convert_state_dict(official, reference)
    meta = _meta(src, checkpoint, official)
    Path(dst).parent.mkdir(parents=True, exist_ok=True)
    torch.save(dict(meta=meta, state_dict=state_dict), dst)
    return meta
