# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Deterministic synthetic KITTI-format demo dataset generator.

The generator renders simple but geometrically exact street scenes so that
a new user can train and evaluate a monocular 3D detector in minutes without
downloading KITTI. The output follows the KITTI object layout::

    out_dir/
        ImageSets/{train,val,trainval,test}.txt
        training/{image_2,calib,label_2}/%06d.{png,txt}
        testing/{image_2,calib}/%06d.{png,txt}

Geometry conventions (identical to KITTI and mmdet3d):

* Objects live in the rectified camera frame (x right, y down, z forward).
  ``location`` is the bottom centre of the box, ``dimensions`` are
  ``h w l`` in metres and ``rotation_y`` rotates the length axis (local +x,
  the object's front) around the camera y axis.
* Points are projected with the full 3x4 ``P2`` including its translation
  column: ``[u*d, v*d, d] = P2 @ [X, Y, Z, 1]`` (mmdet3d's
  ``points_cam2img``).
* ``bbox`` is the tight box of the 8 projected corners clipped to
  ``[0, W - 1] x [0, H - 1]``.
* ``truncated`` is ``1 - area(silhouette clipped to the image) /
  area(silhouette)``, the silhouette being the convex hull of the 8
  projected corners (exact for a box seen from outside).
* ``occluded`` comes from a per-pixel z-buffer: the visible fraction is the
  number of pixels the object wins in the z-buffer divided by the number of
  in-image pixels its silhouette covers. Levels: 0 if >= 80 % visible,
  1 if >= 50 %, 2 if >= 20 %, 3 otherwise. Fully hidden objects are still
  emitted, with ``occluded = 3`` (KITTI's "unknown"; the KITTI metric
  ignores them).
* ``alpha = rotation_y - atan2(x, z)`` wrapped to ``[-pi, pi]``.
* Objects closer than :data:`MIN_DEPTH`, with a corner closer than
  :data:`MIN_CORNER_DEPTH`, or whose clipped 2D box is narrower or lower
  than :data:`MIN_VISIBLE_PX` are neither drawn nor emitted.
* Geometry is rounded to the 2 decimals written in ``label_2`` *before*
  rendering, so the labels are exactly consistent with the pixels.

Each frame uses its own RNG seeded from ``(seed, frame_index, stream)``,
so the output does not depend on the number of worker processes.
"""
from __future__ import annotations

import math
import multiprocessing
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from projects.MonoDGP.monodgp.angles import wrap_angle
from projects.MonoDGP.monodgp.kitti_io import CALIB_KEYS, format_calib

__all__ = [
    'IMAGE_WIDTH', 'IMAGE_HEIGHT', 'CAMERA_HEIGHT', 'CLASS_NAMES',
    'SyntheticObject', 'KittiLabel', 'default_calib', 'box_corners',
    'project_points', 'compute_alpha', 'occlusion_level', 'quantize_object',
    'sample_objects', 'render_background', 'render_frame', 'frame_rng',
    'generate_frame', 'write_frame', 'create_synthetic_kitti'
]

# --------------------------------------------------------------- image/camera
IMAGE_WIDTH = 1242
IMAGE_HEIGHT = 375
CAMERA_HEIGHT = 1.65
GROUND_HEIGHT_NOISE_SD = 0.03

# Typical KITTI calibration (recording day 2011_09_26); only P2 is used to
# render, the other matrices make the calib files complete and consistent.
_KITTI_FOCAL = 721.5377
_KITTI_CX = 609.5593
_KITTI_CY = 172.854
_KITTI_CALIB_VALUES = {
    'P0': [[_KITTI_FOCAL, 0, _KITTI_CX, 0], [0, _KITTI_FOCAL, _KITTI_CY, 0],
           [0, 0, 1, 0]],
    'P1': [[_KITTI_FOCAL, 0, _KITTI_CX, -387.5744],
           [0, _KITTI_FOCAL, _KITTI_CY, 0], [0, 0, 1, 0]],
    'P2': [[_KITTI_FOCAL, 0, _KITTI_CX, 44.85728],
           [0, _KITTI_FOCAL, _KITTI_CY, 0.2163791], [0, 0, 1, 0.002745884]],
    'P3': [[_KITTI_FOCAL, 0, _KITTI_CX, -339.5242],
           [0, _KITTI_FOCAL, _KITTI_CY, 2.199936], [0, 0, 1, 0.002729905]],
    'R0_rect': [[0.9999239, 0.00983776, -0.007445048],
                [-0.009869795, 0.9999421, -0.004278459],
                [0.007402527, 0.004351614, 0.9999631]],
    'Tr_velo_to_cam': [[0.007533745, -0.9999714, -0.000616602, -0.004069766],
                       [0.01480249, 0.0007280733, -0.9998902, -0.07631618],
                       [0.9998621, 0.00752379, 0.01480755, -0.2717806]],
    'Tr_imu_to_velo': [[0.9999976, 0.0007553071, -0.002035826, -0.8086759],
                       [-0.0007854027, 0.9998898, -0.01482298, 0.3195559],
                       [0.002024406, 0.01482454, 0.9998881, -0.7997231]],
}

# ------------------------------------------------------------------- classes
#: Share of each class among the rendered objects (drawn in this order).
CLASS_PROBS = {'Car': 0.75, 'Pedestrian': 0.15, 'Cyclist': 0.10}
CLASS_NAMES = tuple(CLASS_PROBS)
CLASS_MEAN_HWL = {
    'Car': (1.53, 1.63, 3.88),
    'Pedestrian': (1.76, 0.66, 0.84),
    'Cyclist': (1.74, 0.60, 1.76),
}
CLASS_SD_HWL = {
    'Car': (0.10, 0.10, 0.40),
    'Pedestrian': (0.10, 0.08, 0.15),
    'Cyclist': (0.08, 0.08, 0.15),
}
MIN_DIMENSION = 0.3

# ----------------------------------------------------------------- placement
MIN_OBJECTS = 3
MAX_OBJECTS = 10
DEPTH_RANGE = (5.0, 60.0)
DEPTH_BETA = (1.6, 2.6)  # skews depth towards 10-30 m like KITTI
CENTRE_U_RANGE = (-0.1, 1.1)  # projected centre column, fraction of width
# mmdet3d's KittiMetric drops predictions whose centre is more than 40 m
# to the side (its pcd_limit_range); objects stay inside that
MAX_LATERAL_M = 39.5
BEV_CLEARANCE = 0.3  # metres between footprint circles
# Most KITTI cars and cyclists drive along the road (yaw near +-pi/2); this
# share of them does so here (yaw sd below), the rest and all pedestrians
# face any direction.
ALONG_ROAD_PROB = 0.75
ALONG_ROAD_YAW_SD = 0.15
MAX_PLACEMENT_TRIES = 200
MIN_DEPTH = 2.0
MIN_CORNER_DEPTH = 0.5
# narrower visible boxes are not drawn: their 2D box depends on the clip
# convention (KITTI labels end at W - 1, mmdet3d's KittiMetric clips at W)
MIN_VISIBLE_PX = 3.0

# -------------------------------------------------------------------- labels
LABEL_DECIMALS = 2
OCCLUSION_THRESHOLDS = (0.8, 0.5, 0.2)  # visible fraction for levels 0, 1, 2
OCCLUSION_UNKNOWN = 3

# ----------------------------------------------------------------- rendering
SUBPIXEL_BITS = 4
SUBPIXEL_SCALE = 1 << SUBPIXEL_BITS
_LIGHT = np.array([-0.4, -1.0, -0.5])  # towards the light, y is down
LIGHT_DIRECTION = _LIGHT / np.linalg.norm(_LIGHT)
AMBIENT = 0.45
DIFFUSE = 0.55
FOG_DISTANCE = 150.0
HAZE_BGR = (205.0, 195.0, 185.0)
SKY_TOP_BGR = (190.0, 130.0, 70.0)
SKY_NOISE_AMPLITUDE = 12.0
SKY_NOISE_GRID = (6, 24)
TEXTURE_SIZE = 256
TEXEL_METRES = 0.05
TEXTURE_OCTAVE_DECAY = 1.3
GROUND_NOISE_AMPLITUDE = 22.0
ASPHALT_GREY_RANGE = (70.0, 110.0)
TERRAIN_BGR = (60.0, 100.0, 95.0)
LANE_WIDTH = 3.6
LANES_PER_SIDE = 2
LANE_LINE_HALF_WIDTH = 0.08
LANE_LINE_BGR = (225.0, 225.0, 225.0)
DASH_PERIOD = 9.0
DASH_LENGTH = 3.0
NUM_BUILDINGS_RANGE = (8, 20)
BUILDING_DEPTH_RANGE = (90.0, 200.0)
BUILDING_WIDTH_RANGE = (5.0, 30.0)
BUILDING_HEIGHT_RANGE = (4.0, 25.0)
BUILDING_LATERAL_RANGE = 150.0
IMAGE_BLUR_SIGMA = 0.7
IMAGE_NOISE_SD = 2.0
COLOR_JITTER = 15.0
CAR_PALETTE_BGR = ((225, 225, 225), (180, 180, 175), (110, 110, 110),
                   (35, 35, 35), (40, 40, 170), (150, 70, 30), (50, 90, 40),
                   (150, 180, 200))
SKIN_BGR = ((150, 180, 225), (110, 140, 190), (60, 90, 140))
GLASS_BGR = (45.0, 40.0, 35.0)
TAIL_LIGHT_BGR = (30.0, 30.0, 190.0)
FRONT_LIGHTEN = 0.35  # front faces are blended towards white

# Box corners in KITTI order; faces as corner indices with local normals.
# Vertical faces list (bottom a, bottom b, top b, top a).
_LOCAL_CORNERS = np.array([[0.5, 0, 0.5], [0.5, 0, -0.5], [-0.5, 0, -0.5],
                           [-0.5, 0, 0.5], [0.5, -1, 0.5], [0.5, -1, -0.5],
                           [-0.5, -1, -0.5], [-0.5, -1, 0.5]])
_FACES = {
    'front': ((0, 1, 5, 4), (1.0, 0.0, 0.0)),
    'back': ((2, 3, 7, 6), (-1.0, 0.0, 0.0)),
    'left': ((3, 0, 4, 7), (0.0, 0.0, 1.0)),
    'right': ((1, 2, 6, 5), (0.0, 0.0, -1.0)),
    'top': ((4, 5, 6, 7), (0.0, -1.0, 0.0)),
    'bottom': ((0, 3, 2, 1), (0.0, 1.0, 0.0)),
}
_SIDES = ('left', 'right')
_VERTICAL = ('front', 'back', 'left', 'right')
# Decorative bands: (faces, (s0, s1) along the face, (t0, t1) up, colour key)
_CLASS_BANDS = {
    'Car': ((_SIDES, (0.18, 0.82), (0.55, 0.88), 'glass'),
            (('front', ), (0.08, 0.92), (0.55, 0.88), 'glass'),
            (('back', ), (0.05, 0.95), (0.45, 0.55), 'tail')),
    'Pedestrian': ((_VERTICAL, (0.0, 1.0), (0.0, 0.45), 'accent'),
                   (_VERTICAL, (0.15, 0.85), (0.86, 1.0), 'skin')),
    'Cyclist': ((_VERTICAL, (0.0, 1.0), (0.0, 0.40), 'accent'),
                (_VERTICAL, (0.2, 0.8), (0.88, 1.0), 'skin')),
}

TRAIN_STREAM = 0
TEST_STREAM = 1
SPLIT_TRAINING = 'training'
SPLIT_TESTING = 'testing'
DEFAULT_NUM_TEST = 10
POOL_CHUNKSIZE = 4

BGR = Tuple[float, float, float]


@dataclass(frozen=True)
class SyntheticObject:
    """One box-shaped object in the rectified camera frame.

    Attributes:
        name: KITTI class name, e.g. ``'Car'``.
        h: Height in metres.
        w: Width in metres.
        l: Length in metres (along the object's front direction).
        x: Bottom-centre x (right) in metres.
        y: Bottom-centre y (down) in metres.
        z: Bottom-centre z (forward) in metres.
        ry: Rotation around the camera y axis in radians.
        color: Base BGR colour.
        accent: Secondary BGR colour (clothes, bike).
        skin: BGR colour of the head band (pedestrians, cyclists).
    """

    name: str
    h: float
    w: float
    l: float  # noqa: E741
    x: float
    y: float
    z: float
    ry: float
    color: BGR = (128.0, 128.0, 128.0)
    accent: BGR = (40.0, 40.0, 40.0)
    skin: BGR = SKIN_BGR[0]


@dataclass(frozen=True)
class KittiLabel:
    """One ``label_2`` line.

    Attributes:
        name: Class name.
        truncated: Fraction of the silhouette outside the image (0..1).
        occluded: Occlusion level 0..3.
        alpha: Observation angle in radians, in ``(-pi, pi]``.
        bbox: Clipped 2D box ``(x1, y1, x2, y2)`` in pixels.
        dimensions: ``(h, w, l)`` in metres.
        location: Bottom centre ``(x, y, z)`` in the camera frame.
        rotation_y: Yaw around the camera y axis in radians.
        visible_fraction: z-buffer visible fraction (not written).
    """

    name: str
    truncated: float
    occluded: int
    alpha: float
    bbox: Tuple[float, float, float, float]
    dimensions: Tuple[float, float, float]
    location: Tuple[float, float, float]
    rotation_y: float
    visible_fraction: float = 1.0

    def to_line(self) -> str:
        """Formats the label as one KITTI text line (no newline).

        Returns:
            str: The 15 space-separated KITTI fields.
        """
        numbers = (*self.bbox, *self.dimensions, *self.location,
                   self.rotation_y)
        fmt = '%.{}f'.format(LABEL_DECIMALS)
        fields = [
            self.name, fmt % self.truncated,
            '%d' % self.occluded, fmt % self.alpha
        ] + [fmt % value for value in numbers]
        return ' '.join(fields)


@dataclass
class _Canvas:
    """Mutable render targets shared by all objects of a frame."""

    image: np.ndarray  # float32 (H, W, 3) BGR
    inv_depth: np.ndarray  # float64 (H, W), 0 = infinitely far
    ids: np.ndarray  # int32 (H, W), -1 = background


# --------------------------------------------------------------- calibration
def default_calib() -> Dict[str, np.ndarray]:
    """Returns the KITTI-like calibration used for every synthetic frame.

    Returns:
        dict: ``kitti_io.CALIB_KEYS`` -> float64 arrays (3x4, R0_rect
        3x3).
    """
    return {
        key: np.array(_KITTI_CALIB_VALUES[key], dtype=np.float64)
        for key in CALIB_KEYS
    }


# ------------------------------------------------------------------ geometry
def _rotation_y(ry: float) -> np.ndarray:
    """Rotation matrix around the camera y axis (KITTI convention)."""
    c, s = math.cos(ry), math.sin(ry)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def box_corners(obj: SyntheticObject) -> np.ndarray:
    """Computes the 8 box corners in the camera frame (KITTI order).

    Corners 0-3 are on the ground (y = obj.y), 4-7 on top; 0, 1, 4, 5
    belong to the front face (local +x).

    Args:
        obj: The object.

    Returns:
        np.ndarray: Corners of shape (8, 3).
    """
    local = _LOCAL_CORNERS * np.array([obj.l, obj.h, obj.w])
    return local @ _rotation_y(obj.ry).T + np.array([obj.x, obj.y, obj.z])


def project_points(points: np.ndarray,
                   proj: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Projects camera-frame points with a 3x4 matrix (mmdet3d convention).

    Args:
        points: Array of shape (N, 3).
        proj: Projection matrix of shape (3, 4), e.g. ``P2``.

    Returns:
        tuple: ``uv`` of shape (N, 2) and projective depth of shape (N,).
    """
    hom = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    image = hom @ np.asarray(proj, dtype=np.float64)[:3, :4].T
    return image[:, :2] / image[:, 2:3], image[:, 2]


def _camera_centre(proj: np.ndarray) -> np.ndarray:
    """Optical centre of a 3x4 projection matrix in the camera frame."""
    return -np.linalg.solve(proj[:, :3], proj[:, 3])


def _inverse_depth_plane(normal: np.ndarray, point: np.ndarray,
                         proj: np.ndarray) -> np.ndarray:
    """Coefficients ``(a, b, c)`` with ``1 / d = a * u + b * v + c``.

    ``d`` is the projective depth of the plane through ``point`` with
    ``normal`` seen at pixel ``(u, v)``.
    """
    k_inv = np.linalg.inv(proj[:, :3])
    denominator = normal @ point + normal @ (k_inv @ proj[:, 3])
    return (k_inv.T @ normal) / denominator


def compute_alpha(ry: float, x: float, z: float) -> float:
    """KITTI observation angle ``alpha = ry - atan2(x, z)``.

    Args:
        ry: Rotation around the camera y axis.
        x: Object x in the camera frame.
        z: Object z in the camera frame.

    Returns:
        float: Alpha wrapped to ``(-pi, pi]``.
    """
    return wrap_angle(ry - math.atan2(x, z))


def occlusion_level(visible_fraction: float) -> int:
    """Maps a visible fraction to the KITTI occlusion level.

    Args:
        visible_fraction: Fraction in [0, 1] of the in-image silhouette
            that is not hidden by nearer objects.

    Returns:
        int: 0 (>= 80 %), 1 (>= 50 %), 2 (>= 20 %) or 3 (less).
    """
    for level, threshold in enumerate(OCCLUSION_THRESHOLDS):
        if visible_fraction >= threshold:
            return level
    return OCCLUSION_UNKNOWN


def _image_rect() -> Tuple[float, float, float, float]:
    """Clipping rectangle ``(x_min, y_min, x_max, y_max)`` for boxes."""
    return 0.0, 0.0, float(IMAGE_WIDTH - 1), float(IMAGE_HEIGHT - 1)


def _clip_half_plane(poly: np.ndarray, axis: int, bound: float,
                     keep_greater: bool) -> np.ndarray:
    """One Sutherland-Hodgman step against ``coord[axis] >= / <= bound``."""
    sign = 1.0 if keep_greater else -1.0
    inside = sign * (poly[:, axis] - bound) >= 0
    out = []
    for i in range(len(poly)):
        j = (i + 1) % len(poly)
        if inside[i]:
            out.append(poly[i])
        if inside[i] != inside[j]:
            t = (bound - poly[i, axis]) / (poly[j, axis] - poly[i, axis])
            out.append(poly[i] + t * (poly[j] - poly[i]))
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def _clip_to_image(poly: np.ndarray) -> np.ndarray:
    """Clips a convex polygon (N, 2) to the image rectangle."""
    x_min, y_min, x_max, y_max = _image_rect()
    for axis, bound, keep_greater in ((0, x_min, True), (0, x_max, False),
                                      (1, y_min, True), (1, y_max, False)):
        if len(poly) == 0:
            break
        poly = _clip_half_plane(poly, axis, bound, keep_greater)
    return poly


def _polygon_area(poly: np.ndarray) -> float:
    """Shoelace area of a polygon (N, 2)."""
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    cross = np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))
    return 0.5 * abs(float(cross))


