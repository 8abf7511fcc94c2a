# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""GeometryErrorCoder: formulas written from the spec, round trips."""
import math

import numpy as np
import pytest
import torch
from mmdet3d.registry import TASK_UTILS

import projects.MonoDGP.monodgp  # noqa: F401
from model_utils import P2
from projects.MonoDGP.monodgp.datasets.transforms.affine_resize import (
    MonoDGPAffineResize, apply_affine)
from projects.MonoDGP.monodgp.geometry_error_coder import (
    MissingTransMatError, original_affine, original_height)

ORI_SHAPE = (375, 1242)
#: metainfo of the official mapping: the KITTI image at the official input
OFFICIAL_META = dict(ori_shape=ORI_SHAPE, img_shape=(384, 1280))


def build(**kwargs):
    return TASK_UTILS.build(dict(type='GeometryErrorCoder', **kwargs))


def resized_meta(input_size, random_crop=0.0, seed=0):
    """Metainfo of a blank KITTI-sized image after MonoDGPAffineResize at
    ``input_size`` (w, h): its packed trans_mat, shapes and crop_scale."""
    np.random.seed(seed)
    out = MonoDGPAffineResize(input_size=input_size, random_crop=random_crop)(
        dict(img=np.zeros((*ORI_SHAPE, 3), np.uint8), cam2img=P2))
    return dict(ori_shape=ORI_SHAPE, img_shape=out['img_shape'],
                trans_mat=out['trans_mat'], crop_scale=out['crop_scale'])


def test_geometry_error_depth_by_hand():
    coder = build()
    # t + b = 0.1 of H -> 37.5 px in a 375 px image; H3D = 1.5 m
    box6d = torch.tensor([[[0.5, 0.5, 0.05, 0.05, 0.04, 0.06]]])
    size_3d = torch.tensor([[[1.5, 1.6, 3.9]]])
    depth_preds = torch.tensor([[[0.7, -0.3]]])
    out = coder.decode_depth(box6d, size_3d, depth_preds,
                             torch.tensor([721.5377]), torch.tensor([375.]))
    expected = 721.5377 * 1.5 / 37.5 + 0.7
    assert out.shape == (1, 1, 2)
    assert out[0, 0, 0].item() == pytest.approx(expected, rel=1e-6)
    assert out[0, 0, 1].item() == pytest.approx(-0.3)


def test_zero_height_gives_finite_depth():
    coder = build()
    box6d = torch.tensor([[[0.5, 0.5, 0.0, 0.0, 0.0, 0.0]]])
    out = coder.decode_depth(box6d, torch.ones(1, 1, 3), torch.zeros(1, 1, 2),
                             torch.tensor([721.5377]), torch.tensor([375.]))
    # clamped to 1 px: f * H / 1
    assert torch.isfinite(out).all()
    assert out[0, 0, 0].item() == pytest.approx(721.5377)


@pytest.mark.parametrize('mode,expected', [
    ('geometry', 721.5377 * 1.5 / 37.5),
    ('height3d_error', 721.5377 * (1.5 + 0.7) / 37.5),
    ('height2d_error', 721.5377 * 1.5 / (37.5 - 0.7)),
    ('direct', 1 / (1 / (1 + math.exp(-0.7)) + 1e-6) - 1),
])
def test_depth_modes(mode, expected):
    coder = build(depth_mode=mode)
    box6d = torch.tensor([[[0.5, 0.5, 0.05, 0.05, 0.04, 0.06]]])
    out = coder.decode_depth(box6d, torch.tensor([[[1.5, 1.6, 3.9]]]),
                             torch.tensor([[[0.7, 0.0]]]),
                             torch.tensor([721.5377]), torch.tensor([375.]))
    assert out[0, 0, 0].item() == pytest.approx(expected, rel=1e-5)


