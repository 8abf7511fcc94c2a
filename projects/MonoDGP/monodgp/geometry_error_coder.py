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

import torch
import torch.nn.functional as F
from mmdet.models.task_modules import BaseBBoxCoder
from mmdet3d.registry import TASK_UTILS
from torch import Tensor

__all__ = ['GeometryErrorCoder', 'BOX6D_FIELDS']

#: Names of the 6-D box coordinates, in order.
BOX6D_FIELDS = ('cx3d', 'cy3d', 'l', 'r', 't', 'b')
#: Offset of MonoDETR's direct depth decoding 1 / sigmoid(x) - 1.
DIRECT_DEPTH_EPS = 1e-6
#: Smallest decoded box size (metres).
MIN_BOX_SIZE = 0.0


def wrap_angle(angle: Tensor) -> Tensor:
    """Wrap to [-pi, pi] as the official code (one period at most)."""
    angle = torch.where(angle > math.pi, angle - 2 * math.pi, angle)
    return torch.where(angle < -math.pi, angle + 2 * math.pi, angle)


@TASK_UTILS.register_module()
class GeometryErrorCoder(BaseBBoxCoder):
    """Encode / decode MonoDGP's boxes, depth and heading.

    Depth modes (Table 3 of the paper; ``h`` is the 2D box height in
    original-image pixels, ``(t + b) * H_orig`` clamped to at least
    ``min_box_height``, ``H`` the predicted 3D height, ``f`` the original
    focal length, ``o`` the depth parameter of the head):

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
    two ways (``original_mapping``):

    - ``'image_size'`` (official): times the original image size. Exact
      only when the input has the image's aspect ratio (1280x384 vs
      1242x375 on KITTI: 0.6 % off vertically).
    - ``'inverse_affine'``: the inverse of the test-time affine of
      :class:`MonoDGPAffineResize` (uniform scale ``input_w / W``, centres
      aligned), exact for any input size. With a 384x128 input on KITTI
      the official mapping makes 2D heights 9 % too small and the
      geometric depth 10 % too large, an error ``Z_err`` has to learn.

    Args:
        depth_mode (str): One of the modes above.
        original_mapping (str): 'image_size' or 'inverse_affine'.
        num_heading_bins (int): Bins of the observation angle.
        min_box_height (float): Clamp of the 2D height in pixels (1 in the
            official code), which keeps the depth finite.
        code_size (int): Size of the decoded 3D box (x, y, z, l, h, w, ry).
    """
    DEPTH_MODES = ('geometry_error', 'geometry', 'geometry_center',
                   'height3d_error', 'height2d_error', 'direct', 'depth_map',
                   'fusion')
    ORIGINAL_MAPPINGS = ('image_size', 'inverse_affine')

    def __init__(self,
                 depth_mode: str = 'geometry_error',
                 original_mapping: str = 'image_size',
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
    def original_frame(self, ori_shape: Tuple[int, int],
                       input_shape: Tuple[int, int]
                       ) -> Tuple[Tuple[float, float], Tuple[float, float]]:
        """Scale and offset that map normalised input (u, v) to original
        pixels: ``original = normalised * scale + offset``.

        Args:
            ori_shape (tuple[int]): Original image (h, w).
            input_shape (tuple[int]): Network input (h, w) (``img_shape``).

        Returns:
            tuple: ``(scale_u, scale_v)`` and ``(offset_u, offset_v)``.
        """
        ori_h, ori_w = ori_shape[:2]
        if self.original_mapping == 'image_size':
            return (float(ori_w), float(ori_h)), (0., 0.)
        input_h, input_w = input_shape[:2]
        span_v = input_h * ori_w / input_w  # input height in original px
        return (float(ori_w), span_v), (0., (ori_h - span_v) / 2)

    def original_height(self, ori_shape: Tensor,
                        input_shape: Tuple[int, int]) -> Tensor:
        """The vertical scale of :meth:`original_frame` as a tensor.

        Args:
            ori_shape (Tensor): Original image (h, w) per image, (bs, 2).
            input_shape (tuple[int]): Network input (h, w).

        Returns:
            Tensor: Original pixels per normalised input height, (bs, ).
        """
        if self.original_mapping == 'image_size':
            return ori_shape[:, 0]
        input_h, input_w = input_shape[:2]
        return ori_shape[:, 1] * (input_h / input_w)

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
                height (:meth:`original_frame`), (bs, ).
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
                height (:meth:`original_frame`), (bs, ).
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
               ori_shape: Tuple[int, int],
               input_shape: Optional[Tuple[int, int]] = None
               ) -> Dict[str, Tensor]:
        """Decode one image's selected queries to KITTI camera boxes.

        Normalised coordinates are mapped back by
        :meth:`original_frame` (official: times the original image size),
        locations are back-projected with the original intrinsics, ``y`` is
        moved to the bottom centre, and ``ry = alpha + atan2(u_2d - cu,
        fu)`` uses the 2D box centre (as the official code).

        Args:
            box6d (Tensor): Has shape (num_dets, 6).
            size_3d (Tensor): (h, w, l), has shape (num_dets, 3).
            depth (Tensor): Has shape (num_dets, ).
            heading_preds (Tensor): Has shape (num_dets, 2 * bins).
            cam2img (Tensor): Original intrinsics, (3 | 4, 4) or (3, 3).
            ori_shape (tuple[int]): Original image (h, w).
            input_shape (tuple[int], optional): Network input (h, w);
                needed by ``original_mapping='inverse_affine'``.

        Returns:
            dict: ``bboxes_3d`` (num_dets, 7) as (x, y, z, l, h, w, ry)
            with (x, y, z) the bottom centre; ``bboxes`` (num_dets, 4) 2D
            boxes (x1, y1, x2, y2) in original pixels; ``alpha``.
        """
        if input_shape is None and self.original_mapping != 'image_size':
            raise ValueError(f'original_mapping={self.original_mapping!r} '
                             'needs the input shape')
        scale, offset = self.original_frame(ori_shape, input_shape)
        scale, offset = box6d.new_tensor(scale), box6d.new_tensor(offset)
        centre = box6d[:, :2] * scale + offset
        bboxes = (self.box6d_to_xyxy(box6d) * scale.repeat(2) +
                  offset.repeat(2))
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