def _silhouette(uv: np.ndarray) -> np.ndarray:
    """Convex hull (M, 2) of projected corners."""
    hull = cv2.convexHull(uv.astype(np.float32))
    return hull.reshape(-1, 2).astype(np.float64)


def _truncation(uv: np.ndarray) -> float:
    """Fraction of the silhouette area outside the image; 1 if all out."""
    hull = _silhouette(uv)
    full = _polygon_area(hull)
    if full <= 0.0:
        return 1.0
    return max(0.0, 1.0 - _polygon_area(_clip_to_image(hull)) / full)


def _clipped_bbox(uv: np.ndarray) -> Tuple[float, float, float, float]:
    """Tight box of projected corners clipped to the image rectangle."""
    x_min, y_min, x_max, y_max = _image_rect()
    lo = uv.min(axis=0)
    hi = uv.max(axis=0)
    return (float(np.clip(lo[0], x_min, x_max)),
            float(np.clip(lo[1], y_min, y_max)),
            float(np.clip(hi[0], x_min, x_max)),
            float(np.clip(hi[1], y_min, y_max)))


def quantize_object(obj: SyntheticObject) -> SyntheticObject:
    """Rounds the geometry to the precision written in ``label_2``.

    Args:
        obj: The object.

    Returns:
        SyntheticObject: Copy with h, w, l, x, y, z, ry rounded.
    """
    keys = ('h', 'w', 'l', 'x', 'y', 'z', 'ry')
    return replace(
        obj, **{k: round(float(getattr(obj, k)), LABEL_DECIMALS)
                for k in keys})