def test_depth_map_mode_samples_centre():
    coder = build(depth_mode='depth_map')
    depth_map = torch.arange(12.).view(1, 3, 4)
    # centre of the top-left pixel with align_corners=True is (0, 0)
    box6d = torch.tensor([[[0.0, 0.0, .1, .1, .1, .1],
                           [1.0, 1.0, .1, .1, .1, .1]]])
    out = coder.decode_depth(box6d, torch.ones(1, 2, 3), torch.zeros(1, 2, 2),
                             torch.tensor([700.]), torch.tensor([375.]),
                             depth_map)
    assert out[0, :, 0].tolist() == pytest.approx([0., 11.])


def test_unknown_mode_raises():
    with pytest.raises(ValueError, match='depth_mode'):
        build(depth_mode='nope')


def test_heading_round_trip():
    coder = build()
    alpha = torch.linspace(-math.pi + 1e-3, math.pi - 1e-3, 97)
    bins, res = coder.encode_heading(alpha)
    assert bins.min() >= 0 and bins.max() < 12
    assert res.abs().max() <= math.pi / 12 + 1e-6
    logits = torch.nn.functional.one_hot(bins, 12).float()
    residuals = torch.zeros(len(alpha), 12).scatter(1, bins[:, None],
                                                    res[:, None])
    decoded = coder.decode_heading(torch.cat([logits, residuals], 1))
    diff = torch.remainder(decoded - alpha + math.pi, 2 * math.pi) - math.pi
    assert diff.abs().max() < 1e-5


def test_box6d_round_trip_and_decode_location():
    coder = build(original_mapping='image_size')
    centers = torch.tensor([[640., 200.]])
    bboxes = torch.tensor([[600., 180., 700., 230.]])
    box6d = coder.encode_box6d(centers, bboxes, (384, 1280))
    assert torch.allclose(
        box6d, torch.tensor([[0.5, 200 / 384, 40 / 1280, 60 / 1280,
                              20 / 384, 30 / 384]]))
    xyxy = coder.box6d_to_xyxy(box6d) * torch.tensor([1280, 384] * 2)
    assert torch.allclose(xyxy, bboxes, atol=1e-3)

    cam2img = torch.tensor(P2)
    size_3d = torch.tensor([[1.5, 1.6, 3.9]])
    heading = torch.zeros(1, 24)
    heading[0, 3] = 10.  # bin 3 -> alpha = 90 degrees
    out = coder.decode(box6d, size_3d, torch.tensor([20.]), heading, cam2img,
                       OFFICIAL_META)
    u, v = 0.5 * 1242, 200 / 384 * 375
    fu, cu, cv = P2[0][0], P2[0][2], P2[1][2]
    x = (u - cu) * 20 / fu - P2[0][3] / fu
    y = (v - cv) * 20 / P2[1][1] - P2[1][3] / P2[1][1] + 1.5 / 2
    u2d = (box6d[0, 0] - box6d[0, 2] + box6d[0, 0] + box6d[0, 3]) / 2 * 1242
    ry = math.pi / 2 + math.atan2(float(u2d) - cu, fu)
    expected = torch.tensor([x, y, 20., 3.9, 1.5, 1.6, ry])
    assert torch.allclose(out['bboxes_3d'][0], expected, atol=1e-4)
    assert out['alpha'][0].item() == pytest.approx(math.pi / 2)


def test_decoded_sizes_are_never_negative():
    """A barely trained model can predict negative sizes; they are written
    as 0 (no box) while y keeps the official h / 2 shift."""
    coder = build(original_mapping='image_size')
    box6d = torch.tensor([[0.5, 0.5, 0.02, 0.02, 0.03, 0.03]])
    size_3d = torch.tensor([[-0.4, 1.6, -2.0]])  # (h, w, l)
    out = coder.decode(box6d, size_3d, torch.tensor([20.]),
                       torch.zeros(1, 24), torch.tensor(P2), OFFICIAL_META)
    x, y, z, length, h, w, _ = out['bboxes_3d'][0].tolist()
    assert (length, h, w) == (0.0, 0.0, pytest.approx(1.6))
    centre_y = (0.5 * 375 - P2[1][2]) * 20 / P2[1][1] - P2[1][3] / P2[1][1]
    assert y == pytest.approx(centre_y - 0.4 / 2, abs=1e-4)


