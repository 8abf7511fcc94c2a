# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""CenterNet-style affine resize (with random crop/scale) of MonoDGP.

Re-implements ``get_affine_transform`` / the crop augmentation of the
official MonoDGP ``lib/datasets/kitti/{kitti_dataset,kitti_utils}.py``
(https://github.com/PuFanqi23/MonoDGP). Modified from the idea of mmdet3d
1.4.0 ``AffineResize`` (``mmdet3d/datasets/transforms/transforms_3d.py``),
which, unlike this one, drops objects and maps to the feature-map size.
"""
import copy
from typing import Optional, Tuple

import cv2
import numpy as np
from mmcv.transforms import BaseTransform
from mmdet3d.registry import TRANSFORMS
from PIL import Image

__all__ = [
    'MonoDGPAffineResize', 'affine_matrix', 'float32_point_affine',
    'apply_affine', 'affine_intrinsics'
]

#: Network input (w, h) of the official MonoDGP.
INPUT_SIZE = (1280, 384)
#: Warp backends: PIL (as official) and OpenCV.
BACKENDS = ('pillow', 'cv2')
#: PIL and OpenCV sample at pixel centres offset by half a pixel.
HALF_PIXEL = 0.5


def affine_matrix(center: np.ndarray, crop_width: float,
                  input_size: Tuple[int, int]) -> np.ndarray:
    """Original -> input affine that maps a crop of width ``crop_width``.

    Same map as the official ``get_affine_transform(center, crop_size, 0,
    input_size)``: uniform scale ``k = input_w / crop_width`` (only the crop
    width is used, so the aspect ratio is kept), no rotation, and
    ``center`` goes to the input centre.

    Args:
        center (np.ndarray): Crop centre (u, v) in original pixels.
        crop_width (float): Crop width in original pixels.
        input_size (tuple[int, int]): Network input (w, h).

    Returns:
        np.ndarray: float64 3x3 matrix, original pixels -> input pixels.
    """
    scale = input_size[0] / crop_width
    mat = np.eye(3)
    mat[0, 0] = mat[1, 1] = scale
    mat[:2, 2] = np.asarray(input_size, np.float64) / 2 - scale * np.asarray(
        center, np.float64)
    return mat


def _as_3x3(mat2x3: np.ndarray) -> np.ndarray:
    """A 2x3 affine with the row (0, 0, 1) appended, float64."""
    return np.vstack([mat2x3, [0.0, 0.0, 1.0]])


def float32_point_affine(
        center: np.ndarray, crop_width: float,
        input_size: Tuple[int, int]) -> Tuple[np.ndarray, np.ndarray]:
    """The map of :func:`affine_matrix` and its inverse, as the official
    ``get_affine_transform(center, crop_size, 0, input_size, inv=1)``
    computes them.

    Each is solved by ``cv2.getAffineTransform`` from three point pairs
    stored as float32: the crop centre and the input centre, the points
    half a crop width / half an input width above them, and the third
    corners of the right angles at the centres. The float32 rounding of
    the crop centre and width puts the coefficients up to ~4e-6 off the
    exact map (and the inverse off the exact inverse of the map), enough
    to change the bilinear warp by one level at ~1e-4 of the image values.

    Args:
        center (np.ndarray): Crop centre (u, v) in original pixels.
        crop_width (float): Crop width in original pixels.
        input_size (tuple[int, int]): Network input (w, h).

    Returns:
        tuple[np.ndarray]: float64 3x3 ``mat`` (original -> input pixels)
        and ``inv`` (input -> original pixels).
    """
    def right_angle_points(centre, half_width):
        points = np.zeros((3, 2), np.float32)
        points[0] = centre
        points[1] = centre + np.array([0.0, -half_width])
        # rotate (centre - up) by 90 degrees about ``up``, in float32
        along = points[0] - points[1]
        points[2] = points[1] + np.array([-along[1], along[0]], np.float32)
        return points

    src = right_angle_points(np.asarray(center, np.float64), crop_width / 2)
    dst = right_angle_points(
        np.asarray(input_size, np.float64) / 2, input_size[0] / 2)
    return (_as_3x3(cv2.getAffineTransform(src, dst)),
            _as_3x3(cv2.getAffineTransform(dst, src)))


def apply_affine(points: np.ndarray, mat: np.ndarray) -> np.ndarray:
    """Apply a 3x3 affine to points.

    Args:
        points (np.ndarray): Shape (..., 2), (u, v).
        mat (np.ndarray): 3x3 affine matrix.

    Returns:
        np.ndarray: float32 points of the same shape.
    """
    points = np.asarray(points, np.float64)
    out = points @ mat[:2, :2].T + mat[:2, 2]
    return out.astype(np.float32)


def affine_intrinsics(cam2img, mat: np.ndarray):
    """The projection matrix of the warped image: ``mat @ P``.

    Args:
        cam2img (list | np.ndarray): 3x3, 3x4 or 4x4 projection matrix of
            the original image.
        mat (np.ndarray): 3x3 original -> input affine.

    Returns:
        list | np.ndarray: Same shape and container type as ``cam2img``.
    """
    proj = np.array(cam2img, dtype=np.float64)
    proj[:3] = mat @ proj[:3]
    return proj.tolist() if isinstance(cam2img, list) else proj


def warp_image(img: np.ndarray,
               mat: np.ndarray,
               input_size: Tuple[int, int],
               backend: str,
               inv: Optional[np.ndarray] = None) -> np.ndarray:
    """Warp an image with bilinear sampling; outside pixels are 0.

    Args:
        img (np.ndarray): uint8 image, shape (H, W, C).
        mat (np.ndarray): 3x3 original -> input affine.
        input_size (tuple[int, int]): Output (w, h).
        backend (str): 'pillow' (exactly the official ``Image.transform``
            with ``AFFINE`` and ``BILINEAR``) or 'cv2' (``cv2.warpAffine``
            with ``INTER_LINEAR``, half-pixel aligned to PIL; it differs from
            PIL by OpenCV's 1/32-pixel fixed-point weights and at the border,
            where OpenCV blends with black and PIL clamps).
        inv (np.ndarray, optional): 3x3 input -> original affine to sample
            with; defaults to the inverse of ``mat``.

    Returns:
        np.ndarray: Warped image, shape (input_h, input_w, C).
    """
    inv = (np.linalg.inv(mat) if inv is None else np.asarray(inv))[:2]
    if backend == 'pillow':
        out = Image.fromarray(img).transform(
            tuple(input_size),
            Image.Transform.AFFINE,
            data=tuple(inv.reshape(-1).tolist()),
            resample=Image.Resampling.BILINEAR)
        return np.array(out)  # writable copy
    # PIL maps output pixel centres (x + 0.5) and samples at (in - 0.5);
    # fold both half-pixel offsets into the matrix for OpenCV.
    inv_cv = inv.copy()
    inv_cv[:, 2] += inv[:, :2].sum(axis=1) * HALF_PIXEL - HALF_PIXEL
    return cv2.warpAffine(
        img,
        inv_cv,
        tuple(input_size),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0)


@TRANSFORMS.register_module()
class MonoDGPAffineResize(BaseTransform):
    """Map the image to the MonoDGP network input with one affine.

    With probability ``random_crop`` (train): ``crop_scale = clip(1 +
    scale * N(0, 1), 1 - scale, 1 + scale)`` and the crop centre is the
    image centre shifted per axis by ``image_size * clip(shift * N(0, 1),
    -2 shift, 2 shift)``; otherwise (and always with ``random_crop=0``, the
    test setting) the crop is the full image around its centre, i.e. a
    uniform scale ``input_w / W`` (1280/1242 on KITTI). The affine only
    uses the crop width (aspect kept) and has no rotation. Random numbers
    are drawn from numpy's global generator in the official order.

    The map and the inverse the image is sampled with are built as the
    official ``get_affine_transform`` builds them (``float32_points``).
    The image is warped bilinearly (see :func:`warp_image`); 2D boxes are
    mapped by both corners and ``centers_2d`` by the map, without
    clipping (objects are filtered later by :class:`MonoDGPCenterFilter`);
    ``depths`` are multiplied by ``crop_scale`` (official
    ``depth_scale: 'normal'``, see the NOTE). As mmdet3d's ``Resize3D``,
    ``cam2img`` becomes the projection of the image handed on (``trans_mat
    @ P``: 3D boxes drawn with it land on the warped image) and the
    original is kept as ``ori_cam2img``, which the model reads.

    NOTE: the zoom by ``1 / crop_scale`` is modelled as the original
    camera seeing the object at ``crop_scale * z``, which is what the
    geometric depth ``f * H3d / h2d`` of the model computes with the
    original fx and the box height in original-image units of the unzoomed
    transform (``GeometryErrorCoder``'s ``original_height``: ``trans_mat``
    without ``crop_scale``, or the image height in the official mapping).

    Required Keys:

    - img (np.ndarray): uint8, shape (H, W, C), original resolution.
    - gt_bboxes (np.ndarray, optional): (N, 4) xyxy, original pixels.
    - centers_2d (np.ndarray, optional): (N, 2), original pixels.
    - depths (np.ndarray, optional): (N, ).
    - cam2img (list | np.ndarray): projection of the image.

    Modified Keys:

    - img: shape (input_h, input_w, C).
    - img_shape: (input_h, input_w).
    - gt_bboxes, centers_2d: input pixels.
    - depths: times ``crop_scale``.
    - cam2img: projection of the warped image.

    Added Keys:

    - ori_cam2img: the original ``cam2img`` (kept if already set).

    - trans_mat (np.ndarray): float32 3x3, original -> input pixels.
    - crop_scale (float): 1.0 unless randomly cropped.
    - affine_aug (bool): whether the random crop/scale fired.

    Args:
        input_size (tuple[int, int]): Network input (w, h).
            Defaults to (1280, 384).
        random_crop (float): Probability of the random crop/scale.
            Defaults to 0 (set 0.5, the official value, for training).
        scale (float): Crop-scale std and half-range. Defaults to 0.05.
        shift (float): Centre-shift std as a fraction of the image size;
            the shift is clipped to twice that. Defaults to 0.05.
        backend (str): 'pillow' (official) or 'cv2'. Defaults to 'pillow'.
        float32_points (bool): Build the map and the inverse the image is
            sampled with from float32 point pairs, as the official code
            (:func:`float32_point_affine`); False: the exact float64 map
            (:func:`affine_matrix`) and its inverse. Defaults to True.
    """

    def __init__(self,
                 input_size: Tuple[int, int] = INPUT_SIZE,
                 random_crop: float = 0.0,
                 scale: float = 0.05,
                 shift: float = 0.05,
                 backend: str = 'pillow',
                 float32_points: bool = True) -> None:
        assert 0.0 <= random_crop <= 1.0, random_crop
        assert backend in BACKENDS, backend
        self.input_size = tuple(int(v) for v in input_size)
        self.random_crop = random_crop
        self.scale = scale
        self.shift = shift
        self.backend = backend
        self.float32_points = float32_points

    def _crop(self, img_size: np.ndarray) -> Tuple[np.ndarray, float, bool]:
        """Draw the crop centre and scale for an image of (w, h)."""
        center = img_size / 2
        if np.random.random() >= self.random_crop:
            return center, 1.0, False
        crop_scale = float(
            np.clip(np.random.randn() * self.scale + 1, 1 - self.scale,
                    1 + self.scale))
        for axis in range(2):
            center[axis] += img_size[axis] * np.clip(
                np.random.randn() * self.shift, -2 * self.shift,
                2 * self.shift)
        return center, crop_scale, True

    def transform(self, results: dict) -> dict:
        """Warp the image and map the annotations.

        Args:
            results (dict): Pipeline results.

        Returns:
            dict: ``results`` at the network input resolution.
        """
        img_h, img_w = results['img'].shape[:2]
        img_size = np.array([img_w, img_h], dtype=np.float64)
        center, crop_scale, random_crop = self._crop(img_size)
        if self.float32_points:
            mat, inv = float32_point_affine(center, img_w * crop_scale,
                                            self.input_size)
        else:
            mat = affine_matrix(center, img_w * crop_scale, self.input_size)
            inv = np.linalg.inv(mat)
        results['img'] = warp_image(results['img'], mat, self.input_size,
                                    self.backend, inv)
        results['img_shape'] = results['img'].shape[:2]
        if 'gt_bboxes' in results:
            boxes = np.asarray(results['gt_bboxes']).reshape(-1, 2, 2)
            results['gt_bboxes'] = apply_affine(boxes, mat).reshape(-1, 4)
        if 'centers_2d' in results:
            results['centers_2d'] = apply_affine(results['centers_2d'], mat)
        if 'depths' in results:
            results['depths'] = (results['depths'] * crop_scale).astype(
                np.float32)
        results.setdefault('ori_cam2img', copy.deepcopy(results['cam2img']))
        results['cam2img'] = affine_intrinsics(results['cam2img'], mat)
        results['trans_mat'] = mat.astype(np.float32)
        results['crop_scale'] = crop_scale
        results['affine_aug'] = random_crop
        return results

    def __repr__(self) -> str:
        """str: Return a string that describes the module."""
        return (f'{self.__class__.__name__}(input_size={self.input_size}, '
                f'random_crop={self.random_crop}, scale={self.scale}, '
                f'shift={self.shift}, backend={self.backend!r}, '
                f'float32_points={self.float32_points})')