def _is_renderable(obj: SyntheticObject, proj: np.ndarray) -> bool:
    """Depth limits and 'at least :data:`MIN_VISIBLE_PX` inside the
    image' test."""
    if obj.z < MIN_DEPTH:
        return False
    uv, depth = project_points(box_corners(obj), proj)
    if depth.min() < MIN_CORNER_DEPTH:
        return False
    x1, y1, x2, y2 = _clipped_bbox(uv)
    if min(x2 - x1, y2 - y1) < MIN_VISIBLE_PX:
        return False
    return _truncation(uv) < 1.0


# ------------------------------------------------------------------ sampling
def _sample_dimensions(rng: np.random.Generator, name: str) -> np.ndarray:
    """Samples ``(h, w, l)`` from the class's normal distribution."""
    mean = np.array(CLASS_MEAN_HWL[name])
    dims = mean + rng.normal(size=3) * np.array(CLASS_SD_HWL[name])
    return np.maximum(dims, MIN_DIMENSION)


def _sample_colours(rng: np.random.Generator,
                    name: str) -> Tuple[BGR, BGR, BGR]:
    """Samples base, accent and skin colours for one object."""
    if name == 'Car':
        base = np.array(CAR_PALETTE_BGR[rng.integers(len(CAR_PALETTE_BGR))])
        base = base + rng.uniform(-COLOR_JITTER, COLOR_JITTER, size=3)
    else:
        base = rng.uniform(30.0, 220.0, size=3)
    accent = rng.uniform(20.0, 90.0, size=3)
    skin = np.array(SKIN_BGR[rng.integers(len(SKIN_BGR))], dtype=np.float64)
    return (tuple(np.clip(base, 0, 255).tolist()), tuple(accent.tolist()),
            tuple(skin.tolist()))


