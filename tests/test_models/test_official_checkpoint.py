# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Tests of the official-checkpoint converter.

The official key list is ``tests/data/official_state_dict.tsv`` (the
official ``model.state_dict()`` of PuFanqi23/MonoDGP ``aa059a1``, one
``key<TAB>shape<TAB>dtype`` line per tensor after a ``#`` header).
"""
import ast
import math
import os.path as osp
import re

import numpy as np
import pytest
import torch
from mmdet3d.registry import MODELS
from mmengine.runner.checkpoint import load_checkpoint

from projects.MonoDGP.monodgp import official_checkpoint as oc
from model_utils import DATA, REPO, model_cfg, set_scope, stderr_lines
from script_runs import run_script

SPEC_TSV = osp.join(DATA, 'official_state_dict.tsv')
TOOL = osp.join(REPO, 'tools', 'model_converters',
                'convert_official_checkpoint.py')
DTYPES = {
    'float32': torch.float32,
    'float16': torch.float16,
    'int64': torch.int64
}

#: Plugin trainable parameters (official live trainable parameters).
PLUGIN_TRAINABLE_PARAMS = 40_799_625
#: Dead official parameters per group (built by the official code, never used
#: in its forward).
DEAD_GROUPS = {
    r'region_head\.deconv\..+': 787_200,
    r'(class|bbox|angle|depth)_embed\.3\..+|dim_embed_3d\.3\..+': 338_726,
    r'depth_predictor\.depth_pos_embed\.weight': 15_616,
}
#: Official class order: ``cls2id`` of the official kitti_dataset.py.
OFFICIAL_CLS2ID = {'Pedestrian': 0, 'Car': 1, 'Cyclist': 2}
#: (official key, plugin key) written out by hand from the module structure.
SPOT_CHECKS = [
    ('backbone.0.body.conv1.weight', 'backbone.conv1.weight'),
    ('backbone.0.body.layer3.4.bn2.running_var',
     'backbone.layer3.4.bn2.running_var'),
    ('backbone.0.body.layer4.0.downsample.1.bias',
     'backbone.layer4.0.downsample.1.bias'),
    ('input_proj.2.0.weight', 'neck.convs.2.conv.weight'),
    ('input_proj.1.1.bias', 'neck.convs.1.gn.bias'),
    ('input_proj.3.0.weight', 'neck.extra_convs.0.conv.weight'),
    ('input_proj.3.1.weight', 'neck.extra_convs.0.gn.weight'),
    ('region_head.input_proj.3.1.weight',
     'region_seg_head.input_proj.3.gn.weight'),
    ('region_head.attention.2.fc2.bias',
     'region_seg_head.attention.2.fc2.bias'),
    ('region_head.pred.1.2.weight', 'region_seg_head.pred.1.2.weight'),
    ('depth_predictor.upsample.1.weight',
     'depth_predictor.upsample.gn.weight'),
    ('depth_predictor.depth_head.3.weight',
     'depth_predictor.depth_head.1.conv.weight'),
    ('depth_predictor.depth_head.4.bias',
     'depth_predictor.depth_head.1.gn.bias'),
    ('depth_predictor.depth_bin_values', 'depth_predictor.bin_values'),
    ('depth_predictor.depth_encoder.layers.0.self_attn.in_proj_weight',
     'depth_predictor.depth_encoder.layers.0.self_attn.attn.in_proj_weight'),
    ('depth_predictor.depth_encoder.layers.0.linear2.weight',
     'depth_predictor.depth_encoder.layers.0.ffn.layers.1.weight'),
    ('depth_predictor.depth_encoder.layers.0.norm2.bias',
     'depth_predictor.depth_encoder.layers.0.norms.1.bias'),
    ('det2d_transformer.level_embed', 'level_embed'),
    ('det2d_transformer.reference_points.weight',
     'reference_points_fc.weight'),
    ('det2d_transformer.encoder.layers.2.self_attn.sampling_offsets.bias',
     'encoder.layers.2.self_attn.sampling_offsets.bias'),
    ('det2d_transformer.encoder.layers.1.linear1.weight',
     'encoder.layers.1.ffn.layers.0.0.weight'),
    ('det2d_transformer.encoder.layers.0.norm2.weight',
     'encoder.layers.0.norms.1.weight'),
    ('det2d_transformer.decoder.layers.1.self_attn.out_proj.bias',
     'decoder.layers.1.self_attn.attn.out_proj.bias'),
    ('det2d_transformer.decoder.layers.0.cross_attn.value_proj.weight',
     'decoder.layers.0.cross_attn.value_proj.weight'),
    ('det2d_transformer.decoder.layers.2.norm3.bias',
     'decoder.layers.2.norms.2.bias'),
    ('det3d_transformer.decoder.layers.1.cross_attn_depth.in_proj_bias',
     'decoder_3d.layers.1.depth_cross_attn.attn.in_proj_bias'),
    ('det3d_transformer.decoder.layers.0.self_attn.in_proj_weight',
     'decoder_3d.layers.0.self_attn.attn.in_proj_weight'),
    ('det3d_transformer.decoder.layers.2.cross_attn.attention_weights.weight',
     'decoder_3d.layers.2.cross_attn.attention_weights.weight'),
    ('det3d_transformer.decoder.layers.0.norm_depth.weight',
     'decoder_3d.layers.0.norms.0.weight'),
    ('det3d_transformer.decoder.layers.0.norm2.weight',
     'decoder_3d.layers.0.norms.1.weight'),
    ('det3d_transformer.decoder.layers.0.norm1.weight',
     'decoder_3d.layers.0.norms.2.weight'),
    ('det3d_transformer.decoder.layers.0.norm3.weight',
     'decoder_3d.layers.0.norms.3.weight'),
    ('det3d_transformer.decoder.layers.1.linear2.bias',
     'decoder_3d.layers.1.ffn.layers.1.bias'),
    ('class_embed.2.bias', 'bbox_head.cls_branches.2.bias'),
    ('bbox_embed.1.layers.2.weight',
     'bbox_head.reg_branches.1.layers.2.weight'),
    ('dim_embed_3d.0.layers.1.bias',
     'bbox_head.size_branches.0.layers.1.bias'),
    ('angle_embed.2.layers.0.weight',
     'bbox_head.heading_branches.2.layers.0.weight'),
    ('depth_embed.1.layers.1.weight',
     'bbox_head.depth_branches.1.layers.1.weight'),
    ('query_embed.weight', 'query_embedding.weight'),
]


def read_spec():
    """``[(key, shape, dtype)]`` of the official state dict."""
    rows = []
    with open(SPEC_TSV) as f:
        for line in f:
            if line.startswith('#') or not line.strip():
                continue
            key, shape, dtype = line.rstrip('\n').split('\t')
            rows.append((key, tuple(ast.literal_eval(shape)), DTYPES[dtype]))
    return rows


def random_official(spec, seed=0):
    """A random official state dict; shared-bbox_embed copies equal."""
    gen = torch.Generator().manual_seed(seed)
    state = {}
    for key, shape, dtype in spec:
        if dtype.is_floating_point:
            state[key] = torch.randn(shape, generator=gen).to(dtype)
        else:
            state[key] = torch.randint(0, 100, shape, generator=gen)
    for key in state:
        kind, original = oc.resolve_key(key)
        if kind == 'duplicate':
            state[key] = state[original].clone()
    return state


@pytest.fixture(scope='module')
def model():
    set_scope()
    return MODELS.build(model_cfg())


@pytest.fixture(scope='module')
def reference(model):
    return {k: v.clone() for k, v in model.state_dict().items()}


@pytest.fixture(scope='module')
def spec():
    return read_spec()


@pytest.fixture(scope='module')
def official(spec):
    return random_official(spec)


@pytest.fixture(scope='module')
def converted(official, reference):
    return oc.convert_state_dict(official, reference)


def numel(shape):
    return math.prod(shape)


def expected_plugin_value(official_key, value):
    """The official tensor in the plugin layout (class rows reordered)."""
    if re.fullmatch(r'class_embed\.\d+\.(weight|bias)', official_key):
        return value[[OFFICIAL_CLS2ID[c] for c in oc.PLUGIN_CLASSES]]
    return value


# ------------------------------------------------------------ key tables
def test_spec_has_701_official_keys(spec):
    assert len(spec) == 701
    assert len({key for key, _, _ in spec}) == 701


def test_every_official_key_resolves(spec):
    kinds = [oc.resolve_key(key)[0] for key, _, _ in spec]
    assert kinds.count('mapped') == 626
    assert kinds.count('duplicate') == 48
    assert kinds.count('dead') == 27


@pytest.mark.parametrize('official_key,plugin_key', SPOT_CHECKS)
def test_spot_mapping(official_key, plugin_key):
    assert oc.resolve_key(official_key) == ('mapped', plugin_key)


def test_duplicates_point_at_top_level_bbox_embed():
    key = 'det3d_transformer.decoder.bbox_embed.2.layers.1.bias'
    assert oc.resolve_key(key) == ('duplicate', 'bbox_embed.2.layers.1.bias')
    key = 'det2d_transformer.decoder.bbox_embed.3.layers.0.weight'
    assert oc.resolve_key(key) == ('duplicate', 'bbox_embed.3.layers.0.weight')


def test_class_permutation_constant():
    assert oc.OFFICIAL_CLASSES == tuple(
        sorted(OFFICIAL_CLS2ID, key=OFFICIAL_CLS2ID.get))
    from mmdet3d.datasets import KittiDataset
    assert oc.PLUGIN_CLASSES == tuple(KittiDataset.METAINFO['classes'][:3])
    assert oc.CLASS_PERMUTATION == (0, 2, 1)
    assert oc.CLASS_PERMUTATION == tuple(
        oc.OFFICIAL_CLASSES.index(c) for c in oc.PLUGIN_CLASSES)
    bias = torch.tensor([10., 11., 12.])  # Pedestrian, Car, Cyclist
    assert oc.permute_class_rows(bias).tolist() == [10., 12., 11.]


# ---------------------------------------------------------- counts
def test_dead_keys_sum_to_documented_count(spec):
    dead = [(key, shape) for key, shape, _ in spec
            if oc.resolve_key(key)[0] == 'dead']
    assert sum(numel(shape) for _, shape in dead) == oc.DEAD_PARAM_COUNT
    assert oc.DEAD_PARAM_COUNT == 1_141_542
    for pattern, count in DEAD_GROUPS.items():
        assert sum(numel(s) for k, s in dead if re.fullmatch(pattern, k)) \
            == count, pattern


def test_plugin_trainable_params_all_come_from_official(model, spec):
    trainable = {
        name: p.numel()
        for name, p in model.named_parameters() if p.requires_grad
    }
    assert sum(trainable.values()) == PLUGIN_TRAINABLE_PARAMS
    sources = {}
    for key, shape, _ in spec:
        kind, target = oc.resolve_key(key)
        if kind == 'mapped' and target in trainable:
            sources[target] = numel(shape)
    assert sources == trainable


# ---------------------------------------------------- conversion by value
def test_converts_and_loads_strictly(model, converted, reference):
    assert list(converted) == list(reference)
    result = model.load_state_dict(converted, strict=True)
    assert not result.missing_keys and not result.unexpected_keys
    for key, value in model.state_dict().items():
        assert torch.equal(value, converted[key]), key


def fingerprint(value):
    return tuple(value.shape), value.dtype, value.numpy().tobytes()


def test_each_official_tensor_lands_in_exactly_one_plugin_tensor(
        official, converted):
    by_value = {}
    for key, value in converted.items():
        by_value.setdefault(fingerprint(value), []).append(key)
    covered, copied = {}, set()
    for key, value in official.items():
        kind, target = oc.resolve_key(key)
        is_copy = kind == 'duplicate'
        if is_copy:  # shared bbox_embed: lands with its original
            kind, target = oc.resolve_key(target)
        hits = by_value.get(fingerprint(expected_plugin_value(key, value)), [])
        if kind == 'dead':
            assert hits == [], key
            continue
        assert hits == [target], key
        if is_copy:
            copied.add(target)
        else:
            assert target not in covered, (key, covered.get(target))
            covered[target] = key
    assert copied <= set(covered)
    filled = [key for key in converted if key not in covered]
    assert all(key.endswith('.num_batches_tracked') for key in filled)
    for key in filled:
        assert converted[key].dtype == torch.int64
        assert converted[key].shape == () and converted[key].item() == 0


def test_filled_keys_are_the_backbone_bn_counters(model, converted, official):
    sources = {oc.resolve_key(k)[1] for k in official}
    filled = sorted(k for k in converted if k not in sources)
    bn_counters = sorted(f'backbone.{name}.num_batches_tracked'
                         for name, module in model.backbone.named_modules()
                         if isinstance(module, torch.nn.BatchNorm2d))
    assert len(bn_counters) == 53
    assert filled == bn_counters


def test_class_rows_are_permuted(official, converted):
    for i in range(3):
        for name in ('weight', 'bias'):
            src = official[f'class_embed.{i}.{name}']
            dst = converted[f'bbox_head.cls_branches.{i}.{name}']
            assert torch.equal(dst[0], src[0])  # Pedestrian
            assert torch.equal(dst[1], src[2])  # Cyclist
            assert torch.equal(dst[2], src[1])  # Car


# ------------------------------------------------------------- errors
def test_unknown_key_is_named(official, reference):
    state = dict(official, **{'backbone.0.body.fc.weight': torch.zeros(1)})
    with pytest.raises(
            oc.OfficialCheckpointError,
            match=re.escape("'backbone.0.body.fc.weight'")):
        oc.convert_state_dict(state, reference)


def test_wrong_shape_is_named(official, reference):
    state = dict(official, **{'query_embed.weight': torch.zeros(500, 512)})
    with pytest.raises(
            oc.OfficialCheckpointError,
            match=r"shape mismatch.*'query_embed\.weight'"):
        oc.convert_state_dict(state, reference)


def test_differing_duplicate_is_named(official, reference):
    key = 'det3d_transformer.decoder.bbox_embed.1.layers.2.bias'
    state = dict(official, **{key: official[key] + 1})
    with pytest.raises(
            oc.OfficialCheckpointError, match=re.escape(f"'{key}' differs")):
        oc.convert_state_dict(state, reference)


def test_missing_official_key_names_plugin_key(official, reference):
    state = dict(official)
    del state['det2d_transformer.encoder.layers.1.norm1.bias']
    with pytest.raises(
            oc.OfficialCheckpointError,
            match=re.escape("'encoder.layers.1.norms.0.bias'")):
        oc.convert_state_dict(state, reference)


def test_duplicate_of_missing_original_is_named(official, reference):
    state = dict(official)
    del state['bbox_embed.3.layers.0.bias']
    with pytest.raises(
            oc.OfficialCheckpointError,
            match=re.escape("'bbox_embed.3.layers.0.bias', which the")):
        oc.convert_state_dict(state, reference)


@pytest.mark.parametrize('entry', ['model_state', 'state_dict', 'model'])
def test_extract_state_dict_entries(entry):
    state = {'query_embed.weight': torch.zeros(1)}
    assert oc.extract_state_dict({entry: state, 'epoch': 3}) == state
    prefixed = {'module.query_embed.weight': torch.zeros(1)}
    assert list(oc.extract_state_dict({entry: prefixed})) == \
        ['query_embed.weight']


def test_extract_state_dict_bare_and_invalid():
    state = {'query_embed.weight': torch.zeros(1)}
    assert oc.extract_state_dict(state) == state
    with pytest.raises(oc.OfficialCheckpointError, match='model_state'):
        oc.extract_state_dict({'epoch': 3, 'model_state': None})


# ---------------------------------------------------------------- CLI
def test_cli_writes_a_strictly_loadable_checkpoint(tmp_path, model, official,
                                                   converted):
    src, dst = tmp_path / 'checkpoint_best.pth', tmp_path / 'out' / 'm.pth'
    torch.save(
        dict(
            epoch=195,
            model_state=official,
            optimizer_state=None,
            # what the official trainer stores: a numpy scalar from its
            # evaluation (allow-listed by the weights-only loader)
            best_result=np.float64(22.5),
            best_epoch=195), src)
    run_script(TOOL, src, dst, cwd=tmp_path, check=True)
    load_checkpoint(model, str(dst), map_location='cpu', strict=True)
    for key, value in model.state_dict().items():
        assert torch.equal(value, converted[key]), key
    saved = torch.load(dst, map_location='cpu', weights_only=True)
    assert set(saved) == {'meta', 'state_dict'}
    meta = saved['meta']
    assert meta['official_epoch'] == 195
    assert meta['official_best_result'] == 22.5
    assert meta['class_permutation'] == [0, 2, 1]
    assert meta['dataset_meta']['classes'] == list(oc.PLUGIN_CLASSES)
    assert len(meta['dropped_official_keys']) == 27 + 48


def test_cli_reports_errors(tmp_path):
    src = tmp_path / 'bad.pth'
    torch.save({'model_state': {'foo.bar': torch.zeros(1)}}, src)
    proc = run_script(TOOL, src, tmp_path / 'out.pth')
    assert proc.returncode == 2
    err = stderr_lines(proc.stderr)
    assert len(err) == 1 and "'foo.bar'" in err[0]
    assert not (tmp_path / 'out.pth').exists()
