# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Geometry-error depth coder of MonoDGP: the one place where
``Z = f * H3D / h_bbox + Z_err`` (and its variants) and the decoding to
KITTI camera boxes live.

Modified from mmdet3d 1.4.0 ``models/task_modules/coders/smoke_bbox_coder.py``
(layout of a mono3d coder); formulas from the MonoDGP paper
(https://arxiv.org/abs/2410.19590) and the official code's behaviour
(https://github.com/PuFanqi23/MonoDGP).

Tensor layouts used throughout the plugin:

- 6-D box (..., 6): (cx3d, cy3d, l, r, t, b), normalised by the network
  input (w, h): the projected 3D centre and its distances to the left,
  right, top and bottom sides of the 2D box.
- Depth output (..., 2): (depth, log_sigma) after decoding; the raw head
  output is (depth_param, log_sigma), where ``depth_param`` is Z_err in the
  default mode.
- 3D size (..., 3): (h, w, l) in metres, regressed directly.
- Heading (..., 2 * num_heading_bins): bin logits, then per-bin residuals
  of the observation angle alpha.
"""
import math
from typing import Dict, Optional, Tuple

import numpy as np
import torch
import torch.nn.functional as F
from mmdet.models.task_modules import BaseBBoxCoder
from mmdet3d.registry import TASK_UTILS
from torch import Tensor

from .angles import wrap_angle
from .errors import InputError

__all__ = [
    'GeometryErrorCoder', 'BOX6D_FIELDS', 'ORIGINAL_MAPPINGS',
    'DEFAULT_ORIGINAL_MAPPING', 'MissingTransMatError', 'original_affine',
    'original_height'
]

#: Names of the 6-D box coordinates, in order.
BOX6D_FIELDS = ('cx3d', 'cy3d', 'l', 'r', 't', 'b')
#: Offset of MonoDETR's direct depth decoding 1 / sigmoid(x) - 1.
DIRECT_DEPTH_EPS = 1e-6
#: Smallest decoded box size (metres).
MIN_BOX_SIZE = 0.0


#: How normalised input coordinates map to original pixels: the inverse of
#: the packed ``trans_mat`` (the default), or the official
#: times-the-image-size.
ORIGINAL_MAPPINGS = ('trans_mat', 'image_size')
DEFAULT_ORIGINAL_MAPPING = 'trans_mat'


class MissingTransMatError(InputError, ValueError):
    """A sample without the ``trans_mat`` its decoding needs."""


def original_affine(img_meta: dict,
                    mapping: str = DEFAULT_ORIGINAL_MAPPING) -> np.ndarray:
    """The map from normalised input (u, v, 1) to original pixels.

    Args:
        img_meta (dict): An image's metainfo: ``ori_shape``, and for
            ``'trans_mat'`` the network input ``img_shape`` (h, w) and
            ``trans_mat`` (3x3, original -> input pixels, as
            :class:`MonoDGPAffineResize` packs it).
        mapping (str): ``'trans_mat'``: the inverse of ``trans_mat`` (after
            ``(u, v)`` times the input (w, h)); ``'image_size'`` (official):
            ``(u * W, v * H)`` of the original image size.

    Returns:
        np.ndarray: float64 (2, 3); ``original = A[:, :2] @ (u, v) + A[:,
        2]``.

    Raises:
        MissingTransMatError: If ``'trans_mat'`` and the sample has none.
    """
    if mapping not in ORIGINAL_MAPPINGS:
        raise ValueError(f'original_mapping must be one of '
                         f'{ORIGINAL_MAPPINGS}, got {mapping!r}')
    if mapping == 'image_size':
        ori_h, ori_w = img_meta['ori_shape'][:2]
        return np.array([[ori_w, 0., 0.], [0., ori_h, 0.]], np.float64)
    if img_meta.get('trans_mat') is None:
        raise MissingTransMatError(
            "original_mapping='trans_mat' needs the sample's 'trans_mat' "
            '(original -> input pixels, as MonoDGPAffineResize writes it) '
            "in its metainfo; it has none (or set original_mapping="
            "'image_size')")
    input_h, input_w = img_meta['img_shape'][:2]
    inverse = np.linalg.inv(np.asarray(img_meta['trans_mat'], np.float64))
    return (inverse @ np.diag([float(input_w), float(input_h), 1.]))[:2]


def original_height(img_meta: dict,
                    mapping: str = DEFAULT_ORIGINAL_MAPPING) -> float:
    """Original pixels per normalised input height, the 2D-height scale of
    the geometric depth ``f * H / h``.

    With ``'trans_mat'`` it is the vertical scale of
    :func:`original_affine` divided by the sample's ``crop_scale`` (1 when
    absent): a random crop's zoom is part of the depth targets (``z *
    crop_scale``, see :class:`MonoDGPAffineResize`), so the height is taken
    in the unzoomed frame. ``'image_size'``: the original height (official).

    Args:
        img_meta (dict): As :func:`original_affine`.
        mapping (str): As :func:`original_affine`.

    Returns:
        float: The scale.
    """
    if mapping == 'image_size':  # official
        return float(img_meta['ori_shape'][0])
    return float(original_affine(img_meta, mapping)[1, 1] /
                 img_meta.get('crop_scale', 1.0))


@TASK_UTILS.register_module()
class GeometryErrorCoder(BaseBBoxCoder):
    """Encode / decode MonoDGP's boxes, depth and heading.

    Depth modes (Table 3 of the paper; ``h`` is the 2D box height in
    original-image pixels, ``(t + b) * H_orig`` clamped to at least
    ``min_box_height`` with ``H_orig`` the original pixels per normalised
    input height (:func:`original_height`), ``H`` the predicted 3D height,
    ``f`` the original focal length, ``o`` the depth parameter of the
    head):

    - ``'geometry_error'`` (MonoDGP, default): ``f * H / h + o``.
    - ``'geometry'``: ``f * H / h`` (GD with h_bbox, no error term).
    - ``'geometry_center'``: ``f * H / h_c`` with the projected centre
      height predicted as ``h_c = sigmoid(o) * H_orig`` (the official code
      has no such mode; this is our reading of the paper's "GD (h_c)").
    - ``'height3d_error'``: ``f * (H + o) / h`` (GD + 3D height error).
    - ``'height2d_error'``: ``f * H / max(h - o, min_box_height)``
      (GD + 2D-box height error, ``o`` in pixels).
    - ``'direct'``: ``1 / sigmoid(o) - 1`` (MonoDETR's direct depth).
    - ``'depth_map'``: the softmax-weighted depth map sampled at the
      projected centre.
    - ``'fusion'``: the mean of direct, geometric and depth-map depth
      (MonoDETR's weighted fusion).

    Normalised input coordinates are mapped to original pixels in one of
    two ways (``original_mapping``, see :func:`original_affine`):

    - ``'trans_mat'`` (default): through the inverse of the sample's packed
      ``trans_mat`` (original -> input pixels, written by
      :class:`MonoDGPAffineResize`), as mmdet3d's ``SMOKECoder`` inverts
      it: exact for any resize or crop the pipeline records in it.
    - ``'image_size'`` (official): times the original image size. Exact
      only when the input has the image's aspect ratio (1280x384 vs
      1242x375 on KITTI: 0.6 % off vertically); with a 384x128 input on
      KITTI it makes 2D heights 9 % too small and the geometric depth 10 %
      too large, an error ``Z_err`` has to learn.

    Args:
        depth_mode (str): One of the modes above.
        original_mapping (str): 'trans_mat' or 'image_size'.
        num_heading_bins (int): Bins of the observation angle.
        min_box_height (float): Clamp of the 2D height in pixels (1 in the
            official code), which keeps the depth finite.
        code_size (int): Size of the decoded 3D box (x, y, z, l, h, w, ry).
    """
    DEPTH_MODES = ('geometry_error', 'geometry', 'geometry_center',
                   'height3d_error', 'height2d_error', 'direct', 'depth_map',
                   'fusion')
    ORIGINAL_MAPPINGS = ORIGINAL_MAPPINGS

    def __init__(self,
                 depth_mode: str = 'geometry_error',
                 original_mapping: str = DEFAULT_ORIGINAL_MAPPING,
                 num_heading_bins: int = 12,
                 min_box_height: float = 1.0,
                 code_size: int = 7) -> None:
        super().__init__()
        if depth_mode not in self.DEPTH_MODES:
            raise ValueError(f'depth_mode must be one of {self.DEPTH_MODES}, '
                             f'got {depth_mode!r}')
        if original_mapping not in self.ORIGINAL_MAPPINGS:
            raise ValueError('original_mapping must be one of '
                             f'{self.ORIGINAL_MAPPINGS}, got '
                             f'{original_mapping!r}')
        self.depth_mode = depth_mode
        self.original_mapping = original_mapping
        self.num_heading_bins = num_heading_bins
        self.bin_size = 2 * math.pi / num_heading_bins
        self.min_box_height = min_box_height
        self.code_size = code_size

    @property
    def needs_depth_map(self) -> bool:
        """Whether decoding reads the weighted depth map."""
        return self.depth_mode in ('depth_map', 'fusion')

    # ------------------------------------------------------------ encode
    @staticmethod
    def encode_box6d(centers_2d: Tensor, bboxes: Tensor,
                     input_size: Tuple[int, int]) -> Tensor:
        """Targets of the 6-D box.

        Args:
            centers_2d (Tensor): Projected 3D centres in input pixels, has
                shape (num_gts, 2).
            bboxes (Tensor): 2D boxes (x1, y1, x2, y2) in input pixels, has
                shape (num_gts, 4).
            input_size (tuple[int]): Network input (h, w).

        Returns:
            Tensor: Has shape (num_gts, 6), arranged as BOX6D_FIELDS.
        """
        height, width = input_size
        u, v = centers_2d.unbind(-1)
        x1, y1, x2, y2 = bboxes.unbind(-1)
        box = torch.stack([u, v, u - x1, x2 - u, v - y1, y2 - v], -1)
        return box / box.new_tensor(
            [width, height, width, width, height, height])

    def encode_heading(self, alpha: Tensor) -> Tuple[Tensor, Tensor]:
        """Bin index and residual of the observation angle.

        Args:
            alpha (Tensor): Has shape (num_gts, ).

        Returns:
            tuple[Tensor]: int64 bins and float residuals in
            [-bin_size / 2, bin_size / 2), each of shape (num_gts, ).
        """
        shifted = (alpha % (2 * math.pi) + self.bin_size / 2) % (2 * math.pi)
        bins = torch.floor(shifted / self.bin_size).long()
        residual = shifted - (bins * self.bin_size + self.bin_size / 2)
        return bins, residual

    def encode(self, centers_2d: Tensor, bboxes: Tensor,
               input_size: Tuple[int, int]) -> Tensor:
        """Alias of :meth:`encode_box6d` (mmdet's coder interface)."""
        return self.encode_box6d(centers_2d, bboxes, input_size)

    # ------------------------------------------------------------ decode
    def original_affine(self, img_meta: dict) -> np.ndarray:
        """:func:`original_affine` with this coder's mapping."""
        return original_affine(img_meta, self.original_mapping)

    def original_height(self, img_meta: dict) -> float:
        """:func:`original_height` with this coder's mapping."""
        return original_height(img_meta, self.original_mapping)

    @staticmethod
    def to_original(points: Tensor, affine: Tensor) -> Tensor:
        """Normalised input points (..., 2) to original pixels by a (2, 3)
        :func:`original_affine`."""
        return points @ affine[:, :2].T + affine[:, 2]

    @staticmethod
    def box6d_to_xyxy(box6d: Tensor) -> Tensor:
        """(cx3d, cy3d, l, r, t, b) -> (x1, y1, x2, y2), same units."""
        cx, cy, left, right, top, bottom = box6d.unbind(-1)
        return torch.stack([cx - left, cy - top, cx + right, cy + bottom], -1)

    def geometric_depth(self, box6d: Tensor, height_3d: Tensor,
                        focal: Tensor, img_height: Tensor,
                        box_height_error: Optional[Tensor] = None) -> Tensor:
        """``f * H / h`` with ``h = (t + b) * H_orig - error`` clamped.

        Args:
            box6d (Tensor): Has shape (bs, num_queries, 6).
            height_3d (Tensor): Has shape (bs, num_queries).
            focal (Tensor): Original focal length per image, (bs, ).
            img_height (Tensor): Original pixels per normalised input
                height (:func:`original_height`), (bs, ).
            box_height_error (Tensor, optional): Pixels subtracted from the
                2D height, (bs, num_queries).

        Returns:
            Tensor: Has shape (bs, num_queries).
        """
        box_height = (box6d[..., 4] + box6d[..., 5]) * img_height[:, None]
        if box_height_error is not None:
            box_height = box_height - box_height_error
        box_height = box_height.clamp(min=self.min_box_height)
        return height_3d / box_height * focal[:, None]

    def decode_depth(self,
                     box6d: Tensor,
                     size_3d: Tensor,
                     depth_preds: Tensor,
                     focal: Tensor,
                     img_height: Tensor,
                     weighted_depth: Optional[Tensor] = None) -> Tensor:
        """Decode the depth of every query.

        Args:
            box6d (Tensor): Has shape (bs, num_queries, 6).
            size_3d (Tensor): (h, w, l), has shape (bs, num_queries, 3).
            depth_preds (Tensor): Raw depth head output (depth_param,
                log_sigma), has shape (bs, num_queries, 2).
            focal (Tensor): Original fx per image, has shape (bs, ).
            img_height (Tensor): Original pixels per normalised input
                height (:func:`original_height`), (bs, ).
            weighted_depth (Tensor, optional): Softmax-weighted depth map,
                (bs, h_dep, w_dep); needed by 'depth_map' and 'fusion'.

        Returns:
            Tensor: (depth, log_sigma), has shape (bs, num_queries, 2).
        """
        param, log_sigma = depth_preds.unbind(-1)
        height_3d = size_3d[..., 0]
        mode = self.depth_mode
        if mode == 'geometry_error':
            depth = self.geometric_depth(box6d, height_3d, focal,
                                         img_height) + param
        elif mode == 'geometry':
            depth = self.geometric_depth(box6d, height_3d, focal, img_height)
        elif mode == 'height3d_error':
            depth = self.geometric_depth(box6d, height_3d + param, focal,
                                         img_height)
        elif mode == 'height2d_error':
            depth = self.geometric_depth(
                box6d, height_3d, focal, img_height, box_height_error=param)
        elif mode == 'geometry_center':
            centre_height = (param.sigmoid() * img_height[:, None]).clamp(
                min=self.min_box_height)
            depth = height_3d / centre_height * focal[:, None]
        elif mode == 'direct':
            depth = self.direct_depth(param)
        elif mode == 'depth_map':
            depth = self.sample_depth_map(weighted_depth, box6d)
        else:  # fusion
            depth = (self.direct_depth(param) + self.geometric_depth(
                box6d, height_3d, focal, img_height) +
                     self.sample_depth_map(weighted_depth, box6d)) / 3
        return torch.stack([depth, log_sigma], -1)

    @staticmethod
    def direct_depth(param: Tensor) -> Tensor:
        """MonoDETR's direct depth ``1 / sigmoid(x) - 1``."""
        return 1. / (param.sigmoid() + DIRECT_DEPTH_EPS) - 1.

    @staticmethod
    def sample_depth_map(weighted_depth: Tensor, box6d: Tensor) -> Tensor:
        """Bilinear sample of the depth map at the projected 3D centres.

        Args:
            weighted_depth (Tensor): Has shape (bs, h_dep, w_dep).
            box6d (Tensor): Has shape (bs, num_queries, 6).

        Returns:
            Tensor: Has shape (bs, num_queries).
        """
        if weighted_depth is None:
            raise ValueError('this depth mode needs the weighted depth map')
        grid = (box6d[..., :2] * 2 - 1).unsqueeze(2)  # (bs, nq, 1, 2)
        sampled = F.grid_sample(
            weighted_depth.unsqueeze(1), grid, align_corners=True)
        return sampled[:, 0, :, 0]  # (bs, 1, nq, 1) -> (bs, nq)

    def decode_heading(self, heading_preds: Tensor) -> Tensor:
        """Observation angle alpha from bin logits and residuals.

        Args:
            heading_preds (Tensor): Has shape (..., 2 * num_heading_bins).

        Returns:
            Tensor: alpha in (-pi, pi], has shape (...).
        """
        logits, residuals = heading_preds.split(self.num_heading_bins, -1)
        bins = logits.argmax(-1, keepdim=True)
        residual = residuals.gather(-1, bins)[..., 0]
        alpha = bins[..., 0].to(residual.dtype) * self.bin_size + residual
        return torch.where(alpha > math.pi, alpha - 2 * math.pi, alpha)

    def decode(self, box6d: Tensor, size_3d: Tensor, depth: Tensor,
               heading_preds: Tensor, cam2img: Tensor,
               img_meta: dict) -> Dict[str, Tensor]:
        """Decode one image's selected queries to KITTI camera boxes.

        Normalised coordinates are mapped to original pixels by
        :func:`original_affine` (default: the inverse of the packed
        ``trans_mat``), locations are back-projected with the original
        intrinsics, ``y`` is moved to the bottom centre, and ``ry = alpha +
        atan2(u_2d - cu, fu)`` uses the 2D box centre (as the official
        code).

        Args:
            box6d (Tensor): Has shape (num_dets, 6).
            size_3d (Tensor): (h, w, l), has shape (num_dets, 3).
            depth (Tensor): Has shape (num_dets, ).
            heading_preds (Tensor): Has shape (num_dets, 2 * bins).
            cam2img (Tensor): Original intrinsics, (3 | 4, 4) or (3, 3).
            img_meta (dict): The image's metainfo: ``ori_shape``,
                ``img_shape`` and (``'trans_mat'`` mapping) ``trans_mat``.

        Returns:
            dict: ``bboxes_3d`` (num_dets, 7) as (x, y, z, l, h, w, ry)
            with (x, y, z) the bottom centre; ``bboxes`` (num_dets, 4) 2D
            boxes (x1, y1, x2, y2) in original pixels; ``alpha``.
        """
        affine = box6d.new_tensor(self.original_affine(img_meta))
        centre = self.to_original(box6d[:, :2], affine)
        bboxes = self.to_original(
            self.box6d_to_xyxy(box6d).view(-1, 2, 2), affine).view(-1, 4)
        fu, fv = cam2img[0, 0], cam2img[1, 1]
        cu, cv = cam2img[0, 2], cam2img[1, 2]
        tx = -cam2img[0, 3] / fu if cam2img.shape[1] > 3 else 0.
        ty = -cam2img[1, 3] / fv if cam2img.shape[1] > 3 else 0.
        x = (centre[:, 0] - cu) * depth / fu + tx
        y = (centre[:, 1] - cv) * depth / fv + ty + size_3d[:, 0] / 2
        alpha = self.decode_heading(heading_preds)
        ry = wrap_angle(alpha + torch.atan2(
            (bboxes[:, 0] + bboxes[:, 2]) / 2 - cu, fu))
        # official: no clamp; a negative size is no box (its volume would
        # make KITTI's IoU meaningless), so the written sizes are >= 0
        h, w, length = size_3d.clamp(min=MIN_BOX_SIZE).unbind(-1)
        bboxes_3d = torch.stack([x, y, depth, length, h, w, ry], -1)
        return dict(bboxes_3d=bboxes_3d, bboxes=bboxes, alpha=alpha)