def _sample_placement(rng: np.random.Generator,
                      proj: np.ndarray) -> Tuple[float, float, float]:
    """Samples a bottom centre inside the (slightly widened) frustum."""
    near, far = DEPTH_RANGE
    z = near + (far - near) * rng.beta(*DEPTH_BETA)
    u = IMAGE_WIDTH * rng.uniform(*CENTRE_U_RANGE)
    x = float(np.clip((u - proj[0, 2]) * z / proj[0, 0], -MAX_LATERAL_M,
                      MAX_LATERAL_M))
    y = CAMERA_HEIGHT + rng.normal() * GROUND_HEIGHT_NOISE_SD
    return x, y, z


def _footprint_radius(obj: SyntheticObject) -> float:
    """Radius of the circle enclosing the object's ground footprint."""
    return 0.5 * math.hypot(obj.l, obj.w) + 0.5 * BEV_CLEARANCE


def _collides(obj: SyntheticObject, others: Sequence[SyntheticObject]) -> bool:
    """Whether ``obj``'s footprint circle intersects any of ``others``."""
    for other in others:
        distance = math.hypot(obj.x - other.x, obj.z - other.z)
        if distance < _footprint_radius(obj) + _footprint_radius(other):
            return True
    return False


def _sample_yaw(rng: np.random.Generator, name: str) -> float:
    """Samples ``rotation_y``: along the road (either way) with
    probability :data:`ALONG_ROAD_PROB` for vehicles, else uniform."""
    if name != 'Pedestrian' and rng.uniform() < ALONG_ROAD_PROB:
        direction = math.pi / 2 if rng.uniform() < 0.5 else -math.pi / 2
        return wrap_angle(direction + rng.normal() * ALONG_ROAD_YAW_SD)
    return wrap_angle(rng.uniform(-math.pi, math.pi))


def _sample_object(rng: np.random.Generator,
                   proj: np.ndarray) -> SyntheticObject:
    """Samples one random (quantized) object."""
    name = CLASS_NAMES[rng.choice(len(CLASS_NAMES),
                                  p=tuple(CLASS_PROBS.values()))]
    h, w, l = _sample_dimensions(rng, name)  # noqa: E741
    x, y, z = _sample_placement(rng, proj)
    ry = _sample_yaw(rng, name)
    color, accent, skin = _sample_colours(rng, name)
    return quantize_object(
        SyntheticObject(name, h, w, l, x, y, z, ry, color, accent, skin))