def test_image_size_mapping_is_the_official_formula_bit_for_bit():
    """The official mapping decodes exactly as ``normalised * (W, H)`` (the
    formula before the trans_mat path) and scales heights by H."""
    coder = build(original_mapping='image_size')
    gen = torch.Generator().manual_seed(0)
    box6d = torch.rand(200, 6, generator=gen) * 0.3
    out = coder.decode(box6d, torch.rand(200, 3, generator=gen) * 3,
                       torch.rand(200, generator=gen) * 40,
                       torch.randn(200, 24, generator=gen),
                       torch.tensor(P2), OFFICIAL_META)
    scale = torch.tensor([1242., 375.])
    assert torch.equal(out['bboxes'],
                       coder.box6d_to_xyxy(box6d) * scale.repeat(2))
    centre = box6d[:, :2] * scale
    depth = out['bboxes_3d'][:, 2]
    assert torch.equal(out['bboxes_3d'][:, 0],
                       (centre[:, 0] - P2[0][2]) * depth / P2[0][0] -
                       P2[0][3] / P2[0][0])
    assert coder.original_height(OFFICIAL_META) == 375.0
    # no trans_mat needed
    assert coder.original_height(dict(ori_shape=ORI_SHAPE)) == 375.0


def _project(points, mat):
    """Original pixels (n, 2) to input pixels by a float64 3x3."""
    return apply_affine(points, np.asarray(mat, np.float64))


@pytest.mark.parametrize('input_size', [(384, 128), (1280, 384), (640, 320)])
def test_trans_mat_mapping_undoes_the_test_affine(input_size):
    """A 3D box projected with the original camera, mapped to the input by
    MonoDGPAffineResize (its packed trans_mat): decoding gives back its
    original pixels and its depth from f * H / h, for any input aspect
    ratio; the result is the former shape-based inverse affine (uniform
    scale W / input_w, centres aligned)."""
    coder = build()
    meta = resized_meta(input_size)
    (input_w, input_h), (ori_h, ori_w) = input_size, ORI_SHAPE
    # the former 'inverse_affine' mapping, from the shapes alone
    span_v = input_h * ori_w / input_w
    np.testing.assert_allclose(
        coder.original_affine(meta),
        [[ori_w, 0., 0.], [0., span_v, (ori_h - span_v) / 2]], rtol=1e-6,
        atol=1e-4)
    assert coder.original_height(meta) == pytest.approx(span_v, rel=1e-6)

    fu = P2[0][0]
    depth, height_3d = 25., 1.5
    box_px = np.array([[560., 180., 620., 180. + fu * height_3d / depth]])
    centre_px = np.array([[590., 200.]])
    box_in = _project(box_px.reshape(-1, 2, 2), meta['trans_mat'])
    centre_in = _project(centre_px, meta['trans_mat'])
    box6d = coder.encode_box6d(torch.tensor(centre_in),
                               torch.tensor(box_in.reshape(-1, 4)),
                               (input_h, input_w))
    geo = coder.decode_depth(box6d[None], torch.tensor([[[height_3d, 1.6,
                                                          3.9]]]),
                             torch.zeros(1, 1, 2), torch.tensor([fu]),
                             torch.tensor([coder.original_height(meta)]))
    assert geo[0, 0, 0].item() == pytest.approx(depth, rel=1e-5)
    out = coder.decode(box6d, torch.tensor([[1.5, 1.6, 3.9]]),
                       torch.tensor([depth]), torch.zeros(1, 24),
                       torch.tensor(P2), meta)
    np.testing.assert_allclose(out['bboxes'].numpy(), box_px, atol=1e-3)
    x = (centre_px[0, 0] - P2[0][2]) * depth / fu - P2[0][3] / fu
    assert out['bboxes_3d'][0, 0].item() == pytest.approx(x, abs=1e-4)
    # the official mapping is off by the aspect mismatch (9 % at 384x128)
    official = build(original_mapping='image_size').decode(
        box6d, torch.tensor([[1.5, 1.6, 3.9]]), torch.tensor([depth]),
        torch.zeros(1, 24), torch.tensor(P2), meta)['bboxes']
    ratio = (input_h / input_w) / (ori_h / ori_w)
    heights = official[0, 3] - official[0, 1]
    assert heights.item() == pytest.approx(
        (box_px[0, 3] - box_px[0, 1]) / ratio, rel=1e-4)