def sample_objects(rng: np.random.Generator,
                   calib: Dict[str, np.ndarray],
                   num_objects: Optional[int] = None) -> List[SyntheticObject]:
    """Samples a random scene of non-overlapping, at least partly visible
    objects standing on the ground plane.

    Args:
        rng: Random generator (consumed deterministically).
        calib: Calibration; ``P2`` defines the frustum.
        num_objects: Number of objects; random in
            ``[MIN_OBJECTS, MAX_OBJECTS]`` when None. Fewer may be returned
            if placement fails :data:`MAX_PLACEMENT_TRIES` times.

    Returns:
        list[SyntheticObject]: Quantized objects, all renderable.
    """
    proj = np.asarray(calib['P2'], dtype=np.float64)
    if num_objects is None:
        num_objects = int(rng.integers(MIN_OBJECTS, MAX_OBJECTS + 1))
    objects: List[SyntheticObject] = []
    for _ in range(MAX_PLACEMENT_TRIES):
        if len(objects) >= num_objects:
            break
        candidate = _sample_object(rng, proj)
        if _is_renderable(candidate, proj) and not _collides(
                candidate, objects):
            objects.append(candidate)
    return objects


# ---------------------------------------------------------------- background
def _fog(colour: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Blends colours towards the haze colour with distance."""
    depth = np.asarray(depth, dtype=np.float32)
    weight = (1.0 - np.exp(depth * np.float32(-1.0 / FOG_DISTANCE)))[..., None]
    return colour + (np.float32(HAZE_BGR) - colour) * weight


def _periodic_noise(rng: np.random.Generator, size: int) -> np.ndarray:
    """Tileable 1/f noise of shape (size, size), zero mean, unit std."""
    white = rng.normal(size=(size, size))
    freq = np.fft.fftfreq(size)
    radius = np.hypot(freq[:, None], freq[None, :])
    radius[0, 0] = 1.0
    spectrum = np.fft.fft2(white) / radius**TEXTURE_OCTAVE_DECAY
    spectrum[0, 0] = 0.0
    noise = np.real(np.fft.ifft2(spectrum))
    return (noise / (noise.std() + 1e-12)).astype(np.float32)


@dataclass(frozen=True)
class _GroundGeometry:
    """Per-pixel ground-plane geometry for rows ``first_row..H-1``.

    It only depends on ``P2`` and is cached per process.
    """

    first_row: int
    mask: np.ndarray  # (rows, W, 1) bool, pixel ray hits the ground
    x: np.ndarray  # (rows, W) float32 ground X in metres
    z: np.ndarray  # (rows, W) float32 ground Z in metres
    pixels_per_metre: np.ndarray  # (rows, W) float32 lateral resolution
    noise_fade: np.ndarray  # (rows, W) float32 texture contrast vs depth
    fog_weight: np.ndarray  # (rows, W, 1) float32 haze blend weight


_GROUND_CACHE: Dict[bytes, _GroundGeometry] = {}


def _compute_ground_geometry(proj: np.ndarray) -> _GroundGeometry:
    """Intersects every pixel ray with the ground plane y = CAMERA_HEIGHT."""
    coef = _inverse_depth_plane(
        np.array([0.0, -1.0, 0.0]), np.array([0.0, CAMERA_HEIGHT, 0.0]), proj)
    u = np.arange(IMAGE_WIDTH, dtype=np.float64)[None, :]
    v = np.arange(IMAGE_HEIGHT, dtype=np.float64)[:, None]
    inv_depth = coef[0] * u + coef[1] * v + coef[2]
    rows = np.flatnonzero((inv_depth > 0).any(axis=1))
    first_row = int(rows[0]) if len(rows) else IMAGE_HEIGHT
    inv_depth = inv_depth[first_row:]
    mask = inv_depth > 0
    depth = np.where(mask, 1.0 / np.maximum(inv_depth, 1e-9), 0.0)
    u, v = np.broadcast_to(u, depth.shape), v[first_row:] + 0 * depth
    pix = np.stack([u * depth, v * depth, depth], axis=-1) - proj[:, 3]
    points = (pix @ np.linalg.inv(proj[:, :3]).T).astype(np.float32)
    return _GroundGeometry(
        first_row=first_row,
        mask=mask[..., None],
        x=points[..., 0],
        z=points[..., 2],
        pixels_per_metre=(proj[0, 0] / np.maximum(depth, 1e-3)).astype(
            np.float32),
        noise_fade=np.exp(-depth / (0.3 * FOG_DISTANCE)).astype(np.float32),
        fog_weight=(1.0 - np.exp(-depth / FOG_DISTANCE)).astype(
            np.float32)[..., None])


def _ground_geometry(proj: np.ndarray) -> _GroundGeometry:
    """Cached :func:`_compute_ground_geometry` keyed by the matrix bytes."""
    key = np.ascontiguousarray(proj, dtype=np.float64).tobytes()
    if key not in _GROUND_CACHE:
        _GROUND_CACHE[key] = _compute_ground_geometry(proj)
    return _GROUND_CACHE[key]


def _render_sky(rng: np.random.Generator, horizon: int) -> np.ndarray:
    """Vertical gradient (top colour -> haze at the horizon) plus clouds."""
    rows = np.arange(IMAGE_HEIGHT, dtype=np.float32)[:, None, None]
    weight = np.clip(rows / np.float32(max(horizon, 1)), 0.0, 1.0)
    top, haze = np.float32(SKY_TOP_BGR), np.float32(HAZE_BGR)
    clouds = rng.normal(size=SKY_NOISE_GRID).astype(np.float32)
    clouds = cv2.resize(clouds, (IMAGE_WIDTH, IMAGE_HEIGHT),
                        interpolation=cv2.INTER_CUBIC)[..., None]
    return (top + (haze - top) * weight + np.float32(SKY_NOISE_AMPLITUDE) *
            clouds * (1.0 - weight))


def _texture_lookup(texture: np.ndarray, x: np.ndarray,
                    z: np.ndarray) -> np.ndarray:
    """Samples a tileable texture at ground coordinates (metres)."""
    size = texture.shape[0]
    map_x = np.mod(x * np.float32(1.0 / TEXEL_METRES), size)
    map_y = np.mod(z * np.float32(1.0 / TEXEL_METRES), size)
    return cv2.remap(texture, map_x, map_y, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_WRAP)


def _lane_coverage(rng: np.random.Generator, ground: _GroundGeometry,
                   road_centre: float) -> np.ndarray:
    """Anti-aliased lane-marking coverage in [0, 1] per pixel."""
    phase = rng.uniform(0.0, DASH_PERIOD)
    dashes = np.mod(ground.z + np.float32(phase), DASH_PERIOD) < DASH_LENGTH
    coverage = np.zeros_like(ground.x)
    for k in range(-LANES_PER_SIDE, LANES_PER_SIDE + 1):
        centre = np.float32(road_centre + k * LANE_WIDTH)
        offset = np.abs(ground.x - centre)
        line = np.clip((np.float32(LANE_LINE_HALF_WIDTH) - offset) *
                       ground.pixels_per_metre + np.float32(0.5), 0.0, 1.0)
        if abs(k) != LANES_PER_SIDE:
            line = line * dashes
        coverage = np.maximum(coverage, line)
    return coverage


def _render_ground(rng: np.random.Generator, ground: _GroundGeometry,
                   image: np.ndarray) -> None:
    """Paints asphalt, lane markings and terrain onto ``image`` in place."""
    road_centre = rng.uniform(-0.5, 0.5) * LANE_WIDTH
    asphalt = np.float32(rng.uniform(*ASPHALT_GREY_RANGE))
    noise = _texture_lookup(
        _periodic_noise(rng, TEXTURE_SIZE), ground.x, ground.z)
    grey = asphalt + np.float32(GROUND_NOISE_AMPLITUDE) * noise * (
        ground.noise_fade)
    off_road = np.abs(ground.x - np.float32(road_centre)) > (
        LANES_PER_SIDE * LANE_WIDTH + 0.5)
    colour = grey[..., None] + off_road[..., None] * (
        np.float32(TERRAIN_BGR) - asphalt)
    lanes = _lane_coverage(rng, ground, road_centre)[..., None]
    colour += (np.float32(LANE_LINE_BGR) - colour) * lanes
    colour += (np.float32(HAZE_BGR) - colour) * ground.fog_weight
    np.copyto(image[ground.first_row:], colour, where=ground.mask)


def _draw_buildings(rng: np.random.Generator, image: np.ndarray,
                    proj: np.ndarray) -> None:
    """Draws a far skyline of fogged rectangles (back to front)."""
    count = int(rng.integers(NUM_BUILDINGS_RANGE[0],
                             NUM_BUILDINGS_RANGE[1] + 1))
    depths = np.sort(rng.uniform(*BUILDING_DEPTH_RANGE, size=count))[::-1]
    for depth in depths:
        x = rng.uniform(-BUILDING_LATERAL_RANGE, BUILDING_LATERAL_RANGE)
        half_width = 0.5 * rng.uniform(*BUILDING_WIDTH_RANGE)
        height = rng.uniform(*BUILDING_HEIGHT_RANGE)
        corners = np.array([[x - half_width, CAMERA_HEIGHT - height, depth],
                            [x + half_width, CAMERA_HEIGHT, depth]])
        uv, _ = project_points(corners, proj)
        colour = _fog(np.float32(rng.uniform(60.0, 170.0, size=3)), depth)
        cv2.rectangle(image, tuple(int(c) for c in np.round(uv[0])),
                      tuple(int(c) for c in np.round(uv[1])),
                      tuple(float(c) for c in colour), thickness=-1)


def render_background(rng: np.random.Generator,
                      calib: Dict[str, np.ndarray]) -> np.ndarray:
    """Renders sky, distant skyline and textured ground.

    The horizon follows from ``P2``: it is the first image row whose rays
    hit the ground plane ``y = CAMERA_HEIGHT`` in front of the camera.

    Args:
        rng: Random generator.
        calib: Calibration with ``P2``.

    Returns:
        np.ndarray: float32 BGR image of shape (H, W, 3), values 0..255.
    """
    proj = np.asarray(calib['P2'], dtype=np.float64)
    ground = _ground_geometry(proj)
    image = _render_sky(rng, ground.first_row)
    _render_ground(rng, ground, image)
    _draw_buildings(rng, image, proj)
    return image


# ------------------------------------------------------------------- objects
def _pixel_rect(uv: np.ndarray) -> Optional[Tuple[int, int, int, int]]:
    """Integer pixel rectangle ``(x0, y0, x1, y1)`` covering ``uv``."""
    x0 = max(int(math.floor(uv[:, 0].min())), 0)
    y0 = max(int(math.floor(uv[:, 1].min())), 0)
    x1 = min(int(math.ceil(uv[:, 0].max())), IMAGE_WIDTH - 1)
    y1 = min(int(math.ceil(uv[:, 1].max())), IMAGE_HEIGHT - 1)
    if x0 > x1 or y0 > y1:
        return None
    return x0, y0, x1, y1


def _raster_polygon(uv: np.ndarray, rect: Tuple[int, int, int,
                                                int]) -> np.ndarray:
    """Boolean mask of a convex polygon inside ``rect`` (sub-pixel exact)."""
    x0, y0, x1, y1 = rect
    mask = np.zeros((y1 - y0 + 1, x1 - x0 + 1), dtype=np.uint8)
    points = np.round((uv - np.array([x0, y0])) * SUBPIXEL_SCALE)
    cv2.fillConvexPoly(mask, points.astype(np.int32), 1, cv2.LINE_8,
                       SUBPIXEL_BITS)
    return mask.astype(bool)


def _face_shade(normal: np.ndarray) -> float:
    """Lambertian shade factor of a face with world ``normal``."""
    return AMBIENT + DIFFUSE * max(0.0, float(normal @ LIGHT_DIRECTION))


def _face_colour(obj: SyntheticObject, face: str) -> np.ndarray:
    """Unshaded base colour of a face; fronts are lightened."""
    colour = np.array(obj.color, dtype=np.float32)
    if face == 'front':
        colour = colour * (1.0 - FRONT_LIGHTEN) + 255.0 * FRONT_LIGHTEN
    return colour


def _band_colour(obj: SyntheticObject, key: str) -> np.ndarray:
    """Colour of a decorative band."""
    colours = {'glass': GLASS_BGR, 'tail': TAIL_LIGHT_BGR,
               'accent': obj.accent, 'skin': obj.skin}
    return np.array(colours[key], dtype=np.float32)


def _band_corners(face_corners: np.ndarray, s_range: Tuple[float, float],
                  t_range: Tuple[float, float]) -> np.ndarray:
    """3D corners of a sub-rectangle of a vertical face (bilinear)."""
    bottom_a, bottom_b, top_b, top_a = face_corners
    points = []
    for s, t in ((s_range[0], t_range[0]), (s_range[1], t_range[0]),
                 (s_range[1], t_range[1]), (s_range[0], t_range[1])):
        bottom = bottom_a + s * (bottom_b - bottom_a)
        top = top_a + s * (top_b - top_a)
        points.append(bottom + t * (top - bottom))
    return np.array(points)


def _paint_bands(canvas_patch: np.ndarray, won: np.ndarray,
                 obj: SyntheticObject, face: str, face_corners: np.ndarray,
                 proj: np.ndarray, rect: Tuple[int, int, int, int],
                 shade: float, depth: float) -> None:
    """Paints the class's decorative bands onto pixels the face won."""
    for faces, s_range, t_range, key in _CLASS_BANDS.get(obj.name, ()):
        if face not in faces:
            continue
        band_uv, _ = project_points(
            _band_corners(face_corners, s_range, t_range), proj)
        band = _raster_polygon(band_uv, rect) & won
        canvas_patch[band] = _fog(_band_colour(obj, key) * shade, depth)


def _draw_face(canvas: _Canvas, obj_id: int, obj: SyntheticObject, face: str,
               corners: np.ndarray, proj: np.ndarray,
               rect: Tuple[int, int, int, int]) -> np.ndarray:
    """z-buffers one face; returns its coverage mask inside ``rect``."""
    indices, local_normal = _FACES[face]
    face_corners = corners[list(indices)]
    normal = _rotation_y(obj.ry) @ np.array(local_normal)
    uv, _ = project_points(face_corners, proj)
    mask = _raster_polygon(uv, rect)
    x0, y0, x1, y1 = rect
    coef = _inverse_depth_plane(normal, face_corners[0], proj)
    u = np.arange(x0, x1 + 1, dtype=np.float64)[None, :]
    v = np.arange(y0, y1 + 1, dtype=np.float64)[:, None]
    inv_depth = coef[0] * u + coef[1] * v + coef[2]
    window = (slice(y0, y1 + 1), slice(x0, x1 + 1))
    won = mask & (inv_depth > canvas.inv_depth[window])
    canvas.inv_depth[window][won] = inv_depth[won]
    canvas.ids[window][won] = obj_id
    shade = _face_shade(normal)
    depth = float(face_corners[:, 2].mean())
    canvas.image[window][won] = _fog(_face_colour(obj, face) * shade, depth)
    if face in _VERTICAL:
        _paint_bands(canvas.image[window], won, obj, face, face_corners, proj,
                     rect, shade, depth)
    return mask


def _visible_faces(obj: SyntheticObject, corners: np.ndarray,
                   centre: np.ndarray) -> List[str]:
    """Back-face culling: faces whose outward normal points to the camera."""
    rotation = _rotation_y(obj.ry)
    faces = []
    for face, (indices, local_normal) in _FACES.items():
        normal = rotation @ np.array(local_normal)
        face_centre = corners[list(indices)].mean(axis=0)
        if normal @ (centre - face_centre) > 0:
            faces.append(face)
    return faces


def _draw_object(canvas: _Canvas, obj_id: int, obj: SyntheticObject,
                 proj: np.ndarray) -> int:
    """Draws one object; returns the number of in-image silhouette pixels."""
    corners = box_corners(obj)
    uv, _ = project_points(corners, proj)
    rect = _pixel_rect(uv)
    if rect is None:
        return 0
    coverage = np.zeros((rect[3] - rect[1] + 1, rect[2] - rect[0] + 1),
                        dtype=bool)
    for face in _visible_faces(obj, corners, _camera_centre(proj)):
        coverage |= _draw_face(canvas, obj_id, obj, face, corners, proj, rect)
    return int(np.count_nonzero(coverage))


def _finish_image(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Slight blur (anti-aliasing) and sensor noise; returns uint8."""
    image = cv2.GaussianBlur(image, (0, 0), IMAGE_BLUR_SIGMA)
    noise = rng.standard_normal(size=image.shape[:2] + (1, ),
                                dtype=np.float32)
    image += noise * np.float32(IMAGE_NOISE_SD) + np.float32(0.5)
    return np.clip(image, 0, 255).astype(np.uint8)  # +0.5: round half up


def _make_label(obj: SyntheticObject, proj: np.ndarray,
                visible_fraction: float) -> KittiLabel:
    """Builds the KITTI label of a rendered object."""
    uv, _ = project_points(box_corners(obj), proj)
    return KittiLabel(
        name=obj.name,
        truncated=_truncation(uv),
        occluded=occlusion_level(visible_fraction),
        alpha=compute_alpha(obj.ry, obj.x, obj.z),
        bbox=_clipped_bbox(uv),
        dimensions=(obj.h, obj.w, obj.l),
        location=(obj.x, obj.y, obj.z),
        rotation_y=obj.ry,
        visible_fraction=visible_fraction)


def render_frame(
    objects: Sequence[SyntheticObject],
    calib: Dict[str, np.ndarray],
    rng: np.random.Generator,
    background: Optional[np.ndarray] = None
) -> Tuple[np.ndarray, List[KittiLabel]]:
    """Renders explicit objects and computes their KITTI labels.

    Objects are first rounded with :func:`quantize_object`; objects that are
    too close or entirely outside the image are dropped (not drawn, no
    label). Faces are z-buffered per pixel, so occlusion is exact.

    Args:
        objects: Objects to draw (any order).
        calib: Calibration with ``P2``.
        rng: Random generator for the background and the sensor noise.
        background: Optional float32/uint8 (H, W, 3) background; rendered
            with :func:`render_background` when None.

    Returns:
        tuple: uint8 BGR image (H, W, 3) and the labels of the kept objects
        in input order.
    """
    proj = np.asarray(calib['P2'], dtype=np.float64)
    kept = [quantize_object(obj) for obj in objects]
    kept = [obj for obj in kept if _is_renderable(obj, proj)]
    if background is None:
        background = render_background(rng, calib)
    canvas = _Canvas(
        image=np.array(background, dtype=np.float32),
        inv_depth=np.zeros((IMAGE_HEIGHT, IMAGE_WIDTH), dtype=np.float64),
        ids=np.full((IMAGE_HEIGHT, IMAGE_WIDTH), -1, dtype=np.int32))
    silhouette_pixels = [
        _draw_object(canvas, k, obj, proj) for k, obj in enumerate(kept)
    ]
    won = np.bincount(canvas.ids[canvas.ids >= 0], minlength=len(kept))
    labels = []
    for k, obj in enumerate(kept):
        fraction = won[k] / silhouette_pixels[k] if silhouette_pixels[k] else 0
        labels.append(_make_label(obj, proj, min(float(fraction), 1.0)))
    return _finish_image(canvas.image, rng), labels


# ------------------------------------------------------------------- dataset
def frame_rng(seed: int, frame_index: int,
              stream: int = TRAIN_STREAM) -> np.random.Generator:
    """Independent per-frame generator seeded from (seed, index, stream).

    Args:
        seed: Dataset seed (non-negative).
        frame_index: Frame id within its split.
        stream: :data:`TRAIN_STREAM` (training/) or :data:`TEST_STREAM`.

    Returns:
        np.random.Generator: Generator independent of worker scheduling.
    """
    return np.random.default_rng(
        np.random.SeedSequence([int(seed), int(frame_index), int(stream)]))


def generate_frame(
    seed: int,
    frame_index: int,
    stream: int = TRAIN_STREAM,
    calib: Optional[Dict[str, np.ndarray]] = None
) -> Tuple[np.ndarray, List[KittiLabel]]:
    """Samples and renders one random frame deterministically.

    Args:
        seed: Dataset seed.
        frame_index: Frame id.
        stream: Random stream (training or testing split).
        calib: Calibration; :func:`default_calib` when None.

    Returns:
        tuple: uint8 BGR image (H, W, 3) and its labels.
    """
    calib = default_calib() if calib is None else calib
    rng = frame_rng(seed, frame_index, stream)
    objects = sample_objects(rng, calib)
    return render_frame(objects, calib, rng)


def write_frame(split_dir: Path, frame_index: int, image: np.ndarray,
                calib: Dict[str, np.ndarray],
                labels: Optional[Sequence[KittiLabel]] = None) -> None:
    """Writes ``image_2``, ``calib`` and (optionally) ``label_2`` files.

    Args:
        split_dir: ``out_dir/training`` or ``out_dir/testing``.
        frame_index: Frame id used for the ``%06d`` file names.
        image: uint8 BGR image.
        calib: Calibration to write.
        labels: Labels to write; no ``label_2`` file when None.
    """
    name = '%06d' % frame_index
    split_dir = Path(split_dir)
    if not cv2.imwrite(str(split_dir / 'image_2' / (name + '.png')), image):
        raise IOError('could not write image %s' % name)
    (split_dir / 'calib' / (name + '.txt')).write_text(format_calib(calib))
    if labels is not None:
        text = ''.join(label.to_line() + '\n' for label in labels)
        (split_dir / 'label_2' / (name + '.txt')).write_text(text)


def _frame_task(task: Tuple[str, str, int, int, int]) -> Dict[str, int]:
    """Worker: generates and writes one frame, returns class counts."""
    out_dir, split, frame_index, seed, stream = task
    calib = default_calib()
    image, labels = generate_frame(seed, frame_index, stream, calib)
    with_labels = split == SPLIT_TRAINING
    write_frame(Path(out_dir) / split, frame_index, image, calib,
                labels if with_labels else None)
    counts: Dict[str, int] = {}
    for label in labels:
        counts[label.name] = counts.get(label.name, 0) + 1
    return counts if with_labels else {}


def _make_dirs(out_dir: Path) -> None:
    """Creates the KITTI folder layout."""
    for sub in ('training/image_2', 'training/calib', 'training/label_2',
                'testing/image_2', 'testing/calib', 'ImageSets'):
        (out_dir / sub).mkdir(parents=True, exist_ok=True)


def _write_image_sets(out_dir: Path, num_train: int, num_val: int,
                      num_test: int) -> None:
    """Writes train/val/trainval/test id lists."""
    train = list(range(num_train))
    val = list(range(num_train, num_train + num_val))
    splits = {'train': train, 'val': val, 'trainval': train + val,
              'test': list(range(num_test))}
    for name, ids in splits.items():
        text = ''.join('%06d\n' % i for i in ids)
        (out_dir / 'ImageSets' / (name + '.txt')).write_text(text)


def _run_tasks(tasks: List[Tuple[str, str, int, int, int]],
               workers: int) -> List[Dict[str, int]]:
    """Runs frame tasks serially or in a forked process pool.

    OpenCV's thread pool is not fork-safe (a child that touches the
    inherited pool can deadlock), so it is shut down in the parent before
    forking and restored afterwards; workers then run OpenCV serially.
    """
    if workers <= 1 or len(tasks) <= 1:
        return [_frame_task(task) for task in tasks]
    cv2_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        with multiprocessing.get_context('fork').Pool(workers) as pool:
            return pool.map(_frame_task, tasks, chunksize=POOL_CHUNKSIZE)
    finally:
        cv2.setNumThreads(cv2_threads)


def create_synthetic_kitti(out_dir: str,
                           num_train: int = 200,
                           num_val: int = 50,
                           num_test: int = DEFAULT_NUM_TEST,
                           seed: int = 0,
                           workers: int = 1) -> Dict[str, object]:
    """Generates the full synthetic dataset in KITTI layout.

    Training frames are ``000000 .. num_train + num_val - 1`` (train ids
    first, then val ids); testing frames ``000000 .. num_test - 1`` live in
    ``testing/`` without labels. Existing files are overwritten; stale
    extra frames from a larger previous run are left in place but are not
    listed in ``ImageSets``.

    Args:
        out_dir: Output root folder.
        num_train: Number of training-split frames.
        num_val: Number of validation-split frames.
        num_test: Number of testing frames (0 writes an empty test.txt).
        seed: Dataset seed; output is a pure function of the arguments
            (except ``workers``, which does not change it).
        workers: Worker processes (1 = serial).

    Returns:
        dict: ``num_train``, ``num_val``, ``num_test`` and ``objects``
        (class -> count over training/).
    """
    root = Path(out_dir)
    _make_dirs(root)
    tasks = [(str(root), SPLIT_TRAINING, i, seed, TRAIN_STREAM)
             for i in range(num_train + num_val)]
    tasks += [(str(root), SPLIT_TESTING, i, seed, TEST_STREAM)
              for i in range(num_test)]
    totals: Dict[str, int] = {name: 0 for name in CLASS_NAMES}
    for counts in _run_tasks(tasks, workers):
        for name, count in counts.items():
            totals[name] = totals.get(name, 0) + count
    _write_image_sets(root, num_train, num_val, num_test)
    return {'num_train': num_train, 'num_val': num_val,
            'num_test': num_test, 'objects': totals}