@pytest.mark.parametrize('trans_mat', [
    # a random crop of MonoDGPAffineResize (scale and shifted centre)
    None,
    # a non-uniform resize to 640x256 with a 20 px crop at the top and 7 px
    # of left padding (as a keep_ratio=False resize + crop + pad would)
    [[640 / 1242, 0., 7.], [0., 276 / 375, -20.], [0., 0., 1.]],
])
def test_trans_mat_mapping_decodes_another_affine(trans_mat):
    """Decoding goes through whatever transform the sample carries: known
    original pixels mapped by it come back."""
    coder = build()
    if trans_mat is None:
        meta = resized_meta((384, 128), random_crop=1.0, seed=3)
        assert meta['crop_scale'] != 1.0
        assert meta['trans_mat'][0, 2] != 0.0  # shifted centre
    else:
        meta = dict(ori_shape=ORI_SHAPE, img_shape=(256, 640),
                    trans_mat=np.array(trans_mat, np.float32))
    input_h, input_w = meta['img_shape']
    points_px = np.array([[100., 50.], [621., 187.5], [1100., 300.]])
    points_in = _project(points_px, meta['trans_mat'])
    normalised = torch.tensor(points_in / [input_w, input_h])
    affine = torch.tensor(coder.original_affine(meta))
    np.testing.assert_allclose(
        coder.to_original(normalised, affine).numpy(), points_px, atol=1e-3)
    box_px = np.array([[100., 50., 1100., 300.]])
    box_in = _project(box_px.reshape(-1, 2, 2), meta['trans_mat'])
    box6d = coder.encode_box6d(torch.tensor(points_in[1:2]),
                               torch.tensor(box_in.reshape(-1, 4)),
                               (input_h, input_w)).float()
    out = coder.decode(box6d, torch.tensor([[1.5, 1.6, 3.9]]),
                       torch.tensor([20.]), torch.zeros(1, 24),
                       torch.tensor(P2), meta)
    np.testing.assert_allclose(out['bboxes'].numpy(), box_px, atol=1e-2)
    # the geometric depth's scale: original pixels per normalised height
    # without the crop's zoom (the depth targets carry it), i.e. what the
    # former shape-based mapping gave a random crop
    crop_scale = meta.get('crop_scale', 1.0)
    expected = input_h / float(meta['trans_mat'][1, 1]) / crop_scale
    assert coder.original_height(meta) == pytest.approx(expected, rel=1e-6)
    if trans_mat is None:
        assert coder.original_height(meta) == pytest.approx(
            input_h * ORI_SHAPE[1] / input_w, rel=1e-6)


def test_trans_mat_mapping_needs_trans_mat():
    coder = build()
    box6d = torch.full((1, 6), 0.1)
    with pytest.raises(MissingTransMatError, match="'trans_mat'"):
        coder.decode(box6d, torch.ones(1, 3), torch.ones(1),
                     torch.zeros(1, 24), torch.tensor(P2), OFFICIAL_META)
    with pytest.raises(ValueError, match="'trans_mat'"):
        original_height(OFFICIAL_META)
    with pytest.raises(ValueError, match="'trans_mat'"):
        original_affine(dict(OFFICIAL_META, trans_mat=None))


def test_unknown_mapping_raises():
    for mapping in ('nope', 'inverse_affine'):
        with pytest.raises(ValueError, match='original_mapping'):
            build(original_mapping=mapping)
        with pytest.raises(ValueError, match='original_mapping'):
            original_affine(OFFICIAL_META, mapping)
